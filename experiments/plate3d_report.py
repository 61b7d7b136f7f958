"""The 3D recipe study in words and numbers, read from its run records
(``results/plate3d_recipes/runs/*.json``) and the rollout / one-step diagnostics of its runs
(``results/plate3d_recipes/diagnostics/``, written by ``experiments/rollout_diagnostic.py``,
``experiments/one_step_error.py``, ``experiments/strain_breakdown.py``, ``experiments/ensemble_step.py`` and
``experiments/single_plate_fit.sh``): per row the validation RMSE beside the trivial predictors, the
mesh-edge strain error beside the true strains, steps and wall time (and their sum over the finished runs); per
2-hour candidate for the shipped model its validation curve; per diagnosed run how large
its steps are against the true ones, from the true state and in its own rollout; the shipped
model's strain error against rollout step and where it sits; what averaging models' steps leaves; how well the
recipe fits the one-step map. Rewrites the block
between ``<!-- plate3d:start -->`` and ``<!-- plate3d:end -->`` of docs/accuracy.md.

Usage: python experiments/plate3d_report.py [--print]"""
import json
import sys
from pathlib import Path

import numpy as np

from docblock import replace_block
from sgunet.simulate.metrics import mean_std_text

OUT = Path("results/plate3d_recipes")
SHIPPED = Path("results/shipped/plate3d.json")
DOC = Path("docs/accuracy.md")
STEPS_SHOWN = (0, 3, 10, 50, 98)
REFERENCE = ("scratch", "noise15e4")  # the row the levers are measured on top of


def row_lines(runs: list[dict]) -> list[str]:
    """One line per row (tag and method; scratch first): validation scores over its seeds, and the
    validation RMSE during training at the steps that every seed of the reference row reached, with
    how far each run's time-based learning-rate schedule had gone there (runs that shared a core
    with other work reached fewer steps in their time budget: at a given step their learning rate
    had decayed further, which favours them)."""
    lines = []
    rows = sorted({(r["method"], r.get("tag", "")) for r in runs},
                  key=lambda mt: (mt[0] != "scratch", mt[1] != "default", mt[1], mt[0]))
    reference = [r for r in runs if (r["method"], r.get("tag", "")) == REFERENCE]
    shown_steps = sorted(set.intersection(*({h["step"] for h in r["history"] if h["step"] % 500 == 0}
                                            for r in reference))) if reference else []
    for method, tag in rows:
        rs = [r for r in runs if (r["method"], r.get("tag", "")) == (method, tag)]
        name = f"`{tag}`" + ("" if method == "scratch" else f" fine-tuned from the ABCD pre-training ({method} mapping)")
        v = [r["scores"]["valid"] for r in rs]
        steps, minutes = ", ".join(str(r["steps"]) for r in rs), ", ".join(f"{r['wall_time_s'] / 60:.0f}" for r in rs)
        at_steps = []
        for step in shown_steps:
            points = [(h, r) for r in rs for h in r["history"] if h["step"] == step]
            if points:
                progress = ", ".join(f"{h['wall_s'] / (60 * r['config']['train']['minutes']):.0%}" for h, r in points)
                at_steps.append(f"; at step {step}: {mean_std_text([h['valid_rmse'] for h, _ in points])} "
                                f"({progress} of the time budget)")
        lines.append(
            f"- {name} ({len(rs)} seed{'s' if len(rs) > 1 else ''}; {steps} steps in {minutes} min of wall time, scoring included): "
            f"validation RMSE "
            f"{mean_std_text([s['rmse_all']['mean'] for s in v])} = {mean_std_text([s['rmse_vs_follow']['mean'] for s in v])}× "
            f"rigid follow, {mean_std_text([s['rmse_vs_rest']['mean'] for s in v])}× rest; strain error "
            f"{mean_std_text([s['strain_rmse']['mean'] for s in v])} = {mean_std_text([s['strain_vs_true']['mean'] for s in v])}× "
            f"the true strains' RMS ({v[0]['true_strain_rms']['mean']:.2g}, the same plates for every row)"
            + "".join(at_steps))
    return lines


