"""The paper's joint-limit objectives: OM A (Liegeois) and OM B (Klein, as a p-norm)."""

from __future__ import annotations

import numpy as np

from clikqp.errors import ModelInputError
from clikqp.models.base import unbounded_as_inf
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
    return unbounded_as_inf(array)  # +-1.8e308 (Pinocchio's unlimited joints): no limit


class _NormalisedDistance(Objective):
    """Shared part: u = (q - qbar) / (q_max - q_min), the normalised distance from the middle.

    A joint without a finite limit on both sides is ignored (u_i = 0, zero gradient and
    Hessian entries): it is stored with middle 0 and an infinite range. OM A's n still
    counts every joint.
    """

    def __init__(self, lower: np.ndarray, upper: np.ndarray) -> None:
        self.lower = _limits(lower, "lower")
        self.upper = _limits(upper, "upper")
        if self.lower.shape != self.upper.shape:
            raise ModelInputError(
                f"joint-limit objectives need lower and upper of one length, got "
                f"{self.lower.size} lower and {self.upper.size} upper limits"
            )
        # Joints without two finite limits are ignored: middle 0, infinite range, so u = 0.
        bounded = np.isfinite(self.lower) & np.isfinite(self.upper)
        if np.isnan(self.lower).any() or np.isnan(self.upper).any() or np.any(
            self.upper[bounded] <= self.lower[bounded]
        ):
            raise ModelInputError("joint-limit objectives need non-empty joint ranges (no NaN)")
        lower_b, upper_b = np.where(bounded, self.lower, 0.0), np.where(bounded, self.upper, 0.0)
        self.middle = 0.5 * (lower_b + upper_b)
        self.range = np.where(bounded, upper_b - lower_b, np.inf)

    def normalised(self, q: np.ndarray) -> np.ndarray:
        """Return u = (q - qbar) / (q_max - q_min), shape (n,)."""
        return (q - self.middle) / self.range


class LiegeoisObjective(_NormalisedDistance):
    """OM A: Phi(q) = (1/n) sum_i ((q_i - qbar_i) / (q_iM - q_im))^2.

    Args:
        lower: joint lower limits q_im (n,) rad.
        upper: joint upper limits q_iM (n,) rad; qbar is the middle of each range.
    """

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

    Value, gradient and Hessian are computed in scaled form, ``r = |u| / max|u|`` (so that
    sum r^p lies in [1, n]), which neither underflows nor overflows for any finite p >= 2.

    Args:
        lower: joint lower limits (n,) rad.
        upper: joint upper limits (n,) rad; qbar is the middle of each range.
        p: the norm's exponent, >= 2 (finite).
    """

    name = "om_b"

    def __init__(self, lower: np.ndarray, upper: np.ndarray, p: float = 6.0) -> None:
        super().__init__(lower, upper)
        if not (np.isfinite(p) and p >= 2.0):
            raise ModelInputError(f"OM B needs a finite p >= 2, got p = {p}")
        self.p = float(p)
        n = self.range.size
        self._others = np.ones((n, n)) - np.eye(n)
        self._inverse_range2 = 1.0 / np.outer(self.range, self.range)

    def _scaled(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float] | None:
        """Return (u, r = |u| / max|u|, S = sum r^p, max|u|), or None at u = 0."""
        u = (q - self.middle) / self.range
        r = np.abs(u)
        largest = float(r.max())
        if largest == 0.0:
            return None
        r /= largest
        return u, r, float((r**self.p).sum()), largest

    def value(self, q: np.ndarray) -> float:
        """Return Phi(q) = ||u||_p (dimensionless)."""
        scaled = self._scaled(q)
        if scaled is None:
            return 0.0
        _, _, total, largest = scaled
        return largest * total ** (1.0 / self.p)

    def gradient(self, q: np.ndarray) -> np.ndarray:
        """Return ``grad Phi = sign(u) (|u| / ||u||_p)^(p-1) / range``, shape (n,); 0 at u = 0."""
        scaled = self._scaled(q)
        if scaled is None:
            return np.zeros(self.range.size)
        u, r, total, _ = scaled
        # (|u| / ||u||_p)^(p-1) = r^(p-1) S^((1-p)/p), with r <= 1 and S in [1, n].
        gradient = np.copysign(r ** (self.p - 1.0), u)
        gradient *= total ** ((1.0 - self.p) / self.p)
        gradient /= self.range
        return gradient

    def hessian(self, q: np.ndarray) -> np.ndarray:
        """Return the Hessian of ||u||_p in q, shape (n, n); positive semidefinite."""
        scaled = self._scaled(q)
        if scaled is None:
            # The norm has a kink at the middle; the smallest curvature there is zero.
            return np.zeros((self.range.size, self.range.size))
        u, r, total, largest = scaled
        p = self.p
        shrink = total ** (-1.0 / p)  # ratio = |u| / ||u||_p = r S^(-1/p)
        ratio_p2 = (r * shrink) ** (p - 2.0)
        g = np.copysign(ratio_p2 * r * shrink, u)
        h = np.outer(g, -g)
        # ratio^(p-2) - g_i^2 = ratio^(p-2) (S - r_i^p) / S; S - r_i^p is summed from the other
        # joints' r^p, not subtracted, since it cancels to nothing when one joint dominates.
        np.fill_diagonal(h, ratio_p2 * (self._others @ r**p) / total)
        h *= (p - 1.0) / (largest / shrink)
        h *= self._inverse_range2
        return h
