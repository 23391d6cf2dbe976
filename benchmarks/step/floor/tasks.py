"""The floor's task: the CLIK velocity v = xdot_d + K (x_d - x) and its Jacobian rows."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin

from benchmarks.step.floor.spec import Targets, TaskSpec

Array = np.ndarray
FloorTask = Callable[[Array, Array, Array, int], tuple[Array, Array]]


class PoseTask:
    """v = [pdot_d + K (p_d - p); w_d + K log3(R_d R^T)], J the full 6-row Jacobian."""

    def __init__(self, targets: Targets, gain: float, orientation_gain: float) -> None:
        self.targets = targets
        self.gain = gain
        self.orientation_gain = orientation_gain
        self.velocity = np.empty(6)

    def __call__(self, p: Array, rotation: Array, jacobian: Array, k: int) -> tuple[Array, Array]:
        """Return (J (6, n), v (6,)) at step k."""
        targets, v = self.targets, self.velocity
        v[:3] = targets.velocity[k] + self.gain * (targets.position[k] - p)
        v[3:] = targets.angular_velocity[k] + self.orientation_gain * pin.log3(
            targets.rotation[k] @ rotation.T
        )
        return jacobian, v


def _row_selection(axes: Sequence[str]) -> slice | list[int]:
    """Return the Jacobian rows of `axes`, as a slice (a strided view) when they allow one."""
    rows = ["xyz".index(a) for a in axes]
    step = rows[1] - rows[0] if len(rows) > 1 else 1
    if step > 0 and rows == list(range(rows[0], rows[-1] + 1, step)):
        return slice(rows[0], rows[-1] + 1, step)
    return rows


class PositionTask:
    """v = pdot_d + K (p_d - p) and J on the task's axes."""

    def __init__(self, targets: Targets, axes: Sequence[str], gain: float) -> None:
        self.rows = _row_selection(axes)
        self.velocity = targets.velocity[:, self.rows].copy()
        self.position = targets.position[:, self.rows].copy()
        self.gain = gain

    def __call__(self, p: Array, rotation: Array, jacobian: Array, k: int) -> tuple[Array, Array]:
        """Return (J (m, n), v (m,)) at step k."""
        rows = self.rows
        return jacobian[rows], self.velocity[k] + self.gain * (self.position[k] - p[rows])


def make_task(spec: TaskSpec, targets: Targets) -> tuple[FloorTask, int]:
    """Return the floor task of `spec` and its number of rows."""
    if spec.kind == "pose":
        return PoseTask(targets, spec.gain, spec.orientation_gain), 6
    if spec.kind == "position":
        return PositionTask(targets, spec.axes, spec.gain), len(spec.axes)
    raise ValueError(f"the floor has no task of type {spec.kind!r}")