def diagnostic_lines() -> list[str]:
    lines = []
    for path in sorted((OUT / "diagnostics").glob("rollout_*.json")):
        run = path.stem.removeprefix("rollout_")
        d = json.loads(path.read_text())
        per = d["per_step_mean_over_plates"]
        steps = ", ".join(f"step {t + 1}: true {per['true_step_rms'][t]:.2g}, from the true state "
                          f"{per['one_step_rms'][t]:.2g} (error {per['one_step_error_rms'][t]:.2g}), in the rollout "
                          f"{per['rollout_step_rms'][t]:.2g}" for t in STEPS_SHOWN if t < len(per["true_step_rms"]))
        line = (f"- `{run}`, 10 validation plates: RMS per step over the free nodes ({steps}); "
                f"consecutive error increments alike (cosine {d['error_growth_cosine_of_consecutive_steps']['mean']:.2f}: "
                f"a steady drift, not a random walk); final error "
                f"{d['final_error_over_total_displacement']:.2f}× the true total displacement")
        one = OUT / "diagnostics" / f"one_step_{run}.json"
        if one.exists():
            o = json.loads(one.read_text())
            line += (f"; one-step relative error from true states {o['relative_one_step_error']:.2f} "
                     f"(repeating the true last step: {o['repeat_last_step_relative_error']:.2f})")
        lines.append(line)
    return lines


def split_name(split: str) -> str:
    """A data split as the docs name it."""
    return "validation" if split == "valid" else split


def rms(values: list[float]) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def strain_lines() -> list[str]:
    """Where the shipped model's shape goes wrong: its strain error against rollout step on the
    card's fresh plates (its record, ``results/shipped/plate3d.json``) beside the true strains at
    those steps and over the rollout."""
    if not SHIPPED.exists():
        return []
    d = json.loads(SHIPPED.read_text())["fresh"]
    error, true = d["strain_per_step"], d["true_strain_per_step"]
    shown = [t for t in (1, 10, 50, len(error)) if t <= len(error)]
    scale = rms(true)  # the true strains' RMS over plates and steps
    first = error[0] / scale
    at = ", ".join(f"step {t}: {error[t - 1]:.2g} (true strains {true[t - 1]:.2g})" for t in shown)
    return [f"- the shipped `plate3d` on the card's {d['num_trajectories']} fresh plates "
            f"(`{SHIPPED}`, as `sgunet evaluate plate3d --data data/plate3d_fresh --json` gives them): strain error RMS over the plates at "
            f"rollout {at}; over the whole rollout {rms(error):.2g} against true "
            f"strains of {scale:.2g}. After its first step from the true state the strain error is "
            f"{first:.2g}× the true strains' RMS over the rollout"
            + (f", where the true plate has hardly strained yet (true strains {true[0]:.2g}: the actuator has not "
               "reached it)"
               if true[0] < 0.1 * error[0] else "")
            + (": above the 0.5× target before any error has accumulated, so the target needs a more precise single "
               "step, not only less drift." if first > 0.5 else ".")]


def breakdown_lines() -> list[str]:
    """Where the shipped model's strain error sits (``diagnostics/strain_breakdown_plate3d.json``,
    the output of ``experiments/strain_breakdown.py``): after its first step, the error, its rough
    part and the strain error with and without that part; over the rollout, by edge direction; one step
    from the true state at several load steps."""
    path = OUT / "diagnostics" / "strain_breakdown_plate3d.json"
    if not path.exists():
        return []
    d = json.loads(path.read_text())
    f, axes = d["after_first_step_mean_over_plates"], d["edges_along_axis"]
    by_axis = "; ".join(f"{axis}: strain error {a['strain_error_rms']:.2g} against true strains {a['true_strain_rms']:.2g}, "
                        f"median rest length {a['rest_length_median']:.2g}, "
                        f"{a['share_of_squared_strain_error']:.0%} of the squared strain error" for axis, a in axes.items())
    return [f"- the shipped `plate3d` on {d['plates']} {split_name(d['split'])} plates "
            f"(`python experiments/strain_breakdown.py plate3d --data data/plate3d_v2 --plates {d['plates']}`): after its "
            f"first step from the true state, position error {f['error_rms']:.2g} (RMS over normal nodes), of which the "
            f"rough part (each node's error minus its mesh neighbours' mean) {f['rough_rms']:.2g}; strain error "
            f"{f['strain_error_rms']:.2g}, {f['strain_error_rms_without_rough_part']:.2g} with the rough part taken out. "
            f"Over the rollout, edges mostly along x (the plate's length), y, z (its thickness): {by_axis}"
            + one_step_sentence(d["one_step_from_true_state_mean_over_plates"])]


