"""The end-to-end demo, what the project is for in a few minutes: generate a small 2D plate set,
fine-tune the shipped pre-trained SguNet (``abcd-mini``, Uniform mapping) and train the same model
from scratch side by side for the same steps (one process and one CPU thread each), score both
next to the predictors that learn nothing, roll the shipped ``plate2d`` out on the same plates when
it is there, and write a Markdown report with pictures."""
from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

DEMO_SPLITS = {"train": 32, "valid": 4, "test": 8}
DEMO_STEPS = 600
CONFIG = "sgunet_deformable_plate"
PRETRAINED = "abcd-mini"  # pre-trained on ABCD-like CAD pairs (3D), transferred to the 2D plate
TRAINED_2D = "plate2d"  # a shipped 2D plate model, trained on far more plates for far longer
ARMS = {"fine-tuned": "fine-tuned from abcd-mini (Uniform)", "scratch": "from scratch"}
OVERRIDES = ["train.valid_every=100", "train.valid_trajectories=4", "train.log_every=50",
             "train.checkpoint_every=100"]  # the config's training recipe otherwise
STEPS_PER_S = 2.0  # one CPU core beside the other arm, batch 8, validation included: what the estimate assumes


def _train_arm(args: tuple) -> tuple[str, dict]:
    import torch

    from ..config import load_config
    from ..train.finetune import make_prepare
    from ..train.loop import train

    arm, data, out, steps, device = args
    torch.set_num_threads(1)
    logging.basicConfig(level=logging.INFO, format=f"%(asctime)s {arm}: %(message)s")
    prepare = make_prepare(PRETRAINED, "uniform") if arm == "fine-tuned" else None
    return arm, train(load_config(CONFIG, OVERRIDES), data, out, steps=steps, seed=0, resume=True,
                      prepare=prepare, progress=False, device=device)


def _trivial_curves(data: Path, split: str) -> dict[str, list[float]]:
    """RMSE per rollout step of the two predictors that learn nothing, over a split's trajectories."""
    from ..data.storage import TrajectoryStore
    from ..mesh import OBSTACLE
    from ..simulate.metrics import step_errors, trivial_predictions

    store, errors = TrajectoryStore(data), {}
    for position in range(len(store.split_entries(split))):
        traj = store.load(split, position)
        truth, scored = traj["world_pos"].astype(float), traj["node_type"] != OBSTACLE
        for name, pred in trivial_predictions(traj).items():
            errors.setdefault(name, []).append(step_errors(pred, truth, scored))
    return {name: np.sqrt(np.mean(e, axis=0)).tolist() for name, e in errors.items()}


def run_demo(out: Path, steps: int | None = None, device: str = "auto") -> Path:
    """Generate plates, fine-tune and train from scratch side by side for ``steps`` steps each,
    evaluate both (and ``plate2d`` if shipped) next to the trivial predictors, draw and report;
    returns the report's path."""
    from ..data.generate import generate
    from ..parallel import spawn_pool
    from ..simulate.evaluate import evaluate_run
    from ..simulate.shipped import shipped_models

    steps = steps or DEMO_STEPS
    shipped = {m["name"] for m in shipped_models()}
    expected = (30 + steps / STEPS_PER_S + 30) / 60
    print(f"sgunet demo: generate {sum(DEMO_SPLITS.values())} 2D plate trajectories "
          f"({DEMO_SPLITS['train']} to train on), then train SguNet {steps} steps twice side by side "
          f"(one CPU thread each): {ARMS['fine-tuned']} and {ARMS['scratch']}; evaluate both"
          f"{' and the shipped plate2d' if TRAINED_2D in shipped else ''} on the test plates next to the "
          f"trivial predictors. Expected: about {expected:.0f} min on 2 CPU cores. Report: {out / 'report.md'}", flush=True)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    data = out / "data"
    gen = generate("deformable_plate", data, DEMO_SPLITS, seed=0, workers=2)
    times = {"generate": time.perf_counter() - t0}
    jobs = [(arm, str(data), str(out / "runs" / arm), steps, device) for arm in ARMS]
    with spawn_pool(2) as pool:
        summaries = dict(pool.map(_train_arm, jobs))
    times["train"] = time.perf_counter() - t0 - times["generate"]
    models = {arm: out / "runs" / arm for arm in ARMS}
    if TRAINED_2D in shipped:
        models[TRAINED_2D] = TRAINED_2D
    results = {name: evaluate_run(run, data, "test", keep_predictions=True, device=device) for name, run in models.items()}
    times["evaluate"] = time.perf_counter() - t0 - times["generate"] - times["train"]
    report = _write_report(out, data, gen, summaries, results, times, steps)
    print(f"demo finished in {(time.perf_counter() - t0) / 60:.1f} min; report: {report}")
    return report


