"""The objective interface: a scalar function of the joints to optimise in the redundancy."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np


class Objective(ABC):
    """A twice-differentiable scalar Phi(q) to minimise by self-motion."""

    name: str
    # True when the Hessian does not depend on q, so resolvers may compute it once.
    constant_hessian: bool = False

    def diagonal_affine_gradient(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Return (d, c) with grad Phi(q) = d * (q - c) for every q, or None if not of that form."""
        return None

    @abstractmethod
    def value(self, q: np.ndarray) -> float:
        """Return Phi(q) (dimensionless)."""

    @abstractmethod
    def gradient(self, q: np.ndarray) -> np.ndarray:
        """Return grad Phi(q), shape (n,), 1/rad."""

    @abstractmethod
    def hessian(self, q: np.ndarray) -> np.ndarray:
        """Return the Hessian of Phi at q, shape (n, n), 1/rad^2."""