def one_step_sentence(steps: dict) -> str:
    """The breakdown's one step from the true state at several load steps, as a sentence."""
    at = "; ".join(f"step {t}: true step {v['true_step_rms']:.2g}, the model's {v['model_step_rms']:.2g}, its error "
                   f"{v['step_error_rms']:.2g}, strain error {v['strain_error_rms']:.2g} against a true strain change of "
                   f"{v['true_strain_change_rms']:.2g}" for t, v in steps.items())
    return f". One step from the true state (RMS over normal nodes, strains over edges), at {at}"


def first_step_line(runs: list[dict]) -> list[str]:
    """The strain error after the first step from the true state (the plate still at rest), per row
    whose record has the per-step series (``strain_per_step`` of its validation scores), with the
    share of the input noise its target undoes: how precise one step is before any error has built up."""
    rows = {}
    for r in runs:
        series = r["scores"]["valid"].get("strain_per_step")
        if series and r["method"] == "scratch":
            rows.setdefault(r.get("tag", ""), []).append((r["seed"], series[0], r["config"]["data"].get("noise_correction", 1.0)))
    if not rows:
        return []
    parts = [f"`{tag}` {', '.join(f'{value:.2g}' for _, value, _ in sorted(rs))} (target undoing {rs[0][2]:.0%} of the noise)"
             for tag, rs in sorted(rows.items(), key=lambda kv: min(v for _, v, _ in kv[1]))]
    return [f"- strain error after the first step from the true state on the 20 validation plates (the plate at rest), "
            f"seed by seed where the record holds the per-step series, lowest first: {'; '.join(parts)}"]


def ensemble_line() -> list[str]:
    """Whether averaging models' steps makes one step more precise (``diagnostics/ensemble_step_plate3d.json``,
    the output of ``experiments/ensemble_step.py``): per load step each model's strain error after one step
    from the true state, the ensemble's, and the shared part that no ensemble averages away; the same for
    one model's steps from noisy copies of the true state (``diagnostics/noise_averaged_step_plate3d.json``)."""
    lines = []
    path = OUT / "diagnostics" / "ensemble_step_plate3d.json"
    if path.exists():
        d = json.loads(path.read_text())
        at = "; ".join(f"step {t}: each {', '.join(f'{e:.2g}' for e in v['strain_error_rms_each'])}, the mean of their steps "
                       f"{v['strain_error_rms_ensemble']:.2g}, shared part {v['shared_part_rms']:.2g}"
                       for t, v in d["one_step_from_true_state"].items())
        lines.append(f"- {len(d['runs'])} models averaged (`python experiments/ensemble_step.py {' '.join(d['runs'])} "
                     f"--data data/plate3d_v2 --plates {d['plates']}`, {d['plates']} {split_name(d['split'])} plates): strain error after one step "
                     f"from the true state (the root of the mean, over the plates, of each plate's mean square over its edges), at {at}")
    path = OUT / "diagnostics" / "noise_averaged_step_plate3d.json"
    if path.exists():  # the same script with --noisy-copies: one model's steps from noisy copies of the true state
        d = json.loads(path.read_text())
        at = "; ".join(f"step {t}: each copy {np.mean(v['strain_error_rms_each']):.2g} (mean over the copies), the mean of "
                       f"their steps {v['strain_error_rms_ensemble']:.2g}, the part no number of copies averages away "
                       f"{v['shared_part_rms']:.2g}" for t, v in d["one_step_from_true_state"].items())
        lines.append(f"- one model's steps from {d['noisy_copies']} noisy copies of the true state averaged (noise "
                     f"{d['noise_std']:g} on the normal nodes, as in training; `python experiments/ensemble_step.py "
                     f"{' '.join(d['runs'])} --noisy-copies {d['noisy_copies']} --noise-std {d['noise_std']:g} --data "
                     f"data/plate3d_v2 --plates {d['plates']}`, {d['plates']} {split_name(d['split'])} plates): strain "
                     f"error after one step, at {at}")
    return lines


