"""A configuration q (and joint velocity qdot) with the kinematics of the model's frames.

Tasks, objectives and limits read frames from the configuration instead of calling the
model, so a control step runs each frame's kinematics at most once whatever the stack. The
end frame is computed eagerly at every update (every tracking task reads it); any other
frame is computed the first time it is asked for after an update, then cached. The joint
velocity matters at the acceleration level only: it gives each frame's drift Jdot qdot,
computed the first time it is asked for after an update, then cached too.

The end frame is computed lazily as well: the first read of `position`, `rotation` or
`jacobian` after an update runs the model's kinematics (once for the three), so a step
that never reads them (the compiled `FrozenStack`, which computes its frames itself) pays
for no kinematics at all.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from clikqp import kernels
from clikqp.checks import check_seconds
from clikqp.errors import ModelInputError, NonFiniteError
from clikqp.models.base import RobotModel
from clikqp.models.dh import DHTableArm

__all__ = ["Configuration"]

Reference = Literal["world", "local"]
_INF = float("inf")


class _Frame:
    """One frame's kinematics: position (3,) m, rotation (3, 3), world-aligned Jacobian (6, nv)."""

    __slots__ = ("jacobian", "position", "rotation", "version")

    def __init__(self, nv: int) -> None:
        self.position = np.empty(3)
        self.rotation = np.empty((3, 3))
        self.jacobian = np.empty((6, nv))
        self.version = -1


