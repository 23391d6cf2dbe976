"""A configuration q with its end-frame kinematics, computed once per step and cached."""

from __future__ import annotations

import numpy as np

from clikqp.models.base import RobotModel


class Configuration:
    """Joint vector q (rad) plus the end-frame pose and Jacobian, evaluated once per update.

    Tasks, objectives and limits read from this object instead of calling the model, so a
    control step runs the kinematics exactly once whatever the task stack.
    """

    def __init__(self, model: RobotModel, q: np.ndarray) -> None:
        self.model = model
        n = model.nq
        self.q = np.empty(n)
        self.position = np.empty(3)
        self.rotation = np.empty((3, 3))
        self.jacobian = np.empty((6, n))
        self.update(model.check_configuration(q))

    @property
    def nq(self) -> int:
        """Return the number of joints n."""
        return self.model.nq

    def update(self, q: np.ndarray) -> None:
        """Set q (rad, shape (n,)) and recompute the cached kinematics in place."""
        if q is not self.q:
            self.q[:] = q
        self.model.kinematics(self.q, self.position, self.rotation, self.jacobian)

    def copy(self) -> Configuration:
        """Return an independent configuration at the same q."""
        return Configuration(self.model, self.q.copy())
