"""PyTorch Geometric interoperability: one time step as a ``HeteroData`` (optional extra ``pyg``)."""
from __future__ import annotations

import torch

from .records import EDGE_SETS, GraphSample


def to_hetero_data(sample: GraphSample) -> "torch_geometric.data.HeteroData":  # noqa: F821
    """A graph sample of :func:`sgunet.graph.hetero.build_sample` as a PyG ``HeteroData``.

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
        data[node].x = torch.from_numpy(getattr(sample, f"x_{suffix}"))
        data[node].y = torch.from_numpy(getattr(sample, f"target_{suffix}"))
        data[node].train_mask = torch.from_numpy(getattr(sample, f"mask_{suffix}"))
    for name, (src, tgt) in EDGE_SETS.items():
        store = data[src, name, tgt]
        store.edge_index = torch.from_numpy(sample.edge_sets[name].index.astype("int64"))
        store.edge_attr = torch.from_numpy(sample.edge_sets[name].features)
    return data
