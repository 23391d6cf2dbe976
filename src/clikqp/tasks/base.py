"""The task interface every resolver consumes: a Jacobian and a desired task velocity.

A task compares a frame (or the joints) of the configuration with a target it holds. The
target is set at any step (`set_target...`, or `set_target_from_configuration`); a
trajectory feeds it through :meth:`Task.feed` (see `clikqp.tracking`), the task itself
never reads a clock. The rows it gives the resolvers are J qdot = v with the CLIK velocity
v = v_ff + K e, the error e = target - current (so e decays as exp(-K t)).

At the acceleration level (`compute_acceleration`) the rows are J qddot = a with the
second-order CLIK acceleration a = a_ff + K_D (v_ff - J qdot) + K_P e - Jdot qdot, so that
the error obeys e'' + K_D e' + K_P e = 0; by default K_P = K^2 and K_D = 2 K (critically
damped, the velocity level's time constant 1/K).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, TargetNotSetError
from clikqp.trajectories import Sample

#: Largest orthonormality residual a target rotation may have: the sum of |c0.c0 - 1|,
#: |c1.c1 - 1|, |c0.c1| and the three entries' |c0 x c1 - c2| (c_i its columns).
ROTATION_TOLERANCE = 1e-6
_F64 = np.dtype(np.float64)


class Task(ABC):
    """A task of dimension m: rows J qdot = v of the stack, each with its own cost.

    `gain` is K (1/s), a scalar or one value per row. `weight` (>= 0) scales the whole
    task's residual in weighted QPs; 0 disables the task (every resolver skips it).
    `cost` (>= 0, a scalar or one value per row) weights each row's residual: the task's
    rows are multiplied by sqrt(cost), which changes a weighted QP's trade-offs but not the
    solutions of the rows when they can all be met.

    Args:
        gain: K (1/s), a scalar or one value per row (m,).
        weight: scale (>= 0) of the whole task's residual in weighted QPs; 0 disables the task.
        cost: weight (>= 0) of each row's squared residual, a scalar or (m,).
    """

    dim: int
    frame: str | None = None
    # The rows of the frame's Jacobian the task controls ("x", "y", "z", "rx", "ry", "rz"),
    # empty for a task on the joints: what frame criteria (manipulability) look at.
    frame_rows: tuple[str, ...] = ()

    def __init__(
        self,
        gain: float | np.ndarray,
        weight: float = 1.0,
        cost: float | np.ndarray = 1.0,
    ) -> None:
        self.gain = self._per_row(gain, "gain K (1/s)")
        self.weight = self._weight(weight)
        self.cost = self._per_row(cost, "cost")
        root = np.sqrt(np.broadcast_to(self.cost, (self.dim,)))
        # None when every row has unit cost: the rows then go to the resolver unscaled.
        self.row_scale: np.ndarray | None = None if np.all(root == 1.0) else root.copy()
        self._jacobian: np.ndarray | None = None
        self._velocity = np.empty(self.dim)
        self._acceleration = np.empty(self.dim)
        self.set_acceleration_gains()
        # False until a target is set (tasks with a target); compute() refuses to run before.
        self.target_set = True

    def require_target(self, config: Configuration) -> None:
        """Raise TargetNotSetError unless the target is set (finite target arrays count:
        a caller may have written them directly); an unknown frame is reported first.

        Resolvers call it when they first see the stack, before any row reaches a QP (a
        task computed before its target is set gives NaN rows).
        """
        if self.target_set:
            return
        if not all(np.isfinite(array).all() for array in self._target_arrays()):
            if self.frame is not None:
                config.model.check_frame(self.frame)
            raise TargetNotSetError(self)
        self.target_set = True

    def _target_arrays(self) -> tuple[np.ndarray, ...]:
        """Return the arrays that hold the target (empty: the task has none to set)."""
        return ()

    def _describe(self) -> str:
        """Return the task-specific part of the repr (frame, gains, costs)."""
        parts = [f"gain={_short(self.gain)}"]
        if self.frame is not None or self.frame_rows:
            parts.insert(0, f"frame={self.frame!r}")
        return ", ".join([*parts, f"cost={_short(self.cost)}"])

    def __repr__(self) -> str:
        """Return e.g. PoseTask(frame='hand', gain=..., cost=..., weight=1, target set)."""
        target = "target set" if self.target_set else "target not set"
        return f"{type(self).__name__}({self._describe()}, weight={self.weight:g}, {target})"

    def _per_row(self, value: float | np.ndarray, what: str) -> np.ndarray:
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ModelInputError(f"task {what} must be numbers, got {value!r}") from exc
        if array.ndim > 1 or (array.ndim == 1 and array.size != self.dim):
            raise ModelInputError(
                f"task {what} must be a scalar or {self.dim} values (one per row), got "
                f"shape {array.shape}"
            )
        if not np.all(np.isfinite(array)) or np.any(array < 0.0):
            raise ModelInputError(f"task {what} must be finite and >= 0, got {value!r}")
        return array

    @staticmethod
    def _weight(weight: float) -> float:
        if isinstance(weight, bool) or not isinstance(weight, int | float | np.floating):
            raise ModelInputError(f"task weight must be a number, got {weight!r}")
        if not (np.isfinite(weight) and weight >= 0.0):
            raise ModelInputError(f"task weight must be finite and >= 0 (0 disables), got {weight}")
        return float(weight)

    def set_weight(self, weight: float) -> None:
        """Set the task's weight (>= 0; 0 disables the task)."""
        self.weight = self._weight(weight)

    @property
    def active(self) -> bool:
        """Return False when the weight is 0: resolvers then leave the task out."""
        return self.weight > 0.0

    def _buffers(self, nv: int) -> tuple[np.ndarray, np.ndarray]:
        if self._jacobian is None or self._jacobian.shape[1] != nv:
            self._jacobian = np.empty((self.dim, nv))
        return self._jacobian, self._velocity

    def _check_model(self, config: Configuration) -> None:  # noqa: B027 - optional hook
        """Raise ModelInputError if the task cannot work on this configuration's model."""

    @abstractmethod
    def compute(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return the task Jacobian (m, nv) and desired task velocity v (m,), rows scaled.

        The arrays are owned by the task (or are views of the configuration's) and are
        overwritten by the next call: do not modify them.
        """

    @abstractmethod
    def compute_error(self, config: Configuration) -> np.ndarray:
        """Return the task error e = target - current, shape (m,) (m or rad by row)."""

    def compute_jacobian(self, config: Configuration) -> np.ndarray:
        """Return the task Jacobian (m, nv) without the row costs (a copy).

        J is the derivative of the task's current value (position, angles) with respect to
        q, so that the error changes as de/dt = v_target - J qdot.
        """
        jacobian, _ = self.compute(config)
        jacobian = jacobian.copy()
        if self.row_scale is not None:
            jacobian /= self.row_scale[:, None]
        return jacobian

    @property
    def jacobian_is_diagonal(self) -> bool:
        """Return True if `compute` gives a diagonal Jacobian (m = nv) at every q, so that
        `diagonal_jacobian` is not None after it (False by default)."""
        return False

    def diagonal_jacobian(self) -> np.ndarray | None:
        """Return d (m,) when the rows-scaled Jacobian of the last `compute` is diag(d) (m = nv),
        else None (the default): a weighted QP then adds w diag(d)^2 to its Hessian without a
        dense J^T J. Read it right after `compute`; do not modify it."""
        return None

    @abstractmethod
    def set_target_from_configuration(self, config: Configuration) -> None:
        """Set the target to the task's current value at `config` (zero feed-forward)."""

    def feed(self, sample: Sample) -> None:
        """Set the target and feed-forward velocity from a trajectory sample."""
        raise ModelInputError(f"{type(self).__name__} does not follow a Cartesian trajectory")

    def set_acceleration_gains(
        self, kp: float | np.ndarray | None = None, kd: float | np.ndarray | None = None
    ) -> None:
        """Set K_P (1/s^2) and K_D (1/s) of the acceleration level, scalars or one value per
        row (None: K^2 and 2 K from the velocity gain K, critically damped)."""
        gain = np.broadcast_to(self.gain, (self.dim,)).astype(float)
        self.kp = gain**2 if kp is None else np.broadcast_to(
            self._per_row(kp, "acceleration gain K_P (1/s^2)"), (self.dim,)).astype(float)
        self.kd = 2.0 * gain if kd is None else np.broadcast_to(
            self._per_row(kd, "acceleration gain K_D (1/s)"), (self.dim,)).astype(float)

    def acceleration_problem(self) -> str | None:
        """Return why the task gives no acceleration-level rows, or None when it does."""
        if type(self).compute_acceleration is Task.compute_acceleration:
            return f"{type(self).__name__} has no acceleration-level rows"
        return None

    def compute_acceleration(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return J (m, nv) and the task acceleration a (m,), rows scaled like `compute`.

        a = a_ff + K_D (v_ff - J qdot) + K_P e - Jdot qdot at the configuration's q and
        velocity (m/s^2 or rad/s^2 by row). The arrays are owned by the task (or are views
        of the configuration's) and are overwritten by the next call: do not modify them.
        """
        raise ModelInputError(self.acceleration_problem() or "no acceleration-level rows")

    def _scaled(
        self, jacobian: np.ndarray, acceleration: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Return (J, a) multiplied row-wise by sqrt(cost) in place (J must be a buffer)."""
        if self.row_scale is not None:
            acceleration *= self.row_scale
            jacobian *= self.row_scale[:, None]
        return jacobian, acceleration

    def error_norms_many(
        self,
        desired: tuple[np.ndarray, np.ndarray],
        positions: np.ndarray,
        rotations: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Return position errors (N,) m and orientation errors (N,) rad of recorded frames.

        `desired` is (positions (N, 3), rotations (N, 3, 3)) of the trajectory the task
        followed, `positions` and `rotations` its frame over the run; NaN where the task
        has no such rows. A run evaluates them once at the end, off the control loop.
        """
        nan = np.full(len(positions), np.nan)
        return nan, nan.copy()


def geodesic_angles(desired: np.ndarray, actual: np.ndarray) -> np.ndarray:
    """Return the rotation angles (N,) rad of R_d R^T for stacks of rotations (N, 3, 3)."""
    cosine = 0.5 * (np.einsum("nij,nij->n", desired, actual) - 1.0)
    return np.arccos(np.clip(cosine, -1.0, 1.0))


def _short(value: np.ndarray | float) -> str:
    """Return a scalar, or an array whose entries are all equal, as one number."""
    array = np.asarray(value, dtype=float)
    if array.size and np.all(array == array.flat[0]):
        return f"{float(array.flat[0]):g}"
    return "[" + ", ".join(f"{v:g}" for v in array.ravel()) + "]"


def write_or_zero(array: np.ndarray, value: np.ndarray | None) -> None:
    """Copy a checked value into a target buffer, or zero it for None."""
    if value is None:
        array.fill(0.0)
    else:
        array[...] = value


def is_plain_vector(value: object, size: int) -> bool:
    """Return True if `value` is a float64 array (size,) of finite entries: the fast path's
    check (v - v is 0 for a finite v, NaN for NaN or inf). False sends the caller to the
    full check (`target_vector`), which also accepts what this one does not look at."""
    if (value.__class__ is not np.ndarray or value.dtype is not _F64
            or value.shape != (size,)):
        return False
    entries = value.tolist()
    if size == 3:
        a, b, c = entries
        return (a - a) + (b - b) + (c - c) == 0.0
    return 0.0 * sum(entries) == 0.0  # an overflowing sum only costs the full check


def rotation_residual(matrix: np.ndarray) -> float:
    """Return the orthonormality residual of a (3, 3) float array (NaN if an entry is not
    finite): the sum of |c0.c0 - 1|, |c1.c1 - 1|, |c0.c1| and |c0 x c1 - c2| entry by entry,
    for the columns c_i. It is 0 exactly for a rotation (det = +1); a reflection gives >= 2."""
    a, b, c, d, e, f, g, h, i = matrix.ravel().tolist()
    # A sum, not max(): max() drops a NaN that is not its first argument.
    return (
        abs(a * a + d * d + g * g - 1.0) + abs(b * b + e * e + h * h - 1.0)
        + abs(a * b + d * e + g * h)
        + abs(d * h - g * e - c) + abs(g * b - a * h - f) + abs(a * e - d * b - i)
    )


def is_plain_rotation(value: object) -> bool:
    """Return True if `value` is a float64 array (3, 3) that is a rotation (to
    ROTATION_TOLERANCE, every entry finite): the fast path's check, a few dozen flops."""
    if (value.__class__ is not np.ndarray or value.dtype is not _F64
            or value.shape != (3, 3)):
        return False
    residual = rotation_residual(value)
    return residual <= ROTATION_TOLERANCE  # False for NaN


def target_vector(value: object, size: int, what: str) -> np.ndarray:
    """Return `value` as a finite float vector (size,) or raise ModelInputError naming it."""
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelInputError(f"{what} must be {size} numbers, got {value!r}") from exc
    if array.shape != (size,):
        raise ModelInputError(f"{what} must have shape ({size},), got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ModelInputError(f"{what} must be finite, got {array.tolist()}")
    return array


def target_rotation(value: object, what: str = "target rotation") -> np.ndarray:
    """Return `value` as a rotation matrix (3, 3) or raise ModelInputError naming it."""
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelInputError(f"{what} must be a 3 x 3 rotation matrix, got {value!r}") from exc
    if array.shape != (3, 3):
        raise ModelInputError(f"{what} must be a 3 x 3 matrix, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ModelInputError(f"{what} must be finite, got {array.tolist()}")
    residual = rotation_residual(array)
    if not residual <= ROTATION_TOLERANCE:
        kind = "a reflection (det R < 0)" if np.linalg.det(array) < 0.0 else "not orthonormal"
        raise ModelInputError(
            f"{what} is not a rotation matrix: {kind}, orthonormality residual "
            f"{residual:.3g} > {ROTATION_TOLERANCE:g} (got {array.tolist()})"
        )
    return array
