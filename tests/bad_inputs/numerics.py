"""Numerics: parameters at the edge of floating point, durations and periods off the step grid,
runs too large to store, and steps that would leap."""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ClikqpError, ModelInputError, NonFiniteError
from clikqp.metrics import compute_metrics
from clikqp.objectives.joint_range import PNormObjective
from clikqp.resolvers.base import ObjectiveTerm
from clikqp.resolvers.projected_gradient import ProjectedGradient
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.simulation import simulate
from clikqp.trajectories import ClosedCurve
from tests.bad_inputs._common import ELLIPSE, START, ellipse_task, planar_arm
from tests.bad_inputs.cases import Case, register
from tests.helpers import at, following

AREA = "numerics"
ARM = planar_arm()


def case(label: str, run: Callable[[], str], error: type[ClikqpError] | None = None,
         fragment: str = "", gap: str | None = None) -> Case:
    """A numerics case: run() returns the documented result line, or raises `error`."""
    return Case(label, AREA, lambda _workdir: run(), error, fragment, gap)


def p_norm_gradient(p: float, u: list[float]) -> str:
    """OM B's gradient at the normalised distance u from the middle (case A's limits)."""
    objective = PNormObjective(ARM.lower, ARM.upper, p)
    q = objective.middle + np.array(u) * objective.range
    gradient = objective.gradient(q) * objective.range  # in u
    assert np.all(np.isfinite(gradient)) and np.all(np.isfinite(objective.hessian(q)))
    assert np.max(np.abs(gradient)) >= 1.0 / q.size, gradient
    return (f"finite, value {objective.value(q):.6g}, gradient in u "
            f"{np.array2string(gradient, precision=4)}")


def case_a(p: float | None = None, curve: ClosedCurve = ELLIPSE, duration: float = 4.0,
           dt: float = 1e-3, k0: float = 250.0, damping: float = 0.0, **options: object) -> str:
    """Case A with the projected gradient and OM B of exponent p (None: free motion)."""
    task = following(curve, axes=("x", "y"), gain=100.0)
    terms = [] if p is None else [ObjectiveTerm(PNormObjective(ARM.lower, ARM.upper, p), k0)]
    run = simulate(ARM, ProjectedGradient([task], terms, damping=damping), START, task.tracking,
                   duration, dt, **options)  # type: ignore[arg-type]
    metrics = compute_metrics(run)
    low = np.rad2deg(run.q.min(axis=0))
    return (f"runs {run.step_time.size} steps; q min {np.round(low, 1).tolist()} deg, "
            f"violation {np.round(metrics['violation_deg'], 1).tolist()} deg, drift "
            f"{np.round(metrics['drift_deg'], 3).tolist()} deg")


def in_range(p: float) -> str:
    result = case_a(p)
    assert "violation [0.0, 0.0, 0.0]" in result, result
    return result


OUT_OF_REACH = ClosedCurve(2.0, [1.5, 0.4, 0.0], cos=[[-0.2, 0, 0]], sin=[[0, 0.3, 0]])


def regularized_step(regularization: float) -> str:
    task = at(ellipse_task(), 0.0)
    term = ObjectiveTerm(PNormObjective(ARM.lower, ARM.upper, 6), 250.0)
    qdot = WeightedQP([task], [term], regularization=regularization).velocity(
        Configuration(ARM, START), 0.0, 1e-3)
    assert np.all(np.isfinite(qdot))
    return f"a finite step {np.round(qdot, 4).tolist()} rad/s"


