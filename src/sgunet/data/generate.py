"""Data-set generation: seeded simulation tasks run locally (process pool) or on a Ray cluster,
written by one process into the HDF5 store; resumable (existing trajectories are skipped)."""
from __future__ import annotations

import logging
import time
import traceback
from pathlib import Path

import numpy as np

from .storage import MAX_STEP_JUMP, DataError, TrajectoryStore, check_continuity

log = logging.getLogger(__name__)
SPLIT_CODES = {"train": 0, "valid": 1, "test": 2}


def default_split_counts(scenario: str, num: int) -> dict[str, int]:
    """Distribute ``num`` trajectories in the scenario's default split ratios."""
    from ..fem.scenarios import SCENARIOS

    ratios = SCENARIOS[scenario]["splits"]
    total = sum(ratios.values())
    counts = {k: int(num * v // total) for k, v in ratios.items()}
    counts["train"] += num - sum(counts.values())
    return counts


def task_seed(base_seed: int, split: str, index: int, attempt: int) -> int:
    """Seed of one simulation attempt: fixed by (base seed, split, index, attempt), so runs resume and reproduce."""
    code = SPLIT_CODES.get(split, sum(map(ord, split)))
    return int(np.random.SeedSequence([base_seed, code, index, attempt]).generate_state(1)[0])


def simulate(scenario: str, split: str, index: int, base_seed: int, steps: int, options: dict,
             max_attempts: int = 5) -> dict:
    """Run one task; a failed simulation is logged and retried with a new seed, never returned."""
    import os

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from ..fem.scenarios import SCENARIOS

    fn = SCENARIOS[scenario]["fn"]
    failures, discontinuous = [], 0
    for attempt in range(max_attempts):
        seed = task_seed(base_seed, split, index, attempt)
        try:
            traj = fn(seed, steps=steps, **options)
            check_continuity(traj, f"{scenario} seed {seed}")
            traj["attrs"]["attempt"] = attempt
            return {"split": split, "index": index, "traj": traj, "failures": failures,
                    "discontinuous": discontinuous}
        except DataError as exc:  # snapped between equilibrium branches: replaced like a failed simulation
            discontinuous += 1
            failures.append(f"seed {seed}: discontinuous: {exc}")
        except Exception as exc:  # noqa: BLE001 - every failure is reported, then replaced by a new seed
            failures.append(f"seed {seed}: {type(exc).__name__}: {exc}")
    return {"split": split, "index": index, "traj": None, "failures": failures, "discontinuous": discontinuous,
            "error": traceback.format_exc(limit=1)}


def _local_results(tasks, workers):
    if workers <= 1:
        for t in tasks:
            yield simulate(*t)
        return
    from ..parallel import spawn_pool

    with spawn_pool(workers) as pool:
        yield from pool.imap_unordered(_simulate_star, tasks)


def _simulate_star(args):
    return simulate(*args)


def _ray_results(tasks, address, workers):
    import ray

    if not ray.is_initialized():
        if address:
            ray.init(address=address)
        else:
            ray.init(num_cpus=workers, include_dashboard=False)
    remote = ray.remote(num_cpus=1)(simulate)
    pending = [remote.remote(*t) for t in tasks]
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        yield ray.get(done[0])


def check_request(scenario: str, out: str | Path, options: dict, steps: int | None = None) -> None:
    """Refuse, before anything is written, a generation that cannot run: an unknown scenario or
    scenario option, a non-positive step count, or an ``out`` that holds another data set."""
    import inspect

    from ..fem.scenarios import SCENARIOS

    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario '{scenario}' (known: {', '.join(SCENARIOS)})")
    if not isinstance(options, dict):
        raise ValueError(f"--options: must be a JSON object of {scenario} arguments, got {options!r}")
    known = [p for p in inspect.signature(SCENARIOS[scenario]["fn"]).parameters if p not in ("seed", "steps")]
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise ValueError(f"--options: {scenario} has no option {', '.join(unknown)} (it has {', '.join(known)})")
    if steps is not None and steps < 1:
        raise ValueError(f"steps must be at least 1, got {steps}")
    if (Path(out) / "meta.json").exists():
        meta = TrajectoryStore(out).meta
        want = steps or SCENARIOS[scenario]["steps"]
        if meta.get("scenario", scenario) != scenario or meta.get("steps", want) != want:
            raise ValueError(f"{out}: holds '{meta.get('scenario')}' with {meta.get('steps')} steps, "
                             f"not '{scenario}' with {want}")
    elif Path(out).exists() and (not Path(out).is_dir() or any(f.name != "sgunet.log" for f in Path(out).iterdir())):
        raise ValueError(f"{out}: exists and is not a data set folder (no meta.json); choose another --out")


def generate(scenario: str, out: str | Path, counts: dict[str, int], seed: int = 0, workers: int = 1, backend: str = "local",
             steps: int | None = None, options: dict | None = None, ray_address: str | None = None,
             progress: bool = True) -> dict:
    """Generate ``counts`` = {split: number} trajectories into ``out``; returns a summary dict."""
    from ..fem.scenarios import SCENARIOS

    options = options or {}
    check_request(scenario, out, options, steps)
    if any(n < 0 for n in counts.values()):
        raise ValueError(f"trajectory counts must not be negative, got {counts}")
    steps = steps or SCENARIOS[scenario]["steps"]
    store = TrajectoryStore(out, create=True)
    store.update_meta(scenario=scenario, steps=steps, base_seed=seed, options=options,
                      dim=3 if scenario != "deformable_plate" else 2, trajectory_length=steps + 1)
    tasks = [(scenario, split, i, seed, steps, options)
             for split, n in counts.items() for i in range(n) if i not in store.existing(split)]
    skipped = sum(counts.values()) - len(tasks)
    log.info("%s: %d tasks to run, %d already in %s", scenario, len(tasks), skipped, out)
    results = _ray_results(tasks, ray_address, workers) if backend == "ray" else _local_results(tasks, workers)
    from tqdm import tqdm

    written, failed, replaced = 0, 0, 0
    discontinuous = int(store.meta.get("rejected_discontinuous", 0))
    t0 = time.perf_counter()
    with tqdm(total=len(tasks), desc=f"generate {scenario}", disable=not progress, unit="traj") as bar:
        for res in results:
            discontinuous += res["discontinuous"]
            for msg in res["failures"]:
                log.warning("%s %s/%d: simulation failed (%s)", scenario, res["split"], res["index"], msg)
            if res["traj"] is None:
                failed += 1
                log.error("%s %s/%d: gave up after %d seeds", scenario, res["split"], res["index"], len(res["failures"]))
            else:
                replaced += len(res["failures"])
                store.append(res["split"], res["index"], res["traj"])
                written += 1
            bar.update(1)
    wall = time.perf_counter() - t0
    store.pack()
    store.update_meta(rejected_discontinuous=discontinuous, max_step_jump=MAX_STEP_JUMP)
    return {"written": written, "skipped": skipped, "failed": failed, "replaced_seeds": replaced,
            "rejected_discontinuous": discontinuous, "wall_time": wall, "out": str(out)}