def _pictures(out: Path, data: Path, summaries: dict, results: dict) -> dict[str, Path]:
    from ..data.storage import TrajectoryStore
    from ..viz.render import compare_frames, validation_curves

    curves = validation_curves({ARMS[a]: [(h["step"], h["valid_rmse"]) for h in s["history"]] for a, s in summaries.items()},
                               out / "validation_curves.png", title="validation rollout RMSE while training")
    per_step = {name: list(enumerate(r["rmse_per_step"], start=1)) for name, r in results.items()}
    for name, curve in _trivial_curves(data, "test").items():
        per_step[f"{name} (trivial)"] = list(enumerate(curve, start=1))
    error = validation_curves(per_step, out / "error_vs_step.png", title="test RMSE against rollout step",
                              xlabel="rollout step", ylabel="RMSE at that step (over the test plates)")
    rows = {name: r["per_trajectory"][0]["prediction"] for name, r in results.items()}
    traj = TrajectoryStore(data).load(*results["scratch"]["per_trajectory"][0]["trajectory"])
    rows["ground truth"] = traj["world_pos"].astype(float)
    last = len(traj["world_pos"]) - 1
    rollout = compare_frames(rows, traj["cells"], traj["mesh_pos"], [last // 2, last], out / "rollout_test0.png")
    return {"curves": curves, "error": error, "rollout": rollout}


def _write_report(out: Path, data: Path, gen: dict, summaries: dict, results: dict, times: dict, steps: int) -> Path:
    from ..simulate.metrics import shown

    pictures = _pictures(out, data, summaries, results)
    for r in results.values():
        for p in r["per_trajectory"]:
            p.pop("prediction", None)
    first = results["scratch"]["summary"]
    lines = ["# sgunet demo report", "",
             f"Made by `sgunet demo` on {DEMO_SPLITS['train']}/{DEMO_SPLITS['valid']}/{DEMO_SPLITS['test']} freshly "
             f"generated 2D plate trajectories (50 steps each; generated in {times['generate']:.0f} s). SguNet "
             f"(`{CONFIG}`) trained {steps} steps at batch 8, seed 0, twice side by side ({times['train']:.0f} s): "
             f"{ARMS['fine-tuned']}, and {ARMS['scratch']}. Test rollout RMSE from the best-validation checkpoint, "
             "mean ± std over the test plates. One seed on a few plates: a demonstration, not a benchmark "
             "(the measured transfer study: docs/experiments.md).", "",
             "| model | best valid RMSE | test RMSE | × rest | × rigid follow | strain error × true | s/step | FEA s/step |",
             "|---|---|---|---|---|---|---|---|"]
    for name, r in results.items():
        s = r["summary"]
        label = ARMS.get(name, f"shipped `{name}` (no training here)")
        valid = f"{summaries[name]['best_valid_rmse']:.4g}" if name in summaries else "–"
        lines.append(f"| {label} | {valid} | {s['rmse_all']['mean']:.4g} ± {s['rmse_all']['std']:.2g} | "
                     f"{shown(s['rmse_vs_rest']['mean'])} | {shown(s['rmse_vs_follow']['mean'])} | "
                     f"{shown(s['strain_vs_true']['mean'])} | {s['rollout_s_per_step']['mean']:.4f} | "
                     f"{s.get('fea_s_per_step', {'mean': float('nan')})['mean']:.4f} |")
    gain = 1 - results["fine-tuned"]["summary"]["rmse_all"]["mean"] / first["rmse_all"]["mean"]
    lines += ["", f"Predictors that learn nothing, on the same test plates: every node at rest "
              f"{first['rest_rmse_all']['mean']:.4g}, free nodes rigidly following the obstacle "
              f"{first['follow_rmse_all']['mean']:.4g} (the × rest and × rigid follow columns are per-trajectory "
              "ratios, averaged; the strain column is pooled over the plates). "
              f"Fine-tuning changed the test RMSE by {-100 * gain:+.1f}% against training from scratch.",
              "", f"Generation: {gen['written']} trajectories written ({gen['skipped']} already present), "
              f"{gen['replaced_seeds']} failed simulations replaced by new seeds. Evaluation: {times['evaluate']:.0f} s.",
              "", f"![validation curves]({pictures['curves'].name})", "",
              f"![test RMSE against rollout step]({pictures['error'].name})", "",
              f"![test trajectory 0: rollouts and ground truth]({pictures['rollout'].name})", ""]
    (out / "report.md").write_text("\n".join(lines))
    (out / "results.json").write_text(json.dumps({"generation": gen, "times_s": times, "steps": steps, "evaluation": {
        n: {"summary": r["summary"], "rmse_per_step": r["rmse_per_step"], "per_trajectory": r["per_trajectory"]}
        for n, r in results.items()},
        "train": {n: {k: s[k] for k in ("best_valid_rmse", "steps", "wall_time_s", "history")}
                  for n, s in summaries.items()}}, indent=2))
    return out / "report.md"
