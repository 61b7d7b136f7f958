"""Ship a trained model: its best checkpoint without optimiser state as
``src/sgunet/pretrained/NAME.pt`` and a model card ``NAME.md`` (what it is, the data and the
commands that regenerate both, training steps, wall time, machine, and its scores on freshly
generated data next to the trivial predictors). Every number on the card is read from the run's
``summary.json`` or measured here; ``NAME.json`` keeps them for reports.

Usage: python experiments/ship_pretrained.py NAME RUN_DIR --data-command CMD --train-command CMD
           --fresh DIR --fresh-command CMD [--what TEXT] [--split test] [--pool N]
           [--continues RECORD | --continues RUN_DIR --continues-command CMD]
  --continues: for a run warm-started (``sgunet train --init``) from an earlier model, either that
          model's shipped record (``results/shipped/NAME.json``, read before it is replaced) or its
          run folder (with ``summary.json``; then ``--continues-command`` names the command that
          trained it): the card names the earlier training commands (a record's own earlier ones
          too, so a model continued twice names all three) and counts their steps and core-hours
          in the totals.
  --pool: the size of the training pool of base geometries (ABCD): the card also scores the fresh
          pairs made only of seen geometries apart from those with at least one unseen geometry.
Writes a rollout picture of the first fresh trajectory, its error and its strain error against
rollout step, the trivial predictors beside, to results/shipped/NAME_rollout*.png.
"""
import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import torch

from sgunet.config import RunConfig, known_keys
from sgunet.models import build_model, parameter_count
from sgunet.simulate.checkpoint import load_checkpoint, save_checkpoint
from sgunet.simulate.evaluate import evaluate_run
from sgunet.data.storage import DataError, TrajectoryStore
from sgunet.simulate.metrics import mean_std, shown
from sgunet.simulate.rollout import PER_STEP_KEYS
from sgunet.simulate.shipped import PRETRAINED_DIR
from sgunet.viz.rollouts import render_rollouts

LIMIT_MB = 10.0
PICTURE_CAPTIONS = {"": "rollout of fresh trajectory 0 beside the ground truth", "_error": "its RMSE against rollout step",
                    "_strain": "its mesh-edge strain error against rollout step, the true strains beside"}


def machine() -> str:
    cpu = next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                if ln.startswith("model name")), platform.processor()) if Path("/proc/cpuinfo").exists() else platform.processor()
    return f"{cpu}, PyTorch {torch.__version__}"


def cpu_threads(summary: dict) -> int:
    """The CPU threads a training ran with (summaries older than the count ran on one); a GPU
    training counts as one core."""
    return summary.get("cpu_threads", 1) if summary["device"] == "cpu" else 1


def threads_note(summary: dict) -> str:
    return f" with {cpu_threads(summary)} threads" if cpu_threads(summary) > 1 else ""


def scores_line(summary: dict, key: str) -> str:
    return f"{shown(summary[key]['mean'], '.4g')} ± {shown(summary[key]['std'], '.2g')}"


def transfer_line(transfer: dict) -> str:
    """Card line of a fine-tuned model: where its weights started (the run summary's transfer report)."""
    inits = [t["init"] for t in transfer["tensors"].values()]
    kept = sum(init != "random" for init in inits)
    return (f"- initialised from: `{transfer['pretrained']}` by the {transfer['mapping']} mapping, L2-SP "
            f"{transfer['l2sp']:g}: {kept} of {len(inits)} tensors transferred, the rest initialised at random")


def earlier_record(path: Path, command: str | None) -> dict:
    """``--continues`` read as a shipped record: a record file as it is, a run folder as the part of
    a record the card needs (its training command and its run summary)."""
    if path.is_dir():
        if not command:
            raise SystemExit(f"--continues {path}: a run folder needs --continues-command, the command that trained it")
        if not (path / "summary.json").is_file():
            raise SystemExit(f"{path / 'summary.json'}: missing (is {path} a finished run folder?)")
        return {"train_command": command, "run_summary": json.loads((path / "summary.json").read_text())}
    if command:
        raise SystemExit(f"--continues-command: only with a run folder; {path} is a record, which names its command")
    return json.loads(path.read_text())


def earlier_training(record: dict, summary: dict) -> tuple[list[dict], str]:
    """The trainings a warm-started run continued (``--continues``), oldest first: the record's own
    earlier ones (a record of a continued model), then the record's training up to the checkpoint
    the run started from; and their card line."""
    start = summary.get("warm_start")
    if start is None:
        raise SystemExit("--continues: the run's summary.json has no warm_start (was it trained with --init?)")
    before = record.get("continued_from", [])
    stages = [*(before if isinstance(before, list) else [before]),  # a record of one earlier training keeps a dict
              {"train_command": record["train_command"], "checkpoint_step": start["step"],
               **{k: record["run_summary"][k] for k in ("steps", "wall_time_s")}}]
    line = "- started from: " + ", continued to ".join(
        f"the step-{e['checkpoint_step']:,} checkpoint of `{e['train_command']}` "
        f"({e['steps']:,} steps, {e['wall_time_s'] / 3600:.1f} core-hours)" for e in stages)
    return stages, line + ", then the training below; the steps and core-hours of the headline count them all"


