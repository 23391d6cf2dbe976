"""The paper's method: pseudoinverse CLIK plus a projected-gradient self-motion."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.linalg.lapack import dgesv

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, NonFiniteError
from clikqp.limits.base import Limit
from clikqp.resolvers.base import (
    MAX_JOINT_STEP,
    ObjectiveCost,
    ObjectiveTerm,
    Resolver,
    check_dt,
    check_stack,
    check_stack_items,
    joint_motion_error,
    refuse_regularisers,
)
from clikqp.resolvers.stacked import StackedTask
from clikqp.tasks.base import Task


class ProjectedGradient(Resolver):
    """qdot = J# v + (I - J# J) qdot_0, qdot_0 = -sum k0 grad Phi.

    If any objective term has order 2, qdot_0 = -(I + dt sum k0 H)^-1 sum k0 grad Phi
    instead: the minimiser of the same second-order model the QP resolvers use, which keeps
    the per-step correction below the distance to the objective's minimum at any gain.

    With damping = 0, J# is the pseudoinverse J^T (J J^T)^-1 (full row rank needed); with
    damping > 0 it is the damped least-squares inverse J^T (J J^T + damping^2 I)^-1
    (Wampler 1986), whose step stays bounded at singularities. No objective is free motion.

    The method has no constraints: it cannot honour hard limits (joint boxes, collision
    rows); passing any raises ModelInputError naming them (use a QP resolver). Tasks of
    weight 0 are left out; with no task left the step is qdot_0 itself.

    Joint-motion guard: a step that would move a joint by more than `max_joint_step` (rad
    or m per step; default pi, half a turn; inf turns it off) raises NonFiniteError naming
    the joint instead of returning it, as the undamped pseudoinverse does near a
    singularity or towards a target out of reach (thousands of rad/s). `simulate` sets it
    to its own `max_joint_step` for the run.

    Args:
        tasks: the tasks, stacked into one J and v.
        objectives: the objective terms whose descent qdot_0 moves in the null space.
        damping: the damped-least-squares factor (>= 0, in the task rows' units; 0: the
            pseudoinverse).
        limits: must be empty: the method has no constraints (given ones raise ModelInputError).
        max_joint_step: the joint-motion guard, rad (or m) per step (> 0; inf: off).
    """

    name = "projected_gradient"

    def __init__(
        self,
        tasks: Sequence[Task],
        objectives: Sequence[ObjectiveTerm] = (),
        damping: float = 0.0,
        limits: Sequence[Limit] = (),
        max_joint_step: float = MAX_JOINT_STEP,
    ) -> None:
        if not max_joint_step > 0.0:  # also refuses NaN; inf turns the guard off
            raise ModelInputError(
                f"max_joint_step must be > 0 (rad per step, inf for no guard), got "
                f"{max_joint_step!r}"
            )
        self.max_joint_step = float(max_joint_step)
        if limits:
            names = ", ".join(getattr(limit, "name", type(limit).__name__) for limit in limits)
            raise ModelInputError(
                f"the projected-gradient method cannot honour hard limits ({names}): it has no "
                "constraints; use weighted_qp or hierarchical_qp, or express the limit as an "
                "objective"
            )
        if not (np.isfinite(damping) and damping >= 0.0):
            raise ModelInputError(f"damping must be finite and >= 0, got {damping}")
        check_stack_items(self.name, tasks, objectives)
        refuse_regularisers(self.name, tasks)
        self.tasks = tuple(tasks)
        self.objectives = tuple(objectives)
        self.events: list[dict] = []
        self.damping2 = float(damping) ** 2
        self._stack = StackedTask(self.tasks)
        self._objective: ObjectiveCost | None = None
        self._rhs = np.empty((0, 2), order="F")
        self._n = -1
        self._dt = np.nan

    def velocity(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return qdot (nv,) rad/s from the stacked tasks and the projected objective gradient."""
        if config.nv != self._n:
            check_stack(self.name, config, self.tasks, self.objectives)
            self._n = config.nv
        if dt != self._dt:
            self._dt = check_dt(dt)
        qdot = self._step(config, dt)
        if qdot.dot(qdot) > (self.max_joint_step / dt) ** 2:  # |qdot|^2 bounds every qdot_i^2
            error = joint_motion_error(config.model.joint_names, self.name, qdot, dt,
                                       self.max_joint_step)
            if error is not None:
                raise error
        return qdot

    def _step(self, config: Configuration, dt: float) -> np.ndarray:
        """Return the unguarded step qdot (nv,) rad/s."""
        qdot0 = self.descent_velocity(config, dt)
        stacked = self._stack.compute(config)
        if stacked is None:  # no active task: the objectives' descent alone
            return qdot0.copy()
        jacobian, v = stacked
        rows = v.shape[0]
        gram = jacobian @ jacobian.T
        if self.damping2:
            gram.flat[:: rows + 1] += self.damping2
        if self._rhs.shape[0] != rows:
            self._rhs = np.empty((rows, 2), order="F")
        # One factorisation serves both the particular and the homogeneous part.
        rhs = self._rhs
        rhs[:, 0] = v
        np.matmul(jacobian, qdot0, out=rhs[:, 1])
        _, _, y, info = dgesv(gram, rhs)
        if info != 0:
            raise NonFiniteError(
                "singular task Jacobian: the pseudoinverse does not exist here; "
                "set a damping > 0 (damped least squares)"
            )
        qdot = jacobian.T @ (y[:, 0] - y[:, 1])
        qdot += qdot0
        return qdot

    def descent_velocity(self, config: Configuration, dt: float) -> np.ndarray:
        """Return qdot_0 (nv,) rad/s, the objectives' (damped, for order 2) descent velocity.

        The array is the resolver's own buffer, overwritten by the next call.
        """
        if self._objective is None or self._objective.size != config.nv:
            self._objective = ObjectiveCost(self.objectives, config.nv, scale=1.0, diagonal=1.0)
            self._qdot0 = np.empty(config.nv)
        self._objective.write_minimiser(config, dt, self._qdot0)
        return self._qdot0
