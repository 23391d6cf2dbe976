"""Joint posture: drive q towards a reference configuration."""

from __future__ import annotations

import numpy as np

from clikqp.configuration import Configuration
from clikqp.posture import PostureReference, as_reference
from clikqp.tasks.base import Task, target_vector


class PostureTask(Task):
    """n rows J = I, v = v_ref + K (q_ref - q) (rad/s); a regulariser or a low-priority task.

    `reference` is an array (n,) rad or a `PostureReference` shared with other users.

    Args:
        reference: q_ref, an array (n,) rad or a shared :class:`~clikqp.posture.PostureReference`.
        gain: K (1/s), a scalar or (n,).
        weight: scale (>= 0) of the task's squared residual in weighted QPs; 0 disables it.
        cost: weight (>= 0) of each row's squared residual, a scalar or (n,).
    """

    def __init__(
        self,
        reference: np.ndarray | PostureReference,
        gain: float | np.ndarray = 1.0,
        weight: float = 1.0,
        cost: float | np.ndarray = 1.0,
    ) -> None:
        self.posture = as_reference(reference)
        self.dim = self.posture.size
        super().__init__(gain, weight, cost)
        self.target_velocity = np.zeros(self.dim)
        identity = np.eye(self.dim)
        self._identity = identity if self.row_scale is None else identity * self.row_scale[:, None]

    @property
    def reference(self) -> np.ndarray:
        """Return q_ref (n,) rad (the shared reference's array)."""
        return self.posture.reference

    def set_target(self, reference: np.ndarray, velocity: np.ndarray | None = None) -> None:
        """Set q_ref (n,) rad and its velocity (n,) rad/s."""
        self.posture.set(reference)
        self.target_velocity[:] = (
            0.0 if velocity is None else target_vector(velocity, self.dim, "posture velocity")
        )

    def set_target_from_configuration(self, config: Configuration) -> None:
        """Set q_ref to the configuration's q, at rest."""
        self.posture.check_size(config.nq, "posture task")
        self.posture.set_from_configuration(config)
        self.target_velocity.fill(0.0)

    def compute(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return the identity (n, n) and v = v_ref + K (q_ref - q), (n,) rad/s."""
        if config.nq != self.dim:
            self.posture.check_size(config.nq, "posture task")
        velocity = self._velocity
        np.subtract(self.posture.reference, config.q, out=velocity)
        velocity *= self.gain
        velocity += self.target_velocity
        if self.row_scale is not None:
            velocity *= self.row_scale
        return self._identity, velocity

    def compute_acceleration(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return the identity (n, n) and a = K_D (v_ref - qdot) + K_P (q_ref - q), rad/s^2."""
        if config.nq != self.dim:
            self.posture.check_size(config.nq, "posture task")
        acceleration = self._acceleration
        np.subtract(self.target_velocity, config.velocity, out=acceleration)
        acceleration *= self.kd
        acceleration += self.kp * (self.posture.reference - config.q)
        if self.row_scale is not None:
            acceleration *= self.row_scale
        return self._identity, acceleration

    def compute_error(self, config: Configuration) -> np.ndarray:
        """Return q_ref - q, shape (n,), rad."""
        return self.posture.reference - config.q
