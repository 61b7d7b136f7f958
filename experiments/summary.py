"""The summary of the transfer experiments from their run JSONs (no number typed by hand).

Usage: python experiments/summary.py [--root results] [--doc FILE]
  --root: where the experiments' results are (results/first_round: the first round's)
  --doc: rewrite FILE between its ``<!-- experiments:start/end -->`` markers (``<!-- first_round:... -->``
         for --root results/first_round) instead of printing"""
import contextlib
import io
import json
import sys
from pathlib import Path

import numpy as np
from scipy import stats

from docblock import replace_block
from sgunet.simulate.metrics import mean_std_text

PAPER_T2 = {("mgn", "scratch"): (0.062391, 0.064114, 0.070436), ("mgn", "first-n"): (0.056409, 0.057404, 0.058858),
            ("mgn", "uniform"): (0.054644, 0.055432, 0.060024), ("sgunet", "scratch"): (0.059615, 0.063806, 0.064714),
            ("sgunet", "first-n"): (0.057769, 0.059909, 0.061929),
            ("sgunet", "uniform"): (0.056966, 0.057517, 0.057560)}
PAPER_T3 = {("mgn", "scratch"): (0.007058, 0.007068, 0.007477), ("mgn", "first-n"): (0.005903, 0.006977, 0.006350),
            ("mgn", "uniform"): (0.006363, 0.006523, 0.006535), ("sgunet", "scratch"): (0.006402, 0.006585, 0.007045),
            ("sgunet", "first-n"): (0.006071, 0.005993, 0.006006),
            ("sgunet", "uniform"): (0.006173, 0.006140, 0.006272)}


ROOT = Path("results")


def load(name):
    return [json.loads(p.read_text()) for p in sorted((ROOT / name / "runs").glob("*.json"))]


def cell_runs(runs, model, method, fraction, tag=""):
    """The run records of one table cell."""
    return [r for r in runs if (r["model"], r["method"], r["fraction"], r.get("tag", "")) == (model, method, fraction, tag)]


def cell(runs, model, method, fraction, tag="", key="rmse_all"):
    """The test scores ``key`` of one table cell's runs (runs without the score, or with a ratio
    against an exact trivial predictor, None, are left out)."""
    v = [r["scores"]["test"].get(key, {}).get("mean") for r in cell_runs(runs, model, method, fraction, tag)]
    return np.array([x for x in v if x is not None])


def mean_std(v) -> str:
    return f"{mean_std_text(v)} (n={len(v)})" if len(v) else "not run"


def gain(scratch, finetuned) -> float:
    """Relative improvement of fine-tuning over scratch in percent (positive = fine-tuning better)."""
    return 100 * (scratch - finetuned) / scratch


def table(runs, paper, fractions, ratios):
    """Our test RMSE per cell beside the paper's, with the ``ratios`` ({score key: column label})
    that the runs recorded (the first round's recorded none)."""
    labels = ["all" if f == 1 else f"1/{f}" for f in fractions]
    ratios = {k: v for k, v in ratios.items() if any(k in r["scores"]["test"] for r in runs)}
    print("\n| model | method | " + " | ".join(f"{x} (ours) | " + "".join(f"{v} | " for v in ratios.values())
                                              + f"{x} (paper)" for x in labels) + " |")
    print("|---|---|" + "---|" * (2 + len(ratios)) * len(fractions))
    for (model, method), values in paper.items():
        if not any(len(cell(runs, model, method, f)) for f in fractions):
            continue
        cells = []
        for f, p in zip(fractions, values):
            extra = "".join(f" | {mean_std(cell(runs, model, method, f, key=k))}" for k in ratios)
            cells.append(mean_std(cell(runs, model, method, f)) + extra + f" | {p}")
        print(f"| {model} | {method} | " + " | ".join(cells) + " |")


