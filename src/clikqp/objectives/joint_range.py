"""The paper's joint-limit objectives: OM A (Liegeois) and OM B (Klein, as a p-norm)."""

from __future__ import annotations

import numpy as np

from clikqp.errors import ModelInputError
from clikqp.objectives.base import Objective


class _NormalisedDistance(Objective):
    """Shared part: u = (q - qbar) / (q_max - q_min), the normalised distance from the middle.

    A joint without a finite limit on both sides is ignored (u_i = 0, zero gradient and
    Hessian entries): it is stored with middle 0 and an infinite range. OM A's n still
    counts every joint.
    """

    def __init__(self, lower: np.ndarray, upper: np.ndarray) -> None:
        self.lower = np.array(lower, dtype=float)
        self.upper = np.array(upper, dtype=float)
        bounded = np.isfinite(self.lower) & np.isfinite(self.upper)
        if (np.isnan(self.lower).any() or np.isnan(self.upper).any()
                or np.any(self.upper[bounded] <= self.lower[bounded])):
            raise ModelInputError("joint-limit objectives need non-empty joint ranges (no NaN)")
        lower_b, upper_b = np.where(bounded, self.lower, 0.0), np.where(bounded, self.upper, 0.0)
        self.middle = 0.5 * (lower_b + upper_b)
        self.range = np.where(bounded, upper_b - lower_b, np.inf)

    def normalised(self, q: np.ndarray) -> np.ndarray:
        """Return u = (q - qbar) / (q_max - q_min), shape (n,)."""
        return (q - self.middle) / self.range


class LiegeoisObjective(_NormalisedDistance):
    """OM A: Phi(q) = (1/n) sum_i ((q_i - qbar_i) / (q_iM - q_im))^2."""

    name = "om_a"
    constant_hessian = True

    def __init__(self, lower: np.ndarray, upper: np.ndarray) -> None:
        super().__init__(lower, upper)
        n = self.range.size
        self._hessian_diagonal = 2.0 / (n * self.range**2)
        self._hessian = np.diag(self._hessian_diagonal)

    def diagonal_affine_gradient(self) -> tuple[np.ndarray, np.ndarray]:
        """Return (2 / (n range^2), qbar): grad Phi = d * (q - qbar)."""
        return self._hessian_diagonal, self.middle

    def value(self, q: np.ndarray) -> float:
        """Return Phi(q) (dimensionless)."""
        u = self.normalised(q)
        return float(u @ u) / u.size

    def gradient(self, q: np.ndarray) -> np.ndarray:
        """Return grad Phi = (2/n) (q - qbar) / range^2, shape (n,)."""
        return self._hessian_diagonal * (q - self.middle)

    def hessian(self, q: np.ndarray) -> np.ndarray:
        """Return the constant Hessian diag(2 / (n range^2)), shape (n, n)."""
        return self._hessian


class PNormObjective(_NormalisedDistance):
    """OM B: Phi(q) = || (q - qbar) / range ||_p, p >= 2; p -> inf approaches the max."""

    name = "om_b"

    def __init__(self, lower: np.ndarray, upper: np.ndarray, p: float = 6.0) -> None:
        super().__init__(lower, upper)
        if not (np.isfinite(p) and p >= 2.0):
            raise ModelInputError(f"OM B needs a finite p >= 2, got p = {p}")
        self.p = float(p)

    def value(self, q: np.ndarray) -> float:
        """Return Phi(q) = ||u||_p (dimensionless)."""
        return float(np.sum(np.abs(self.normalised(q)) ** self.p) ** (1.0 / self.p))

    def gradient(self, q: np.ndarray) -> np.ndarray:
        """Return grad Phi = sign(u) |u|^(p-1) / ||u||_p^(p-1) / range, shape (n,); 0 at u = 0."""
        u = self.normalised(q)
        norm = np.sum(np.abs(u) ** self.p) ** (1.0 / self.p)
        if norm == 0.0:
            return np.zeros_like(u)
        return np.sign(u) * (np.abs(u) / norm) ** (self.p - 1.0) / self.range

    def hessian(self, q: np.ndarray) -> np.ndarray:
        """Return the Hessian of ||u||_p in q, shape (n, n); positive semidefinite."""
        u = self.normalised(q)
        norm = np.sum(np.abs(u) ** self.p) ** (1.0 / self.p)
        if norm == 0.0:
            # The norm has a kink at the middle; the smallest curvature there is zero.
            return np.zeros((u.size, u.size))
        ratio = np.abs(u) / norm
        g = np.sign(u) * ratio ** (self.p - 1.0)
        h_u = (self.p - 1.0) / norm * (np.diag(ratio ** (self.p - 2.0)) - np.outer(g, g))
        return h_u / np.outer(self.range, self.range)
