"""Resumable experiment grids (Tables 2-3, pre-training, ablations).

A spec (YAML) names a data set, the model configs, the pre-trained checkpoints and a grid of
(model, method, fraction, seed). Every run trains (resuming from its checkpoint if interrupted),
is scored on its reshuffled test split from the best-validation checkpoint, and writes
``<out>/runs/<run>.json`` atomically as it lands; finished runs are skipped. ``summarize`` turns
the JSONs into Markdown tables and pictures (:mod:`.experiment_tables`).
"""
from __future__ import annotations

import itertools
import json
import logging
import time
from pathlib import Path

import yaml

from ..atomic import atomic_write_text
from ..config import RunConfig, load_config
from ..parallel import spawn_pool
from ..simulate.checkpoint import CheckpointError
from ..simulate.rollout import PER_STEP_KEYS
from ..simulate.shipped import resolve_checkpoint
from .experiment_tables import write_tables

log = logging.getLogger(__name__)


SPEC_KEYS = {"name", "description", "command", "data", "generate", "out", "runs_dir", "reshuffle", "steps", "overrides",
             "evaluate", "evaluate_limit", "evaluate_batch", "metric", "models", "pretrained", "pictures", "grid",
             "include", "l2sp"}
GRID_KEYS = {"models", "methods", "fractions", "seeds", "overrides", "tag", "l2sp", "threads", "steps"}
PICTURE_KEYS = {"model", "seed", "tags", "fractions"}


def load_spec(path: str | Path, check: bool = False) -> dict:
    """An experiment spec (YAML), checked for the keys every spec needs and for keys it cannot have
    (a misspelt key would otherwise be ignored); with ``check``, also every run's config
    (:func:`check_runs`)."""
    spec = yaml.safe_load(Path(path).read_text())
    for key in ("name", "data", "out", "runs_dir", "models", "steps", "grid"):
        if key not in spec:
            raise ValueError(f"{path}: experiment spec lacks '{key}'")
    pictures = picture_entries(spec)
    unknown = (sorted(set(spec) - SPEC_KEYS) + [f"grid[{i}].{k}" for i, g in enumerate(spec["grid"])
                                                for k in sorted(set(g) - GRID_KEYS)]
               + [f"pictures.{k}" for p in pictures for k in sorted(set(p) - PICTURE_KEYS)])
    if unknown:
        raise ValueError(f"{path}: unknown experiment spec key '{unknown[0]}' (known: {', '.join(sorted(SPEC_KEYS))}; "
                         f"in a grid row: {', '.join(sorted(GRID_KEYS))}; in pictures: {', '.join(sorted(PICTURE_KEYS))})")
    for key in ("model", "seed"):
        if any(key not in p for p in pictures):
            raise ValueError(f"{path}: pictures: an entry lacks '{key}'")
    if check:
        check_runs(path, spec, run_list(spec))
    return spec


def picture_entries(spec: dict) -> list[dict]:
    """The spec's ``pictures`` as a list of entries (one mapping or a list of them; none: [])."""
    want = spec.get("pictures") or []
    return want if isinstance(want, list) else [want]


def run_list(spec: dict) -> list[dict]:
    """Every run of the grid(s): {id, model, method, fraction, seed, l2sp, overrides, tag, threads, steps_budget}; a
    row's ``threads`` (default 1) and ``steps`` (default: the spec's) are those of each of its runs."""
    runs = []
    for grid in spec["grid"]:
        for model, method, fraction, seed in itertools.product(grid["models"], grid["methods"], grid["fractions"],
                                                                grid["seeds"]):
            l2sp = grid.get("l2sp", spec.get("l2sp", 0.0)) if method != "scratch" else 0.0
            tag = grid.get("tag", "")
            run_id = f"{model}_{method}_f{fraction}_s{seed}{('_' + tag) if tag else ''}"
            runs.append({"id": run_id, "model": model, "method": method, "fraction": int(fraction), "seed": int(seed),
                         "l2sp": float(l2sp), "overrides": list(grid.get("overrides", [])), "tag": tag,
                         "threads": int(grid.get("threads", 1)), "steps_budget": int(grid.get("steps", spec["steps"]))})
    return runs


def run_config(spec: dict, run: dict) -> RunConfig:
    """The config of one run: its model's config with the spec's and then the grid row's overrides."""
    return load_config(spec["models"][run["model"]], list(spec.get("overrides", [])) + run["overrides"])