def still_falling(runs, model, method, fraction) -> str:
    """Why a cell is where it is, from its validation curves: how many of its seeds had their
    lowest validation RMSE at their last validation, and the cell's mean over its last two."""
    histories = [r["history"] for r in cell_runs(runs, model, method, fraction) if len(r.get("history", [])) >= 2]
    if not histories:
        return ""
    last_best = sum(min(h, key=lambda v: v["valid_rmse"]) is h[-1] for h in histories)
    before, last = (np.mean([h[i]["valid_rmse"] for h in histories]) for i in (-2, -1))
    steps = {(h[-2]["step"], h[-1]["step"]) for h in histories}
    at = "step {} -> {}; ".format(*steps.pop()) if len(steps) == 1 else ""
    return (f": {last_best} of {len(histories)} seeds at their lowest validation RMSE at their last validation, "
            f"the mean {before:.4g} -> {last:.4g} over the last two ({at}curves_f{fraction}.png)")


def over_limit(runs, fractions, limit, key, what):
    """The learned cells whose mean ratio to a trivial predictor is above ``limit``, each with its
    validation curves' trend at the end (:func:`still_falling`)."""
    over = []
    for model in ("sgunet", "mgn"):
        for method in ("scratch", "first-n", "uniform"):
            for f in fractions:
                ratio = cell(runs, model, method, f, key=key)
                if len(ratio) and ratio.mean() > limit:
                    over.append(f"{model} {method} at {'all' if f == 1 else f'1/{f}'} data ({ratio.mean():.2f}×"
                                f"{still_falling(runs, model, method, f)})")
    if any(key in r["scores"]["test"] for r in runs):
        print(f"- Cells above {limit}× {what}: " + ("; ".join(over) if over else "none") + ".")


def core_hours(run: dict) -> float:
    """A run's core-hours: its wall time × its threads (records older than the count ran on one)."""
    return run.get("core_hours", run["wall_time_s"] / 3600)


def cost(runs) -> str:
    """Core-hours of a grid's runs: training, validation and scoring."""
    return f"{sum(core_hours(r) for r in runs):.1f} core-hours over {len(runs)} runs"


def improvements(runs, paper, fractions):
    for model in ("sgunet", "mgn"):
        for i, f in enumerate(fractions):
            a, b = cell(runs, model, "scratch", f), cell(runs, model, "uniform", f)
            if len(a) and len(b):
                ref = gain(paper[(model, "scratch")][i], paper[(model, "uniform")][i])
                test = (f"Welch t-test p = {stats.ttest_ind(a, b, equal_var=False).pvalue:.2f}"
                        if min(len(a), len(b)) > 1 else f"n = {len(a)} / {len(b)} seeds, no test")
                print(f"- {model}, {'all' if f == 1 else f'1/{f}'} data: FT-Uniform vs scratch "
                      f"{gain(a.mean(), b.mean()):+.2f}% ({test}; paper {ref:+.2f}%)")


def trivial(name, runs):
    """The predictors that learn nothing on the runs' own test trajectories (from the run records;
    the first round kept them in trivial_baselines.json)."""
    path = ROOT / name / "trivial_baselines.json"
    rest = [r["scores"]["test"]["rest_rmse_all"]["mean"] for r in runs if "rest_rmse_all" in r["scores"]["test"]]
    follow = [r["scores"]["test"]["follow_rmse_all"]["mean"] for r in runs if "follow_rmse_all" in r["scores"]["test"]]
    if rest:
        if len(set(rest)) == len(set(follow)) == 1:  # splits kept (no reshuffle): one score each
            where, rest_s, follow_s = "one split for every run", f"{rest[0]:.4g}", f"{follow[0]:.4g}"
        else:
            where, rest_s, follow_s = ("each seed's split", f"{min(rest):.4g}–{max(rest):.4g}",
                                       f"{min(follow):.4g}–{max(follow):.4g}")
        print(f"\nPredictors that learn nothing, on the same test trajectories ({where}): rest {rest_s}, "
              f"rigid follow of the obstacle {follow_s}")
    elif path.exists():
        b = json.loads(path.read_text())["mean_over_seeds"]
        print(f"\nPredictors that learn nothing, on the same test trajectories (experiments/trivial_baselines.py): "
              f"rest {b['rest']['mean']:.4g}, rigid follow of the obstacle {b['follow']['mean']:.4g}")


