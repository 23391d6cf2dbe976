"""Joint posture: drive q towards a reference configuration."""

from __future__ import annotations

import numpy as np

from clikqp.configuration import Configuration
from clikqp.tasks.base import Task


class PostureTask(Task):
    """n rows J = I, v = K (q_ref - q); a regulariser or a low-priority task."""

    def __init__(self, reference: np.ndarray, gain: float = 1.0, weight: float = 1.0) -> None:
        self.reference = np.array(reference, dtype=float)
        self.dim = self.reference.size
        super().__init__(gain, weight)
        self._jacobian = np.eye(self.dim)

    def compute(self, config: Configuration, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Return the identity (n, n) and v = K (q_ref - q), (n,) rad/s."""
        jacobian, velocity = self._buffers(config.nq)
        np.subtract(self.reference, config.q, out=velocity)
        velocity *= self.gain
        return jacobian, velocity

    def error(self, config: Configuration, t: float) -> np.ndarray:
        """Return q_ref - q, shape (n,), rad."""
        return self.reference - config.q
