"""The accuracy study's report: per recipe, validation rollout RMSE against training
step and against wall-clock time (mean over seeds), test RMSE next to the two trivial predictors
on the same test trajectories, RMSE@1/@10/@50, error growth rmse_50 / rmse_1, Welch p-values of each
recipe against the first one, and the error against rollout step. Reads the run JSONs of
``sgunet experiment experiments/accuracy.yaml``; writes results/accuracy/report.md and pictures.

A longer run of the configs' default recipe (``sgunet train`` + ``sgunet evaluate --json`` into its
folder) is recorded with ``--long RUN_DIR`` (copied to results/accuracy/<name>.json) and reported
below the table: best validation at 1,000 / 2,000 / 3,000 / 4,000 steps and its test scores.

Usage: python experiments/accuracy_report.py [SPEC] [--long RUN_DIR]"""
import json
import re
import sys
from pathlib import Path

import numpy as np
from scipy import stats

from docblock import replace_block
from sgunet.data.storage import TrajectoryStore
from sgunet.mesh import OBSTACLE
from sgunet.apps.experiment import experiment_splits, load_spec
from sgunet.train.runlog import logged_losses
from sgunet.simulate.metrics import baseline_rmse, mean_std_text
from sgunet.viz.render import validation_curves


def long_runs(out: Path) -> list[Path]:
    """The single long runs recorded with ``--long`` (one JSON each)."""
    return sorted(out.glob("default_*.json")) + sorted(out.glob("pool8*.json"))


def warm_unroll_lines(out: Path) -> list[str]:
    """Lines on ``finetune_unroll.json`` (``experiments/finetune_unroll.py --summary``), if it exists:
    per arm the best validation, test and error growth, then the Welch p-values."""
    path = out / "finetune_unroll.json"
    if not path.exists():
        return []
    rec = json.loads(path.read_text())
    res = rec["results"]
    lines = [f"Rollout training on a model that fits single steps (`experiments/finetune_unroll.py`, "
             f"{len(rec['seeds'])} seeds): `{rec['config']}` trained {rec['base_steps']} steps at batch "
             f"{rec['batch_size']} (base), then {rec['arm_steps']} more steps from its last checkpoint "
             f"(`sgunet train --init`, {', '.join(rec['warm_start'])}) plainly (plain) or with "
             f"{', '.join(rec['arms']['unroll2'])} (unroll2):"]
    for arm, r in res.items():
        m = {k: v["mean"] for k, v in r.items()}
        lines.append(f"- {arm}: best validation {r['best_valid_rmse']['mean']:.4g} ± {r['best_valid_rmse']['std']:.2g}; "
                     f"test {r['test_rmse']['mean']:.4g} ± {r['test_rmse']['std']:.2g} = {m['test_vs_rest']:.3f}× rest, "
                     f"{m['test_vs_follow']:.3f}× rigid follow; @1 {m['test_rmse_1']:.3g}, @10 {m['test_rmse_10']:.3g}, "
                     f"@50 {m['test_rmse_50']:.3g}, rmse_50 / rmse_1 {m['test_rmse_50_over_rmse_1']:.1f}; "
                     f"{m['wall_s'] / 60:.0f} min of wall time per run")
    for pair, p in rec.get("welch_p", {}).items():
        lines.append(f"- Welch p, {pair}: {p['best_valid_rmse']:.3g} on validation, {p['test_rmse']:.3g} on test")
    return lines


def budget_text(rec: dict) -> str:
    """", time budget M min" for a run trained with ``--minutes`` (``train.minutes``), else ""."""
    minutes = rec["config"]["train"].get("minutes")
    return "" if minutes is None else f" (time budget {minutes:g} min)"


def seed_groups(out: Path) -> dict[str, list[dict]]:
    """Long runs repeated with other seeds (``NAME``, ``NAME_s2``, ``NAME_s3``, ...), by ``NAME``:
    the groups of two or more runs."""
    groups = {}
    for path in long_runs(out):
        groups.setdefault(re.sub(r"_s\d+$", "", path.stem), []).append(json.loads(path.read_text()))
    return {name: sorted(recs, key=lambda r: r["seed"]) for name, recs in groups.items() if len(recs) > 1}