def grid_section(name, title, paper, fractions, limit=None, key="rmse_vs_rest", what="the rest predictor",
                 ratios=None):
    """Table, gains over scratch and trivial baselines of one grid; returns its runs."""
    runs = load(name)
    if runs:
        print(f"\n**{title}** ({ROOT / name / 'table.md'}; {cost(runs)})")
        table(runs, paper, fractions, ratios or {"rmse_vs_rest": "× rest"})
        print()
        improvements(runs, paper, fractions)
        if limit is not None:
            over_limit(runs, fractions, limit, key, what)
        trivial(name, runs)
    return runs


def verdict(holds: bool) -> str:
    """The claim on the means; the p-value beside it says whether the seeds can tell."""
    return "holds in the mean" if holds else "does not hold in the mean"


def welch(a, b) -> str:
    return f"Welch p = {stats.ttest_ind(a, b, equal_var=False).pvalue:.2g}" if min(len(a), len(b)) > 1 else "no test: one seed"


def paired(runs, fraction, first, second) -> str:
    """"; paired by seed p = ...": a seed's runs share their split and training trajectories
    whatever their (model, method) ``first`` and ``second``, so the per-seed differences are the
    samples (more power than Welch's test across the seeds' spread); empty under two common seeds."""
    a, b = ({r["seed"]: r["scores"]["test"]["rmse_all"]["mean"] for r in cell_runs(runs, *which, fraction)
             if "rmse_all" in r["scores"]["test"]} for which in (first, second))
    common = sorted(a.keys() & b.keys())
    if len(common) < 2:
        return ""
    p = stats.ttest_rel([a[s] for s in common], [b[s] for s in common]).pvalue
    return f"; paired by seed p = {p:.2g}, {' '.join(second)} lower in {sum(b[s] < a[s] for s in common)} of {len(common)} seeds"


def claims(t2, pre, t3):
    """One plain statement per claim of the paper, with its p-value, whatever its sign (the heading
    only once a claim can be tested)."""
    lines = list(claim_lines(t2, pre)) + list(claim_lines_3d(t3))
    if lines:
        print("\n**The paper's claims on our data**\n\n" + "\n".join(lines))


def ft_vs_scratch(runs, fraction, claim, holds, paper=None):
    """The claim "FT-Uniform {claim}" per model at one data fraction: the gain over scratch in %,
    whether ``holds(gain)``, its p-values and seed counts; ``paper`` (the column of PAPER_T3) adds the
    paper's gain from Table 3."""
    for model in ("sgunet", "mgn"):
        a, b = cell(runs, model, "scratch", fraction), cell(runs, model, "uniform", fraction)
        if len(a) and len(b):
            g = gain(a.mean(), b.mean())
            ref = ("" if paper is None else
                   f"; paper {gain(PAPER_T3[(model, 'scratch')][paper], PAPER_T3[(model, 'uniform')][paper]):+.2f}%")
            yield (f"- FT-Uniform {claim} ({model}{ref}): {g:+.1f}%, {verdict(holds(g))} ({welch(a, b)}, "
                   f"{len(a)} scratch / {len(b)} FT-Uniform seeds{paired(runs, fraction, (model, 'scratch'), (model, 'uniform'))}).")


def claim_lines(t2, pre):
    yield from ft_vs_scratch(t2, 16, "at least 10% better than scratch at 1/16", lambda g: g >= 10)
    for model in ("sgunet", "mgn"):
        for f in (1, 8, 16):
            u, n = cell(t2, model, "uniform", f), cell(t2, model, "first-n", f)
            if len(u) and len(n):
                yield (f"- Uniform at least as good as First-N ({model}, {'all' if f == 1 else f'1/{f}'} data): "
                       f"{u.mean():.4g} vs {n.mean():.4g}, {verdict(u.mean() <= n.mean())} ({welch(u, n)}{paired(t2, f, (model, 'first-n'), (model, 'uniform'))}).")
    yield from sgunet_vs_mgn(t2, (1, 8, 16), "data")
    yield from pretrained_claim(pre)


