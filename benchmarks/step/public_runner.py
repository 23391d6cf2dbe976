"""The step a user writes: ``task.set_target(...)`` + ``solve_ik(...)`` + ``integrate``.

It is timed beside clikqp's own step (the trajectory feeding the task a ``Sample`` and the
resolver's ``velocity``, the benchmark's fast path) on the velocity-level weighted-QP row:
same tasks, objectives, limits, solver and regularisation (read from the fast path's
resolver), the same targets (the trajectory sampled at k dt before the loop). ``vs public``
in the table is public / clikqp, the overhead of the public API (issue 20: at most 1.15x).
"""

from __future__ import annotations

import numpy as np

from benchmarks.step.competitors import Competitor, register
from benchmarks.step.problem import Case, make_clikqp
from clikqp.configuration import Configuration
from clikqp.ik import solve_ik
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.tasks.pose import PoseTask

LABEL = "public"
ROW = "weighted_qp"


class PublicRunner:
    """One step: ``task.set_target(position, rotation, twist)`` at t = k dt, then
    ``qdot = solve_ik(config, [task], dt, limits=..., objectives=..., solver=...,
    regularization=...)`` and ``config.integrate(qdot, dt)``."""

    label = LABEL

    def __init__(self, case: Case, solver: str) -> None:
        resolver, tracking = make_clikqp(case, ROW, solver)
        if not isinstance(resolver, WeightedQP) or not isinstance(tracking.task, PoseTask):
            raise TypeError("the public runner implements the weighted QP of a pose task")
        self.task = tracking.task
        self.tasks = list(resolver.tasks)
        self.limits = list(resolver.limits)
        self.objectives = list(resolver.objectives)
        self.solver, self.regularization = solver, resolver.regularization
        targets = case.targets
        self.positions, self.rotations = targets.position, targets.rotation
        self.twists = np.hstack((targets.velocity, targets.angular_velocity))
        self.config = Configuration(case.model, case.q0)
        self.q0, self.dt = case.q0, case.dt
        self.error: str | None = None
        self._reached = np.empty((len(self.positions) - 1, 3))
        self._last = -1

    def step(self, k: int) -> None:
        """Run step k: the target of t = k dt, one solve_ik, one Euler step."""
        self.task.set_target(self.positions[k], self.rotations[k], self.twists[k])
        qdot = solve_ik(self.config, self.tasks, self.dt, limits=self.limits,
                        objectives=self.objectives, solver=self.solver,
                        regularization=self.regularization)
        self.config.integrate(qdot, self.dt)

    @property
    def q(self) -> np.ndarray:
        """Return the current configuration (rad, read-only)."""
        return self.config.q

    def after(self, k: int) -> None:
        """Keep the frame's position after step k (one copy: the bookkeeping between timed
        steps stays as light as clikqp's runner's, which has none)."""
        self._reached[k] = self.config.frame_position(self.task.frame)
        self._last = max(self._last, k)

    @property
    def max_error(self) -> float:
        """Return the largest position error (m) after the steps run since the rewind, against
        the target of the next step (the same as the velocity_wqp runner's)."""
        if self._last < 0:
            return 0.0
        done = slice(0, self._last + 1)
        return float(np.max(np.linalg.norm(self._reached[done] - self.positions[1:][done],
                                           axis=1)))

    def rewind(self) -> None:
        """Go back to q0 and forget the tracking error (the cached resolver stays warm)."""
        self.config.update(self.q0)
        self._last = -1


def _applies(case: Case, resolver: str, solver: str) -> bool:
    """Return whether the public step runs beside this configuration: the weighted-QP row of
    a case whose task is a pose (the Panda)."""
    return resolver == ROW and case.scenario.task_spec["type"] == "pose"


def _note(robots: list[str]) -> str | None:
    """Return the description printed after the tables."""
    return (
        f"{LABEL}: the public step on the same weighted QP (task.set_target(position, "
        "rotation, twist) + solve_ik(config, tasks, dt, limits, objectives, solver, "
        f"regularization) + config.integrate); 'vs {LABEL}' = public / clikqp (issue 20's "
        "budget: at most 1.15x)."
    )


register(Competitor(LABEL, _applies, PublicRunner, _note))
