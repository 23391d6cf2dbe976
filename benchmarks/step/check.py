"""Lockstep check: clikqp, the floor and an exact reference at the same q for the first steps."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from benchmarks.step.floor import AccelerationFloor, Floor, make_floor
from benchmarks.step.floor.spec import FloorProblem
from benchmarks.step.problem import Case, make_clikqp
from clikqp.app.methods import uses_qp_solver
from clikqp.configuration import Configuration

CHECK_TOLERANCE = 1e-6  # floor vs clikqp qdot (qddot), inf-norm relative to max(1, |qdot|)


@dataclass(frozen=True)
class Agreement:
    """Worst relative qdot differences (inf-norm / max(1, |qdot|)) over the checked steps (at
    the acceleration level, of qddot: inf-norm / max(1, |qddot|))."""

    clikqp_vs_floor: float
    clikqp_vs_exact: float  # exact: the floor's QP solved by daqp (active set); NaN: no QP
    floor_vs_exact: float

    @property
    def ok(self) -> bool:
        """Return whether the floor and clikqp computed the same qdot."""
        return bool(self.clikqp_vs_floor <= CHECK_TOLERANCE)

    def verdict(self) -> str:
        """Return which side a disagreement comes from, judged against the exact solution."""
        clikqp, floor = self.clikqp_vs_exact, self.floor_vs_exact
        if not np.isfinite(clikqp):
            return "the floor does NOT measure the same problem"
        if clikqp > 10.0 * floor:
            return "clikqp's solution is the inaccurate one (the floor solves the same QP)"
        if floor > 10.0 * clikqp:
            return "the floor's solution is the inaccurate one"
        if min(clikqp, floor) > CHECK_TOLERANCE:
            return ("both are off the exact solution by similar amounts: the solver's accuracy "
                    "at these settings, not a different problem")
        return "the floor does NOT measure the same problem"


def check_agreement(case: Case, problem: FloorProblem, resolver_name: str, solver: str,
                    steps: int) -> Agreement:
    """Return how far clikqp's, the floor's and the exact qdot are apart, lockstep at the same q.

    All three see the same q_k at every step (clikqp's trajectory), so any difference is the
    problem or the solver's accuracy, not drift. At the acceleration level they see the same
    (q_k, qdot_k), from the start velocity, and qddot is compared.
    """
    resolver, tracking = make_clikqp(case, resolver_name, solver)
    floor = make_floor(problem, solver)
    qp = uses_qp_solver(case.specs[resolver_name])
    exact = make_floor(problem, "daqp") if qp else None
    config = Configuration(case.model, case.scenario.q0)
    q, dt = case.scenario.q0.copy(), case.dt
    qdot = problem.acceleration.velocity0.copy() if problem.acceleration else np.zeros_like(q)
    worst = np.zeros(3)
    for k in range(steps):
        config.update(q, qdot)
        tracking.update(k * dt)
        if isinstance(floor, AccelerationFloor):
            ours = np.array(resolver.acceleration(config, k * dt, dt))
            theirs = np.array(floor.step(q, qdot, k))
            best = np.array(exact.step(q, qdot, k)) if isinstance(exact, AccelerationFloor) \
                else theirs
        else:
            assert isinstance(floor, Floor)
            ours = np.array(resolver.velocity(config, k * dt, dt))
            theirs = np.array(floor.step(q, k))
            best = np.array(exact.step(q, k)) if isinstance(exact, Floor) else theirs
        scale = max(1.0, float(np.max(np.abs(ours))))
        pairs = ((ours, theirs), (ours, best), (theirs, best))
        for i, (a, b) in enumerate(pairs):
            worst[i] = max(worst[i], float(np.max(np.abs(a - b))) / scale)
        if isinstance(floor, AccelerationFloor):
            q = q + dt * qdot + (0.5 * dt * dt) * ours
            qdot = qdot + dt * ours
        else:
            q = q + dt * ours
    if exact is None:
        return Agreement(float(worst[0]), float("nan"), float("nan"))
    return Agreement(*map(float, worst))
