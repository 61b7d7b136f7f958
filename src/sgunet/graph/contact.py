"""Contact edges: element nodes of different bodies closer than a radius, both directions. One
search in NumPy with KD-trees (a CPU) and one in torch with blocked exact distances (where the model
runs otherwise), over the same candidate sets, so both give the same edges in the same order."""
from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import torch
from scipy.spatial import cKDTree

from ..mesh import both_directions

# candidate pairs per distance block of the torch search (float64: 128 MiB of distances)
CONTACT_BLOCK = 1 << 24


def near_box(points: np.ndarray, other: np.ndarray, radius: float) -> np.ndarray:
    """Mask [P] of ``points`` [P, d] inside the bounding box of ``other`` [Q, d] grown by ``radius``:
    the only candidates for a pair closer than the radius."""
    return ((points >= other.min(0) - radius) & (points <= other.max(0) + radius)).all(1)


def candidate_sets(elem_pos: Any, members: list, radius: float, inside: Callable = near_box) -> Iterator[tuple[Any, Any]]:
    """Per pair of bodies a < b (``members``: each body's element indices), the elements of each
    inside the other's bounding box grown by ``radius``, the only ones that can be that close:
    yields ``(ia, ib)``, pairs with no candidate left out. NumPy arrays, or torch tensors with the
    torch ``inside``."""
    for a in range(len(members)):
        for b in range(a + 1, len(members)):
            ia = members[a][inside(elem_pos[members[a]], elem_pos[members[b]], radius)]
            if len(ia):
                yield ia, members[b][inside(elem_pos[members[b]], elem_pos[ia], radius)]


def contact_edges(elem_pos: np.ndarray, body: np.ndarray, radius: float) -> np.ndarray:
    """Element pairs of different bodies at most ``radius`` apart, both directions [2, E] (pairs sorted).

    Only the :func:`candidate_sets` are searched (a plate has few elements near its actuator), with
    two KD-trees per pair of bodies: the cost follows the elements near another body, not the mesh."""
    bodies = np.unique(body)
    if radius <= 0 or len(bodies) < 2:
        return np.zeros((2, 0), np.int64)
    found = []
    for ia, ib in candidate_sets(elem_pos, [np.flatnonzero(body == b) for b in bodies], radius):
        near = cKDTree(elem_pos[ia]).sparse_distance_matrix(cKDTree(elem_pos[ib]), radius, output_type="ndarray")
        found.append(np.stack([ia[near["i"]], ib[near["j"]]], axis=1))
    pairs = np.sort(np.concatenate(found), axis=1) if found else np.zeros((0, 2), np.int64)
    if not len(pairs):
        return np.zeros((2, 0), np.int64)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    return both_directions(pairs)


def _sorted_both_directions(pairs: torch.Tensor, num: int) -> torch.Tensor:
    """Pairs [P, 2] (i < j) sorted by (i, j), then both directions: [2, 2P] (as :func:`both_directions`)."""
    pairs = pairs[torch.argsort(pairs[:, 0] * num + pairs[:, 1])]
    return torch.cat([pairs.T, pairs.flip(1).T], dim=1)


def _near_box(points: torch.Tensor, other: torch.Tensor, radius: float) -> torch.Tensor:
    """:func:`near_box` in torch (tensors have ``amin``, not NumPy's ``min(0)``)."""
    return ((points >= other.amin(0) - radius) & (points <= other.amax(0) + radius)).all(1)


def contact_edges_torch(elem_pos: torch.Tensor, body: torch.Tensor, radius: float) -> torch.Tensor:
    """:func:`contact_edges` on ``elem_pos``'s device [2, E]: the same
    candidate sets, then their exact distances (no matrix-product shortcut) in blocks."""
    bodies = torch.unique(body)
    empty = torch.zeros((2, 0), dtype=torch.int64, device=elem_pos.device)
    if radius <= 0 or len(bodies) < 2:
        return empty
    found = []
    for ia, ib in candidate_sets(elem_pos, [torch.nonzero(body == b).flatten() for b in bodies], radius, _near_box):
        pa, pb = elem_pos[ia], elem_pos[ib]
        rows = max(CONTACT_BLOCK // max(len(ib), 1), 1)
        for start in range(0, len(ia), rows):
            dist = torch.cdist(pa[start:start + rows], pb, compute_mode="donot_use_mm_for_euclid_dist")
            near = torch.nonzero(dist <= radius)
            found.append(torch.stack([ia[start + near[:, 0]], ib[near[:, 1]]], dim=1))
    if not found:
        return empty
    pairs = torch.sort(torch.cat(found), dim=1).values
    return _sorted_both_directions(pairs, len(elem_pos)) if len(pairs) else empty
