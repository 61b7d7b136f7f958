"""The ``sgunet`` command line: it parses, checks what it can before any work, and dispatches to the
library (info, models, generate, export, convert, train, finetune, evaluate, render, demo, experiment)."""
from __future__ import annotations

import argparse
import json
import logging
import shutil
import sys
from pathlib import Path

from .host_memory import keep_freed_host_memory

log = logging.getLogger("sgunet")
WORK_FILES = ("*.pt", "*.h5", "meta.json", "summary.json", "report.md")  # a new folder with these is kept


def _setup_logging(out: Path | None = None, verbose: bool = False) -> None:
    handlers = [logging.StreamHandler(sys.stderr)]
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        handlers.append(logging.FileHandler(out / "sgunet.log"))
    logging.basicConfig(level=logging.DEBUG if verbose else logging.INFO, handlers=handlers, force=True,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")


def _at_least_one(args: argparse.Namespace, *names: str) -> None:
    for name in names:  # count options: None means not given
        if (value := getattr(args, name)) is not None and value < 1:
            raise ValueError(f"--{name} must be at least 1, got {value}")


def _data_folder(path: str) -> Path:
    """``--data`` checked: an sgunet data set folder (its ``meta.json`` readable)."""
    from .data.storage import TrajectoryStore

    TrajectoryStore(path)  # raises one line naming the folder and what is wrong
    return Path(path)


# ------------------------------------------------------------------ info and shipped models
def cmd_info(args: argparse.Namespace) -> int | None:
    """Print a config's parameter count, receptive field and message-passing steps (next to Table 1's)."""
    from .config import load_config
    from .models.factory import model_summary

    info = model_summary(load_config(args.config, args.override))
    print(json.dumps(info, indent=2) if args.json else "\n".join(f"{k:24s} {v}" for k, v in info.items()))


def cmd_models(args: argparse.Namespace) -> int | None:
    """List the shipped pre-trained checkpoints with their model cards' summaries."""
    from .simulate.shipped import shipped_models

    models = shipped_models()
    print(json.dumps(models, indent=2) if args.json else "\n".join(
        f"{m['name']:16s} {m['size_mb']:5.1f} MB  {m['summary']}\n{'':16s} card: {m['card']}" for m in models))


# ------------------------------------------------------------------ data
def cmd_generate(args: argparse.Namespace) -> int | None:
    """Generate FEA trajectories of a scenario into a data set folder (resumable)."""
    from .data.generate import check_request, default_split_counts, generate

    _at_least_one(args, "num", "workers", "steps")
    try:
        options = json.loads(args.options) if args.options else {}
    except json.JSONDecodeError as exc:
        raise ValueError(f"--options: not valid JSON ({exc})") from exc
    counts = {args.split: args.num} if args.split else default_split_counts(args.scenario, args.num)
    check_request(args.scenario, args.out, options, args.steps)
    _setup_logging(Path(args.out))
    summary = generate(args.scenario, args.out, counts, seed=args.seed, workers=args.workers, backend=args.backend,
                       steps=args.steps, options=options, ray_address=args.ray_address)
    print(json.dumps(summary, indent=2))
    return 0 if summary["failed"] == 0 else 1


def cmd_export(args: argparse.Namespace) -> int | None:
    """Write one stored trajectory as XDMF or VTK for ParaView."""
    from .data.export import export_trajectory
    from .data.splits import stored_position
    from .data.storage import TrajectoryStore

    traj = TrajectoryStore(args.data).load(*stored_position(args.data, args.split, args.traj, args.reshuffle))
    for p in export_trajectory(traj, args.out, args.format):
        print(p)


def cmd_convert(args: argparse.Namespace) -> int | None:
    """Convert a DeepMind (TFRecord) or GGNS (pickle) data set into the sgunet HDF5 format."""
    from .data.formats import convert

    print(json.dumps(convert(args.source, args.out, args.format, overwrite=args.overwrite), indent=2))


# ------------------------------------------------------------------ training
def _run_config(args: argparse.Namespace):
    """The run's config, checked against ``--data`` and the command line before anything is written."""
    from .train.loop import checked_config

    overrides = args.override + ([f"train.minutes={args.minutes}"] if args.minutes is not None else [])
    return checked_config(args.config, overrides, _data_folder(args.data), args.steps, args.fraction)


def _train_common(args: argparse.Namespace, cfg, prepare=None) -> dict:
    from .train.loop import train

    out = Path(args.out)
    _setup_logging(out)
    summary = train(cfg, args.data, out, steps=args.steps, seed=args.seed, fraction=args.fraction,
                    resume=args.resume, prepare=prepare, device=args.device, precision=args.precision)
    print(json.dumps({k: summary[k] for k in ("best_valid_rmse", "steps", "wall_time_s", "train_trajectories")}, indent=2))
    return summary


def cmd_train(args: argparse.Namespace) -> int | None:
    """Train a model from scratch, or from a checkpoint's weights (``--init``), on a data set."""
    from .train.finetune import make_warm_start

    cfg = _run_config(args)
    _train_common(args, cfg, make_warm_start(args.init, cfg.model) if args.init else None)


def cmd_finetune(args: argparse.Namespace) -> int | None:
    """Train a model initialised from a pre-trained checkpoint (transfer mapping, optional L2-SP)."""
    from .simulate.simulator import LearnedSimulator
    from .train.finetune import make_prepare
    from .transfer.mapping import format_report

    cfg = _run_config(args)
    l2sp = args.l2sp if args.l2sp is not None else cfg.transfer.l2sp
    if l2sp < 0:
        raise ValueError(f"--l2sp must not be negative, got {l2sp}")
    prepare = make_prepare(args.pretrained, args.mapping or cfg.transfer.mapping, l2sp, args.keep_io or cfg.transfer.keep_io)
    if args.dry_run:
        print(format_report(prepare(LearnedSimulator(cfg.model))[1]["transfer"]["tensors"]))
        return
    summary = _train_common(args, cfg, prepare)
    (Path(args.out) / "transfer_report.txt").write_text(format_report(summary["transfer"]["tensors"]) + "\n")


# ------------------------------------------------------------------ evaluation
def cmd_evaluate(args: argparse.Namespace) -> int | None:
    """Roll a model out on a split and report the RMSE next to the trivial predictors."""
    from .simulate.evaluate import evaluate_run
    from .simulate.metrics import shown

    _at_least_one(args, "steps", "limit", "batch")
    result = evaluate_run(args.run, _data_folder(args.data), args.split, args.checkpoint, args.steps, args.limit,
                          device=args.device, precision=args.precision, batch=args.batch, compile=args.compile)
    out = Path(args.out) if args.out else (Path(args.run) / f"eval_{args.split}.json" if Path(args.run).is_dir() else None)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)  # written only once scored: a failure leaves no folder
        out.write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2) if args.json else "\n".join(
        f"{k:20s} {shown(v['mean'], '.6g')} ± {shown(v['std'], '.2g')}  (n={v['n']})" for k, v in result["summary"].items()))