def check_runs(spec_path: str | Path, spec: dict, runs: list[dict]) -> None:
    """Before any work: every run's model is named in ``models`` and its overrides make a valid config
    (a misspelt override would otherwise stop the grid only when that run starts, hours in)."""
    for run in runs:
        if run["model"] not in spec["models"]:
            raise ValueError(f"{spec_path}: run {run['id']}: model '{run['model']}' is not in models "
                             f"(known: {', '.join(sorted(spec['models']))})")
        try:
            run_config(spec, run)
        except (ValueError, FileNotFoundError) as e:
            raise ValueError(f"{spec_path}: run {run['id']}: {e}") from None


def run_record(spec: dict, run_id: str) -> Path:
    """Where a finished run's record (JSON) lies: ``<out>/runs/<id>.json``."""
    return Path(spec["out"]) / "runs" / f"{run_id}.json"


def _write_json(path: Path, obj) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(obj, indent=2))


def experiment_splits(spec: dict, seed: int) -> dict:
    """The splits a run of ``seed`` uses: reshuffled per seed unless the spec says ``reshuffle: false``."""
    from ..data.splits import reshuffled_splits
    from ..data.storage import TrajectoryStore

    return reshuffled_splits(TrajectoryStore(spec["data"]), seed if spec.get("reshuffle", True) else 0)


def execute(spec: dict, run: dict, device: str | None = None, precision: str | None = None) -> dict:
    """Train and score one run (on ``device``, in ``precision``); returns its result record."""
    import torch

    from ..simulate.evaluate import evaluate_run
    from ..train.finetune import make_prepare
    from ..train.loop import train
    from ..train.runlog import logged_losses

    torch.set_num_threads(run["threads"])
    cfg = run_config(spec, run)
    splits = experiment_splits(spec, run["seed"])
    prepare = None
    if run["method"] != "scratch":
        prepare = make_prepare(spec["pretrained"][run["model"]], run["method"], run["l2sp"])
    run_dir = Path(spec["runs_dir"]) / run["id"]
    summary = train(cfg, spec["data"], run_dir, steps=run["steps_budget"], seed=run["seed"], fraction=run["fraction"],
                    resume=True, prepare=prepare, progress=False, splits=splits, device=device, precision=precision)
    t0, scores = time.perf_counter(), {}
    for split in spec.get("evaluate", ["test"]):
        items = splits[split] if split != "train" else summary["train_items"]
        res = evaluate_run(run_dir, spec["data"], split, items=items[: spec.get("evaluate_limit")],
                           device=device or "auto", batch=spec.get("evaluate_batch", 1))
        scores[split] = {**res["summary"], **{key: res[key] for key in PER_STEP_KEYS}}
    # wall time: training and validation across every resume, plus this scoring; core_hours: × CPU threads
    wall = summary["wall_time_s"] + time.perf_counter() - t0
    return {**run, "experiment": spec["name"], "config": cfg.to_dict(), "steps": summary["steps"],
            "stopped_by": summary["stopped_by"], "train_trajectories": summary["train_trajectories"], "wall_time_s": wall,
            "core_hours": wall * (run["threads"] if summary["device"] == "cpu" else 1) / 3600,
            "best_valid_rmse": summary["best_valid_rmse"], "history": summary["history"], "scores": scores,
            "loss_curve": logged_losses(run_dir / "log.csv"), "data": str(spec["data"])}


def _job(args):
    spec, run, device, precision = args
    path = run_record(spec, run["id"])
    if path.exists():  # finished meanwhile by another process working on the same grid
        return run["id"]
    result = execute(spec, run, device, precision)
    _write_json(path, result)
    return run["id"]


def ensure_data(spec: dict, workers: int) -> None:
    """Generate (or complete) the spec's data set when it has a ``generate`` section."""
    gen = spec.get("generate")
    if not gen:
        return
    from ..data.generate import generate

    summary = generate(gen["scenario"], spec["data"], gen["splits"], seed=gen.get("seed", 0), workers=workers,
                       steps=gen.get("steps"), options=gen.get("options", {}))
    if summary["failed"]:
        raise RuntimeError(f"{spec['data']}: {summary['failed']} trajectories could not be generated")