def seed_group_line(name: str, recs: list[dict]) -> str:
    """One line on a long run over its seeds: wall time and test RMSE against rest per seed, mean ± std."""
    ratio = [r["test"]["rmse_all"]["mean"] / r["test"]["rest_rmse_all"]["mean"] for r in recs]
    minutes = [r["wall_time_s"] / 60 for r in recs]
    return (f"`{name}` over {len(recs)} seeds ({', '.join(str(r['seed']) for r in recs)}; same command, "
            f"`--seed` changed): {', '.join(str(r['steps']) for r in recs)} steps in "
            f"{', '.join(f'{m:.1f}' for m in minutes)} min (max {max(minutes):.1f}); "
            f"test RMSE {mean_std_text([r['test']['rmse_all']['mean'] for r in recs])}; "
            f"× rest {', '.join(f'{x:.3f}' for x in ratio)} = {mean_std_text(ratio, '.3g')}×; "
            f"× rigid follow {mean_std_text([r['test']['rmse_all']['mean'] / r['test']['follow_rmse_all']['mean'] for r in recs], '.3g')}×")


# the recipe choices made on these runs: (candidate row, the row it was measured against, what differs)
CHOICES = [("r8", "lr1e3nodisp", "pooling ratio 8 vs Table 1's 2, same recipe"),
           ("r8n1e3", "r8", "input noise 0.001 vs 0.0003, pooling ratio 8"),
           ("n1e3", "lr1e3nodisp", "input noise 0.001 vs 0.0003, Table 1's pooling ratio 2"),
           ("r8n1e3pf", "r8n1e3", "pushforward (one unrolled step) vs none, on the best recipe"),
           ("mgnn1e3", "mgnn3e4", "MGN baseline, input noise 0.001 vs 0.0003"),
           ("n1e3", "mgnn1e3", "SguNet vs MGN, Table 1's 2D configs on the same recipe"),
           ("r8u2e3", "r8n1e3", "input-noise std drawn per sample from [0, 0.002] vs 0.001 fixed, on the best recipe"),
           ("r8u3e3", "r8n1e3", "input-noise std drawn per sample from [0, 0.003] vs 0.001 fixed, on the best recipe"),
           ("r8n1e3noclip", "r8n1e3", "no gradient clipping vs a clip at 1.0, on the best recipe"),
           ("r8n1e3abs", "r8n1e3", "the displacement from rest x^{t+1} − x^0 as the target vs the step, on the best recipe"),
           ("r8n1e3h", "r8n1e3", "the best recipe re-run (AVX2 machine, fp32, two runs side by side) vs its first runs"),
           ("r8n1e3la", "r8n1e3h", "each edge after the prescribed step as edge inputs (model.edge_lookahead) vs none, on the "
                                   "best recipe, both rows run alike (AVX2 machine, fp32, two runs side by side)")]
# comparisons that chose nothing (the validation p-value is then not "the choice")
FINDINGS = {("n1e3", "mgnn1e3"), ("r8n1e3h", "r8n1e3")}


def score(run: dict, split: str) -> float:
    """A grid run's RMSE on ``split``: the best validation RMSE during training, or the test RMSE."""
    return run["best_valid_rmse"] if split == "valid" else run["scores"]["test"]["rmse_all"]["mean"]


def best_checkpoint_minutes(rec: dict) -> float:
    """Wall-clock minutes of training (validation included) when the best validation checkpoint was written."""
    best = min(rec["history"], key=lambda h: h["valid_rmse"])
    return best["wall_s"] / 60


def loss_spike(rec: dict, runs_dir: Path) -> float | None:
    """Largest logged training loss (mean over each log interval) over the running median of the
    ten intervals before it: from the record's ``loss_curve``, else the run folder's ``log.csv``
    (records from before the curve was kept), else None."""
    log_csv = runs_dir / rec["id"] / "log.csv"
    curve = rec.get("loss_curve") or (logged_losses(log_csv) if log_csv.exists() else None)
    if curve is None:
        return None
    losses = [loss for _, loss in curve]
    ratios = [losses[i] / np.median(losses[max(0, i - 10):i]) for i in range(3, len(losses))]
    return float(max(ratios)) if ratios else float("nan")