def cmd_render(args: argparse.Namespace) -> int | None:
    """Pictures of rollouts against the ground truth, and the error against rollout step."""
    from .data.splits import stored_position
    from .viz.rollouts import render_rollouts

    item = stored_position(args.data, args.split, args.traj, args.reshuffle)
    for p in render_rollouts(args.run, _data_folder(args.data), item, args.out, args.steps, args.gif, args.vtk,
                             device=args.device, precision=args.precision, compile=args.compile):
        print(p)


def cmd_experiment(args: argparse.Namespace) -> int | None:
    """Run (or resume) an experiment grid, then write its table and plots."""
    from .apps.experiment import load_spec, run_experiment, summarize

    spec = load_spec(args.spec, check=True)  # before the log folder: a bad spec leaves nothing behind
    _setup_logging(Path(spec["out"]))
    if args.summary_only:
        print(summarize(args.spec))
        return
    done = run_experiment(args.spec, jobs=args.jobs, only=args.only, device=args.device, precision=args.precision)
    print(f"{len(done)} runs finished; table: {Path(spec['out']) / 'table.md'}")


def cmd_demo(args: argparse.Namespace) -> int | None:
    """The README's main job: fine-tune the shipped model and train from scratch on fresh 2D plates."""
    from .apps.demo import run_demo

    _at_least_one(args, "steps")
    run_demo(Path(args.out), steps=args.steps, device=args.device)


# ------------------------------------------------------------------ parser
def _engine(s: argparse.ArgumentParser, precision: bool = True, compile: bool = False) -> None:
    s.add_argument("--device", default="auto", help="auto (CUDA if available), cpu, cuda or cuda:K")
    if precision:
        s.add_argument("--precision", choices=["fp32", "bf16", "auto"], help="auto: bf16 where the device has it")
    if compile:
        s.add_argument("--compile", action="store_true", help="torch.compile the model (slow first step)")


