"""Attraction to a reference posture: the term that makes a repetitive task repeatable."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from clikqp.objectives.base import Objective
from clikqp.posture import PostureReference, as_reference


class PostureObjective(Objective):
    """Phi(q) = 1/2 ||q - q_ref||^2 (rad^2); with gain k_p its descent is -k_p (q - q_ref).

    `reference` is an array (n,) rad or a `PostureReference` shared with a `PostureTask`.

    Args:
        reference: q_ref, an array (n,) rad or a shared :class:`~clikqp.posture.PostureReference`.
    """

    name = "posture"
    constant_hessian = True

    def __init__(self, reference: np.ndarray | PostureReference) -> None:
        self.posture = as_reference(reference)
        self._hessian = np.eye(self.posture.size)

    @property
    def reference(self) -> np.ndarray:
        """Return q_ref (n,) rad."""
        return self.posture.reference

    @property
    def version(self) -> int:
        """Return the reference's change count (resolvers cache the affine gradient by it)."""
        return self.posture.version

    def diagonal_affine_gradient(self) -> tuple[np.ndarray, np.ndarray]:
        """Return (1, q_ref): grad Phi = q - q_ref."""
        return np.ones(self.posture.size), self.posture.reference

    def value(self, q: np.ndarray) -> float:
        """Return Phi(q), rad^2."""
        d = q - self.posture.reference
        return 0.5 * float(d @ d)

    def gradient(self, q: np.ndarray) -> np.ndarray:
        """Return q - q_ref, shape (n,), rad."""
        return q - self.posture.reference

    def hessian(self, q: np.ndarray) -> np.ndarray:
        """Return the identity, shape (n, n)."""
        return self._hessian


def equilibrium_reference(
    start: np.ndarray, posture_gain: float, others: Sequence[tuple[Objective, float]]
) -> np.ndarray:
    """Return q_ref (n,) rad such that `start` minimises k_p Phi_posture + sum k0 Phi_other.

    The combined gradient k_p (q - q_ref) + sum k0 grad Phi(q) vanishes at q = start when
    q_ref = start + sum (k0 / k_p) grad Phi(start). The combined objective is strictly convex
    (the posture term is, the joint-limit objectives are convex), so the start is its unique
    minimum: the self-motion settles back on it whenever the task returns to its start pose.

    Args:
        start: the start configuration (n,) rad.
        posture_gain: k_p (1/s, > 0), the posture term's gain.
        others: the other objectives with their gains k0 (1/s).

    Returns:
        q_ref, shape (n,), rad.
    """
    reference = np.array(start, dtype=float)
    for objective, gain in others:
        reference += (gain / posture_gain) * objective.gradient(start)
    return reference