register(
    case("OM B p = 1000: gradient at u = (0.1, -0.3, 0.25) (once underflowed to 0)",
         partial(p_norm_gradient, 1000.0, [0.1, -0.3, 0.25]), fragment="finite"),
    case("OM B p = 1e4: gradient at u = (0.01, 0.02, -0.005)",
         partial(p_norm_gradient, 1e4, [0.01, 0.02, -0.005]), fragment="finite"),
    case("OM B p = 1e300: gradient at u = (0.1, -0.3, 0.25)",
         partial(p_norm_gradient, 1e300, [0.1, -0.3, 0.25]), fragment="finite"),
    case("OM B p = 1e4: gradient at u = 1e200 (far outside the range)",
         partial(p_norm_gradient, 1e4, [1e200, -5e199, 0.0]), fragment="finite"),
    case("OM B p = 1e4: gradient at u = 1e-300 (at the middle, not exactly)",
         partial(p_norm_gradient, 1e4, [1e-300, 0.0, 0.0]), fragment="finite"),
    case("OM B p = 1000 on case A (projected gradient, k0 = 250, 4 s)",
         partial(in_range, 1000.0), fragment="violation [0.0, 0.0, 0.0]"),
    case("OM B p = 1e4 on case A", partial(in_range, 1e4), fragment="violation [0.0, 0.0, 0.0]"),
    case("duration = 4.0 s at dt = 0.001 s (3999.9999999999995 steps in floating point)",
         partial(case_a, None), fragment="runs 4000 steps"),
    case("duration = 4.0005 s at dt = 0.001 s (not a whole number of steps)",
         partial(case_a, None, duration=4.0005), ModelInputError,
         "use duration = 4 s or 4.001 s"),
    case("duration = 0.0001 s at dt = 0.001 s (a tenth of a step)",
         partial(case_a, None, duration=1e-4), ModelInputError,
         "use duration = 0.001 s or 0.002 s"),
    case("period 2 s at dt = 3 ms (666.67 steps): drift at the exact period",
         partial(case_a, None, duration=4.002, dt=0.003), fragment="runs 1334 steps"),
    case("period 1e-4 s, shorter than the 1 ms step",
         partial(case_a, None, curve=ClosedCurve(1e-4, [0.0, 0.4, 0.0], cos=[[-0.2, 0, 0]]),
                 duration=0.01), ModelInputError, "shorter than one step"),
    case("a run of 5e7 steps (about 25 GiB) with the default memory limit",
         partial(case_a, None, duration=5e4), ModelInputError,
         "about 25 GiB (26800000536 bytes), above max_memory_bytes = 2147483648 (2 GiB)"),
    case("a run of 4000 steps with max_memory_bytes = 1e5",
         partial(case_a, None, max_memory_bytes=100_000), ModelInputError,
         "above max_memory_bytes = 100000"),
    case("undamped projected gradient on a target 0.3 to 0.5 m out of reach",
         partial(case_a, None, curve=OUT_OF_REACH, duration=1.0), NonFiniteError,
         "joint-motion guard"),
    case("the same, damping = 0.1", partial(case_a, None, curve=OUT_OF_REACH, duration=1.0,
                                            damping=0.1), fragment="runs 1000 steps"),
    case("the same, guard off (max_joint_step = inf): leaps",
         partial(case_a, None, curve=OUT_OF_REACH, duration=1.0, max_joint_step=np.inf),
         fragment="runs 1000 steps"),
    case("OM B p = 6 with k0 = 1e9 (a descent of 1e8 rad/s)",
         partial(case_a, 6.0, k0=1e9, duration=0.1), NonFiniteError, "joint-motion guard"),
    case("task gain K = 1e308 (the task velocity overflows)",
         lambda: case_a_gain(1e308), NonFiniteError, "step 0"),
    case("weighted QP step with regularization = 1e-300", partial(regularized_step, 1e-300),
         fragment="a finite step"),
    case("weighted QP step with regularization = 1e30", partial(regularized_step, 1e30),
         fragment="a finite step"),
    case("weighted QP step with regularization = 1e50", partial(regularized_step, 1e50),
         fragment="a finite step"),
    case("weighted QP step with regularization = 1e200 (finite, large)",
         partial(regularized_step, 1e200), fragment="a finite step"),
)

def case_a_gain(gain: float) -> str:
    task = following(ELLIPSE, axes=("x", "y"), gain=gain)
    simulate(ARM, ProjectedGradient([task]), START + 0.01, task.tracking, 0.1, 1e-3)
    return "runs"