def _trajectory_choice(s: argparse.ArgumentParser) -> None:
    s.add_argument("--data", required=True, help="data set folder")
    s.add_argument("--split", default="test", help="train, valid or test")
    s.add_argument("--traj", type=int, default=0, help="position in the split")
    s.add_argument("--reshuffle", type=int, default=0, help="the splits as reshuffled for this experiment seed")


def _data_parsers(sub) -> None:
    s = sub.add_parser("generate", help="generate an FEA data set")
    s.add_argument("scenario", choices=["deformable_plate", "deforming_plate", "abcd"])
    s.add_argument("--out", required=True, help="data set folder (resumed if it exists)")
    s.add_argument("--num", type=int, required=True, help="trajectories (split by the scenario's ratios)")
    s.add_argument("--split", help="put all --num trajectories in this split")
    s.add_argument("--seed", type=int, default=0, help="seed of the data set (trajectory seeds derive from it)")
    s.add_argument("--workers", type=int, default=1, help="processes solving trajectories at once")
    s.add_argument("--backend", choices=["local", "ray"], default="local", help="local processes or a Ray cluster")
    s.add_argument("--ray-address", help="address of a running Ray cluster (default: start a local one)")
    s.add_argument("--steps", type=int, help="load steps per trajectory (default: the scenario's)")
    s.add_argument("--options", help='JSON of extra scenario arguments, e.g. \'{"pool_size": 40}\'')
    s.set_defaults(fn=cmd_generate)
    s = sub.add_parser("export", help="write a trajectory as XDMF or VTK for ParaView")
    _trajectory_choice(s)
    s.add_argument("--format", choices=["xdmf", "vtk"], default="xdmf")
    s.add_argument("--out", required=True, help="output file or folder")
    s.set_defaults(fn=cmd_export, split="train")
    s = sub.add_parser("convert", help="convert a DeepMind (tfrecord) or GGNS (pickle) data set to HDF5")
    s.add_argument("source", help="DeepMind data set folder (meta.json + *.tfrecord) or GGNS pickle folder")
    s.add_argument("--format", choices=["deepmind", "ggns"], required=True)
    s.add_argument("--out", required=True, help="HDF5 data set folder to write")
    s.add_argument("--overwrite", action="store_true", help="replace a non-empty --out once all converted")
    s.set_defaults(fn=cmd_convert)


def _training_parsers(sub) -> None:
    for name, fn in (("train", cmd_train), ("finetune", cmd_finetune)):
        s = sub.add_parser(name, help=f"{name} a model")
        s.add_argument("config", help="config name (configs/*.yaml) or path")
        s.add_argument("override", nargs="*", help="section.key=value")
        s.add_argument("--data", required=True, help="data set folder")
        s.add_argument("--out", required=True, help="run folder (checkpoints, logs, summary)")
        s.add_argument("--steps", type=int, help="training steps (default: the config's train.steps)")
        s.add_argument("--seed", type=int, help="default: the config's train.seed")
        s.add_argument("--fraction", type=int, default=1, help="keep 1/K of the training trajectories")
        s.add_argument("--minutes", type=float, help="time budget (train.minutes): stop at --steps or after this long")
        s.add_argument("--resume", action="store_true", help="continue from the run folder's last checkpoint")
        if name == "train":
            s.add_argument("--init", metavar="CKPT", help="warm start from a checkpoint of the same model config")
        else:
            s.add_argument("--pretrained", required=True, help="shipped name (sgunet models), .pt file or run folder")
            s.add_argument("--mapping", choices=["uniform", "first-n"], help="block mapping (default: the config's)")
            s.add_argument("--l2sp", type=float, help="L2-SP weight towards the pre-trained weights (default: the config's)")
            s.add_argument("--keep-io", action="store_true", help="keep encoder/decoder MLPs when shapes match")
            s.add_argument("--dry-run", action="store_true", help="print the transfer report and stop")
        _engine(s)
        s.set_defaults(fn=fn)


