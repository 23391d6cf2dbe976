"""The robot-model interface every resolver sees: joint limits and the kinematics of its frames."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from clikqp.errors import ModelInputError

# Anything that converts to a float vector: a list, a tuple or a numpy array.
Vector = Sequence[float] | np.ndarray


class RobotModel(ABC):
    """A serial arm with n joints, named frames and one default end frame.

    q has nq coordinates, qdot nv; they differ only for Pinocchio arms with continuous joints
    (stored as (cos, sin)). Names and limits are per velocity coordinate (nv,); a limit may
    be infinite (no limit on that side).

    Subclasses fill preallocated arrays in :meth:`kinematics` (the end frame, the hot path)
    and :meth:`frame_kinematics` (any frame). Jacobians are expressed in the world frame at
    the frame's origin (rows: linear x, y, z, then angular x, y, z), the convention Pinocchio
    calls LOCAL_WORLD_ALIGNED.
    """

    name: str
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity_limit: np.ndarray
    acceleration_limit: np.ndarray
    end_frame: str
    #: The name of a floating (free-flyer or planar) root joint, None for a fixed base.
    root_joint: str | None = None

    def set_limits(
        self,
        names: Sequence[str],
        lower: Vector,
        upper: Vector,
        velocity_limit: Vector | None = None,
        acceleration_limit: Vector | None = None,
    ) -> None:
        """Set the joint names and their position (rad or m), velocity (rad/s) and
        acceleration (rad/s^2) limits, checked; None (or inf) means no limit."""
        self.joint_names = tuple(names)
        n = len(self.joint_names)
        # An infinite limit means "no limit on that side" (continuous or unbounded joints).
        self.lower = unbounded_as_inf(_finite_vector(lower, n, "lower limits", allow_inf=True))
        self.upper = unbounded_as_inf(_finite_vector(upper, n, "upper limits", allow_inf=True))
        if np.any(self.lower >= self.upper):
            bad = [nm for nm, lo, hi in zip(names, self.lower, self.upper, strict=True) if lo >= hi]
            raise ModelInputError(f"empty joint range (lower >= upper) for joints {bad}")
        if velocity_limit is None:
            self.velocity_limit = np.full(n, np.inf)
        else:
            self.velocity_limit = unbounded_as_inf(
                _finite_vector(velocity_limit, n, "velocity limits", True))
            if np.any(self.velocity_limit <= 0.0):
                raise ModelInputError("velocity limits must be positive")
        if acceleration_limit is None:
            self.acceleration_limit = np.full(n, np.inf)
        else:
            self.acceleration_limit = unbounded_as_inf(_finite_vector(
                acceleration_limit, n, "acceleration limits", True
            ))
            if np.any(self.acceleration_limit <= 0.0):
                raise ModelInputError(
                    f"acceleration limits must be positive: {self.acceleration_limit.tolist()}"
                )

    @property
    def nq(self) -> int:
        """Return the number of joint coordinates (the size of q)."""
        return len(self.joint_names)

    @property
    def nv(self) -> int:
        """Return the number of velocity coordinates (the size of qdot; nq unless overridden)."""
        return self.nq

    def integrate(self, q: np.ndarray, qdot: np.ndarray, dt: float) -> np.ndarray:
        """Return q (nq,) moved by qdot (nv,) rad/s over dt s: q + qdot dt for vector spaces."""
        return q + qdot * dt

    def difference(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        """Return the tangent vector (nv,) that moves q0 (nq,) to q1 in unit time: q1 - q0 for
        vector spaces (rad or m by coordinate)."""
        return q1 - q0

    def difference_jacobian(self, q0: np.ndarray, q1: np.ndarray, argument: int) -> np.ndarray:
        """Return d difference(q0, q1) / d q_argument (nv, nv) in the tangent space (argument
        0 or 1): -I or I for vector spaces."""
        return (-1.0 if argument == 0 else 1.0) * np.eye(self.nv)

    def center_of_mass(self, q: np.ndarray, position: np.ndarray, jacobian: np.ndarray) -> None:
        """Fill the centre of mass's world position (3,) m and its Jacobian (3, nv) at q.

        Raises ModelInputError for models without masses (every model but Pinocchio's).
        """
        raise ModelInputError(f"model {self.name!r} has no masses: no centre of mass")

    def center_of_mass_drift(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Return Jdot qdot (3,) m/s^2 of the centre of mass (models with masses only)."""
        raise ModelInputError(f"model {self.name!r} has no masses: no centre of mass")

    @property
    def curved_coordinates(self) -> np.ndarray:
        """Return the mask (nv,) of velocity coordinates of joints whose configurations are
        not a vector space of their own (free flyer, planar, spherical): none here."""
        return np.zeros(self.nv, dtype=bool)

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Return each velocity coordinate's joint position (nv,) rad or m: q itself here."""
        return q

    def from_joint_positions(self, positions: Vector) -> np.ndarray:
        """Return the configuration q (nq,) with these joint positions (nv,) rad or m."""
        return _finite_vector(positions, self.nv, "joint positions", allow_inf=False)

    def joint_position_series(self, q_series: np.ndarray) -> np.ndarray:
        """Return the joint positions (N, nv) along configurations (N, nq) of a run, each
        continuous joint's angle unwrapped over the series (no 2 pi jumps)."""
        return np.asarray(q_series, dtype=float)

    def frame_kinematic_hessian(
        self, q: np.ndarray, frame: str | None = None, jacobian: np.ndarray | None = None
    ) -> np.ndarray:
        """Return dJ/dq (nv, 6, nv) of the frame's world-aligned Jacobian: [i] = dJ/dq_i.

        Closed form for a serial chain of 1-DoF joints (see :func:`serial_kinematic_hessian`).
        `jacobian` (6, nv) is the frame's Jacobian at q if the caller has it already.
        """
        if jacobian is None:
            name = self.check_frame(frame)
            jacobian = np.empty((6, self.nv))
            self.frame_kinematics(q, name, np.empty(3), np.empty((3, 3)), jacobian)
        return serial_kinematic_hessian(jacobian)

    @property
    @abstractmethod
    def frame_names(self) -> tuple[str, ...]:
        """Return the names of every frame :meth:`frame_kinematics` knows."""

    def check_frame(self, frame: str | None) -> str:
        """Return the frame's name (the end frame for None) or raise ModelInputError."""
        if frame is None:
            return self.end_frame
        if not isinstance(frame, str) or frame not in self.frame_names:
            names = self.frame_names
            shown = ", ".join(names if len(names) <= 12 else (*names[:4], "...", *names[-6:]))
            raise ModelInputError(
                f"unknown frame {frame!r} in model {self.name!r}; its frames: {shown}"
            )
        return frame

    @abstractmethod
    def frame_kinematics(
        self,
        q: np.ndarray,
        frame: str,
        position: np.ndarray,
        rotation: np.ndarray,
        jacobian: np.ndarray,
    ) -> None:
        """Fill a frame's position (3,) m, rotation (3, 3) and world-aligned Jacobian (6, nv)."""

    @abstractmethod
    def frame_drift(
        self, q: np.ndarray, qdot: np.ndarray, frame: str | None, out: np.ndarray
    ) -> None:
        """Write Jdot qdot (6,) of a frame (None: the end frame) at q (nq,) and qdot (nv,).

        That is the classical acceleration of the frame's origin when qddot = 0: [linear (3)
        m/s^2; angular (3) rad/s^2], world-aligned axes at the frame's origin (the convention
        of :meth:`frame_kinematics`' Jacobian), so the frame's acceleration is J qddot + out.
        """

    def frame_drift_unchecked(
        self, q: np.ndarray, qdot: np.ndarray, frame: str | None, out: np.ndarray
    ) -> None:
        """Write Jdot qdot (6,) like :meth:`frame_drift` for a caller whose arguments are
        known valid (float64 arrays (nq,), (nv,), writable (6,), a known frame or None): the
        Configuration's own arrays. Models whose check costs more than their drift skip it."""
        self.frame_drift(q, qdot, frame, out)

    def check_drift_arguments(self, q: object, qdot: object, out: object) -> None:
        """Raise ModelInputError unless q, qdot and out are float arrays (nq,), (nv,), (6,)."""
        expected = ((q, "q", (self.nq,)), (qdot, "qdot", (self.nv,)), (out, "out", (6,)))
        for value, what, shape in expected:
            if not (isinstance(value, np.ndarray) and value.dtype == np.float64
                    and value.shape == shape):
                got = (f"{value.dtype} array of shape {value.shape}"
                       if isinstance(value, np.ndarray) else type(value).__name__)
                raise ModelInputError(
                    f"frame_drift of model {self.name!r}: {what} must be a float64 array of "
                    f"shape {shape}, got {got}"
                )
        if isinstance(out, np.ndarray) and not out.flags.writeable:
            raise ModelInputError(f"frame_drift of model {self.name!r}: out is read-only")

    @property
    def middle(self) -> np.ndarray:
        """Return the middle of each joint range, shape (nv,), rad (NaN or inf if unbounded)."""
        with np.errstate(invalid="ignore"):  # -inf + inf: NaN for a coordinate with no limit
            return 0.5 * (self.lower + self.upper)

    @abstractmethod
    def kinematics(
        self, q: np.ndarray, position: np.ndarray, rotation: np.ndarray, jacobian: np.ndarray
    ) -> None:
        """Fill the end-frame position (3,) m, rotation (3, 3) and Jacobian (6, n) at q."""

    def check_configuration(self, q: np.ndarray) -> np.ndarray:
        """Return q as a float array of shape (nq,) or raise ModelInputError."""
        return _finite_vector(q, self.nq, "configuration q", allow_inf=False)


def serial_kinematic_hessian(jacobian: np.ndarray) -> np.ndarray:
    """Return dJ/dq (nv, 6, nv), [i][:, j] = dJ_j/dq_i, from a world-aligned Jacobian (6, nv).

    For a serial chain of 1-DoF joints numbered from the base (columns of joints that do not
    move the frame are zero), with w_i the angular column (0 for a prismatic joint) and v_j
    the linear one: dv_j/dq_i = w_i x v_j and dw_j/dq_i = w_i x w_j for i < j (joint i
    carries joint j's axis and the frame), dv_j/dq_i = w_j x v_i and dw_j/dq_i = 0 for
    i >= j (joint i moves only the frame point, by v_i).
    """
    nv = jacobian.shape[1]
    w = jacobian[3:]
    skew = (w.T @ _SKEW).reshape(nv, 3, 3)  # skew[i] @ x = w_i x x (np.cross is slow here)
    # crossed[i, :, j] = w_i x v_j and crossed[i, :, nv + j] = w_i x w_j
    crossed = skew @ np.hstack((jacobian[:3], w))
    linear, angular = crossed[:, :, :nv], crossed[:, :, nv:]
    before = _before(nv)
    hessian = np.empty((nv, 6, nv))
    hessian[:, :3] = np.where(before, linear, linear.transpose(2, 1, 0))
    hessian[:, 3:] = np.where(before, angular, 0.0)
    return hessian


class SerialDrift:
    """Jdot qdot (6,) of a frame of a serial chain of 1-DoF joints from its Jacobian (6, nv).

    Closed form in three small matrix products (no kinematic Hessian, no finite differences).

    With the columns numbered from the base (zero for joints that do not move the frame),
    w_j qd_j the angular and v_j qd_j the linear column times the joint rate, and W_j =
    sum_{i <= j} w_i qd_i the angular velocity of link j, the contraction of
    :func:`serial_kinematic_hessian` with qdot twice collapses to
        angular = sum_j W_j x (w_j qd_j),
        linear  = sum_j (W_{j-1} + W_j) x (v_j qd_j) = sum_j (2 W_j - w_j qd_j) x (v_j qd_j):
    joint j's axis is turned by the links before it, the frame point by every joint up to j.
    W = (w qd) T with T[i, j] = (i <= j), and 2 W - w qd = (w qd) (2 T - I); each sum of
    cross products a_j x b_j is the axial vector of sum_j a_j b_j^T. The buffers are held.
    This is the numpy definition of the compiled kernel `clikqp.kernels.serial_drift` (one
    O(nv) loop), which the control step runs.
    """

    def __init__(self, nv: int) -> None:
        upper = np.triu(np.ones((nv, nv)))
        self._weights = np.hstack((2.0 * upper - np.eye(nv), upper))  # (nv, 2 nv)
        self._scaled = np.empty((6, nv))  # the Jacobian's columns times qdot
        self._carried = np.empty((3, 2 * nv))  # [2 W - w qd | W], column j for joint j
        # [sum_j (2 W_j - w_j qd_j) (v_j qd_j)^T, sum_j W_j (w_j qd_j)^T]
        self._outer = np.empty((2, 3, 3))
        self._result = np.empty((2, 3))
        # [linear; angular] pairs of the scaled Jacobian's rows, and of the carried axes.
        self._rows = self._scaled.reshape(2, 3, nv).transpose(0, 2, 1)
        self._carriers = self._carried.reshape(3, 2, nv).transpose(1, 0, 2)
        self._angular = self._scaled[3:]
        self._outer_rows = self._outer.reshape(2, 9)
        self._flat_result = self._result.reshape(6)

    def __call__(self, jacobian: np.ndarray, qdot: np.ndarray, out: np.ndarray) -> None:
        """Write Jdot qdot (6,) [m/s^2; rad/s^2] of the frame whose Jacobian (6, nv) is given."""
        np.multiply(jacobian, qdot, out=self._scaled)
        np.dot(self._angular, self._weights, out=self._carried)
        np.matmul(self._carriers, self._rows, out=self._outer)
        np.dot(self._outer_rows, _AXIAL, out=self._result)
        out[:] = self._flat_result


# M.ravel() @ _AXIAL = (M[1, 2] - M[2, 1], M[2, 0] - M[0, 2], M[0, 1] - M[1, 0]) for M (3, 3):
# sum_j a_j x b_j when M = sum_j a_j b_j^T.
_AXIAL = np.zeros((9, 3))
for _k, (_r, _c) in enumerate(((1, 2), (2, 0), (0, 1))):
    _AXIAL[3 * _r + _c, _k], _AXIAL[3 * _c + _r, _k] = 1.0, -1.0


# _SKEW[a, 3 c + b] = epsilon_cab, so (w @ _SKEW).reshape(3, 3) is the matrix of w x (.).
_SKEW = np.zeros((3, 9))
for _c, _a, _b in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _SKEW[_a, 3 * _c + _b], _SKEW[_b, 3 * _c + _a] = 1.0, -1.0


@lru_cache(maxsize=16)
def _before(nv: int) -> np.ndarray:
    """Return the mask [i, 0, j] = i < j, shape (nv, 1, nv), read-only."""
    mask = np.triu(np.ones((nv, nv), dtype=bool), k=1)[:, None, :]
    mask.flags.writeable = False
    return mask


#: A joint limit of a larger magnitude means no limit on that side: Pinocchio writes
#: +-1.8e308 (the largest double) for the limits of unlimited joints, and sums or
#: differences of such numbers overflow. Every place that reads limits makes them +-inf.
UNBOUNDED_LIMIT = 1e300


def unbounded_as_inf(values: np.ndarray) -> np.ndarray:
    """Return a float array with every entry of magnitude > UNBOUNDED_LIMIT as +-inf."""
    array = np.array(values, dtype=float)
    huge = np.abs(array) > UNBOUNDED_LIMIT
    if huge.any():
        array[huge] = np.copysign(np.inf, array[huge])
    return array


def _finite_vector(values: object, n: int, what: str, allow_inf: bool) -> np.ndarray:
    if (values.__class__ is np.ndarray and values.shape == (n,)
            and values.dtype == np.float64):
        # the common case: 0 * sum is NaN as soon as an entry is NaN or infinite (Python
        # floats: no warning); an overflowing sum of finite entries takes the full check
        if 0.0 * sum(values.tolist()) == 0.0:
            return values.copy()
    try:
        raw = np.asarray(values)
    except (TypeError, ValueError) as exc:
        raise ModelInputError(f"{what} must be numbers, got {values!r}") from exc
    if raw.dtype.kind not in "biuf":
        raise ModelInputError(f"{what} must be real numbers, got {values!r} ({raw.dtype})")
    array = raw.astype(float)
    if array.shape != (n,):
        raise ModelInputError(f"{what} must have shape ({n},), got shape {array.shape}")
    bad = np.isnan(array) if allow_inf else ~np.isfinite(array)
    if np.any(bad):
        raise ModelInputError(f"{what} contain non-finite values: {array.tolist()}")
    return array
