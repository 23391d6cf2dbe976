"""A frozen stack: the weighted QP of fixed tasks, objectives and limits in one compiled call.

`FrozenStack` takes what `WeightedQP` takes, reads everything but the tasks' targets once at
construction, and then runs each step as a single call of the compiled kernel
`kernels.chain_step`: the forward kinematics and world-aligned Jacobians of the tasks' frames
(the model's joint tree read from Pinocchio once), the task rows, the objective's terms, the
box of the position and velocity limits, the normal equations, and the box-constrained QP,
solved exactly by a primal active set warm started from the previous step's.

What it accepts, and refuses (ModelInputError, naming the item) at construction:

- the model: a `PinocchioArm` whose joints are all 1-DoF revolute or prismatic joints (any
  tree; nq == nv, at most 64 joints);
- tasks: `PoseTask` with the log orientation error and `PositionTask` (any frame, axes, gains,
  weight, costs), at most 8;
- objectives: terms whose gradients are diagonal-affine with a constant diagonal Hessian
  (the joint-range criterion OM A, the posture objective);
- limits: at most one `PositionLimit` and one `VelocityLimit` (a box only: limits that give
  rows, such as collision avoidance, need `WeightedQP`).

"Frozen" means the tasks' gains, weights and costs, the objectives' gains and the limits are
those of construction: changing them afterwards has no effect (build a new stack), except
the tasks' weights and the position limit's gain, which `refresh()` reads again (`solve_ik`
calls it when they change). Targets (`set_target`, `set_target_transform`, `feed`) and a
posture objective's reference are read at every step.

Without the compiled kernels (the extension not built, or CLIKQP_PURE_PYTHON=1), the stack
warns once (RuntimeWarning) and runs `WeightedQP` with daqp on the same stack: the same
minimiser, at the speed of the numpy path.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from functools import partial
from operator import attrgetter

import numpy as np

from clikqp import kernels
from clikqp.configuration import Configuration
from clikqp.errors import InfeasibleQPError, ModelInputError, NonFiniteError
from clikqp.limits.base import Limit
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.models.base import RobotModel
from clikqp.models.pinocchio_arm import PinocchioArm
from clikqp.qp import QP
from clikqp.resolvers.base import (
    ObjectiveCost,
    ObjectiveTerm,
    Resolver,
    check_dt,
    check_stack_items,
)
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.tasks.base import Task
from clikqp.tasks.pose import PoseTask
from clikqp.tasks.position import PositionTask

__all__ = ["FrozenStack"]

MAX_JOINTS = 64
MAX_TASKS = 8
# Pinocchio's 1-DoF joints with a fixed axis: (prismatic, axis) by short name.
_AXIS_JOINTS = {
    "JointModelRX": (0, (1.0, 0.0, 0.0)),
    "JointModelRY": (0, (0.0, 1.0, 0.0)),
    "JointModelRZ": (0, (0.0, 0.0, 1.0)),
    "JointModelPX": (1, (1.0, 0.0, 0.0)),
    "JointModelPY": (1, (0.0, 1.0, 0.0)),
    "JointModelPZ": (1, (0.0, 0.0, 1.0)),
}
_UNALIGNED_JOINTS = {"JointModelRevoluteUnaligned": 0, "JointModelPrismaticUnaligned": 1}
_TARGETS = attrgetter("target_position", "target_rotation", "target_twist")
_STATUS = {3: "the active set did not settle within its iteration limit",
           4: "the QP's Hessian is not positive definite on the free joints"}


def joint_table(model: RobotModel) -> np.ndarray:
    """Return the model's joint tree as chain_step reads it, shape (n, 17).

    Row k (joint k + 1 of Pinocchio, coordinate q[k]): parent row (-1: the world), type (0
    revolute, 1 prismatic), unit axis (3), placement in the parent joint (rotation (9,
    row-major), translation (3) m). Raises ModelInputError for a joint chain_step cannot run.
    """
    if not isinstance(model, PinocchioArm):
        raise ModelInputError(
            f"FrozenStack needs a PinocchioArm model, got {type(model).__name__}"
        )
    pin_model = model.model
    n = pin_model.njoints - 1
    if not 1 <= n <= MAX_JOINTS or pin_model.nq != n or pin_model.nv != n:
        raise ModelInputError(
            f"FrozenStack needs 1 to {MAX_JOINTS} one-coordinate joints (nq == nv == joints), "
            f"got {n} joints, nq = {pin_model.nq}, nv = {pin_model.nv}"
        )
    table = np.zeros((n, 17))
    for k in range(n):
        joint = pin_model.joints[k + 1]
        name, kind = pin_model.names[k + 1], joint.shortname()
        if joint.idx_q != k or joint.idx_v != k:
            raise ModelInputError(f"FrozenStack: joint {name!r} is not coordinate {k}")
        if kind in _AXIS_JOINTS:
            prismatic, axis = _AXIS_JOINTS[kind]
            axis_array = np.array(axis)
        elif kind in _UNALIGNED_JOINTS:
            prismatic = _UNALIGNED_JOINTS[kind]
            axis_array = np.asarray(joint.extract().axis, dtype=float)
            axis_array = axis_array / np.linalg.norm(axis_array)
        else:
            raise ModelInputError(
                f"FrozenStack: joint {name!r} is a {kind}; only 1-DoF revolute and prismatic "
                "joints are compiled (use WeightedQP)"
            )
        placement = pin_model.jointPlacements[k + 1]
        table[k, 0] = pin_model.parents[k + 1] - 1
        table[k, 1] = prismatic
        table[k, 2:5] = axis_array
        table[k, 5:14] = np.asarray(placement.rotation).reshape(9)
        table[k, 14:17] = placement.translation
    return table


def task_row(model: PinocchioArm, task: Task) -> np.ndarray:
    """Return a task as chain_step reads it, shape (25,): the frame's parent joint row, its
    placement in that joint (9 + 3), the gains (6) 1/s and the row weights (6) (task weight
    times row cost) of the rows [x, y, z, rx, ry, rz]; a position task's other rows weigh 0.
    Raises ModelInputError for a task chain_step cannot run."""
    row = np.zeros(25)
    if type(task) is PositionTask:
        row[13 + task.rows] = np.broadcast_to(task.gain, (task.dim,))
        row[19 + task.rows] = task.weight * np.broadcast_to(task.cost, (task.dim,))
    elif type(task) is PoseTask and task.kind == "log":
        row[13:19] = np.broadcast_to(task.gain, (6,))
        row[19:25] = task.weight * np.broadcast_to(task.cost, (6,))
    else:
        what = type(task).__name__ + ("" if type(task) is not PoseTask else f" ({task.kind})")
        raise ModelInputError(
            f"FrozenStack compiles pose tasks with the log error and position tasks only, got "
            f"{what} (use WeightedQP)"
        )
    pin_model = model.model
    frame_name = model.check_frame(task.frame)
    frame = pin_model.frames[pin_model.getFrameId(frame_name)]
    row[0] = frame.parentJoint - 1
    row[1:10] = np.asarray(frame.placement.rotation).reshape(9)
    row[10:13] = frame.placement.translation
    return row


def target_reader(task: Task) -> Callable[[], tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Return a function giving the task's (position (3,), rotation (3, 3), twist (6,))
    target as chain_step reads it, from the task's arrays at the time of the call."""
    if type(task) is PoseTask:
        return partial(_TARGETS, task)
    assert isinstance(task, PositionTask)
    twist, rotation = np.zeros(6), np.eye(3)  # the orientation rows weigh 0

    def position_target() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        twist[:3] = task.target_velocity
        return task.target, rotation, twist

    return position_target