RECORDED_SPIKES = Path("results/accuracy/loss_spikes_recorded.json")


def recipe_loss_spike(tag: str, rs: list, runs_dir: Path) -> float:
    """The largest :func:`loss_spike` over a recipe's runs; for a recipe none of whose runs has its
    loss any more, the value an earlier report computed from their logs (``RECORDED_SPIKES``)."""
    found = [v for v in (loss_spike(r, runs_dir) for r in rs) if v is not None]
    if found:
        return max(found)
    return json.loads(RECORDED_SPIKES.read_text())["max_loss_over_running_median"].get(tag, float("nan"))


def baselines(spec, split, seed):
    store = TrajectoryStore(spec["data"])
    rows = []
    for sp, pos in experiment_splits(spec, seed)[split][: spec.get("evaluate_limit")]:
        traj = store.load(sp, pos)
        rows.append(baseline_rmse(traj, traj["node_type"] != OBSTACLE, len(traj["world_pos"])))
    return {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}


def growth_during_training(runs: list[dict], rest: dict, out: Path) -> tuple[list[str], list[Path]]:
    """Report lines and pictures of how the validation error over the first 1 / 10 / 50 steps moves
    while a model trains, for the runs whose validations recorded it (``valid_rmse_<h>``)."""
    tracked = [r for r in runs if r["history"] and "valid_rmse_1" in r["history"][0]]
    if not tracked:
        return [], []
    lines = ["", "Error growth during training (validation, all 20 plates, at each validation of the runs that "
                 "recorded it): RMSE over the first 1 / 10 / 50 steps, rmse_50 / rmse_1, and @10 / @50 over the "
                 "rest predictor's on the same plates.", "",
             "| run | step | RMSE@1 | @10 | @50 | @50 / @1 | @10 / rest | @50 / rest |", "|---|---|---|---|---|---|---|---|"]
    curves, ratios = {}, {}
    for r in tracked:
        name = f"{r['tag']} s{r['seed']}"
        for e in r["history"]:
            lines.append(f"| {name} | {e['step']} | {e['valid_rmse_1']:.3g} | {e['valid_rmse_10']:.3g} | "
                         f"{e['valid_rmse_50']:.3g} | {e['valid_rmse_50'] / e['valid_rmse_1']:.1f} | "
                         f"{e['valid_rmse_10'] / rest['rest_rmse_10']:.3f} | {e['valid_rmse_50'] / rest['rest_rmse_50']:.3f} |")
        for h in (1, 10, 50):
            curves[f"{name} @{h}"] = [(e["step"], e[f"valid_rmse_{h}"]) for e in r["history"]]
        ratios[name] = [(e["step"], e["valid_rmse_50"] / e["valid_rmse_1"]) for e in r["history"]]
    pics = [validation_curves(curves, out / "growth_vs_step.png", "validation RMSE over the first 1 / 10 / 50 steps"),
            validation_curves(ratios, out / "growth_ratio_vs_step.png", "validation rmse_50 / rmse_1 vs training step",
                              ylabel="rmse_50 / rmse_1")]
    return lines, pics


# runs of the best recipe (r8n1e3: sgunet_deformable_plate_pool8's) that differ only in length:
# the grid rows and the long runs recorded with --long
SAME_RECIPE_TAGS, SAME_RECIPE_LONG = ("r8n1e3", "r8n1e3h"), "pool8n1e3_"


