"""The ``sgunet`` command line: info, generate, export, convert, train, finetune, evaluate, render, demo."""
from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from .host_memory import keep_freed_host_memory

log = logging.getLogger("sgunet")


def _setup_logging(out: Path | None = None, verbose: bool = False):
    handlers = [logging.StreamHandler(sys.stderr)]
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        handlers.append(logging.FileHandler(out / "sgunet.log"))
    logging.basicConfig(level=logging.DEBUG if verbose else logging.INFO, handlers=handlers, force=True,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")


# ------------------------------------------------------------------ info
def cmd_info(args: argparse.Namespace) -> int | None:
    """Print a config's parameter count, receptive field and message-passing steps (next to Table 1's)."""
    from .config import load_config
    from .models import build_model, parameter_count, receptive_field
    from .models.factory import message_passing_steps

    cfg = load_config(args.config, args.override)
    m = cfg["model"]
    info = {"name": cfg.get("name"), "model": m["type"], "parameters": parameter_count(build_model(m)),
            "receptive_field": receptive_field(m), "message_passing_steps": message_passing_steps(m),
            "paper_parameters": cfg.get("paper", {}).get("table1_parameters"),
            "paper_receptive_field": cfg.get("paper", {}).get("table1_receptive_field"),
            "batch_size": cfg["train"]["batch_size"]}
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        for k, v in info.items():
            print(f"{k:24s} {v}")


# ------------------------------------------------------------------ data
def _parse_counts(args):
    from .data.generate import default_split_counts

    if args.split:
        return {args.split: args.num}
    return default_split_counts(args.scenario, args.num)


def cmd_generate(args: argparse.Namespace) -> int | None:
    """Generate FEA trajectories of a scenario into a data set folder (resumable)."""
    from .data.generate import generate

    out = Path(args.out)
    _setup_logging(out)
    counts = _parse_counts(args)
    options = json.loads(args.options) if args.options else {}
    summary = generate(args.scenario, out, counts, seed=args.seed, workers=args.workers, backend=args.backend,
                       steps=args.steps, options=options, ray_address=args.ray_address)
    print(json.dumps(summary, indent=2))
    return 0 if summary["failed"] == 0 else 1


def _stored_position(args) -> tuple[str, int]:
    """(stored split, position) of trajectory ``--traj`` of ``--split``, as reshuffled for ``--reshuffle``."""
    from .data.splits import reshuffled_splits
    from .data.storage import TrajectoryStore

    splits = reshuffled_splits(TrajectoryStore(args.data), args.reshuffle)
    if args.split not in splits:
        raise SystemExit(f"{args.data}: no split '{args.split}' (it has {', '.join(splits)})")
    split = splits[args.split]
    if not 0 <= args.traj < len(split):
        raise SystemExit(f"{args.data}: --traj {args.traj} is outside split '{args.split}' ({len(split)} trajectories)")
    return split[args.traj]


def cmd_export(args: argparse.Namespace) -> int | None:
    """Write one stored trajectory as XDMF or VTK for ParaView."""
    from .data.export import export_trajectory
    from .data.storage import TrajectoryStore

    traj = TrajectoryStore(args.data).load(*_stored_position(args))
    for p in export_trajectory(traj, args.out, args.format):
        print(p)


def cmd_convert(args: argparse.Namespace) -> int | None:
    """Convert a DeepMind (TFRecord) or GGNS (pickle) data set into the sgunet HDF5 format."""
    from .data.formats import convert

    print(json.dumps(convert(args.source, args.out, args.format, overwrite=args.overwrite), indent=2))


# ------------------------------------------------------------------ training
def _train_config(args) -> dict:
    """The run's config: CONFIG with the command line's overrides (and ``--minutes``)."""
    from .config import load_config

    return load_config(args.config, args.override + ([f"train.minutes={args.minutes}"] if args.minutes else []))


def _train_common(args, cfg: dict, prepare=None):
    from .train.loop import train

    out = Path(args.out)
    _setup_logging(out)
    summary = train(cfg, args.data, out, steps=args.steps, seed=args.seed, fraction=args.fraction,
                    resume=args.resume, prepare=prepare, device=args.device, precision=args.precision)
    print(json.dumps({k: summary[k] for k in ("best_valid_rmse", "steps", "wall_time_s", "train_trajectories")}, indent=2))
    return summary


def cmd_train(args: argparse.Namespace) -> int | None:
    """Train a model from scratch, or from a checkpoint's weights (``--init``), on a data set."""
    cfg, prepare = _train_config(args), None
    if args.init:
        from .train.finetune import make_warm_start

        prepare = make_warm_start(args.init, cfg["model"])
    _train_common(args, cfg, prepare)
    return 0


def cmd_finetune(args: argparse.Namespace) -> int | None:
    """Train a model initialised from a pre-trained checkpoint (transfer mapping, optional L2-SP)."""
    from .train.finetune import make_prepare
    from .transfer.mapping import format_report

    cfg = _train_config(args)
    mapping = args.mapping or cfg.get("transfer", {}).get("mapping", "uniform")
    l2sp = args.l2sp if args.l2sp is not None else cfg.get("transfer", {}).get("l2sp", 0.0)
    prepare = make_prepare(args.pretrained, mapping, l2sp, args.keep_io or cfg.get("transfer", {}).get("keep_io", False))
    if args.dry_run:
        from .train.simulator import LearnedSimulator

        _, report = prepare(LearnedSimulator(cfg["model"]))
        print(format_report(report["transfer"]["tensors"]))
        return
    summary = _train_common(args, cfg, prepare)
    (Path(args.out) / "transfer_report.txt").write_text(format_report(summary["transfer"]["tensors"]) + "\n")


# ------------------------------------------------------------------ evaluation
def cmd_evaluate(args: argparse.Namespace) -> int | None:
    """Roll a run's checkpoint out on a split and report the RMSE next to the trivial predictors."""
    from .train.evaluate import evaluate_run

    result = evaluate_run(args.run, args.data, args.split, args.checkpoint, args.steps, args.limit,
                          device=args.device, precision=args.precision, batch=args.batch, compile=args.compile)
    Path(args.run, f"eval_{args.split}.json").write_text(json.dumps(result, indent=2))
    if args.json:
        print(json.dumps(result, indent=2))
        return
    for k, v in result["summary"].items():
        print(f"{k:20s} {v['mean']:.6g} ± {v['std']:.2g}  (n={v['n']})")


def cmd_render(args: argparse.Namespace) -> int | None:
    """Pictures of rollouts against the ground truth, and the error against rollout step."""
    import numpy as np

    from .data.export import export_trajectory
    from .data.storage import TrajectoryStore
    from .mesh import OBSTACLE
    from .train.evaluate import evaluate_run
    from .train.metrics import step_errors, trivial_predictions
    from .viz.render import animate, compare_frames, validation_curves

    item = _stored_position(args)
    truth_rows, preds, curves = None, {}, {}
    for run in args.run:
        res = evaluate_run(run, args.data, args.split, items=[item], keep_predictions=True, device=args.device,
                           precision=args.precision, compile=args.compile)
        record = res["per_trajectory"][0]
        preds[Path(run).name] = record.pop("prediction")
        curves[Path(run).name] = list(enumerate(record["rmse_per_step"], start=1))
    truth_rows = TrajectoryStore(args.data).load(*item)
    truth = truth_rows["world_pos"].astype(float)
    scored = truth_rows["node_type"] != OBSTACLE
    for name, pred in trivial_predictions(truth_rows).items():
        curves[f"{name} (trivial)"] = list(enumerate(np.sqrt(step_errors(pred, truth, scored)), start=1))
    rows = {**preds, "ground truth": truth_rows["world_pos"].astype(float)}
    last = len(truth_rows["world_pos"]) - 1
    steps = args.steps or sorted({last // 2, last})
    out = Path(args.out)
    print(compare_frames(rows, truth_rows["cells"], truth_rows["mesh_pos"], steps, out.with_suffix(".png")))
    print(validation_curves(curves, out.with_name(out.stem + "_error.png"), title="RMSE against rollout step",
                            xlabel="rollout step", ylabel="RMSE at that step"))
    if args.gif:
        print(animate(rows, truth_rows["cells"], truth_rows["mesh_pos"], out.with_suffix(".gif"),
                      stride=max(1, last // 40)))
    if args.vtk:
        first = next(iter(preds.values()))
        export_trajectory({**truth_rows, "world_pos": first}, out.with_suffix(".xdmf"),
                          extra_point_data={"error": first - truth_rows["world_pos"]})


def cmd_experiment(args: argparse.Namespace) -> int | None:
    """Run (or resume) an experiment grid, then write its table and plots."""
    from .experiment import load_spec, run_experiment, summarize

    spec = load_spec(args.spec)
    _setup_logging(Path(spec["out"]))
    if args.summary_only:
        print(summarize(args.spec))
        return
    done = run_experiment(args.spec, jobs=args.jobs, only=args.only, device=args.device, precision=args.precision)
    print(f"{len(done)} runs finished; table: {Path(spec['out']) / 'table.md'}")


def cmd_demo(args: argparse.Namespace) -> int | None:
    """The README's main job: generate 2D plates, train SguNet and MGN, evaluate and render."""
    from .demo import run_demo

    run_demo(Path(args.out), device=args.device)


# ------------------------------------------------------------------ parser
def build_parser() -> argparse.ArgumentParser:
    """The ``sgunet`` command line: one sub-command per task."""
    p = argparse.ArgumentParser(prog="sgunet", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("info", help="parameter count and mesh receptive field of a config")
    s.add_argument("config", help="config name (configs/*.yaml) or path")
    s.add_argument("--json", action="store_true", help="print JSON instead of text")
    s.add_argument("override", nargs="*", help="section.key=value")
    s.set_defaults(fn=cmd_info)

    s = sub.add_parser("generate", help="generate an FEA data set")
    s.add_argument("scenario", choices=["deformable_plate", "deforming_plate", "abcd"])
    s.add_argument("--out", required=True, help="data set folder (resumed if it exists)")
    s.add_argument("--num", type=int, required=True, help="trajectories (split by the scenario's ratios)")
    s.add_argument("--split", help="put all --num trajectories in this split")
    s.add_argument("--seed", type=int, default=0, help="seed of the data set (trajectory seeds derive from it)")
    s.add_argument("--workers", type=int, default=1, help="processes solving trajectories at once")
    s.add_argument("--backend", choices=["local", "ray"], default="local",
                   help="spread the solves over local processes or a Ray cluster")
    s.add_argument("--ray-address", help="address of a running Ray cluster (default: start a local one)")
    s.add_argument("--steps", type=int, help="load steps per trajectory (default: the scenario's)")
    s.add_argument("--options", help='JSON of extra scenario arguments, e.g. \'{"pool_size": 40}\'')
    s.set_defaults(fn=cmd_generate)

    s = sub.add_parser("export", help="write a trajectory as XDMF or VTK for ParaView")
    s.add_argument("--data", required=True, help="data set folder")
    s.add_argument("--split", default="train", help="train, valid or test")
    s.add_argument("--traj", type=int, default=0, help="position in the split")
    s.add_argument("--reshuffle", type=int, default=0,
                   help="use the splits as reshuffled for this experiment seed (0: the stored splits)")
    s.add_argument("--format", choices=["xdmf", "vtk"], default="xdmf")
    s.add_argument("--out", required=True, help="output file or folder")
    s.set_defaults(fn=cmd_export)

    s = sub.add_parser("convert", help="convert a DeepMind (tfrecord) or GGNS (pickle) data set to HDF5")
    s.add_argument("source", help="DeepMind data set folder (meta.json + *.tfrecord) or GGNS pickle folder")
    s.add_argument("--format", choices=["deepmind", "ggns"], required=True)
    s.add_argument("--out", required=True, help="HDF5 data set folder to write")
    s.add_argument("--overwrite", action="store_true", help="replace a non-empty --out (only once all converted)")
    s.set_defaults(fn=cmd_convert)

    for name, fn in (("train", cmd_train), ("finetune", cmd_finetune)):
        s = sub.add_parser(name, help=f"{name} a model")
        s.add_argument("config", help="config name (configs/*.yaml) or path")
        s.add_argument("override", nargs="*", help="section.key=value")
        s.add_argument("--data", required=True, help="data set folder")
        s.add_argument("--out", required=True, help="run folder (checkpoints, logs, summary)")
        s.add_argument("--steps", type=int, help="training steps (default: the config's train.steps)")
        s.add_argument("--seed", type=int, help="default: the config's train.seed")
        s.add_argument("--fraction", type=int, default=1, help="keep 1/K of the training trajectories")
        s.add_argument("--minutes", type=float,
                       help="time budget: stop at --steps or after this much wall time, whichever comes first; "
                            "the LR schedule ends with the budget (train.minutes)")
        s.add_argument("--resume", action="store_true", help="continue from the run folder's last checkpoint")
        if name == "train":
            s.add_argument("--init", metavar="CKPT",
                           help="warm start: begin from this checkpoint's weights and normalisers (same model "
                                "config), with this run's optimiser, LR schedule and steps")
        if name == "finetune":
            s.add_argument("--pretrained", required=True, help="checkpoint path or shipped name (abcd-mini)")
            s.add_argument("--mapping", choices=["uniform", "first-n"],
                           help="how blocks of the pre-trained model map to the new one (default: the config's)")
            s.add_argument("--l2sp", type=float, help="L2-SP weight towards the pre-trained weights (default: the config's)")
            s.add_argument("--keep-io", action="store_true", help="keep encoder/decoder MLPs when shapes match")
            s.add_argument("--dry-run", action="store_true", help="print the transfer report and stop")
        _add_engine_options(s)
        s.set_defaults(fn=fn)

    s = sub.add_parser("evaluate", help="rollout RMSE of a run")
    s.add_argument("run", help="run folder of sgunet train / finetune")
    s.add_argument("--data", required=True, help="data set folder")
    s.add_argument("--split", default="test", help="train, valid or test")
    s.add_argument("--checkpoint", default="best", choices=["best", "last"])
    s.add_argument("--steps", type=int, help="roll out only the first STEPS steps (default: whole trajectories)")
    s.add_argument("--limit", type=int, help="only the first LIMIT trajectories of the split")
    s.add_argument("--batch", type=int, default=1, help="trajectories rolled out together as one batch")
    s.add_argument("--json", action="store_true",
                   help="print the summary and per-trajectory scores (with the error at every step) as JSON")
    _add_engine_options(s, compile=True)
    s.set_defaults(fn=cmd_evaluate)

    s = sub.add_parser("render", help="prediction vs ground truth pictures")
    s.add_argument("run", nargs="+", help="run folders, one row of pictures each")
    s.add_argument("--data", required=True, help="data set folder")
    s.add_argument("--split", default="test", help="train, valid or test")
    s.add_argument("--traj", type=int, default=0, help="position in the split")
    s.add_argument("--reshuffle", type=int, default=0,
                   help="use the splits as reshuffled for this experiment seed (0: the stored splits)")
    s.add_argument("--steps", type=int, nargs="*", help="rollout steps to draw (default: the middle and the last)")
    s.add_argument("--gif", action="store_true", help="also write OUT.gif, an animation of the rollout")
    s.add_argument("--vtk", action="store_true", help="also write OUT.xdmf: the first run's rollout with its error, for ParaView")
    s.add_argument("--out", required=True, help="picture path without suffix: writes OUT.png and OUT_error.png")
    _add_engine_options(s, compile=True)
    s.set_defaults(fn=cmd_render)

    s = sub.add_parser("experiment", help="run (or resume) an experiment grid and write its table")
    s.add_argument("spec", help="experiment YAML (experiments/*.yaml)")
    s.add_argument("--jobs", type=int, default=2, help="runs at a time, one CPU thread each")
    s.add_argument("--only", help="run only the runs whose id contains this text")
    s.add_argument("--summary-only", action="store_true", help="only rebuild the table and plots")
    _add_engine_options(s)
    s.set_defaults(fn=cmd_experiment)

    s = sub.add_parser("demo", help="small end-to-end run on generated 2D plates")
    s.add_argument("--out", default="runs/demo", help="folder for the data, runs and report")
    _add_engine_options(s, precision=False)
    s.set_defaults(fn=cmd_demo)
    return p


def _add_engine_options(s, precision: bool = True, compile: bool = False) -> None:
    s.add_argument("--device", default="auto", help="auto (CUDA if available), cpu, cuda or cuda:K")
    if precision:
        s.add_argument("--precision", choices=["fp32", "bf16", "auto"],
                       help="model arithmetic: bf16 autocast for the MLPs, or auto: bf16 where the CPU/GPU "
                            "multiplies bf16 natively (AVX512-BF16, AMX, CUDA), else fp32 (default: the config's, fp32)")
    if compile:
        s.add_argument("--compile", action="store_true",
                       help="torch.compile the model (slow first step; faster rollouts, see benchmarks/rollout_vs_fea.py)")


def main(argv: list[str] | None = None) -> None:
    """Entry point of ``sgunet``: parse, run the sub-command and exit with its code; known errors
    become a one-line message and exit code 2."""
    keep_freed_host_memory()  # before torch is imported: torch reads THP_MEM_ALLOC_ENABLE once
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    # section.key=value overrides may also follow the options (argparse takes them only before)
    if extra and hasattr(args, "override") and all("=" in e and not e.startswith("-") for e in extra):
        args.override = list(args.override or []) + extra
    elif extra:
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    if not logging.getLogger().handlers:
        _setup_logging()
    try:
        code = args.fn(args)
    except (ValueError, FileNotFoundError, OSError) as exc:
        log.error("%s", exc)
        sys.exit(2)
    sys.exit(code or 0)


if __name__ == "__main__":
    main()
