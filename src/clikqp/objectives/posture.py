"""Attraction to a reference posture, normalised by the joint ranges."""

from __future__ import annotations

import numpy as np

from clikqp.objectives.base import Objective


class PostureObjective(Objective):
    """Phi(q) = (1/2) sum_i ((q_i - q_ref,i) / range_i)^2: pulls the joints to q_ref."""

    name = "posture"

    def __init__(self, reference: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
        self.reference = np.array(reference, dtype=float)
        self._scale = 1.0 / (np.array(upper, dtype=float) - np.array(lower, dtype=float)) ** 2
        self._hessian = np.diag(self._scale)

    def value(self, q: np.ndarray) -> float:
        """Return Phi(q) (dimensionless)."""
        d = q - self.reference
        return 0.5 * float(d @ (self._scale * d))

    def gradient(self, q: np.ndarray) -> np.ndarray:
        """Return (q - q_ref) / range^2, shape (n,)."""
        return self._scale * (q - self.reference)

    def hessian(self, q: np.ndarray) -> np.ndarray:
        """Return diag(1 / range^2), shape (n, n)."""
        return self._hessian


class SumObjective(Objective):
    """A weighted sum of objectives: Phi = sum_k w_k Phi_k."""

    def __init__(self, terms: list[tuple[Objective, float]]) -> None:
        self.terms = terms
        self.name = "+".join(f"{w:g}*{o.name}" for o, w in terms)

    def value(self, q: np.ndarray) -> float:
        """Return the weighted sum of the terms' values."""
        return sum(w * o.value(q) for o, w in self.terms)

    def gradient(self, q: np.ndarray) -> np.ndarray:
        """Return the weighted sum of gradients, shape (n,)."""
        return sum((w * o.gradient(q) for o, w in self.terms), np.zeros(q.size))

    def hessian(self, q: np.ndarray) -> np.ndarray:
        """Return the weighted sum of Hessians, shape (n, n)."""
        return sum((w * o.hessian(q) for o, w in self.terms), np.zeros((q.size, q.size)))
