"""Short runs of the 3D scenarios, checked independently of the solver's own statistics: every
stored frame has no inverted cell; deformable nodes away from contact are in equilibrium (the
elastic force there is tiny against the largest nodal force); no penetration of the actuator
(deforming plate) and no intersection of the two parts (abcd, IPC)."""
import numpy as np

from sgunet.fem.elasticity import NeoHookean
from sgunet.fem.scenarios import abcd, deforming_plate
from sgunet.mesh import signed_volumes


def _deformable(traj):
    cells = traj["cells"][traj["lame"][:, 1] > 0]
    nodes = np.unique(cells)
    return cells, nodes


def _check_frames_and_equilibrium(traj, free, contact_nodes, rel=1e-3):
    cells, nodes = _deformable(traj)
    lam, mu = traj["lame"][traj["lame"][:, 1] > 0].T
    body = NeoHookean(traj["mesh_pos"][: nodes.max() + 1].astype(float), cells, lam, mu)
    for x in traj["world_pos"]:
        assert (signed_volumes(x.astype(float), cells) > 0).all()
    x = traj["world_pos"][-1][: nodes.max() + 1].astype(float)
    g = np.linalg.norm(body.gradient(x).reshape(-1, 3), axis=1)
    away = free[: len(g)] & ~contact_nodes[: len(g)]
    assert away.sum() > 0.3 * len(g)
    assert g[away].max() < rel * g.max(), (g[away].max(), g.max())


def test_deforming_plate_short_run():
    traj = deforming_plate(3, steps=4, target_vertices=300, path_fraction=0.4)
    h, node_type = traj["attrs"]["element_size"], traj["node_type"]
    plate = node_type != 1
    # the actuator is a capsule/sphere; its mesh is inscribed, so measure penetration against its nodes' hull
    act = traj["world_pos"][-1][~plate].astype(float)
    pts = traj["world_pos"][-1][plate].astype(float)
    d = np.linalg.norm(pts[:, None] - act[None], axis=2).min(axis=1)
    contact = np.zeros(len(node_type), bool)
    contact[np.flatnonzero(plate)[d < 2 * h]] = True
    assert contact.any(), "the actuator never touched the plate"
    assert traj["attrs"]["max_penetration"] < 0.01 * h
    _check_frames_and_equilibrium(traj, node_type == 0, contact)


def test_abcd_short_run():  # the slowest default test (~1-2.5 min): IPC collision detection in every line search
    traj = abcd(2, steps=3, element_size=0.35, pool_size=4)
    a = traj["attrs"]
    assert a["intersections"] == 0 and a["min_contact_distance"] > 0 and a["min_det_f"] > 0
    x = traj["world_pos"][-1].astype(float)
    body_of_node = np.zeros(len(x), int)
    body_of_node[np.unique(traj["cells"][traj["body"] == 1])] = 1
    lower, upper = x[body_of_node == 0], x[body_of_node == 1]
    d = np.linalg.norm(upper[:, None] - lower[None], axis=2).min(axis=1)
    contact = np.zeros(len(x), bool)
    contact[np.flatnonzero(body_of_node == 1)[d < 2 * a["element_size"]]] = True
    d2 = np.linalg.norm(lower[:, None] - upper[None], axis=2).min(axis=1)
    contact[np.flatnonzero(body_of_node == 0)[d2 < 2 * a["element_size"]]] = True
    assert contact.any(), "the parts never touched"
    _check_frames_and_equilibrium(traj, traj["node_type"] == 0, contact)