def fit_line() -> list[str]:
    """Whether the recipe can fit the one-step map (``diagnostics/one_step_fit_*.json``, written by
    ``experiments/single_plate_fit.sh``): the shipped model's relative one-step error from the true state on
    plates it trained on and on validation plates, and that of the recipe trained on a single plate, on it."""
    fit = {p.stem.removeprefix("one_step_fit_"): json.loads(p.read_text())
           for p in sorted((OUT / "diagnostics").glob("one_step_fit_*.json"))}
    if not {"plate3d_trained", "plate3d_valid", "noise", "clean"} <= fit.keys():
        return []
    shipped, valid = fit["plate3d_trained"], fit["plate3d_valid"]
    single = "; ".join(f"{label}: {fit[name]['relative_one_step_error']:.2g} after {fit[name]['run_steps']} steps"
                       for name, label in (("noise", "with the recipe's input noise"), ("clean", "without input noise")))
    return [f"- how well the recipe fits the one-step map (`bash experiments/single_plate_fit.sh`; relative error of one "
            f"step from the true state, every third load step, repeating the true last step beside it): the shipped "
            f"`plate3d` on {shipped['trajectories']} of its training plates {shipped['relative_one_step_error']:.2g} "
            f"(repeating: {shipped['repeat_last_step_relative_error']:.2g}), on {valid['trajectories']} validation plates "
            f"{valid['relative_one_step_error']:.2g} (repeating: {valid['repeat_last_step_relative_error']:.2g}); the recipe "
            f"trained on a single training plate, on that plate ({single}; repeating: "
            f"{fit['clean']['repeat_last_step_relative_error']:.2g})"]


def ratios(summary: dict) -> str:
    """An evaluation summary's rollout RMSE over both trivial predictors' and strain error over the true strains."""
    return (f"{summary['rmse_vs_follow']['mean']:.3g}× rigid follow, {summary['rmse_vs_rest']['mean']:.3g}× rest, "
            f"strain error {summary['strain_vs_true']['mean']:.3g}× the true strains")


def repo_path(path: str) -> str:
    """A checkpoint path as the repository names it: a shipped model's file without the machine's
    checkout folder before ``src/`` (a run folder's relative path as it is)."""
    return "src/" + path.split("/src/", 1)[1] if Path(path).is_absolute() and "/src/" in path else path


def candidate_lines(candidates: list[dict]) -> list[str]:
    """One line per 2-hour training on all 120 plates (``results/plate3d_recipes/candidates/*.json``:
    the run's summary and command, and the scores on its model card when it was shipped): its
    validation RMSE during training (10 plates) at each validation, the best one, whether it is the
    shipped ``plate3d`` (the card's command) and its scores on the card's fresh plates."""
    shipped = json.loads(SHIPPED.read_text())["train_command"] if SHIPPED.exists() else None
    lines = []
    for c in candidates:
        s, fresh, valid = c["summary"], c.get("fresh"), c.get("valid")
        curve = ", ".join(f"{h['step']}: {h['valid_rmse']:.4g}" for h in s["history"])
        transfer, warm = s.get("transfer"), s.get("warm_start")
        start = (f" fine-tuned from `{transfer['pretrained']}` ({transfer['mapping']} mapping)" if transfer else
                 f" continued from `{repo_path(warm['checkpoint'])}` (step {warm['step']}"
                 f"{', the file as shipped then' if '/pretrained/' in warm['checkpoint'] else ''}), lr "
                 f"{s['config']['train']['lr']:g} -> {s['config']['train']['lr_final']:g}, batch "
                 f"{s['config']['train']['batch_size']}" if warm else "")
        state = ("the shipped `plate3d`" if c["train_command"] == shipped
                 else "shipped before, then replaced" if fresh else "not shipped")
        lines.append(f"- `{c['tag']}`{start} ({state}): "
                     f"{s['steps']} steps in {s['wall_time_s'] / 60:.0f} min of one core, best validation RMSE "
                     f"{s['best_valid_rmse']:.4g}; at each validation (step: RMSE) {curve}"
                     + (f"; on its {fresh['num_trajectories']} fresh plates (the card's): {ratios(fresh['summary'])}"
                        if fresh else "")
                     + (f"; on all {valid['num_trajectories']} validation plates (`{valid['command']}`): rollout RMSE "
                        f"{valid['summary']['rmse_all']['mean']:.4g}, {ratios(valid['summary'])}" if valid else ""))
    return lines


