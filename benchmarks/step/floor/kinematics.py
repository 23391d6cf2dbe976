"""The floor's kinematics: one Pinocchio call per step, or the model's closed form."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

Array = np.ndarray
LOCAL_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class PinocchioKinematics:
    """One computeFrameJacobian (LOCAL_WORLD_ALIGNED) and a read of data.oMf[frame].

    computeFrameJacobian refreshes data.oMf[frame]; when the bindings hand out live views of
    its translation and rotation (Pinocchio 4.1 does), they are taken once and read for free.
    """

    def __init__(self, model: pin.Model, frame_id: int, probe: Array) -> None:
        self.model = model
        self.data = model.createData()
        self.frame_id = frame_id
        placement = self.data.oMf[frame_id]
        self.translation, self.rotation = placement.translation, placement.rotation
        self.live = False
        self(probe)
        reference = model.createData()
        pin.framesForwardKinematics(model, reference, probe)
        expected = reference.oMf[frame_id]
        self.live = bool(
            np.allclose(self.translation, expected.translation, rtol=0.0, atol=1e-12)
            and np.allclose(self.rotation, expected.rotation, rtol=0.0, atol=1e-12)
        )

    def __call__(self, q: Array) -> tuple[Array, Array, Array]:
        """Return (position (3,), rotation (3, 3), Jacobian (6, n)) at q."""
        jacobian = pin.computeFrameJacobian(
            self.model, self.data, q, self.frame_id, LOCAL_WORLD_ALIGNED
        )
        if self.live:
            return self.translation, self.rotation, jacobian
        placement = self.data.oMf[self.frame_id]
        return placement.translation, placement.rotation, jacobian


class ClosedFormKinematics:
    """A closed-form kernel f(q, position, rotation, jacobian) into preallocated arrays."""

    def __init__(self, kernel: Callable[[Array, Array, Array, Array], object], n: int) -> None:
        self.kernel = kernel
        self.position = np.empty(3)
        self.rotation = np.empty((3, 3))
        self.jacobian = np.empty((6, n))

    def __call__(self, q: Array) -> tuple[Array, Array, Array]:
        """Return (position (3,), rotation (3, 3), Jacobian (6, n)) at q."""
        self.kernel(q, self.position, self.rotation, self.jacobian)
        return self.position, self.rotation, self.jacobian