def _evaluation_parsers(sub) -> None:
    s = sub.add_parser("evaluate", help="rollout RMSE of a model next to the trivial predictors")
    s.add_argument("run", help="run folder, .pt file or shipped name (sgunet models)")
    s.add_argument("--data", required=True, help="data set folder")
    s.add_argument("--split", default="test", help="train, valid or test")
    s.add_argument("--checkpoint", default="best", choices=["best", "last"], help="which checkpoint of a run folder")
    s.add_argument("--steps", type=int, help="roll out only the first STEPS steps (default: whole trajectories)")
    s.add_argument("--limit", type=int, help="only the first LIMIT trajectories of the split")
    s.add_argument("--batch", type=int, default=1, help="trajectories rolled out together as one batch")
    s.add_argument("--out", help="write the JSON here (default: eval_SPLIT.json in a run folder)")
    s.add_argument("--json", action="store_true", help="print the summary and per-trajectory scores as JSON")
    _engine(s, compile=True)
    s.set_defaults(fn=cmd_evaluate)
    s = sub.add_parser("render", help="prediction vs ground truth pictures")
    s.add_argument("run", nargs="+", help="run folders, .pt files or shipped names, one row of pictures each")
    _trajectory_choice(s)
    s.add_argument("--steps", type=int, nargs="*", help="rollout steps to draw (default: the middle and the last)")
    s.add_argument("--gif", action="store_true", help="also write OUT.gif, an animation of the rollout")
    s.add_argument("--vtk", action="store_true", help="also write OUT.xdmf (ParaView): the first rollout, its error")
    s.add_argument("--out", required=True, help="picture path without suffix: writes OUT.png, OUT_error.png, OUT_strain.png")
    _engine(s, compile=True)
    s.set_defaults(fn=cmd_render)


def build_parser() -> argparse.ArgumentParser:
    """The ``sgunet`` command line: one sub-command per task."""
    p = argparse.ArgumentParser(prog="sgunet", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("info", help="parameter count and mesh receptive field of a config")
    s.add_argument("config", help="config name (configs/*.yaml) or path")
    s.add_argument("--json", action="store_true", help="print JSON instead of text")
    s.add_argument("override", nargs="*", help="section.key=value")
    s.set_defaults(fn=cmd_info)
    s = sub.add_parser("models", help="list the shipped pre-trained checkpoints")
    s.add_argument("--json", action="store_true", help="print JSON instead of text")
    s.set_defaults(fn=cmd_models)
    _data_parsers(sub)
    _training_parsers(sub)
    _evaluation_parsers(sub)
    s = sub.add_parser("experiment", help="run (or resume) an experiment grid and write its table")
    s.add_argument("spec", help="experiment YAML (experiments/*.yaml)")
    s.add_argument("--jobs", type=int, default=2, help="runs at a time, each on its grid row's CPU threads (one unless the row says threads: N)")
    s.add_argument("--only", help="run only the runs whose id contains this text")
    s.add_argument("--summary-only", action="store_true", help="only rebuild the table and plots")
    _engine(s)
    s.set_defaults(fn=cmd_experiment)
    s = sub.add_parser("demo", help="fine-tune the shipped model and train from scratch on fresh 2D plates")
    s.add_argument("--out", default="runs/demo", help="folder for the data, runs and report")
    s.add_argument("--steps", type=int, default=None, help="training steps per model (default: the demo's)")
    _engine(s, precision=False)
    s.set_defaults(fn=cmd_demo)
    return p


def _discard_if_new(out: Path | None, existed: bool) -> None:
    """After a refused command: remove ``out`` if this command created it and it holds no work."""
    if out is None or existed or not out.exists():
        return
    if out.is_dir() and not any(next(out.rglob(pattern), None) for pattern in WORK_FILES):
        shutil.rmtree(out, ignore_errors=True)


def main(argv: list[str] | None = None) -> None:
    """Entry point of ``sgunet``: parse, run the sub-command and exit with its code; known errors
    become a one-line message and exit code 2, and leave no output folder the command created."""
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
    out = Path(args.out) if getattr(args, "out", None) and args.command not in ("evaluate", "render", "export") else None
    existed = out is not None and out.exists()
    try:
        code = args.fn(args)
    except BrokenPipeError:  # the reader of the output left (sgunet info | head): nothing went wrong here
        sys.exit(0)
    except (ValueError, OSError) as exc:  # DataError, CheckpointError, MeshError, TransferError, missing files
        _discard_if_new(out, existed)
        print(f"sgunet {args.command}: error: {exc}", file=sys.stderr, flush=True)
        sys.exit(2)
    except KeyboardInterrupt:  # what was written stays: runs resume with --resume, data sets with the same command
        print(f"sgunet {args.command}: interrupted; run it again (train: with --resume) to go on", file=sys.stderr)
        sys.exit(130)
    sys.exit(code or 0)


if __name__ == "__main__":
    main()
