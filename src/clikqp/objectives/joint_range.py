"""The paper's joint-limit objectives: OM A (Liegeois) and OM B (Klein, as a p-norm)."""

from __future__ import annotations

import numpy as np

from clikqp.errors import ModelInputError
from clikqp.objectives.base import Objective


def _limits(values: np.ndarray, name: str) -> np.ndarray:
    """Return the limits as a float array of shape (n,), n >= 1; raise ModelInputError if not."""
    try:
        array = np.array(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelInputError(f"joint-limit objectives: {name} must be numbers (rad), got "
                              f"{values!r}") from exc
    if array.ndim != 1 or array.size == 0:
        raise ModelInputError(f"joint-limit objectives: {name} must have shape (n,), n >= 1, "
                              f"got shape {array.shape}")
    return array


class _NormalisedDistance(Objective):
    """Shared part: u = (q - qbar) / (q_max - q_min), the normalised distance from the middle."""

    def __init__(self, lower: np.ndarray, upper: np.ndarray) -> None:
        self.lower = _limits(lower, "lower")
        self.upper = _limits(upper, "upper")
        if self.lower.shape != self.upper.shape:
            raise ModelInputError(
                f"joint-limit objectives need lower and upper of one length, got "
                f"{self.lower.size} lower and {self.upper.size} upper limits"
            )
        self.middle = 0.5 * (self.lower + self.upper)
        self.range = self.upper - self.lower
        if np.any(~np.isfinite(self.range)) or np.any(self.range <= 0.0):
            raise ModelInputError("joint-limit objectives need finite, non-empty joint ranges")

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
    """OM B: Phi(q) = || (q - qbar) / range ||_p, p >= 2; p -> inf approaches the max.

    Value, gradient and Hessian are computed in scaled form, r = |u| / max|u| (so that
    sum r^p lies in [1, n]), which neither underflows nor overflows for any finite p >= 2.
    """

    name = "om_b"

    def __init__(self, lower: np.ndarray, upper: np.ndarray, p: float = 6.0) -> None:
        super().__init__(lower, upper)
        if not (np.isfinite(p) and p >= 2.0):
            raise ModelInputError(f"OM B needs a finite p >= 2, got p = {p}")
        self.p = float(p)
        n = self.range.size
        self._others = np.ones((n, n)) - np.eye(n)

    def _scaled(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, np.ndarray] | None:
        """Return (u, w = r^p, S = sum w, |u| / ||u||_p), or None at u = 0."""
        u = self.normalised(q)
        magnitude = np.abs(u)
        largest = float(magnitude.max())
        if largest == 0.0:
            return None
        w = (magnitude / largest) ** self.p
        total = float(w.sum())
        ratio = magnitude / (largest * total ** (1.0 / self.p))
        return u, w, total, ratio

    def value(self, q: np.ndarray) -> float:
        """Return Phi(q) = ||u||_p (dimensionless)."""
        scaled = self._scaled(q)
        if scaled is None:
            return 0.0
        u, _, total, _ = scaled
        return float(np.abs(u).max() * total ** (1.0 / self.p))

    def gradient(self, q: np.ndarray) -> np.ndarray:
        """Return grad Phi = sign(u) (|u| / ||u||_p)^(p-1) / range, shape (n,); 0 at u = 0."""
        scaled = self._scaled(q)
        if scaled is None:
            return np.zeros(self.range.size)
        u, _, _, ratio = scaled
        return np.sign(u) * ratio ** (self.p - 1.0) / self.range

    def hessian(self, q: np.ndarray) -> np.ndarray:
        """Return the Hessian of ||u||_p in q, shape (n, n); positive semidefinite."""
        scaled = self._scaled(q)
        if scaled is None:
            # The norm has a kink at the middle; the smallest curvature there is zero.
            return np.zeros((self.range.size, self.range.size))
        u, w, total, ratio = scaled
        norm = float(np.abs(u).max() * total ** (1.0 / self.p))
        g = np.sign(u) * ratio ** (self.p - 1.0)
        h_u = -np.outer(g, g)
        # ratio^(p-2) - g_i^2 = ratio^(p-2) (S - w_i) / S; S - w_i is summed from the other
        # joints' w, not subtracted, since it cancels to nothing when one joint dominates.
        np.fill_diagonal(h_u, ratio ** (self.p - 2.0) * (self._others @ w) / total)
        h_u *= (self.p - 1.0) / norm
        return h_u / np.outer(self.range, self.range)
