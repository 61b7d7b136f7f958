"""Pictures of learned rollouts: each model's rollout of one stored trajectory beside the ground
truth, the error against rollout step beside the trivial predictors, an animation and a ParaView
file with the error field."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..data.export import export_trajectory
from ..data.storage import TrajectoryStore
from ..mesh import OBSTACLE
from ..simulate.evaluate import evaluate_run
from ..simulate.metrics import step_errors, trivial_predictions
from .render import animate, compare_frames, validation_curves


def render_rollouts(runs: list[str], data: str | Path, item: tuple[str, int], out: str | Path,
                    steps: list[int] | None = None, gif: bool = False, vtk: bool = False, **engine) -> list[Path]:
    """Roll stored trajectory ``item`` (split, position) out with every model of ``runs`` (run
    folders, ``.pt`` files or shipped names) and draw ``OUT.png`` (a row per model and the ground
    truth, at ``steps``: default the middle and the last), ``OUT_error.png`` (RMSE against rollout
    step, the trivial predictors beside), ``OUT_strain.png`` (the mesh-edge strain error against
    rollout step beside the true strains, which both trivial predictors score), with ``gif``
    ``OUT.gif`` and with ``vtk`` ``OUT.xdmf`` (the first model's rollout and its error).
    ``engine``: device, precision, compile. Returns the files written."""
    preds, curves, strains = {}, {}, {}
    for run in runs:
        res = evaluate_run(run, data, item[0], items=[item], keep_predictions=True, **engine)
        record = res["per_trajectory"][0]
        preds[Path(run).name] = record.pop("prediction")
        curves[Path(run).name] = list(enumerate(record["rmse_per_step"], start=1))
        strains[Path(run).name] = list(enumerate(record["strain_per_step"], start=1))
    # both trivial predictors keep the rest shape: their strain error is the true strains (any record's)
    strains["true strains (both trivial)"] = list(enumerate(record["true_strain_per_step"], start=1))
    truth_rows = TrajectoryStore(data).load(*item)
    truth = truth_rows["world_pos"].astype(float)
    scored = truth_rows["node_type"] != OBSTACLE
    for name, pred in trivial_predictions(truth_rows).items():
        curves[f"{name} (trivial)"] = list(enumerate(np.sqrt(step_errors(pred, truth, scored)), start=1))
    rows = {**preds, "ground truth": truth}
    last = len(truth) - 1
    out = Path(out)
    written = [compare_frames(rows, truth_rows["cells"], truth_rows["mesh_pos"], steps or sorted({last // 2, last}),
                              out.with_suffix(".png")),
               validation_curves(curves, out.with_name(out.stem + "_error.png"), title="RMSE against rollout step",
                                 xlabel="rollout step", ylabel="RMSE at that step")]
    if any(strains.values()):
        written.append(validation_curves(strains, out.with_name(out.stem + "_strain.png"),
                                         title="mesh-edge strain error against rollout step",
                                         xlabel="rollout step", ylabel="strain error (RMS over edges)"))
    if gif:
        written.append(animate(rows, truth_rows["cells"], truth_rows["mesh_pos"], out.with_suffix(".gif"),
                               stride=max(1, last // 40)))
    if vtk:
        first = next(iter(preds.values()))
        written += export_trajectory({**truth_rows, "world_pos": first}, out.with_suffix(".xdmf"),
                                     extra_point_data={"error": first - truth_rows["world_pos"]})
    return [Path(p) for p in written]
