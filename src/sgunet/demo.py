"""The end-to-end demo: generate a small 2D deformable-plate set, train SguNet and MGN side by side
(one process and one thread each), evaluate both on the test split, write a Markdown report."""
from __future__ import annotations

import json
import logging
import time
from pathlib import Path

log = logging.getLogger(__name__)

DEMO_SPLITS = {"train": 32, "valid": 4, "test": 6}
DEMO_STEPS = 1500
MODELS = ("sgunet_deformable_plate", "mgn_deformable_plate")
OVERRIDES = ["train.valid_every=250", "train.valid_trajectories=4", "train.log_every=50",
             "train.checkpoint_every=250"]  # the configs' training recipe otherwise


def _train_one(args):
    import torch

    from .config import load_config
    from .train.loop import train

    name, data, out, steps, device = args
    torch.set_num_threads(1)
    logging.basicConfig(level=logging.INFO, format=f"%(asctime)s {name.split('_')[0]}: %(message)s")
    cfg = load_config(name, OVERRIDES)
    return name, train(cfg, data, out, steps=steps, seed=0, resume=True, progress=False, device=device)


def run_demo(out: Path, steps: int = DEMO_STEPS, device: str = "auto") -> Path:
    """Generate 2D plates, train SguNet and MGN side by side for ``steps`` steps each, evaluate both
    next to the trivial predictors and render; returns the report's path."""
    from .data.generate import generate
    from .data.storage import TrajectoryStore
    from .parallel import spawn_pool
    from .train.evaluate import evaluate_run
    from .viz.render import compare_frames, validation_curves

    out.mkdir(parents=True, exist_ok=True)
    print(f"sgunet demo: generate {sum(DEMO_SPLITS.values())} 2D plate trajectories, train SguNet and MGN "
          f"side by side for {steps} steps each (one CPU thread each), evaluate, report in {out}", flush=True)
    t0 = time.perf_counter()
    data = out / "data"
    gen = generate("deformable_plate", data, DEMO_SPLITS, seed=0, workers=2)
    t_gen = time.perf_counter() - t0
    jobs = [(name, str(data), str(out / "runs" / name), steps, device) for name in MODELS]
    with spawn_pool(2) as pool:
        summaries = dict(pool.map(_train_one, jobs))
    t_train = time.perf_counter() - t0 - t_gen
    results = {name: evaluate_run(out / "runs" / name, data, "test", keep_predictions=True, device=device)
               for name in MODELS}
    curves = validation_curves({n: [(h["step"], h["valid_rmse"]) for h in summaries[n]["history"]] for n in MODELS},
                               out / "validation_curves.png")
    rows = {name.split("_")[0]: results[name]["per_trajectory"][0].pop("prediction") for name in MODELS}
    for r in results.values():
        for p in r["per_trajectory"]:
            p.pop("prediction", None)
    traj = TrajectoryStore(data).load("test", 0)
    rows["ground truth"] = traj["world_pos"].astype(float)
    last = len(traj["world_pos"]) - 1
    picture = compare_frames(rows, traj["cells"], traj["mesh_pos"], [last // 2, last], out / "rollout_test0.png")
    report = _report(gen, summaries, results, t_gen, t_train, steps, curves, picture)
    (out / "report.md").write_text(report)
    (out / "results.json").write_text(json.dumps({"generation": gen, "evaluation": {
        n: {"summary": r["summary"], "per_trajectory": r["per_trajectory"]} for n, r in results.items()},
        "train": {n: {k: s[k] for k in ("best_valid_rmse", "steps", "wall_time_s", "history")}
                  for n, s in summaries.items()}}, indent=2))
    print(f"demo finished in {(time.perf_counter() - t0) / 60:.1f} min; report: {out / 'report.md'}")
    return out / "report.md"


def _report(gen, summaries, results, t_gen, t_train, steps, curves, picture) -> str:
    from .models import build_model, parameter_count

    lines = ["# sgunet demo report", "",
             "Scaled-down run made by `sgunet demo` (the README's first command). Data: "
             f"{DEMO_SPLITS['train']}/{DEMO_SPLITS['valid']}/{DEMO_SPLITS['test']} generated 2D deformable-plate "
             f"trajectories (50 steps each), generated in {t_gen:.0f} s. Each model trained {steps} steps at batch 8, "
             f"seed 0, one CPU thread, side by side ({t_train:.0f} s). Test RMSE from the best-validation checkpoint, "
             "mean ± std over the test trajectories (one seed: this is a demo, not a benchmark).", "",
             "| model | parameters | best valid RMSE | test RMSE (all steps) | × rest | × rigid follow | test RMSE @1 | @10 | "
             "@50 | rollout s/step | FEA s/step |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in results.items():
        s = r["summary"]
        cfg = summaries[name]["config"]
        params = parameter_count(build_model(cfg["model"]))
        fea = s.get("fea_s_per_step", {"mean": float("nan")})["mean"]
        lines.append(f"| {name} | {params:,} | {summaries[name]['best_valid_rmse']:.4g} | "
                     f"{s['rmse_all']['mean']:.4g} ± {s['rmse_all']['std']:.2g} | {s['rmse_vs_rest']['mean']:.3f} | "
                     f"{s['rmse_vs_follow']['mean']:.3f} | {s['rmse_1']['mean']:.3g} | "
                     f"{s['rmse_10']['mean']:.3g} | {s['rmse_50']['mean']:.3g} | {s['rollout_s_per_step']['mean']:.4f} | "
                     f"{fea:.4f} |")
    first = next(iter(results.values()))["summary"]
    lines += ["", f"Predictors that learn nothing, on the same test trajectories: every node at rest "
              f"{first['rest_rmse_all']['mean']:.4g}, free nodes rigidly following the obstacle "
              f"{first['follow_rmse_all']['mean']:.4g} (the × columns are per-trajectory ratios, averaged)."]
    lines += ["", f"Generation: {gen['written']} trajectories written ({gen['skipped']} already present), "
              f"{gen['replaced_seeds']} failed simulations replaced by new seeds.", "", f"![validation curves]({curves.name})", "",
              f"![test trajectory 0: prediction vs ground truth]({picture.name})", ""]
    return "\n".join(lines)
