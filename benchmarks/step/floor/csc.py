"""CSC patterns for the sparse solvers (OSQP, Clarabel), set up once, values written in place.

The floor's own, built with scipy.sparse: P's upper triangle, and [A; s_1 I; s_2 I; ...] with a
dense block A on top of scaled identities.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.sparse as spa

Array = np.ndarray


class UpperTriangle:
    """The upper triangle of a dense symmetric (n, n) matrix as CSC values, column by column."""

    def __init__(self, n: int) -> None:
        pattern = spa.csc_matrix(np.triu(np.ones((n, n))))
        pattern.sort_indices()
        self.pattern = pattern
        columns = np.repeat(np.arange(n), np.diff(pattern.indptr))
        self._flat = pattern.indices * n + columns  # positions in the C-ordered dense matrix
        self.data = np.empty(self._flat.size)

    def values(self, M: Array) -> Array:
        """Return the CSC values of M's upper triangle, written into ``data``."""
        np.take(M.reshape(-1), self._flat, out=self.data)
        return self.data

    def matrix(self) -> spa.csc_matrix:
        """Return a CSC matrix with a copy of the current values."""
        return spa.csc_matrix((self.data.copy(), self.pattern.indices, self.pattern.indptr),
                              shape=self.pattern.shape)


class StackedRows:
    """[A; s_1 I; s_2 I; ...] in CSC: A (m, n) dense and rewritten, the identities constant."""

    def __init__(self, n: int, m: int, scales: Sequence[float]) -> None:
        blocks = [np.ones((m, n))] + [s * np.eye(n) for s in scales]
        pattern = spa.csc_matrix(np.vstack(blocks))
        pattern.sort_indices()
        self.pattern = pattern
        self.data = pattern.data.copy()
        # Every column holds its m entries of A first (rows 0 .. m - 1), then one per identity.
        per_column = m + len(scales)
        self._view = self.data.reshape(n, per_column)[:, :m]

    def set_rows(self, A: Array) -> None:
        """Copy the dense block A (m, n) into the values, in place."""
        self._view[...] = A.T

    def matrix(self) -> spa.csc_matrix:
        """Return a CSC matrix with a copy of the current values."""
        return spa.csc_matrix((self.data.copy(), self.pattern.indices, self.pattern.indptr),
                              shape=self.pattern.shape)