def run_experiment(spec_path: str | Path, jobs: int = 2, only: str | None = None, device: str | None = None,
                   precision: str | None = None) -> list[str]:
    """Generate missing data, then run every unfinished run of the spec, ``jobs`` at a time."""
    spec = load_spec(spec_path, check=True)
    pending = [r for r in run_list(spec) if not run_record(spec, r["id"]).exists()
               and (only is None or only in r["id"])]
    for model in sorted({r["model"] for r in pending if r["method"] != "scratch"}):
        if model not in spec.get("pretrained", {}):
            raise ValueError(f"{spec_path}: pretrained.{model}: missing (a fine-tuning run of '{model}' "
                             "needs its checkpoint)")
        try:  # before any work: a fine-tuning run needs its pre-trained checkpoint
            resolve_checkpoint(spec["pretrained"][model])
        except CheckpointError as e:
            raise ValueError(f"{spec_path}: pretrained.{model}: {e} (pre-train first, or --only the scratch runs)") from None
    ensure_data(spec, jobs)
    log.info("%s: %d runs to do", spec["name"], len(pending))
    done = []
    if jobs <= 1:
        for r in pending:
            done.append(_job((spec, r, device, precision)))
            log.info("finished %s", done[-1])
    else:
        with spawn_pool(jobs, maxtasksperchild=1) as pool:
            for run_id in pool.imap_unordered(_job, [(spec, r, device, precision) for r in pending]):
                done.append(run_id)
                log.info("finished %s (%d/%d)", run_id, len(done), len(pending))
    rollout_pictures(spec)
    summarize(spec_path)
    return done


def rollout_pictures(spec: dict) -> list[Path]:
    """With ``pictures: {model: M, seed: S}`` in the spec: per fraction, the first trajectory of the
    split the table scores (the first of ``evaluate``: test, or validation for a study that chooses
    a recipe) of seed S's splits rolled out by every finished untagged run of model M and seed S (one row per
    method; with ``tags: [...]`` the runs of those grid tags instead, one row per tag) beside the
    ground truth, with the error against rollout step: ``<out>/rollout_<M>_f<K>_s<S>.png``.
    ``pictures`` may also be a list of such entries, each with ``fractions: [...]`` to draw only
    those (e.g. another seed for a fraction whose runs of seed S are gone). A finished run whose
    checkpoint is not on this machine is named in a warning, and a picture that exists is then kept
    rather than drawn again without it."""
    return [path for entry in picture_entries(spec) for path in _rollout_pictures(spec, entry)]


def _rollout_pictures(spec: dict, want: dict) -> list[Path]:
    """The pictures of one ``pictures`` entry (see :func:`rollout_pictures`)."""
    from ..viz.rollouts import render_rollouts

    written, tags = [], want.get("tags")
    fractions = sorted({r["fraction"] for r in run_list(spec)})
    for fraction in [f for f in fractions if f in want.get("fractions", fractions)]:
        runs = [Path(spec["runs_dir"]) / r["id"] for r in run_list(spec) if r["model"] == want["model"]
                and r["seed"] == want["seed"] and r["fraction"] == fraction
                and (r["tag"] in tags if tags else not r["tag"])]
        out = Path(spec["out"]) / f"rollout_{want['model']}_f{fraction}_s{want['seed']}"
        # a finished run whose folder another machine held is named, not left out silently, and a
        # picture drawn when it was here is not replaced by one with fewer rows
        gone = [r.name for r in runs if not (r / "best.pt").exists()
                and run_record(spec, r.name).exists()]
        if gone:
            kept = out.with_suffix(".png").exists()
            log.warning("rollout picture of 1/%s: %s finished, but no best.pt under %s on this machine; %s",
                        fraction, ", ".join(gone), spec["runs_dir"],
                        f"{out}.png kept as it is" if kept else "the picture leaves them out")
            if kept:
                continue
        runs = [str(r) for r in runs if (r / "best.pt").exists()]
        if runs:
            item = experiment_splits(spec, want["seed"])[spec.get("evaluate", ["test"])[0]][0]
            written += render_rollouts(runs, spec["data"], item, out, device="cpu")
    return written


def summarize(spec_path: str | Path) -> Path:
    """Tables and plots of the finished runs of the spec at ``spec_path``; returns the table's path."""
    return write_tables(load_spec(spec_path), spec_path)
