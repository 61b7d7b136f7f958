"""Does training on the model's own rollouts pay once the model fits single steps?

Every rollout-trained recipe of ``experiments/accuracy.yaml`` (pushforward 1/4/8 steps, unrolled 2/3
steps) switched on at step 250 of 2,000 and ended worse than plain next-step training: the
hypothesis was that an underfit model cannot spare the single-step fit. Here each seed first
trains the best recipe plainly (``BASE_STEPS``), then continues from that model with a warm start
(``sgunet train --init``: same weights and normalisers, a new LR schedule) for ``ARM_STEPS`` more
steps in each arm: plain next-step training (the control) and unrolled training
(``train.unroll``). Same data, seeds and steps in both arms; compared on validation.

    python experiments/finetune_unroll.py --seed 1     # one seed's chain (resumable), one core
    python experiments/finetune_unroll.py --summary    # results/accuracy/finetune_unroll.json
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from scipy import stats

CONFIG, DATA, RUNS = "sgunet_deformable_plate_pool8", "data/accuracy2d", Path("runs/finetune_unroll")
OUT = Path("results/accuracy/finetune_unroll.json")
BASE_STEPS, ARM_STEPS = 3000, 500
BASE_VALIDATION = ["train.valid_every=500", "train.valid_trajectories=20", "train.checkpoint_every=500"]
ARM_VALIDATION = ["train.valid_every=250", "train.valid_trajectories=20", "train.checkpoint_every=250"]
# the continuation's schedule: a tenth of the base's peak LR, cosine down to its final LR, no warm-up
WARM = ["train.lr=1.0e-4", "train.lr_final=1.0e-5", "train.lr_warmup=0", "train.lr_schedule=cosine"]
ARMS = {"plain": [], "unroll2": ["train.unroll=2", "train.unroll_after=0"]}


def sgunet(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "sgunet", *args], check=True,
                   env={**os.environ, "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1")})


def trained(run: Path, steps: int, *extra: str) -> None:
    """Train (or finish training) ``run`` unless its summary exists."""
    if (run / "summary.json").exists():
        return
    sgunet("train", CONFIG, *extra, "--data", DATA, "--out", str(run), "--steps", str(steps),
           *(["--resume"] if (run / "last.pt").exists() else []))


def evaluated(run: Path) -> None:
    for split in ("valid", "test"):
        if not (run / f"eval_{split}.json").exists():
            sgunet("evaluate", str(run), "--data", DATA, "--split", split, "--device", "cpu")


def chain(seed: int) -> None:
    base = RUNS / f"base_s{seed}"
    trained(base, BASE_STEPS, *BASE_VALIDATION, "--seed", str(seed))
    evaluated(base)
    for arm, extra in ARMS.items():
        run = RUNS / f"{arm}_s{seed}"
        trained(run, ARM_STEPS, *ARM_VALIDATION, *WARM, *extra, "--seed", str(seed), "--init", str(base / "last.pt"))
        evaluated(run)


def scores(run: Path) -> dict:
    summary = json.loads((run / "summary.json").read_text())
    row = {"steps": summary["steps"], "wall_s": summary["wall_time_s"], "best_valid_rmse": summary["best_valid_rmse"]}
    for split in ("valid", "test"):
        s = json.loads((run / f"eval_{split}.json").read_text())["summary"]
        row[split] = {k: s[k]["mean"] for k in ("rmse_all", "rmse_1", "rmse_10", "rmse_50", "rmse_vs_rest",
                                               "rmse_vs_follow", "rest_rmse_all", "follow_rmse_all")}
        row[split]["rmse_50_over_rmse_1"] = row[split]["rmse_50"] / row[split]["rmse_1"]
    return row


def summary() -> dict:
    seeds = sorted(int(p.name.split("_s")[1]) for p in RUNS.glob("unroll2_s*") if (p / "eval_test.json").exists())
    if not seeds:
        raise SystemExit(f"{RUNS}: no finished chain yet (run --seed S first)")
    rows = {arm: {s: scores(RUNS / f"{arm}_s{s}") for s in seeds} for arm in ("base", *ARMS)}

    def stat(arm, get):
        v = [get(r) for r in rows[arm].values()]
        return {"mean": float(np.mean(v)), "std": float(np.std(v, ddof=1)) if len(v) > 1 else 0.0, "values": v}

    # x rest / x follow: ratios of the means over the split's trajectories, as in report.md
    metrics = {"best_valid_rmse": lambda r: r["best_valid_rmse"], "valid_rmse": lambda r: r["valid"]["rmse_all"],
               "test_rmse": lambda r: r["test"]["rmse_all"], "test_vs_rest": lambda r: r["test"]["rmse_all"] / r["test"]["rest_rmse_all"],
               "test_vs_follow": lambda r: r["test"]["rmse_all"] / r["test"]["follow_rmse_all"], "test_rmse_1": lambda r: r["test"]["rmse_1"],
               "test_rmse_10": lambda r: r["test"]["rmse_10"], "test_rmse_50": lambda r: r["test"]["rmse_50"],
               "test_rmse_50_over_rmse_1": lambda r: r["test"]["rmse_50_over_rmse_1"],
               "wall_s": lambda r: r["wall_s"]}
    out = {"description": __doc__.split("\n\n")[1].replace("\n", " "), "config": CONFIG, "data": DATA,
           "seeds": seeds, "base_steps": BASE_STEPS, "arm_steps": ARM_STEPS, "warm_start": WARM,
           "batch_size": json.loads((RUNS / f"base_s{seeds[0]}" / "summary.json").read_text())["config"]["train"]["batch_size"],
           "arms": {arm: extra for arm, extra in ARMS.items()},
           "results": {arm: {m: stat(arm, f) for m, f in metrics.items()} for arm in rows}, "runs": rows}
    if len(seeds) > 1:
        def welch(a, b, m):
            return float(stats.ttest_ind([metrics[m](r) for r in rows[a].values()],
                                         [metrics[m](r) for r in rows[b].values()], equal_var=False).pvalue)
        out["welch_p"] = {f"{a} vs {b}": {m: welch(a, b, m) for m in ("best_valid_rmse", "test_rmse")}
                          for a, b in (("unroll2", "plain"), ("plain", "base"), ("unroll2", "base"))}
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, help="run this seed's chain: base, then each arm, each evaluated")
    ap.add_argument("--summary", action="store_true", help=f"write {OUT} from the finished chains")
    args = ap.parse_args(argv)
    if args.seed is not None:
        chain(args.seed)
    if args.summary:
        result = summary()
        OUT.write_text(json.dumps(result, indent=1) + "\n")
        for arm, r in result["results"].items():
            print(f"{arm:8s} best valid {r['best_valid_rmse']['mean']:.5g} ± {r['best_valid_rmse']['std']:.2g}  "
                  f"test {r['test_rmse']['mean']:.5g} = {r['test_vs_rest']['mean']:.3f}x rest  "
                  f"rmse_50/rmse_1 {r['test_rmse_50_over_rmse_1']['mean']:.1f}  wall {r['wall_s']['mean']:.0f} s")
        for pair, p in result.get("welch_p", {}).items():
            print(f"Welch p {pair}: valid {p['best_valid_rmse']:.3g}, test {p['test_rmse']:.3g}")


if __name__ == "__main__":
    main()