def by_pool(fresh: dict, data: Path, split: str, pool: int) -> list[str]:
    """Card lines: the fresh pairs whose two geometries both come from the first ``pool`` of the
    pool (seen in training) against those with at least one geometry beyond it."""
    store, groups = TrajectoryStore(data), {"seen": [], "unseen": []}
    for position, record in enumerate(fresh["per_trajectory"]):
        attrs = store.load(split, position)["attrs"]
        seen = max(int(attrs["geometry_a"]), int(attrs["geometry_b"])) < pool
        groups["seen" if seen else "unseen"].append(record)
    lines = ["", f"By geometry (the training pool holds geometries 0-{pool - 1} of the generator's pool):", ""]
    for name, what in (("seen", "both geometries from the training pool"), ("unseen", "at least one unseen geometry")):
        if groups[name]:
            ratio = mean_std(r["rmse_vs_rest"] for r in groups[name])
            lines.append(f"- {what}: {len(groups[name])} pairs, rollout RMSE "
                         f"{mean_std(r['rmse_all'] for r in groups[name])['mean']:.4g}, "
                         f"{shown(ratio['mean'])} ± {shown(ratio['std'], '.2g')}× the rest predictor")
    return lines


def main():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("name")
    p.add_argument("run", type=Path, help="run folder with summary.json and best.pt")
    p.add_argument("--data-command", required=True, help="the command that generates the training data")
    p.add_argument("--train-command", required=True, help="the command that trained the run")
    p.add_argument("--fresh", type=Path, required=True, help="freshly generated data set to score on")
    p.add_argument("--fresh-command", required=True, help="the command that generated --fresh")
    p.add_argument("--split", default="test")
    p.add_argument("--what", default="", help="one line: what the model is for")
    p.add_argument("--pool", type=int, help="size of the training pool of base geometries (ABCD)")
    p.add_argument("--continues", type=Path, help="record or run folder of the model the run was warm-started from")
    p.add_argument("--continues-command", help="with a --continues run folder: the command that trained it")
    args = p.parse_args()
    for need in (args.run / "summary.json", args.run / "best.pt"):
        if not need.is_file():
            raise SystemExit(f"{need}: missing (is {args.run} a finished run folder?)")
    summary = json.loads((args.run / "summary.json").read_text())
    if args.continues_command and not args.continues:
        raise SystemExit("--continues-command: only with --continues RUN_DIR")
    earlier, earlier_line = (earlier_training(earlier_record(args.continues, args.continues_command), summary)
                             if args.continues else (None, None))
    if args.continues and args.continues.is_dir():
        started = Path(summary["warm_start"]["checkpoint"]).parent
        if started.resolve() != args.continues.resolve():
            raise SystemExit(f"--continues {args.continues}: {args.run} was warm-started from {started}, not from this run folder")
    try:
        if not TrajectoryStore(args.fresh).split_entries(args.split):
            raise SystemExit(f"{args.fresh}: split '{args.split}' holds no trajectories")
    except DataError as e:
        raise SystemExit(str(e)) from None
    state = load_checkpoint(args.run / "best.pt")
    cfg = RunConfig.from_dict(known_keys(state["config"]))
    out = PRETRAINED_DIR / f"{args.name}.pt"
    with tempfile.TemporaryDirectory(dir=PRETRAINED_DIR) as staging:
        # scored from a staging copy, moved into place only once scoring succeeded: a failure ships nothing
        staged = Path(staging) / out.name
        save_checkpoint(staged, {"config": state["config"], "model": state["model"], "step": state["step"],
                                 "best_valid": state["best_valid"], "history": state["history"]})
        size_mb = staged.stat().st_size / 2 ** 20
        if size_mb > LIMIT_MB:
            raise SystemExit(f"{out}: {size_mb:.1f} MB, over the {LIMIT_MB} MB a shipped model may have")
        t0 = time.perf_counter()
        fresh = evaluate_run(staged, args.fresh, args.split, device="cpu")
        scored_s = time.perf_counter() - t0
        Path("results", "shipped").mkdir(parents=True, exist_ok=True)
        pictures = render_rollouts([str(staged)], args.fresh, (args.split, 0),
                                   Path("results", "shipped", f"{args.name}_rollout"), device="cpu")
        os.replace(staged, out)
    s = fresh["summary"]
    params = parameter_count(build_model(cfg.model))
    core_hours = (summary["wall_time_s"] * cpu_threads(summary) + sum(e["wall_time_s"] for e in earlier or [])) / 3600
    steps = " + ".join([*(f"{e['checkpoint_step']:,}" for e in earlier or []), f"{summary['steps']:,}"])
    lead = args.what.rstrip(": ")  # "WHAT: MODEL (CONFIG), ..." whether or not WHAT ends with its colon
    transfer = summary.get("transfer")
    trained = f"fine-tuned from `{transfer['pretrained']}` for" if transfer else "trained"
    headline = (f"{lead + ': ' if lead else ''}{cfg.model.type} ({cfg.name}), {params:,} parameters, {trained} {steps} steps "
                f"({core_hours:.1f} core-hours) on {summary['train_trajectories']} trajectories: on "
                f"{fresh['num_trajectories']} freshly generated ones {shown(s['rmse_vs_rest']['mean'])}× the rest "
                f"predictor, {shown(s['rmse_vs_follow']['mean'])}× rigid follow.").strip()
    card = [f"# Shipped model `{args.name}`", "", headline, "",
            "## What it is",
            f"- model: `{cfg.name}`, {params:,} parameters, config `{json.dumps(state['config']['model'])}`",
            f"- training data: `{args.data_command}` ({summary['train_trajectories']} training, "
            f"{summary['valid_trajectories']} validation trajectories)",
            *([transfer_line(transfer)] if transfer else []),
            *([earlier_line] if earlier else []),
            f"- training: `{args.train_command}`: {summary['steps']:,} steps at batch {cfg.train.batch_size}, seed "
            f"{summary['seed']}, lr {cfg.train.lr} -> {cfg.train.final_lr} ({cfg.train.lr_schedule}), stopped by "
            f"{summary['stopped_by']}, {summary['wall_time_s'] / 60:.0f} min of wall time on {summary['device']}"
            f"{threads_note(summary)} in "
            f"{summary['precision_ran']} ({machine()})",
            f"- checkpoint: the best validation step, {state['step']:,} (validation rollout RMSE "
            f"{state['best_valid']:.4g}); {size_mb:.1f} MB", "",
            f"## Scores on fresh data (`{args.fresh_command}`, split {args.split}, {fresh['num_trajectories']} trajectories)",
            "", "| | learned | every node at rest | rigid follow of the obstacle |", "|---|---|---|---|",
            f"| rollout RMSE | {scores_line(s, 'rmse_all')} | {scores_line(s, 'rest_rmse_all')} | "
            f"{scores_line(s, 'follow_rmse_all')} |",
            f"| learned RMSE ÷ this predictor's | 1 | {scores_line(s, 'rmse_vs_rest')} | {scores_line(s, 'rmse_vs_follow')} |",
            f"| mesh-edge strain error | {scores_line(s, 'strain_rmse')} | {scores_line(s, 'true_strain_rms')} | "
            f"{scores_line(s, 'true_strain_rms')} |", "",
            "(The ÷ row is per trajectory, averaged; both trivial "
            "predictors keep the rest shape, so their strain error is the RMS of the true strains: "
            f"the learned rollout's is {shown(s['strain_vs_true']['mean'])}× that, pooled over the trajectories.) Scored in "
            f"{scored_s:.0f} s on a CPU.", *(by_pool(fresh, args.fresh, args.split, args.pool) if args.pool else []), "",
            *[f"![{PICTURE_CAPTIONS[p.stem.rsplit('_rollout', 1)[1]]}](../../../results/shipped/{p.name})"
              for p in pictures], "",
            f"Use: `sgunet evaluate {args.name} --data DIR`, `sgunet render {args.name} --data DIR --out PICTURE`, "
            f"`sgunet finetune CONFIG --pretrained {args.name} --mapping uniform --data DIR --out RUN`.", ""]
    (PRETRAINED_DIR / f"{args.name}.md").write_text("\n".join(card))
    record = {"name": args.name, "headline": headline, "run_summary": {k: summary[k] for k in (
        "steps", "wall_time_s", "stopped_by", "train_trajectories", "valid_trajectories", "best_valid_rmse", "history",
        "device", "precision_ran")}, "fresh": {"command": args.fresh_command, "split": args.split,
        "num_trajectories": fresh["num_trajectories"], "summary": s, **{key: fresh[key] for key in PER_STEP_KEYS}},
        "data_command": args.data_command, "train_command": args.train_command, "machine": machine(), "size_mb": size_mb,
        **({"continued_from": earlier} if earlier else {})}
    Path("results", "shipped", f"{args.name}.json").write_text(json.dumps(record, indent=2))
    print(headline)


if __name__ == "__main__":
    main()