def growth_extrapolation(runs: list[dict], out: Path) -> list[str]:
    """Least-squares power laws through the best recipe's runs of every length: test rmse_50 and
    rmse_50 / rmse_1 against training steps, and the steps at which each would reach the target's
    rmse_50 / rmse_1 <= 15 (an extrapolation, said so in the report)."""
    points = [(r["steps"], r["scores"]["test"]["rmse_50"]["mean"], r["scores"]["test"]["rmse_1"]["mean"])
              for r in runs if r["tag"] in SAME_RECIPE_TAGS]
    points += [(rec["steps"], rec["test"]["rmse_50"]["mean"], rec["test"]["rmse_1"]["mean"])
               for rec in (json.loads(p.read_text()) for p in sorted(out.glob(f"{SAME_RECIPE_LONG}*.json")))]
    if len({n for n, _, _ in points}) < 2:
        return []
    steps, r50, r1 = (np.array(v, float) for v in zip(*points))
    fit50 = stats.linregress(np.log(steps), np.log(r50))
    fit_ratio = stats.linregress(np.log(steps), np.log(r50 / r1))
    longest = steps >= 0.9 * steps.max()
    goal50 = 15 * r1[longest].mean()  # rmse_50 that meets 15 if rmse_1 stays where the longest runs have it
    at = {name: float(np.exp((np.log(goal) - f.intercept) / f.slope)) if f.slope < 0 else float("inf")
          for name, f, goal in (("rmse_50", fit50, goal50), ("ratio", fit_ratio, 15.0))}
    return ["", f"Extrapolation, not a measurement: power laws fitted (least squares on log-log) through the "
                f"{len(points)} runs of the best recipe (rows {', '.join(SAME_RECIPE_TAGS)} and the long runs "
                f"{SAME_RECIPE_LONG}*; {int(steps.min())}–{int(steps.max())} steps at batch 8, test split). "
                f"Test rmse_50 ∝ steps^{fit50.slope:.3f} (r² {fit50.rvalue ** 2:.2f}); rmse_50 / rmse_1 ∝ "
                f"steps^{fit_ratio.slope:.3f} (r² {fit_ratio.rvalue ** 2:.2f}): RMSE@1 falls too, as "
                f"steps^{fit50.slope - fit_ratio.slope:.3f}. rmse_50 would reach 15 × the mean RMSE@1 of the runs "
                f"within 10% of the longest's length ({goal50:.3g}) after about {at['rmse_50']:,.0f} "
                f"steps; the fitted ratio would reach 15 after about {at['ratio']:,.0f} steps."]


