"""Sparse assembly with a CSR pattern computed once per mesh and per set of free degrees of freedom."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp


class SparsePattern:
    """Global stiffness pattern of a mesh; per-cell matrices are scattered with one ``bincount``.

    The pattern always holds each node's d x d self block, so node-local contact Hessians can be
    added into the same data array without changing the sparsity.
    """

    def __init__(self, cell_dofs: np.ndarray, num_dofs: int, dim: int):
        self.num_dofs, self.dim = num_dofs, dim
        n = cell_dofs.shape[1]
        rows = np.repeat(cell_dofs, n, axis=1).ravel()
        cols = np.tile(cell_dofs, (1, n)).ravel()
        nodes = np.arange(num_dofs // dim)
        self_r = (nodes[:, None, None] * dim + np.arange(dim)[None, :, None]).repeat(dim, 2).ravel()
        self_c = (nodes[:, None, None] * dim + np.arange(dim)[None, None, :]).repeat(dim, 1).ravel()
        keys = np.concatenate([rows, self_r]) * num_dofs + np.concatenate([cols, self_c])
        unique, inverse = np.unique(keys, return_inverse=True)
        self.cell_map = inverse[: rows.size]  # entry of each cell-matrix coefficient
        self.rows, self.cols = unique // num_dofs, unique % num_dofs
        self._keys = unique
        self.free = None

    def node_block_positions(self, nodes: np.ndarray) -> np.ndarray:
        """Pattern entries of the d x d self blocks of ``nodes``, shape [n, d, d]."""
        d = self.dim
        r = nodes[:, None, None] * d + np.arange(d)[None, :, None]
        c = nodes[:, None, None] * d + np.arange(d)[None, None, :]
        return np.searchsorted(self._keys, (r * self.num_dofs + c).ravel()).reshape(len(nodes), d, d)

    def data(self, cell_matrices: np.ndarray) -> np.ndarray:
        """Values of the assembled matrix in pattern order from per-cell matrices [C, k, k]."""
        return np.bincount(self.cell_map, weights=cell_matrices.ravel(), minlength=len(self.rows))

    def set_free(self, free: np.ndarray) -> None:
        """Precompute the free-free block's CSR layout (no sparse slicing per Newton iteration)."""
        free = np.asarray(free, bool)
        self.free = free
        self.free_dofs = np.flatnonzero(free)
        reduced = -np.ones(self.num_dofs, np.int64)
        reduced[self.free_dofs] = np.arange(len(self.free_dofs))
        keep = np.flatnonzero(free[self.rows] & free[self.cols])
        nf = len(self.free_dofs)
        skeleton = sp.csr_matrix((np.arange(1, len(keep) + 1, dtype=float),
                                  (reduced[self.rows[keep]], reduced[self.cols[keep]])), shape=(nf, nf))
        self._ff_indptr, self._ff_indices = skeleton.indptr, skeleton.indices
        self._ff_perm = keep[(skeleton.data - 1).astype(np.int64)]

    def free_matrix(self, data: np.ndarray) -> sp.csr_matrix:
        """The free-free block of the matrix with pattern values ``data`` (layout from :meth:`set_free`)."""
        nf = len(self.free_dofs)
        return sp.csr_matrix((data[self._ff_perm], self._ff_indices, self._ff_indptr), shape=(nf, nf))