def pretrained_claim(pre):
    """Pre-trained SguNet vs pre-trained MGN: on the held-out ABCD pairs (Welch, from the records' mean
    ± std over pairs) and, pair by pair, on the fresh ABCD pairs that both shipped models rolled out
    (``sgunet evaluate NAME --data data/abcd_fresh --out results/pretrain/fresh/NAME.json``; paired
    t-test, where the rest predictor's per-pair errors show that both scored the very same pairs)."""
    runs = {r["model"]: r["scores"].get("test", r["scores"].get("valid")) for r in pre}
    if {"sgunet", "mgn"} <= set(runs):
        s, m = runs["sgunet"]["rmse_all"], runs["mgn"]["rmse_all"]
        p = stats.ttest_ind_from_stats(s["mean"], s["std"], s["n"], m["mean"], m["std"], m["n"], equal_var=False).pvalue
        yield (f"- Pre-trained SguNet at most pre-trained MGN's error on ABCD: {s['mean']:.4g} vs {m['mean']:.4g}, "
               f"{verdict(s['mean'] <= m['mean'])} (Welch p = {p:.2g} over {s['n']} / {m['n']} held-out pairs, one seed each).")
    paths = [ROOT / "pretrain" / "fresh" / f"{name}.json" for name in ("abcd-mini", "abcd-mini-mgn")]
    if not all(path.exists() for path in paths):
        return
    s, m = (json.loads(path.read_text())["per_trajectory"] for path in paths)
    if [t["rest_rmse_all"] for t in s] == [t["rest_rmse_all"] for t in m]:
        a, b = np.array([t["rmse_all"] for t in s]), np.array([t["rmse_all"] for t in m])
        yield (f"- The same on {len(a)} freshly generated ABCD pairs (the shipped `abcd-mini` and `abcd-mini-mgn`, "
               f"results/pretrain/fresh/): {a.mean():.4g} vs {b.mean():.4g}, {verdict(a.mean() <= b.mean())} "
               f"(paired t-test p = {stats.ttest_rel(a, b).pvalue:.2g}; SguNet lower on {int((a < b).sum())} of {len(a)} pairs).")


def claim_lines_3d(t3):
    """Table 3's claims: FT-Uniform better than scratch at 1/8 of the 3D training plates; SguNet at
    most MGN's error at equal parameters (the Table 1 rows) where both scratch cells have run."""
    yield from ft_vs_scratch(t3, 8, "better than scratch at 1/8 of the 3D plates", lambda g: g > 0, paper=2)
    yield from sgunet_vs_mgn(t3, (1, 4, 8), "of the 3D plates", seeds=True)


def sgunet_vs_mgn(runs, fractions, what, seeds=False):
    """The claim SguNet at most MGN's error at equal parameters (the Table 1 rows, scratch), at each
    fraction where both cells have run; ``what`` names the data, ``seeds`` adds the seed counts."""
    for f in fractions:
        sg, mg = cell(runs, "sgunet", "scratch", f), cell(runs, "mgn", "scratch", f)
        if len(sg) and len(mg):
            counts = f", {len(sg)} SguNet / {len(mg)} MGN seeds" if seeds else ""
            yield (f"- SguNet at most MGN's error at equal parameters (scratch, {'all' if f == 1 else f'1/{f}'} {what}): "
                   f"{sg.mean():.4g} vs {mg.mean():.4g}, {verdict(sg.mean() <= mg.mean())} ({welch(sg, mg)}{counts}"
                   f"{paired(runs, f, ('mgn', 'scratch'), ('sgunet', 'scratch'))}).")


