"""PyG export of one time step (runs where torch_geometric is installed)."""
import pytest
import torch

pyg = pytest.importorskip("torch_geometric")


def test_hetero_data_holds_every_node_and_edge_set(plate_data):
    from torch_geometric.loader import DataLoader

    from sgunet.graph.interop import to_hetero_data
    from sgunet.simulate.dataset import TrajectoryDataset

    ds = TrajectoryDataset(plate_data, "train", [], 0.12)
    sample = ds[4]
    data = to_hetero_data(sample)
    assert data["mesh"].num_nodes == sample.num_mesh and data["elem"].num_nodes == sample.num_elem
    assert torch.equal(data["mesh"].y, sample.target_mesh)
    for name, src, tgt in (("mm", "mesh", "mesh"), ("ee", "elem", "elem"), ("contact", "elem", "elem"),
                           ("me", "mesh", "elem"), ("em", "elem", "mesh")):
        assert torch.equal(data[src, name, tgt].edge_index, sample.edge_sets[name].index)
        assert data[src, name, tgt].edge_attr.shape == sample.edge_sets[name].features.shape
    data.validate()
    batch = next(iter(DataLoader([data, to_hetero_data(ds[30])], batch_size=2)))
    assert batch["mesh"].num_nodes == sample.num_mesh + ds[30].num_mesh
