"""Fixed CSC patterns for dense QP data: set up once per structure, values rewritten in place.

Sparse solvers (OSQP, Clarabel) take P's upper triangle and the constraint matrix in CSC form
and, once set up, accept new values for the same pattern.  These helpers build the patterns
and copy dense values into preallocated value arrays without allocating.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.sparse as spa
from numpy.typing import NDArray

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]


class UpperTriangleCSC:
    """The full upper triangle of a dense symmetric (n, n) matrix as CSC values (column order)."""

    def __init__(self, n: int) -> None:
        # tril_indices lists (i, j), j <= i, row by row: read as (col, row), column by column.
        cols, rows = np.tril_indices(n)
        self.n = n
        self.indices = rows
        self.indptr = np.concatenate([[0], np.cumsum(np.arange(1, n + 1))]).astype(np.int64)
        self._flat = rows * n + cols  # positions in the C-ordered dense matrix
        self.data = np.empty(rows.size)

    def values(self, M: Array) -> Array:
        """Return the CSC values (n (n + 1) / 2,) of M's upper triangle, written into ``data``."""
        np.take(M.reshape(-1), self._flat, out=self.data)
        return self.data

    def matrix(self) -> spa.csc_matrix:
        """Return a CSC matrix (n, n) holding a copy of the current values."""
        return spa.csc_matrix(
            (self.data.copy(), self.indices, self.indptr), shape=(self.n, self.n)
        )


class StackedCSC:
    """CSC pattern of [M; s_1 E_1; s_2 E_2; ...]: a dense (m, n) block M, then scaled row
    selections E_k of the identity (the rows where mask_k is True; all n rows for None).

    Only M's values change between calls (``set_rows``); the identity blocks are constant.
    """

    def __init__(
        self, n: int, m: int, blocks: Sequence[tuple[float, Mask | None]] = ()
    ) -> None:
        selected = [np.arange(n) if mask is None else np.flatnonzero(mask) for _, mask in blocks]
        counts = np.full(n, m, dtype=np.int64)
        for rows in selected:
            counts[rows] += 1
        indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        data = np.empty(int(indptr[-1]))
        indices = np.empty(int(indptr[-1]), dtype=np.int64)
        dense = indptr[:-1, None] + np.arange(m)  # (n, m): where column j keeps M[:, j]
        indices[dense] = np.arange(m)
        cursor = indptr[:-1] + m
        offset = m
        for (scale, _), rows in zip(blocks, selected, strict=True):
            slots = cursor[rows]
            data[slots] = scale
            indices[slots] = offset + np.arange(rows.size)
            cursor[rows] += 1
            offset += rows.size
        self.shape = (offset, n)
        self.data, self.indices, self.indptr = data, indices, indptr
        self._dense = dense
        # Every column alike (no masks): the dense block is a strided view of the values.
        uniform = all(mask is None for _, mask in blocks)
        self._view = data.reshape(n, m + len(blocks))[:, :m] if uniform else None

    def set_rows(self, start: int, M: Array) -> None:
        """Copy the dense rows M (k, n) into rows start .. start + k of the block, in place."""
        stop = start + M.shape[0]
        if self._view is not None:
            self._view[:, start:stop] = M.T
        else:
            self.data[self._dense[:, start:stop]] = M.T

    def set_dense(self, *blocks: Array | None) -> None:
        """Copy row blocks (k_i, n) into M one after the other (None: a block without rows)."""
        start = 0
        for M in blocks:
            if M is not None:
                self.set_rows(start, M)
                start += M.shape[0]

    def matrix(self) -> spa.csc_matrix:
        """Return a CSC matrix of ``shape`` holding a copy of the current values."""
        return spa.csc_matrix((self.data.copy(), self.indices, self.indptr), shape=self.shape)