class FrozenStack(Resolver):
    """The weighted QP of `WeightedQP` (same cost, same box) for a stack fixed at construction,
    each step one compiled call (see the module's docstring for what it accepts).

    Args:
        model: the robot (a `PinocchioArm` of 1-DoF joints).
        tasks: `PoseTask` (log error) and `PositionTask` tasks; targets are read at every step.
        objectives: `ObjectiveTerm` terms with a constant diagonal Hessian and affine gradient.
        limits: at most one `PositionLimit` and one `VelocityLimit`.
        regularization: lambda, the weight of the velocity damping (> 0), as in WeightedQP.

    `step(q, dt)` is the hot path (`advance(q, dt)` also moves q by dt qdot in place);
    `velocity(config, t, dt)` is the `Resolver` interface.
    `compiled` says whether steps run the compiled kernel; `events` records the steps that
    fell back to the weighted QP (an active set that did not settle).
    """

    name = "frozen_stack"

    def __init__(
        self,
        model: RobotModel,
        tasks: Sequence[Task],
        objectives: Sequence[ObjectiveTerm] = (),
        limits: Sequence[Limit] = (),
        regularization: float = 1e-6,
    ) -> None:
        check_stack_items(self.name, tasks, objectives, limits)
        if not (np.isfinite(regularization) and regularization > 0.0):
            raise ModelInputError(
                f"regularization must be a positive, finite number, got {regularization}"
            )
        self.model = model
        self.tasks, self.objectives, self.limits = tuple(tasks), tuple(objectives), tuple(limits)
        self.regularization = float(regularization)
        n = joint_table(model).shape[0]  # refuses a model chain_step cannot run
        assert isinstance(model, PinocchioArm)
        self.nv = n
        if len(self.tasks) > MAX_TASKS:
            raise ModelInputError(
                f"FrozenStack compiles at most {MAX_TASKS} tasks, got {len(self.tasks)}"
            )
        nt = len(self.tasks)
        # One contiguous vector in chain_step's layout: n, t, joints, tasks, objective, box;
        # the objective and box rows are views into it, rewritten when dt or a reference moves.
        self._frozen = np.zeros(2 + 25 * n + 25 * nt)
        self._frozen[:2] = n, nt
        self._frozen[2:2 + 17 * n] = joint_table(model).reshape(-1)
        tail = self._frozen[2 + 17 * n:]
        self._task_rows = tail[:25 * nt].reshape(nt, 25)
        self._write_tasks()
        self._objective = tail[25 * nt:25 * nt + 3 * n].reshape(3, n)
        self._box = tail[25 * nt + 3 * n:].reshape(5, n)
        self._probe = Configuration(model, np.zeros(n))  # objective Hessians, the fallback
        self._cost = ObjectiveCost(self.objectives, n, scale=self.regularization,
                                   diagonal=self.regularization)
        if not self._cost.diagonal_hessian:
            raise ModelInputError(
                "FrozenStack compiles objectives with a constant diagonal Hessian and a "
                "diagonal-affine gradient only (joint range, posture); use WeightedQP"
            )
        self._write_affine()
        self._box[:] = np.vstack((np.full(n, -np.inf), np.full(n, np.inf), np.full(n, -np.inf),
                                  np.full(n, np.inf), np.ones(n)))
        self._position: PositionLimit | None = None
        self._read_limits(n)
        self._out = np.zeros((n + 5, n))  # qdot, working set, H, g, lower, upper
        self._qdot_view = self._out[0].view()
        self._qdot_view.flags.writeable = False
        self._dt = np.nan
        self.events: list[dict] = []
        self._fallback = WeightedQP(self.tasks, self.objectives, self.limits, solver="daqp",
                                    regularization=self.regularization)
        self.compiled = kernels.COMPILED
        if not self.compiled:
            warnings.warn(
                f"FrozenStack runs the weighted QP (daqp) instead of its compiled step: "
                f"{kernels.describe()}",
                RuntimeWarning,
                stacklevel=2,
            )
        self._kernel = kernels.chain_step
        self._versioned = self._cost.versioned  # the objectives are fixed: so is this
        # Each step reads the tasks' target arrays anew (a task may replace them).
        self._readers = tuple(target_reader(task) for task in self.tasks)
        if len(self.tasks) == 1 and type(self.tasks[0]) is PoseTask:
            only = self.tasks[0]
            self._targets: Callable[[], tuple] = lambda: (_TARGETS(only),)
        else:
            readers = self._readers
            self._targets = lambda: tuple(read() for read in readers)

    def _write_tasks(self) -> None:
        for k, task in enumerate(self.tasks):
            self._task_rows[k] = task_row(self.model, task)  # type: ignore[arg-type]

    def refresh(self) -> None:
        """Read the tasks' weights and the position limit's gain again (the rest stays
        frozen). `solve_ik` calls it when it sees them change."""
        self._write_tasks()
        if self._position is not None and self._dt == self._dt:
            self._box[4] = self._position.gain / self._dt

    def _read_limits(self, n: int) -> None:
        velocity: VelocityLimit | None = None
        for limit in self.limits:
            limit.check_model(n)
            if type(limit) is PositionLimit and self._position is None:
                self._position = limit
                self._box[0], self._box[1] = limit.lower, limit.upper
            elif type(limit) is VelocityLimit and velocity is None:
                velocity = limit
                self._box[2], self._box[3] = -limit.bound, limit.bound
            else:
                raise ModelInputError(
                    f"FrozenStack compiles one PositionLimit and one VelocityLimit, got "
                    f"{type(limit).__name__} {limit.name!r} besides (use WeightedQP)"
                )

    def _write_affine(self) -> None:
        slope, offset = self._cost.affine_form()
        self._objective[1], self._objective[2] = slope, offset

    def _set_dt(self, dt: float) -> None:
        self._dt = check_dt(dt)
        self._objective[0] = self._cost.hessian_diagonal(self._probe, dt)
        if self._position is not None:
            self._box[4] = self._position.gain / dt

    def step(self, q: np.ndarray | Configuration, dt: float) -> np.ndarray:
        """Return the QP's minimiser qdot (nv,) rad/s at joint positions q for a step dt.

        Args:
            q: joint positions (nv,) rad or m (a float64 array is read as it is; other
                sequences are converted), or a Configuration (its joint positions).
            dt: the step (s), > 0.

        Returns:
            qdot (nv,) rad/s, read-only, overwritten by the next step: copy it to keep it.

        Raises:
            NonFiniteError: q or a target is not finite.
            InfeasibleQPError: the position and velocity bounds conflict (q outside its
                limits by more than a step at the velocity limit can undo).
            ModelInputError: q of another shape, or not numbers; dt not positive.
        """
        if dt != self._dt:
            self._set_dt(dt)
        if self._versioned and self._cost.refresh():
            self._write_affine()
        if not self.compiled:
            return self._reference_step(
                q.joint_positions if isinstance(q, Configuration) else np.asarray(q), dt)
        try:
            status = self._kernel(self._out, q, self._frozen, self._targets())
        except (TypeError, ValueError):
            if isinstance(q, Configuration):  # its joint positions
                return self.step(q.joint_positions, dt)
            # Not a float64 array of nv: ModelInputError naming the problem, or the numbers
            # as the kernel reads them (a list, integers, another dtype).
            checked = np.ascontiguousarray(self.model.check_configuration(q), dtype=float)
            if checked is q:  # pragma: no cover - the kernel took such a q
                raise
            return self.step(checked, dt)
        if status:
            return self._recover(status, np.asarray(q), dt)  # q was the kernel's: an array
        return self._qdot_view

    def advance(self, q: np.ndarray, dt: float) -> np.ndarray:
        """Run `step` and move q (nv,) in place by the explicit Euler step q += dt qdot.

        Args:
            q: joint positions (nv,) rad or m, a writable float64 array, updated in place.
            dt: the step (s).

        Returns:
            qdot (nv,) rad/s, the step's velocity (read-only, overwritten by the next step).
        """
        qdot = self.step(q, dt)
        try:
            moved = kernels.euler_step(q, qdot, dt)
        except (TypeError, ValueError):
            raise ModelInputError(
                f"{self.name}: advance moves q in place: q must be a writable float64 array "
                f"of shape ({self.nv},), got {type(q).__name__} of shape {np.shape(q)}"
            ) from None
        if not moved:  # pragma: no cover - qdot is finite
            raise NonFiniteError(f"{self.name}: q + dt qdot is not finite")
        return qdot

    def _reference_step(self, q: np.ndarray, dt: float) -> np.ndarray:
        """The weighted QP (daqp) on the same stack: the path without the compiled kernels."""
        self._probe.update(q)
        self._out[0] = self._fallback.velocity(self._probe, float("nan"), dt)
        return self._qdot_view

    def _recover(self, status: int, q: np.ndarray, dt: float) -> np.ndarray:
        if status == 1:
            for task in self.tasks:  # a target never set: the task's own error, if it has one
                require = getattr(task, "require_target", None)
                if require is not None:
                    require(self._probe)
            bad = [f"task {k} ({type(task).__name__}) target" for k, task in
                   enumerate(self.tasks)
                   if not all(np.isfinite(a).all() for a in self._readers[k]())]
            what = "joint positions q" if not np.isfinite(q).all() else ", ".join(bad)
            raise NonFiniteError(f"{self.name}: {what or 'the QP data'} not finite "
                                 f"(q = {np.asarray(q).tolist()})")
        if status == 2:
            lower, upper = self._out[-2], self._out[-1]
            names = self.model.joint_names
            raise InfeasibleQPError(
                f"{self.name}: joint velocity bounds conflict (lower > upper) for "
                + ", ".join(f"{names[i]}: [{lower[i]:.6g}, {upper[i]:.6g}] rad/s"
                            for i in np.flatnonzero(~(lower <= upper)))
                + f" at joint positions {np.round(q, 6).tolist()} rad"
            )
        self.events.append({"time": float("nan"), "kind": "compiled_fallback",
                            "reason": _STATUS.get(status, f"status {status}")})
        self._out[1] = 0.0
        return self._reference_step(q, dt)

    def velocity(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return qdot (nv,) rad/s at the configuration's joint positions (a new array).

        Args:
            config: the configuration (its joint positions are read, not its kinematics).
            t: the time (s), unused (the tasks hold their targets).
            dt: the step (s).

        Returns:
            qdot (nv,) rad/s.
        """
        return np.array(self.step(config.joint_positions, dt))

    def last_qp(self) -> QP:
        """Return a copy of the box QP of the last compiled step: P (nv, nv), q (nv,), lb, ub.

        The same QP `WeightedQP.build_qp` gives for this stack (for lambda <= 1).
        """
        n, out = self.nv, self._out
        return QP(out[2:n + 2].copy(), out[n + 2].copy(), lb=out[n + 3].copy(),
                  ub=out[n + 4].copy())

    def reset(self) -> None:
        """Forget the warm-start working set and the events."""
        self._out[1] = 0.0
        self._fallback.reset()
        self.events.clear()
