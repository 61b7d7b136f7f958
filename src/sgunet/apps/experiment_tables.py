"""The Markdown tables and pictures of an experiment grid's finished runs (``<out>/runs/*.json``):
the cells as mean ± std over seeds, each run's scores beside the trivial predictors, each cell's
error over rollout horizons, validation curves against step and core-hours, and the test RMSE
against rollout length."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..simulate.metrics import HORIZONS, shown

RATIOS = ("rmse_vs_rest", "rmse_vs_follow", "strain_vs_true")  # per-run columns beside the RMSE
METHOD_LABELS = {"scratch": "From scratch", "first-n": "Fine-tuned (First-N)", "uniform": "Fine-tuned (uni)"}


def _results(spec) -> list[dict]:
    """The spec's finished runs, plus the runs of other experiments that ``include`` names as
    reference rows ({out: results/..., fractions: [...]}, e.g. an ablation's lambda = 0 counterpart)."""
    runs = [json.loads(p.read_text()) for p in sorted((Path(spec["out"]) / "runs").glob("*.json"))]
    for ref in spec.get("include", []):
        for p in sorted((Path(ref["out"]) / "runs").glob("*.json")):
            r = json.loads(p.read_text())
            if r["fraction"] in ref.get("fractions", [r["fraction"]]):
                runs.append(r)
    return runs


def _fmt(values) -> str:
    v = np.asarray(values, float)
    if len(v) == 0:
        return "–"
    std = v.std(ddof=1) if len(v) > 1 else 0.0
    return f"{v.mean():.4g} ± {std:.2g} (n={len(v)})"


def _steps_done(spec, results: list[dict]) -> str:
    """The training steps the runs made: their budget (a row's or the spec's), or the range a time budget let them reach."""
    done = sorted({r["steps"] for r in results}) or [spec["steps"]]
    budgets = sorted({r.get("steps_budget", spec["steps"]) for r in results}) or [spec["steps"]]
    if len(budgets) == 1 and done == budgets:
        return f"{budgets[0]} training steps per run"
    reached = f"{done[0]}–{done[-1]}" if len(done) > 1 else str(done[0])
    stops = ", ".join(sorted({r.get("stopped_by", "steps") for r in results}))
    return f"{reached} training steps per run (stopped by: {stops}; at most {' or '.join(map(str, budgets))})"


def write_tables(spec: dict, spec_path: str | Path) -> Path:
    """Table (mean ± std over seeds), the error over rollout horizons and plots of the finished runs
    of a loaded ``spec`` (read from ``spec_path``, which the table names to regenerate it); returns
    the table's path."""
    results = _results(spec)
    out = Path(spec["out"])
    metric = spec.get("metric", "rmse_all")
    split = spec.get("evaluate", ["test"])[0]
    fractions = sorted({r["fraction"] for r in results})
    lines = [f"# {spec['name']}", "", spec.get("description", "").strip(), "",
             f"Regenerate: `{spec.get('command', 'sgunet experiment ' + str(spec_path))}`", "",
             f"{split} rollout RMSE ({metric}) from the best-validation checkpoint, mean ± std over seeds (n = seeds); "
             f"{_steps_done(spec, results)}.", "",
             "| model | method | " + " | ".join(f"{_fraction_name(f)} data" for f in fractions) + " |",
             "|---|---|" + "---|" * len(fractions)]
    keys = sorted({(r["model"], r["method"], r.get("tag", "")) for r in results},
                  key=lambda k: (k[0], list(METHOD_LABELS).index(k[1]) if k[1] in METHOD_LABELS else 9, k[2]))
    for key in keys:
        cells = [_fmt([s[metric]["mean"] for s in _cell_runs(results, key, f, split)]) for f in fractions]
        lines.append(f"| {key[0]} | {_method_label(key)} | " + " | ".join(cells) + " |")
    evaluated = spec.get("evaluate", ["test"])
    lines += ["", "| run | train traj | steps | best valid (during training) | "
              + " | ".join(f"{s} RMSE" for s in evaluated) + f" | {split}: rest | rigid follow | × rest | × rigid follow "
              "| strain error × true | wall s |", "|---|---|---|---|" + "---|" * len(evaluated) + "---|---|---|---|---|---|"]
    for r in results:
        scores = " | ".join(f"{r['scores'][s][metric]['mean']:.4g}" if s in r["scores"] else "–" for s in evaluated)
        scores += "".join(f" | {r['scores'][split][k]['mean']:.4g}" if k in r["scores"].get(split, {}) else " | –"
                          for k in (f"rest_{metric}", f"follow_{metric}"))
        ratios = " | ".join(shown(r["scores"][split][k]["mean"]) if k in r["scores"].get(split, {}) else "–"
                            for k in RATIOS)
        lines.append(f"| {r['id']} | {r['train_trajectories']} | {r.get('steps', '–')} | {r['best_valid_rmse']:.4g} | "
                     f"{scores} | {ratios} | "
                     f"{r['wall_time_s']:.0f} |")
    lines += _horizon_table(results, keys, fractions, split)
    for f in fractions:
        lines += _curve_pictures(spec["name"], results, keys, f, out)
        lines += _step_error_picture(spec["name"], results, keys, f, split, out)
        lines += [f"![{split} rollout, fraction 1/{f}]({p.name})" for p in sorted(out.glob(f"rollout_*_f{f}_s*.png"))]
    path = out / "table.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _method_label(key: tuple) -> str:
    """A table row's method as the table names it, its tag beside: ``Fine-tuned (uni) [l2sp]``."""
    return METHOD_LABELS.get(key[1], key[1]) + (f" [{key[2]}]" if key[2] else "")


def _curve_label(key: tuple) -> str:
    """A table row as the pictures' legends name it: ``sgunet uniform l2sp``."""
    return " ".join(k for k in key if k)


def _fraction_name(fraction: int) -> str:
    """``all`` or ``1/8``: a data fraction as the tables and pictures name it."""
    return "all" if fraction == 1 else f"1/{fraction}"


def _cell(results: list[dict], key: tuple, fraction: int) -> list[dict]:
    """The run records of one table cell: one row ``key`` = (model, method, tag), one fraction."""
    return [r for r in results if (r["model"], r["method"], r.get("tag", ""), r["fraction"]) == (*key, fraction)]


def _cell_runs(results: list[dict], key: tuple, fraction: int, split: str) -> list[dict]:
    """The scores on ``split`` of one table cell's runs."""
    return [r["scores"][split] for r in _cell(results, key, fraction) if split in r["scores"]]


def _horizon_table(results: list[dict], keys: list, fractions: list[int], split: str) -> list[str]:
    """The learned RMSE over the first h rollout steps beside both trivial predictors' on the same
    trajectories, each the mean over a cell's seeds: where a rollout's error builds up. Markdown lines."""
    lengths = [len(r["scores"][split]["rmse_per_step"]) for r in results if "rmse_per_step" in r["scores"].get(split, {})]
    horizons = [h for h in HORIZONS if not lengths or h < max(lengths)]  # a horizon as long as the rollout is "whole"
    prefixes = (("", "learned"), ("rest_", "rest"), ("follow_", "rigid follow"))
    columns = [(f"{p}rmse_{h}", f"{name} {'whole' if h == 'all' else f'@{h}'}") for p, name in prefixes
               for h in (*horizons, "all")]
    lines = ["", f"{split} RMSE over the first {' / '.join(map(str, horizons))} rollout steps and over the whole rollout (@h, whole), "
             "the learned model beside every node at rest and the free nodes rigidly following the obstacle "
             "on the same trajectories; mean over seeds:", "",
             "| model | method | data | " + " | ".join(label for _, label in columns) + " |",
             "|---|---|---|" + "---|" * len(columns)]
    for key in keys:
        for f in fractions:
            scores = _cell_runs(results, key, f, split)
            if not scores:
                continue
            cells = [f"{np.mean([s[k]['mean'] for s in scores]):.4g}" if all(k in s for s in scores) else "–"
                     for k, _ in columns]
            lines.append(f"| {key[0]} | {_method_label(key)} | {_fraction_name(f)} | " + " | ".join(cells) + " |")
    return lines


def _step_error_picture(name: str, results: list[dict], keys: list, fraction: int, split: str, out: Path) -> list[str]:
    """The RMSE over the first h rollout steps against h of each table row at one fraction (from its
    seeds' error per step: the root of the mean square over trajectories and seeds, so its end lies a
    little above the table's mean of per-trajectory RMSEs), both trivial predictors' at the horizon
    table's h and the whole rollout beside: picture, Markdown."""
    from ..viz.render import validation_curves

    curves = {}
    for key in keys:
        series = [s["rmse_per_step"] for s in _cell_runs(results, key, fraction, split) if "rmse_per_step" in s]
        if series:
            length = min(map(len, series))
            mse = np.mean([np.square(s[:length]) for s in series], axis=0)
            first_h = np.sqrt(np.cumsum(mse) / np.arange(1, length + 1))
            curves[_curve_label(key)] = list(enumerate(first_h.tolist(), start=1))
    scores = [s for key in keys for s in _cell_runs(results, key, fraction, split)]
    if not curves:
        return []  # records older than the per-step series
    whole = max(len(c) for c in curves.values())
    for label, prefix in (("every node at rest", "rest_"), ("rigid follow", "follow_")):
        points = [(h, float(np.mean([s[f"{prefix}rmse_{h}"]["mean"] for s in scores]))) for h in HORIZONS if h < whole]
        points.append((whole, float(np.mean([s[f"{prefix}rmse_all"]["mean"] for s in scores]))))
        curves[f"{label} (trivial)"] = [(h, m) for h, m in points if m > 0]  # at rest the first step is exact
    data = _fraction_name(fraction)
    picture = validation_curves(curves, out / f"step_error_f{fraction}.png", xlabel="rollout steps h",
                                ylabel=f"{split} RMSE over the first h steps",
                                title=f"{name}: {split} RMSE against rollout length, {data} data")
    return ["", f"![{split} RMSE against rollout length, fraction 1/{fraction}]({picture.name})"]


def _curve_pictures(name: str, results: list[dict], keys: list, fraction: int, out: Path) -> list[str]:
    """Validation RMSE of each table row (mean over its seeds) against step and core-hours: pictures, Markdown."""
    from ..viz.render import validation_curves

    curves, by_wall = {}, {}
    for key in keys:
        hs = [[{**e, "core_h": e["wall_s"] * r.get("core_hours", r["wall_time_s"] / 3600) / r["wall_time_s"]}
               if "wall_s" in e else e for e in r["history"]]  # at the run's own core-hours per wall second
              for r in _cell(results, key, fraction)]
        if hs:
            label, longest = _curve_label(key), max(hs, key=len)
            mean = lambda key, i: float(np.mean([h[i][key] for h in hs if len(h) > i]))  # noqa: E731
            curves[label] = [(e["step"], mean("valid_rmse", i)) for i, e in enumerate(longest)]
            if all("core_h" in e for h in hs for e in h):  # records older than wall-time logging lack it
                by_wall[label] = [(mean("core_h", i), mean("valid_rmse", i)) for i in range(len(longest))]
    data = _fraction_name(fraction)
    picture = validation_curves(curves, out / f"curves_f{fraction}.png", title=f"{name}: validation RMSE, {data} data")
    line = f"![validation curves, fraction 1/{fraction}]({picture.name})"
    if by_wall:
        wall = validation_curves(by_wall, out / f"curves_f{fraction}_wall.png", xlabel="core-hours (wall time × threads)",
                                 title=f"{name}: validation RMSE against wall time, {data} data")
        line += f" ![against wall time]({wall.name})"
    return ["", line]
