"""Trajectories of an HDF5 data set as graphs: each trajectory's static graph (topology, DFS pooling
hierarchy, contact radius) built once and cached, its rollout cases, and training samples
(trajectory, t) with the training noise."""
from __future__ import annotations

from collections import OrderedDict
from pathlib import Path

import numpy as np
import torch

import scipy.sparse as sp

from ..config import RunConfig
from ..data.splits import select_fraction
from ..data.storage import DataError, TrajectoryStore
from ..graph.batch import GraphBatch
from ..graph.builder import build_batch
from ..graph.features import KINEMATIC_TYPES
from ..graph.hetero import MeshTopology, StaticGraph, build_topology
from ..mesh import mean_edge_length
from .rollout import SimulationCase


def _nbytes(traj: dict) -> int:
    return sum(v.nbytes for v in traj.values() if isinstance(v, np.ndarray))


class TrajectoryDataset(torch.utils.data.Dataset):
    """Items are ``(sample_index, noise_seed)`` pairs, or lists of them (one training batch, as
    :class:`sgunet.train.samples.StepBatchSampler` draws them) -> :class:`~sgunet.graph.batch.GraphBatch`.

    Args:
        root: data set folder; split: split name; ratios: pooling ratio per GUnet stage (``[]`` for MGN).
        contact_radius: element-node contact radius (absolute length); contact_radius_h: if given, the
            radius in mean rest edge lengths of each mesh instead (contact edges then grow linearly
            with mesh size); noise_std: std of the Gaussian noise added to the
            positions of normal nodes (0 for evaluation).
        noise_draw: ``fixed`` (every sample's noise has std ``noise_std``) or ``uniform`` (each
            sample's std drawn from [0, noise_std]): clean and barely noisy inputs are then seen in
            training too, where a model trained on one noise level corrects noise that is not there.
        time_noise: K > 0 puts the normal nodes of a training input at the stored state of a random
            nearby step t' in [t - K, t + K] (kinematic nodes stay at t) before the Gaussian noise: an
            equilibrium state that lags behind or runs ahead of the obstacle, the kind of smooth, large
            error a rollout accumulates; the target x^{t+1} - input teaches the model to catch up.
            With ``history`` the normal nodes of x^{t-1} come from step t' - 1, so the last step's
            motion stays the plate's own, as a lagging rollout's does.
        smooth_noise_std: > 0 adds, after the Gaussian noise, a spatially smooth displacement field to
            the normal nodes: white noise averaged ``smooth_noise_hops`` times over the mesh edges
            (zero on kinematic nodes, so it fades towards clamps), rescaled to an RMS drawn uniformly
            from [0, smooth_noise_std]. A rollout's error is smooth like this, not per-node white; the
            target x^{t+1} - input teaches the model to pull such drift back to equilibrium.
        cache_mb: loaded trajectories are kept up to this many MB (least recently used dropped first;
            the static topology of every trajectory stays: it is small and costly to rebuild).
        fraction: keep 1/fraction of the trajectories (seeded).
        items: explicit ``[(split, position), ...]`` instead of all of ``split`` (reshuffled splits).
        allow_discontinuous: accept trajectories that jump between equilibrium branches (see
            ``storage.check_continuity``); refused with a clear error by default.
        history: samples carry the last step's motion x^t - x^{t-1} (models with ``model.history``;
            the stored x^{t-1}, x^0 at t = 0; the training noise on x^t is noise on that motion too).
        history_noise_std: std of Gaussian noise on the normal nodes of that x^{t-1} only: noise on the
            last step's motion that leaves the target unchanged (a rollout's own last step is wrong too).
        clamped_edges: keep the edges among clamped nodes (see ``graph.hetero.build_topology``).
        noise_correction: the share of the training input's perturbation (noise, time shift) that the
            target undoes: the target is x^{t+1} + (1 - share) (input - x^t) - input. 1 (default):
            all of it; below 1 (MeshGraphNets' cloth: 0.1) most of the noise stays in the target
            state, so the target is mostly the true step, which the model then learns more precisely,
            at the price of a weaker pull back towards the true states.
    """

    def __init__(self, root, split: str, ratios, contact_radius: float, noise_std: float = 0.0,
                 fraction: int = 1, seed: int = 0, items=None, allow_discontinuous: bool = False,
                 contact_radius_h: float | None = None, time_noise: int = 0, cache_mb: float = 4096.0,
                 smooth_noise_std: float = 0.0, smooth_noise_hops: int = 16, history: bool = False,
                 history_noise_std: float = 0.0, noise_draw: str = "fixed", clamped_edges: bool = True,
                 noise_correction: float = 1.0):
        self.store = TrajectoryStore(root)
        if items is None:
            items = [(split, p) for p in range(len(self.store.split_entries(split)))]
        if len(items) == 0:
            raise DataError(f"{root}: split '{split}' is empty")
        keep = select_fraction(len(items), fraction, seed)
        self.items = [(str(items[i][0]), int(items[i][1])) for i in keep]
        self.ratios, self.contact_radius, self.noise_std = list(ratios), contact_radius, noise_std
        if noise_draw not in ("fixed", "uniform"):
            raise ValueError(f"noise_draw must be 'fixed' or 'uniform', got {noise_draw!r}")
        self.noise_draw = noise_draw
        self.allow_discontinuous, self.contact_radius_h = allow_discontinuous, contact_radius_h
        self.time_noise, self.history, self.history_noise_std = int(time_noise), bool(history), float(history_noise_std)
        self.smooth_noise_std, self.smooth_noise_hops = float(smooth_noise_std), int(smooth_noise_hops)
        self.clamped_edges = bool(clamped_edges)
        if not 0.0 <= noise_correction <= 1.0:
            raise ValueError(f"noise_correction must lie in [0, 1], got {noise_correction}")
        self.noise_correction = float(noise_correction)
        self._radius, self._topo, self._smoother = {}, {}, {}
        self._traj: OrderedDict[int, dict] = OrderedDict()
        self.cache_bytes, self._cached_bytes = int(cache_mb * 2 ** 20), 0
        entries = {sp: self.store.split_entries(sp) for sp in {sp for sp, _ in self.items}}
        self.steps = [entries[sp][p]["num_steps"] - 1 for sp, p in self.items]
        self.offsets = np.concatenate([[0], np.cumsum(self.steps)])

    def __len__(self) -> int:
        return int(self.offsets[-1])

    def trajectory(self, k: int) -> dict:
        """The k-th kept trajectory (arrays; cached up to ``cache_mb``)."""
        if k in self._traj:
            self._traj.move_to_end(k)
            return self._traj[k]
        split, position = self.items[k]
        traj = self.store.load(split, position, self.allow_discontinuous)
        if k not in self._topo:
            source = f"{self.store.root}/{split}[{position}]"
            self._topo[k] = build_topology(traj["mesh_pos"], traj["cells"], traj["node_type"], traj.get("body"),
                                           traj.get("lame"), self.ratios, source=source, checked=True,
                                           clamped_edges=self.clamped_edges)
            self._radius[k] = (self.contact_radius if self.contact_radius_h is None else
                               self.contact_radius_h * mean_edge_length(traj["mesh_pos"], traj["cells"]))
        self._traj[k] = traj
        self._cached_bytes += _nbytes(traj)
        while self._cached_bytes > self.cache_bytes and len(self._traj) > 1:
            _, dropped = self._traj.popitem(last=False)
            self._cached_bytes -= _nbytes(dropped)
        return traj

    def radius(self, k: int) -> float:
        """Contact radius of trajectory k (absolute, or ``contact_radius_h`` x its mean edge length)."""
        if k not in self._radius:
            self.trajectory(k)
        return self._radius[k]

    def topology(self, k: int) -> MeshTopology:
        """Static edge sets and pooling hierarchy of trajectory k (built once)."""
        if k not in self._topo:
            self.trajectory(k)
        return self._topo[k]

    def dimension(self) -> int:
        """Spatial dimension d of the stored trajectories (``meta.json``'s ``dim``, else the first one's ``mesh_pos``)."""
        dim = self.store.meta.get("dim")
        return int(dim) if dim is not None else int(self.trajectory(0)["mesh_pos"].shape[-1])

    def static_graph(self, k: int) -> StaticGraph:
        """Trajectory k's static graph: topology, rest positions and contact radius."""
        return StaticGraph(self.topology(k), self.trajectory(k)["mesh_pos"].astype(np.float64), self.radius(k))

    def case(self, k: int) -> SimulationCase:
        """Trajectory k with its static graph, as a rollout takes it."""
        return SimulationCase(self.trajectory(k), self.static_graph(k))

    def locate(self, index: int) -> tuple[int, int]:
        """Sample ``index`` -> (kept trajectory k, time step t)."""
        k = int(np.searchsorted(self.offsets, index, side="right") - 1)
        return k, int(index - self.offsets[k])

    def noisy_state(self, k: int, t: int, noise_seed: int) -> np.ndarray:
        """x^t of trajectory k [N, d] with training noise on the normal nodes (time noise, then
        Gaussian noise; see the class arguments)."""
        world = self.trajectory(k)["world_pos"]
        x_t = world[t].astype(np.float64)
        if self.noise_std <= 0 and self.time_noise <= 0 and self.smooth_noise_std <= 0:
            return x_t
        rng = np.random.default_rng(noise_seed)
        normal = ~np.isin(self.topology(k).node_type, KINEMATIC_TYPES)
        if self.time_noise > 0:
            x_t[normal] = world[self._shifted_step(t, len(world), rng)][normal]
        if self.noise_std > 0:
            std = self.noise_std if self.noise_draw == "fixed" else rng.uniform(0.0, self.noise_std)
            x_t = x_t + rng.normal(0.0, std, x_t.shape) * normal[:, None]
        if self.smooth_noise_std > 0:
            x_t = x_t + self.smooth_noise(k, rng)
        return x_t  # the target x^{t+1} - x_t then corrects the noise

    def _shifted_step(self, t: int, length: int, rng: np.random.Generator) -> int:
        """The step t' of the time noise: the first draw of a sample's noise stream, so that
        :meth:`previous_state` finds the same t' from the same seed."""
        return int(np.clip(t + rng.integers(-self.time_noise, self.time_noise + 1), 0, length - 1))

    def smooth_noise(self, k: int, rng: np.random.Generator) -> np.ndarray:
        """Smooth random displacement of trajectory k's normal nodes [N, d] (see ``smooth_noise_std``)."""
        topo = self.topology(k)
        if k not in self._smoother:
            n = topo.num_mesh
            normal = (~np.isin(topo.node_type, KINEMATIC_TYPES)).astype(np.float64)
            adjacency = sp.coo_matrix((np.ones(topo.mm.shape[1]), (topo.mm[1], topo.mm[0])), shape=(n, n)).tocsr()
            adjacency = adjacency + sp.identity(n, format="csr")
            # row-normalised averaging, then zeroed on kinematic nodes: a Dirichlet condition there
            average = sp.diags(normal / np.asarray(adjacency.sum(axis=1)).ravel()) @ adjacency
            self._smoother[k] = (average.tocsr(), normal)
        average, normal = self._smoother[k]
        field = rng.normal(size=(topo.num_mesh, self.trajectory(k)["world_pos"].shape[-1]))
        field *= normal[:, None]
        for _ in range(self.smooth_noise_hops):
            field = average @ field
        rms = np.sqrt(np.mean(field[normal > 0] ** 2)) if normal.any() else 0.0
        return field * (rng.uniform(0.0, self.smooth_noise_std) / rms) if rms > 0 else field

    def batch_at(self, located: list[tuple[int, int]], states: list[np.ndarray],
                 previous: list[np.ndarray | None] | None = None,
                 target_offsets: list[np.ndarray] | None = None) -> GraphBatch:
        """One batch of trajectories k at steps t (``located``: ``[(k, t), ...]``) from the states
        ``x_t`` [N_k, d], target x^{t+1} - x_t (plus ``target_offsets`` [N_k, d] where given); with
        ``history``, ``previous`` x^{t-1} [N_k, d] (default, or an entry None: the stored one)."""
        ks = [k for k, _ in located]
        previous = None if not self.history else [
            self.previous_state(k, t) if previous is None or previous[n] is None else previous[n]
            for n, (k, t) in enumerate(located)]
        targets = [self.trajectory(k)["world_pos"][t + 1].astype(np.float64) for k, t in located]
        if target_offsets is not None:
            targets = [target + offset for target, offset in zip(targets, target_offsets)]
        return build_batch([self.static_graph(k) for k in ks], states, targets, previous)

    def previous_state(self, k: int, t: int, noise_seed: int | None = None) -> np.ndarray | None:
        """The stored x^{t-1} of trajectory k (x^0 at t = 0) for the history inputs (None without
        ``history``); with a ``noise_seed``, the normal nodes from step t' - 1 under time noise and
        ``history_noise_std`` noise on them."""
        if not self.history:
            return None
        world = self.trajectory(k)["world_pos"]
        x_prev = world[max(t - 1, 0)].astype(np.float64)
        normal = ~np.isin(self.topology(k).node_type, KINEMATIC_TYPES)
        if noise_seed is not None and self.time_noise > 0:
            shifted = self._shifted_step(t, len(world), np.random.default_rng(noise_seed))
            x_prev[normal] = world[max(shifted - 1, 0)][normal]
        if noise_seed is not None and self.history_noise_std > 0:
            rng = np.random.default_rng([noise_seed, 1])  # a stream apart from the noise on x^t
            x_prev = x_prev + rng.normal(0.0, self.history_noise_std, x_prev.shape) * normal[:, None]
        return x_prev

    def __getitem__(self, items: int | tuple[int, int] | list) -> GraphBatch:
        """The batch of ``items``: one ``(index, noise_seed)``, a plain index (noise seed 0) or a list of them."""
        items = [(i, 0) if np.ndim(i) == 0 else tuple(i) for i in (items if isinstance(items, list) else [items])]
        located = [self.locate(index) for index, _ in items]
        states = [self.noisy_state(k, t, seed) for (k, t), (_, seed) in zip(located, items)]
        kept = None
        if self.noise_correction < 1.0:  # the uncorrected share of the perturbation stays in the target
            kept = [(1.0 - self.noise_correction) * (state - self.trajectory(k)["world_pos"][t])
                    for (k, t), state in zip(located, states)]
        return self.batch_at(located, states, [self.previous_state(k, t, seed) for (k, t), (_, seed) in
                                               zip(located, items)], kept)


def dataset_for(cfg: RunConfig, data_dir: str | Path, split: str, **kwargs) -> TrajectoryDataset:
    """The data set of ``split`` as a config's model and data sections need it (pooling ratios,
    contact radius, continuity rule, history inputs); ``kwargs`` go to :class:`TrajectoryDataset`
    (training noise, fraction, explicit items)."""
    kwargs.setdefault("allow_discontinuous", cfg.data.allow_discontinuous)
    kwargs.setdefault("cache_mb", cfg.data.cache_mb)
    kwargs.setdefault("history", cfg.model.history)
    kwargs.setdefault("clamped_edges", cfg.data.clamped_edges)
    return TrajectoryDataset(data_dir, split, cfg.model.pooling_ratios, cfg.data.contact_radius,
                             contact_radius_h=cfg.data.contact_radius_h, **kwargs)