def main(spec_path="experiments/accuracy.yaml"):
    spec = load_spec(spec_path)
    out = Path(spec["out"])
    runs = [json.loads(p.read_text()) for p in sorted((out / "runs").glob("*.json"))]
    tags = [g["tag"] for g in spec["grid"] if any(r["tag"] == g["tag"] for r in runs)]  # spec order: old first
    base = {split: baselines(spec, split, 0) for split in ("valid", "test")}
    lines = ["# Accuracy study", "", spec["description"].strip(), "",
             f"Regenerate: `{spec['command']}` then `python experiments/accuracy_report.py`.", "",
             f"Trivial predictors on the same trajectories — validation: rest {base['valid']['rest_rmse_all']:.4g}, "
             f"rigid follow {base['valid']['follow_rmse_all']:.4g}; test: rest {base['test']['rest_rmse_all']:.4g}, "
             f"rigid follow {base['test']['follow_rmse_all']:.4g}. Over the first 1 / 10 / 50 test steps rest scores "
             f"{base['test']['rest_rmse_1']:.3g} / {base['test']['rest_rmse_10']:.3g} / {base['test']['rest_rmse_50']:.3g}: "
             "the plates do not move in the first step (the obstacle has not reached them), so rmse_50 / rmse_1 "
             "grows without bound as a model's first step gets exact; the columns @10 / rest and @50 / rest "
             "(the model's RMSE over the first h steps over rest's) say whether the error outgrows the motion.", "",
             "Recipes are ranked by **validation**; the test columns are reported, not used for choosing.", "",
             "| recipe | seeds | best valid RMSE | valid / rest | test RMSE (best-valid ckpt) | test / rest | "
             "test / follow | RMSE@1 | @10 | @50 | @50 / @1 | @10 / rest | @50 / rest | best@1000 → best@2000 | max loss / running median | wall s | "
             "p (test vs old) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    first = None
    curves_step, curves_wall, curves_err = {}, {}, {}
    for tag in tags:
        rs = [r for r in runs if r["tag"] == tag]
        test = [score(r, "test") for r in rs]
        first = first if first is not None else test
        p = stats.ttest_ind(test, first, equal_var=False).pvalue if len(rs) > 1 and test is not first else float("nan")
        h = [{e["step"]: e["valid_rmse"] for e in r["history"]} for r in rs]
        b1000 = [min(v for s, v in hh.items() if s <= 1000) for hh in h]
        b_end = [min(hh.values()) for hh in h]
        r1 = [r["scores"]["test"]["rmse_1"]["mean"] for r in rs]
        r10 = [r["scores"]["test"]["rmse_10"]["mean"] for r in rs]
        r50 = [r["scores"]["test"]["rmse_50"]["mean"] for r in rs]
        lines.append(
            f"| {tag} | {len(rs)} | {mean_std_text(b_end)} | {np.mean(b_end) / base['valid']['rest_rmse_all']:.3f} | {mean_std_text(test)} | "
            f"{np.mean(test) / base['test']['rest_rmse_all']:.3f} | {np.mean(test) / base['test']['follow_rmse_all']:.3f} | "
            f"{mean_std_text(r1, '.3g')} | {mean_std_text(r10, '.3g')} | {mean_std_text(r50, '.3g')} | {np.mean(np.array(r50) / np.array(r1)):.1f} | "
            f"{np.mean(r10) / base['test']['rest_rmse_10']:.3f} | {np.mean(r50) / base['test']['rest_rmse_50']:.3f} | "
            f"{np.mean(b1000):.4g} → {np.mean(b_end):.4g} ({100 * (1 - np.mean(b_end) / np.mean(b1000)):.0f}% better) | "
            f"{recipe_loss_spike(tag, rs, Path(spec['runs_dir'])):.1f} | "
            f"{np.mean([r['wall_time_s'] for r in rs]):.0f} | {p:.3g} |")
        steps = sorted(h[0])
        curves_step[tag] = [(s, float(np.mean([hh[s] for hh in h if s in hh]))) for s in steps]
        walls = [{e["step"]: e.get("wall_s") for e in r["history"]} for r in rs]
        if all(w.get(steps[0]) is not None for w in walls):
            curves_wall[tag] = [(float(np.mean([w[s] for w in walls if s in w])) / 60, v) for s, v in curves_step[tag]]
        per_step = [r["scores"]["test"].get("rmse_per_step") for r in rs]
        if all(per_step):
            curve = np.sqrt(np.mean(np.square(per_step), axis=0))
            curves_err[tag] = list(enumerate(curve.tolist(), start=1))
    pics = [validation_curves(curves_step, out / "valid_vs_step.png", "validation rollout RMSE vs training step")]
    if curves_wall:
        pics.append(validation_curves(curves_wall, out / "valid_vs_wall.png", "validation rollout RMSE vs wall time",
                                      xlabel="wall-clock minutes (one CPU thread)"))
    if curves_err:
        pics.append(validation_curves(curves_err, out / "test_error_vs_rollout_step.png",
                                      "test RMSE at each rollout step", xlabel="rollout step", ylabel="RMSE"))
    for path in long_runs(out):
        rec = json.loads(path.read_text())
        hist = {h["step"]: h["valid_rmse"] for h in rec["history"]}
        best = {n: min(v for k, v in hist.items() if k <= n) for n in (1000, 2000, 3000, 4000) if n <= max(hist)}
        t = rec["test"]
        precision = rec["config"]["train"].get("precision", "fp32")
        lines += ["", f"**{path.stem}** (`sgunet train {rec['config']['name']}` with the config's recipe of then, "
                      f"input noise {rec['config']['data']['noise_std']:g}, {rec['steps']} steps{budget_text(rec)}, {precision}, "
                      f"seed {rec['seed']}, "
                      f"{rec['wall_time_s'] / 60:.0f} min on one shared core, best validation checkpoint at "
                      f"{best_checkpoint_minutes(rec):.1f} min): "
                      "best validation RMSE up to step " + ", ".join(f"{n}: {v:.4g}" for n, v in best.items())
                  + (f" ({100 * (1 - best[3000] / best[1000]):.0f}% better at 3,000 than at 1,000)" if 3000 in best else "")
                  + f"; test RMSE {t['rmse_all']['mean']:.4g} ± {t['rmse_all']['std']:.2g} = "
                    f"{t['rmse_all']['mean'] / t['rest_rmse_all']['mean']:.3f}× rest, "
                    f"{t['rmse_all']['mean'] / t['follow_rmse_all']['mean']:.3f}× rigid follow (ratios of the means, "
                    f"as in the table; mean of the per-trajectory ratios {t['rmse_vs_rest']['mean']:.3f}× rest); "
                    f"@1 {t['rmse_1']['mean']:.3g}, @10 {t['rmse_10']['mean']:.3g}, @50 {t['rmse_50']['mean']:.3g}."]
    groups = seed_groups(out)
    if groups:
        lines += ["", "Long runs over seeds:", ""] + [f"- {seed_group_line(n, recs)}" for n, recs in groups.items()]
    fits = sorted(out.glob("one_step_*.json"))
    if fits:
        lines += ["", "One-step fit (`python experiments/one_step_error.py RUN`, 10 validation plates, every third "
                      "step from the true state; `--split train`: 10 training plates): relative one-step error "
                      "|Δx_pred − Δx_true| / |Δx_true|, overall and by distance to the obstacle, and that of "
                      "repeating the true last step where measured.", "",
                  "| run | plates | overall | repeat last step | " + " | ".join(
                      f"{b['band'][0]}–{b['band'][1] or '∞'}" for b in json.loads(fits[0].read_text())["by_distance_to_obstacle"]) + " |",
                  "|---|---|---|---|" + "---|" * len(json.loads(fits[0].read_text())["by_distance_to_obstacle"])]
        for path in fits:
            fit = json.loads(path.read_text())
            repeat = fit.get("repeat_last_step_relative_error")
            lines.append(f"| {path.stem.removeprefix('one_step_').removeprefix('train_')} | {fit.get('split', 'valid')} | "
                         f"{fit['relative_one_step_error']:.3f} | {'' if repeat is None else f'{repeat:.3f}'} | "
                         + " | ".join(f"{b['relative_error']:.2f}" for b in fit["by_distance_to_obstacle"]) + " |")
    warm = warm_unroll_lines(out)
    if warm:
        lines += ["", *warm]
    growth, growth_pics = growth_during_training(runs, base["valid"], out)
    lines += growth + growth_extrapolation(runs, out)
    lines += [""] + [f"![{p.stem}]({p.name})" for p in pics + growth_pics]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    print(out / "report.md")


def readme_block(spec_path="experiments/accuracy.yaml") -> list[str]:
    """Summary lines for docs/accuracy.md, made from the run JSONs (never typed)."""
    spec = load_spec(spec_path)
    out = Path(spec["out"])
    runs = [json.loads(p.read_text()) for p in sorted((out / "runs").glob("*.json"))]
    by_tag = {}
    for r in runs:
        by_tag.setdefault(r["tag"], []).append(r)
    base = baselines(spec, "test", 0)
    lines = [f"2D plate, SguNet (MGN in rows `mgn*`), {spec['steps']} steps at batch 8, test split (20 plates), mean ± std over seeds; "
             "× rest / × rigid follow: the model's mean RMSE over that predictor's on the same trajectories; "
             "@10 / rest: the same over the first 10 steps (rest scores 0 at step 1, see the report):"]
    for tag in [g["tag"] for g in spec["grid"]]:
        rs = by_tag.get(tag, [])
        if len(rs) < 3:
            continue
        test, valid = [score(r, "test") for r in rs], [score(r, "valid") for r in rs]
        ratio = [score(r, "test") / r["scores"]["test"]["rest_rmse_all"]["mean"] for r in rs]
        growth = [r["scores"]["test"]["rmse_50"]["mean"] / r["scores"]["test"]["rmse_1"]["mean"] for r in rs]
        lines.append(f"- `{tag}` ({len(rs)} seeds): best validation {mean_std_text(valid)}; test {mean_std_text(test)} = "
                     f"{np.mean(ratio):.3f}× rest; rmse_50 / rmse_1 {np.mean(growth):.0f}; "
                     f"@10 / rest {np.mean([r['scores']['test']['rmse_10']['mean'] for r in rs]) / base['rest_rmse_10']:.2f}")
    for new, old, what in CHOICES:
        if len(by_tag.get(new, [])) >= 3 and len(by_tag.get(old, [])) >= 3:
            p = {split: stats.ttest_ind([score(r, split) for r in by_tag[new]], [score(r, split) for r in by_tag[old]],
                                        equal_var=False).pvalue for split in ("valid", "test")}
            choice = "" if (new, old) in FINDINGS else " (the choice)"
            lines.append(f"- {what} (`{new}` vs `{old}`): Welch p = {p['valid']:.3g} on validation{choice}, "
                         f"{p['test']:.3g} on test")
    for path in long_runs(out):
        rec = json.loads(path.read_text())
        t = rec["test"]
        lines.append(f"- `{path.stem}` (`{rec['config']['name']}`, input noise {rec['config']['data']['noise_std']:g}, "
                     f"{rec['steps']} steps{budget_text(rec)}, {rec['config']['train'].get('precision', 'fp32')}, "
                     f"{rec['wall_time_s'] / 60:.0f} min on one shared core, best validation checkpoint at "
                     f"{best_checkpoint_minutes(rec):.0f} min, seed {rec['seed']}): "
                     f"test {t['rmse_all']['mean']:.4g} = {t['rmse_all']['mean'] / t['rest_rmse_all']['mean']:.3f}× rest, "
                     f"{t['rmse_all']['mean'] / t['follow_rmse_all']['mean']:.3f}× rigid follow; "
                     f"rmse_50 / rmse_1 {t['rmse_50']['mean'] / t['rmse_1']['mean']:.0f}")
    lines += [f"- {seed_group_line(n, recs)}" for n, recs in seed_groups(out).items()]
    runs3d = [json.loads(p.read_text()) for p in sorted(Path("results/accuracy3d/runs").glob("*.json"))]
    if runs3d:
        t3 = [r["scores"]["test"] for r in runs3d]
        lines.append(f"- 3D plate (`experiments/accuracy3d.yaml`, {runs3d[0]['steps']} steps, "
                     f"{np.mean([r['wall_time_s'] for r in runs3d]) / 60:.0f} min of one shared core per run, "
                     f"{len(runs3d)} seed{'s' if len(runs3d) > 1 else ''}): test {mean_std_text([t['rmse_all']['mean'] for t in t3])} = "
                     f"{mean_std_text([t['rmse_all']['mean'] / t['follow_rmse_all']['mean'] for t in t3], '.3g')}× rigid follow, "
                     f"{mean_std_text([t['rmse_all']['mean'] / t['rest_rmse_all']['mean'] for t in t3], '.3g')}× rest")
    warm = warm_unroll_lines(out)
    lines += [f"- {warm[0]}", *(f"  {line}" for line in warm[1:])] if warm else []
    lines += [f"- {line}" for line in growth_extrapolation(runs, out) if line]
    for path in sorted(out.glob("one_step_*.json")):
        fit = json.loads(path.read_text())
        repeat = fit.get("repeat_last_step_relative_error")
        lines.append(f"- one-step relative error from true states ({fit.get('split', 'valid')} plates), "
                     f"`{path.stem.removeprefix('one_step_').removeprefix('train_')}`: "
                     f"{fit['relative_one_step_error']:.2f}"
                     + (f" (repeating the true last step: {repeat:.2f})" if repeat is not None else ""))
    return lines


def update_doc() -> None:
    replace_block("docs/accuracy.md", "accuracy", readme_block())


def record_long(run_dir: str, out: str = "results/accuracy") -> None:
    run = Path(run_dir)
    summary = json.loads((run / "summary.json").read_text())
    test = json.loads((run / "eval_test_full.json").read_text())["summary"]
    record = {k: summary[k] for k in ("steps", "seed", "wall_time_s", "best_valid_rmse", "history",
                                      "train_trajectories", "config")}
    record["test"] = test
    (Path(out) / f"{run.name}.json").write_text(json.dumps(record, indent=2))


if __name__ == "__main__":
    args = sys.argv[1:]
    if "--doc" in args:
        update_doc()
        sys.exit(0)
    if "--long" in args:
        i = args.index("--long")
        record_long(args[i + 1])
        args = args[:i] + args[i + 2:]
    main(*args)