# the 2-hour lookahead model and its continuations, each warm-started (sgunet train --init) from the one before
CONTINUED = ("plate3d_lookahead", "plate3d_lookahead_long", "plate3d_lookahead_longer", "plate3d_lookahead_longest")
STRAIN_TARGET = 0.5  # strain error over the true strains' RMS that the 3D work asks of plate3d


def training_trend_line(candidates: list[dict]) -> list[str]:
    """How the errors on all validation plates fell with the training core-hours along the
    continued chain, and where a power law through those points (log strain error against log
    core-hours) would reach the strain target: an extrapolation, said as one."""
    by_name = {c["name"]: c for c in candidates}
    points, hours = [], 0.0
    for name in CONTINUED:
        if name not in by_name:
            break
        hours += by_name[name]["summary"]["wall_time_s"] / 3600
        if "valid" in by_name[name]:
            points.append((hours, by_name[name]["valid"]["summary"]))
    if len(points) < 3:
        return []
    h = np.log([p[0] for p in points])
    strain = np.log([p[1]["strain_vs_true"]["mean"] for p in points])
    slope, offset = np.polyfit(h, strain, 1)
    shown = "; ".join(f"{t:.1f} core-hours: {s['rmse_vs_follow']['mean']:.3g}× rigid follow, strain error "
                      f"{s['strain_vs_true']['mean']:.3g}× the true strains" for t, s in points)
    reach = (f"reaches the strain target ({STRAIN_TARGET}× the true strains) at about "
             f"{np.exp((np.log(STRAIN_TARGET) - offset) / slope):,.0f} core-hours of this training" if slope < 0
             else "does not fall towards the strain target")
    return [f"- the lookahead model and its continuations (`{'`, `'.join(CONTINUED[:len(points)])}`, each warm-started "
            f"from the one before, each with a new cosine LR schedule from a lower start), on all 20 validation plates "
            f"against the training core-hours so far: {shown}. A power law through these {len(points)} points (log strain "
            f"error against log core-hours, slope {slope:.2f}) {reach}: an extrapolation from one chain of trainings, "
            f"not a measurement"]


def block() -> list[str]:
    runs = [json.loads(p.read_text()) for p in sorted((OUT / "runs").glob("*.json"))]
    candidates = [json.loads(p.read_text()) for p in sorted((OUT / "candidates").glob("*.json"))]
    return (["Rows of `experiments/plate3d_recipes.yaml` (table and curves: `results/plate3d_recipes/table.md`; "
             "generated by `python experiments/plate3d_report.py`); the scores on all 20 validation plates from the "
             "best checkpoint, then the validation RMSE during training (5 plates) at the steps that both seeds of `noise15e4`, "
             "the row the levers are measured on top of, reached:"] + row_lines(runs)
            + ["", "Two-hour trainings on all 120 training plates, candidates for the shipped `plate3d` "
                   "(`results/plate3d_recipes/candidates/`; validation during training on 10 plates, so the "
                   "numbers compare among these lines, not with the rows above):"] + candidate_lines(candidates)
            + ["", "Diagnostics (`experiments/rollout_diagnostic.py`, `experiments/one_step_error.py`, "
                   "`experiments/strain_breakdown.py`, `experiments/ensemble_step.py`, `experiments/single_plate_fit.sh`):"]
            + diagnostic_lines() + strain_lines() + breakdown_lines() + first_step_line(runs) + ensemble_line() + fit_line()
            + training_trend_line(candidates)
            + ["", f"Compute of the finished rows: {sum(r['wall_time_s'] for r in runs) / 3600:.1f} core-hours over "
               f"{len(runs)} runs (`wall_time_s` of the run records, scoring included); the 2-hour candidates: "
               f"{sum(c['summary']['wall_time_s'] for c in candidates) / 3600:.1f} core-hours of training over "
               f"{len(candidates)} runs."])


def update_doc() -> None:
    replace_block(DOC, "plate3d", block())


if __name__ == "__main__":
    if "--print" in sys.argv:
        print("\n".join(block()))
    else:
        update_doc()
