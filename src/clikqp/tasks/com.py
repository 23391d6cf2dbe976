"""Centre of mass: its world position on any subset of the axes."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import TargetNotSetError
from clikqp.tasks.base import Task
from clikqp.tasks.position import PointTarget, axis_indices


class ComTask(PointTarget, Task):
    """Bring the centre of mass to a target world position on the chosen axes (m).

    J is the centre-of-mass Jacobian (``pin.jacobianCenterOfMass``, world axes, (m, nv));
    v = cdot_d + K (c_d - c) m/s. With axes ("x", "y") the task keeps the centre of mass
    over a point of the ground (a humanoid's support polygon) and leaves its height free.
    Needs a model with masses (:class:`clikqp.models.PinocchioRobot` from a URDF with
    inertials). The acceleration level gives a = cddot_d + K_D (cdot_d - J qdot) +
    K_P (c_d - c) - Jdot qdot, the drift from Pinocchio's centre-of-mass acceleration.
    The target starts as NaN: set it before the first step.

    Args:
        axes: the world axes of the rows, a non-empty subset of ("x", "y", "z").
        gain: K (1/s), a scalar or one value per axis.
        weight: scale (>= 0) of the task's squared residual in weighted QPs; 0 disables it.
        cost: weight (>= 0) of each row's squared residual, a scalar or one value per axis.
    """

    def __init__(
        self,
        axes: Sequence[str] = ("x", "y", "z"),
        gain: float | np.ndarray = 1.0,
        weight: float = 1.0,
        cost: float | np.ndarray = 1.0,
    ) -> None:
        self.rows = axis_indices(axes)
        first = int(self.rows[0]) if len(self.rows) else 0
        contiguous = list(self.rows) == list(range(first, first + len(self.rows)))
        self._row_slice: slice | np.ndarray = (
            slice(first, first + len(self.rows)) if contiguous else np.asarray(self.rows))
        self.axes = tuple(axes)
        self.dim = len(self.rows)
        super().__init__(gain, weight, cost)
        self.target = np.full(3, np.nan)
        self.target_velocity = np.zeros(3)
        self.target_acceleration = np.zeros(3)
        self.target_set = False
        self._position = np.empty(3)
        self._com_jacobian: np.ndarray | None = None

    def _target_arrays(self) -> tuple[np.ndarray, ...]:
        return (self.target,)

    def _describe(self) -> str:
        return (f"axes={''.join(self.axes)!r}, " + super()._describe()
                + f", target={np.round(self.target, 6).tolist()} m")

    def set_target_from_configuration(self, config: Configuration) -> None:
        """Set the target to the current centre of mass, at rest."""
        self.hold(self.center_of_mass(config))

    def center_of_mass(self, config: Configuration) -> np.ndarray:
        """Return the centre of mass (3,) m at the configuration (the task's buffer)."""
        self._kinematics(config)
        return self._position

    def _kinematics(self, config: Configuration) -> np.ndarray:
        """Compute the centre of mass and its Jacobian (3, nv) at config; return the Jacobian."""
        if self._com_jacobian is None or self._com_jacobian.shape[1] != config.nv:
            self._com_jacobian = np.empty((3, config.nv))
        config.model.center_of_mass(config.q, self._position, self._com_jacobian)
        return self._com_jacobian

    def _check_target(self) -> None:
        if not self.target_set and not np.isfinite(self.target).all():
            raise TargetNotSetError(self)

    def compute(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return J (m, nv) and v = cdot_d + K (c_d - c) (m,) m/s on the task axes."""
        self._check_target()
        com_jacobian = self._kinematics(config)
        jacobian, velocity = self._buffers(config.nv)
        rows = self._row_slice  # a slice for contiguous axes: views, no fancy indexing
        jacobian[...] = com_jacobian[rows]  # np.copyto's copy without its dispatch
        np.subtract(self.target[rows], self._position[rows], out=velocity)
        velocity *= self.gain
        velocity += self.target_velocity[rows]
        return self._scaled(jacobian, velocity)

    def compute_acceleration(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return J (m, nv) and a = cddot_d + K_D (cdot_d - J qdot) + K_P e - Jdot qdot, m/s^2."""
        self._check_target()
        com_jacobian = self._kinematics(config)
        drift = config.model.center_of_mass_drift(config.q, config.velocity)
        jacobian, _ = self._buffers(config.nv)
        np.take(com_jacobian, self.rows, axis=0, out=jacobian)
        rows = self.rows
        acceleration = self._acceleration
        acceleration[:] = (
            self.target_acceleration[rows]
            + self.kd * (self.target_velocity[rows] - jacobian @ config.velocity)
            + self.kp * (self.target - self._position)[rows]
            - drift[rows]
        )
        return self._scaled(jacobian, acceleration)

    def compute_error(self, config: Configuration) -> np.ndarray:
        """Return c_d - c on the task axes, shape (m,), metres."""
        self._check_target()
        return (self.target - self.center_of_mass(config))[self.rows]
