"""PyTorch Geometric interoperability: one time step as a ``HeteroData`` (optional extra ``pyg``)."""
from __future__ import annotations

from .batch import GraphBatch
from .records import EDGE_SETS


def to_hetero_data(batch: GraphBatch) -> "torch_geometric.data.HeteroData":  # noqa: F821
    """A time step's :class:`~sgunet.graph.batch.GraphBatch` (of one graph or several, on any
    device) as a PyG ``HeteroData`` on the CPU.

    Node types ``mesh`` (x [N, F_M], y = Delta x [N, d], train_mask [N]) and ``elem`` (x [C, F_E],
    y [C, d], train_mask [C]); edge types ``(mesh, mm, mesh)``, ``(elem, ee, elem)``,
    ``(elem, contact, elem)``, ``(mesh, me, elem)``, ``(elem, em, mesh)``, each with ``edge_index``
    [2, E] (row 0 source) and ``edge_attr`` [E, 2d+2]. Features are raw (not normalised). The DFS
    pooling levels have no PyG counterpart and are left out. Needs ``pip install sgunet[pyg]``."""
    try:
        from torch_geometric.data import HeteroData
    except ImportError as exc:
        raise ImportError("to_hetero_data needs PyTorch Geometric: pip install 'sgunet[pyg]'") from exc
    data = HeteroData()
    for node, suffix in (("mesh", "mesh"), ("elem", "elem")):
        data[node].x = getattr(batch, f"x_{suffix}").cpu()
        data[node].y = getattr(batch, f"target_{suffix}").cpu()
        data[node].train_mask = getattr(batch, f"mask_{suffix}").cpu()
    for name, (src, tgt) in EDGE_SETS.items():
        store = data[src, name, tgt]
        store.edge_index = batch.edge_sets[name].index.cpu()
        store.edge_attr = batch.edge_sets[name].features.cpu()
    return data