class Configuration:
    """Joint vector q (rad) of a model plus the kinematics of its frames at q.

    `q` is read-only (writing into it raises): change it with :meth:`update` or
    :meth:`integrate`. It is a view of the configuration's own copy, so a caller's array is
    never written and a `q` read earlier follows the configuration; take `q.copy()` to keep
    a snapshot. `position`, `rotation` and `jacobian` are the end frame's.
    `joint_positions` (nv,), read-only too, is each velocity coordinate's joint position, the
    vector that joint limits and joint-space objectives compare: `q` itself unless the
    model has continuous joints (then their angles atan2(sin, cos)).
    `velocity` (nv,) rad/s, read-only, is the joint velocity qdot (zeros unless set by
    `update`, `set_velocity` or `integrate_acceleration`); velocity-level resolvers ignore it.

    Args:
        model: the robot model.
        q: the joint vector (nq,) rad (m for prismatic joints), copied.
        velocity: the joint velocity (nv,) rad/s; None: zeros.
    """

    def __init__(
        self, model: RobotModel, q: np.ndarray, velocity: np.ndarray | None = None
    ) -> None:
        self.model = model
        self.nq: int = model.nq  # the number of joint coordinates
        self.nv: int = model.nv  # the number of velocity coordinates (the size of qdot)
        self._q = np.empty(model.nq)
        self._q_view = self._q.view()
        self._q_view.flags.writeable = False
        self._positions = self._q if model.nq == model.nv else np.empty(model.nv)
        self.joint_positions = self._positions.view()
        self.joint_positions.flags.writeable = False
        self._position = np.empty(3)
        self._rotation = np.empty((3, 3))
        self._jacobian = np.empty((6, model.nv))
        self._end_version = -1  # the version the end frame's arrays hold
        self._frames: dict[str, _Frame] = {}
        self._version = 0
        self._end_frame = model.end_frame
        self._qdot_shape = (model.nv,)
        self._kinematics = model.kinematics
        self._euler = kernels.euler_step
        self._velocity = np.zeros(model.nv)
        self.velocity = self._velocity.view()
        self.velocity.flags.writeable = False
        self._drifts: dict[str | None, tuple[np.ndarray, list[int]]] = {}
        self._state_version = 0  # changes with q and with qdot: what the drifts depend on
        # The configuration's arrays are valid by construction: no per-call argument check.
        self._drift = model.frame_drift_unchecked
        # A DH-table arm is a serial chain of 1-DoF joints numbered from the base: its drift
        # follows from the frame's Jacobian, which the configuration has cached already.
        self._serial_drift = isinstance(model, DHTableArm)
        self.update(q, velocity)

    @property
    def position(self) -> np.ndarray:
        """The end frame's origin (3,) m, world axes (the configuration's array: do not modify)."""
        if self._end_version != self._version:
            self._end_kinematics()
        return self._position

    @property
    def rotation(self) -> np.ndarray:
        """The end frame's rotation to the world (3, 3) (do not modify)."""
        if self._end_version != self._version:
            self._end_kinematics()
        return self._rotation

    @property
    def jacobian(self) -> np.ndarray:
        """The end frame's world-aligned Jacobian (6, nv), linear rows then angular (do not
        modify)."""
        if self._end_version != self._version:
            self._end_kinematics()
        return self._jacobian

    def _end_kinematics(self) -> None:
        """Compute the end frame's kinematics at the current q."""
        self._kinematics(self._q, self._position, self._rotation, self._jacobian)
        self._end_version = self._version

    @property
    def q(self) -> np.ndarray:
        """The joint vector (nq,) rad, a read-only view that follows the configuration."""
        return self._q_view

    @q.setter
    def q(self, value: object) -> None:
        raise ModelInputError(
            "Configuration.q is read-only (assigning it would leave the kinematics at the old "
            "q): use config.update(q) or config.integrate(qdot, dt)"
        )

    def update(self, q: np.ndarray, velocity: np.ndarray | None = None) -> None:
        """Set q (rad, shape (nq,)), and qdot (nv,) rad/s unless None (then it is kept), and
        recompute the cached kinematics."""
        q = self.model.check_configuration(q)  # raises ModelInputError naming the problem
        if velocity is not None:
            self.set_velocity(velocity)
        self._q[:] = q
        self._refresh()

    def set_velocity(self, velocity: np.ndarray) -> None:
        """Set the joint velocity qdot (nv,) rad/s (q and its kinematics are unchanged)."""
        try:
            array = np.asarray(velocity, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ModelInputError(
                f"joint velocity must be {self.nv} numbers (rad/s), got {velocity!r}"
            ) from exc
        if array.shape != self._qdot_shape:
            raise ModelInputError(
                f"joint velocity must have shape {self._qdot_shape}, got shape {array.shape}"
            )
        if not np.isfinite(array).all():
            raise NonFiniteError(f"joint velocity qdot is not finite: {array.tolist()}")
        self._velocity[:] = array
        self._state_version += 1

    def integrate_acceleration(self, qddot: np.ndarray, dt: float) -> None:
        """Advance (q, qdot) by qddot (nv,) rad/s^2 held over dt s, and update the kinematics.

        The zero-order hold, exact for a constant acceleration over the step:
        q += dt qdot + dt^2/2 qddot (the model's `integrate` of that tangent step when
        nq != nv), qdot += dt qddot. A qddot that is not finite, or a step that overflows,
        raises NonFiniteError and leaves the state as it was (a dt that is not a positive
        finite number of seconds: ModelInputError).
        """
        if dt.__class__ is not float or not 0.0 < dt < np.inf:
            dt = check_seconds(dt, "integration step dt")
        if qddot.__class__ is not np.ndarray or qddot.shape != self._qdot_shape:
            raise ModelInputError(
                f"joint acceleration qddot must be an array of shape {self._qdot_shape}, got "
                f"{type(qddot).__name__} of shape {np.shape(qddot)}"
            )
        if qddot.dtype != np.float64:
            qddot = qddot.astype(float)  # the step kernel reads float64
        if self._positions is self._q:  # nq == nv: one kernel steps q and qdot in place
            if not kernels.hold_step(self._q, self._velocity, qddot, dt):
                raise NonFiniteError(_hold_step_problem(qddot, self._velocity, dt))
            self._refresh()
            return
        with np.errstate(over="ignore", invalid="ignore"):  # refused below, not warned
            mean_velocity = self._velocity + (0.5 * dt) * qddot  # the step's average velocity
            velocity = self._velocity + dt * qddot
        if not (np.isfinite(mean_velocity).all() and np.isfinite(velocity).all()):
            raise NonFiniteError(_hold_step_problem(qddot, self._velocity, dt))
        self.integrate(mean_velocity, dt)
        self._velocity[:] = velocity
        self._state_version += 1

    def integrate(self, qdot: np.ndarray, dt: float) -> None:
        """Advance q by qdot (nv,) rad/s over dt s (explicit Euler) and update the kinematics.

        With nq != nv (continuous joints) the step is the model's `integrate` (Pinocchio's).

        Raises:
            ModelInputError: qdot not a float array (nv,), or dt not a positive finite
                number of seconds (q is then unchanged).
            NonFiniteError: qdot not finite (q is then unchanged).
        """
        if dt.__class__ is not float or not 0.0 < dt < _INF:
            dt = check_seconds(dt, "integration step dt")
        if self._positions is self._q:  # nq == nv: q += qdot dt in one kernel call
            try:
                moved = self._euler(self._q, qdot, dt)  # False (q unchanged) if not finite
            except (TypeError, ValueError):  # not a float64 array (nv,) apart from q
                moved = None
            if moved:
                self._version += 1  # the kinematics follow when read (see _refresh)
                self._state_version += 1
                return
            if moved is not None:
                raise NonFiniteError(f"joint velocity qdot is not finite: {qdot.tolist()}")
        if qdot.__class__ is not np.ndarray or qdot.shape != self._qdot_shape:
            raise ModelInputError(
                f"joint velocity qdot must be an array of shape {self._qdot_shape}, got "
                f"{type(qdot).__name__} of shape {np.shape(qdot)}"
            )
        if self._positions is self._q:
            raise ModelInputError(
                f"joint velocity qdot must be a float64 array of shape {self._qdot_shape} "
                f"that is not a view of q, got dtype {qdot.dtype}")
        if not np.isfinite(qdot).all():  # nq != nv: continuous joints
            raise NonFiniteError(f"joint velocity qdot is not finite: {qdot.tolist()}")
        self._q[:] = self.model.integrate(self._q, qdot, dt)
        self._refresh()

    def _refresh(self) -> None:
        self._version += 1
        self._state_version += 1
        if self._positions is not self._q:
            self._positions[:] = self.model.joint_positions(self._q)

    def is_end_frame(self, frame: str | None) -> bool:
        """Return True if `frame` names the model's end frame (None does)."""
        return frame is None or frame == self._end_frame

    def _frame(self, frame: str) -> _Frame:
        """Return a frame's cached kinematics (not the end frame's), computed if stale."""
        name = frame
        cached = self._frames.get(name)
        if cached is None:
            self.model.check_frame(name)
            cached = self._frames[name] = _Frame(self.nv)
        if cached.version != self._version:
            self.model.frame_kinematics(
                self._q, name, cached.position, cached.rotation, cached.jacobian
            )
            cached.version = self._version
        return cached

    def frame_placement(self, frame: str | None = None
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return the frame's (position (3,) m, rotation (3, 3), world-aligned Jacobian (6, nv))
        in one look-up (end frame for None): the arrays of `frame_position`, `frame_rotation`
        and `frame_jacobian`, the cache; do not modify them."""
        if frame is None or frame == self._end_frame:
            if self._end_version != self._version:
                self._end_kinematics()
            return self._position, self._rotation, self._jacobian
        cached = self._frame(frame)
        return cached.position, cached.rotation, cached.jacobian

    def frame_position(self, frame: str | None = None) -> np.ndarray:
        """Return the frame origin's world position (3,) m (end frame for None); do not modify."""
        if frame is None or frame == self._end_frame:
            return self.position
        return self._frame(frame).position

    def frame_rotation(self, frame: str | None = None) -> np.ndarray:
        """Return the frame's rotation to the world (3, 3) (end frame for None); do not modify."""
        if frame is None or frame == self._end_frame:
            return self.rotation
        return self._frame(frame).rotation

    def frame_jacobian(
        self, frame: str | None = None, reference: Reference = "world"
    ) -> np.ndarray:
        """Return the frame's Jacobian (6, nv): rows linear then angular velocity.

        "world": both in world axes at the frame origin (Pinocchio's LOCAL_WORLD_ALIGNED; the
        array is the cache, do not modify it). "local": in the frame's own axes (Pinocchio's
        LOCAL, pink's and mink's frame Jacobian; a new array).
        """
        if frame is None or frame == self._end_frame:
            jacobian, rotation = self.jacobian, self.rotation
        else:
            cached = self._frame(frame)
            jacobian, rotation = cached.jacobian, cached.rotation
        if reference == "world":
            return jacobian
        if reference != "local":
            raise ModelInputError(f"reference must be 'world' or 'local', got {reference!r}")
        return np.vstack((rotation.T @ jacobian[:3], rotation.T @ jacobian[3:]))

    def frame_drift(self, frame: str | None = None) -> np.ndarray:
        """Return the frame's drift Jdot qdot (6,): [linear m/s^2; angular rad/s^2], world axes.

        The frame origin's acceleration at qddot = 0 (the world-aligned Jacobian's convention),
        at the configuration's q and velocity; cached until either changes (do not modify).
        """
        cached = self._drifts.get(frame)
        if cached is None:
            name = self.model.check_frame(frame)
            cached = self._drifts[frame] = (np.empty(6), [-1])
            if frame is not None and frame == self._end_frame:
                self._drifts[None] = cached
            elif frame is None:
                self._drifts[name] = cached
        drift, version = cached
        if version[0] != self._state_version:
            if self._serial_drift:
                kernels.serial_drift(drift, self.frame_jacobian(frame), self._velocity)
            else:
                self._drift(self._q, self._velocity, frame, drift)
            version[0] = self._state_version
        return drift

    def get_transform_frame_to_world(self, frame: str | None = None) -> np.ndarray:
        """Return the frame's placement in the world as a homogeneous matrix (4, 4)."""
        transform = np.eye(4)
        transform[:3, :3] = self.frame_rotation(frame)
        transform[:3, 3] = self.frame_position(frame)
        return transform

    def copy(self) -> Configuration:
        """Return an independent configuration at the same q and velocity."""
        return Configuration(self.model, self._q.copy(), self._velocity.copy())


def _hold_step_problem(qddot: np.ndarray, qdot: np.ndarray, dt: float) -> str:
    """Return why the zero-order-hold step of qddot from qdot over dt was refused."""
    if not np.isfinite(qddot).all():
        return f"joint acceleration qddot is not finite: {qddot.tolist()}"
    return (
        f"the step of qddot = {qddot.tolist()} rad/s^2 from qdot = {qdot.tolist()} rad/s over "
        f"dt = {dt!r} s does not give a finite q and qdot"
    )