def pretrain_section(pre):
    for r in pre:
        s = r["scores"]
        line = (f"- pre-trained {r['model']}: {r['steps']} steps ({r.get('stopped_by', 'steps')}), "
                f"{core_hours(r):.1f} core-hours")
        for split in ("train", "valid", "test"):
            if split in s:
                v = s[split]
                line += f"; {split} RMSE {v['rmse_all']['mean']:.4g}"
                if "rmse_vs_rest" in v:
                    line += (f" (rest {v['rest_rmse_all']['mean']:.4g}, rigid follow {v['follow_rmse_all']['mean']:.4g}: "
                             f"{v['rmse_vs_rest']['mean']:.3f}× / {v['rmse_vs_follow']['mean']:.3f}×)")
        print(line + " (paper, 1M steps: train / valid SguNet 4.20e-4 / 4.27e-4, MGN 8.32e-4 / 5.80e-4)")


def generation_line(path: Path) -> str:
    g = json.loads(path.read_text())
    v, w = g["vertices_per_trajectory"], g["written"]
    return (f"- data ({path}): {sum(w.values()):,} pair simulations ({w['train']} / {w['valid']} / {w['test']}) from "
            f"{g['base_geometries_used']} base geometries, {v['mean']:,.0f} vertices per pair ({v['min']:,}–{v['max']:,}); "
            f"{g['replaced_failed_seeds']} failed seeds replaced, {g['rejected_discontinuous']} rejected by the continuity "
            f"rule; FEA {g['fea_core_hours']:.1f} core-hours")


def main():
    pre = load("pretrain")
    if pre:
        print(f"**Pre-training on ABCD-mini** ({ROOT / 'pretrain' / 'table.md'})\n")
        if (ROOT / "pretrain" / "generation.json").exists():
            print(generation_line(ROOT / "pretrain" / "generation.json"))
        pretrain_section(pre)
    t2 = grid_section("table2", "Table 2, 2D deformable plate", PAPER_T2, (1, 8, 16), limit=0.30)
    t3 = grid_section("table3", "Table 3, 3D deforming plate", PAPER_T3, (1, 4, 8), limit=0.5, key="rmse_vs_follow",
                      what="rigid follow", ratios={"rmse_vs_follow": "× rigid follow", "strain_vs_true": "strain × true"})
    ab = load("ablations")
    if ab:
        print(f"\n**Ablations, 2D plate at 1/16** ({ROOT / 'ablations' / 'table.md'}; {cost(ab)})\n")
    off = cell(t2, "sgunet", "uniform", 16)
    for tag in sorted({r.get("tag", "") for r in ab} - {""}):
        on = cell(ab, "sgunet", "uniform", 16, tag)
        lam = next(r["l2sp"] for r in ab if r.get("tag") == tag)
        print(f"- L2-SP, SguNet FT-Uniform: lambda = {lam:g} {mean_std(on)} vs lambda = 0 {mean_std(off)} ({welch(on, off)})")
    for method in ("scratch", "uniform"):
        pooled, flat = cell(t2, "sgunet", method, 16), cell(t2, "mgn", method, 16)
        if ab and len(pooled) and len(flat):
            print(f"- DFS-pooling U-Net (SguNet) vs no U-Net (MGN, same encoder/decoder, equal parameters), {method}: "
                  f"{mean_std(pooled)} vs {mean_std(flat)} ({welch(pooled, flat)})")
    claims(t2, pre, t3)


def update_doc(doc: Path):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        main()
    replace_block(doc, "experiments" if ROOT == Path("results") else ROOT.name, [
        f"Output of `python experiments/summary.py --root {ROOT}` (test rollout RMSE from the best-validation "
        "checkpoint, mean ± std over seeds; paper values beside ours — different data and units, so only the "
        "orderings compare):", "", buf.getvalue().strip()])


if __name__ == "__main__":
    args = sys.argv[1:]
    if "--root" in args:
        ROOT = Path(args[args.index("--root") + 1])
    update_doc(Path(args[args.index("--doc") + 1])) if "--doc" in args else main()
