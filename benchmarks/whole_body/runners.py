"""clikqp's and pink's G1 steps as runners of benchmarks/step's interleaved loop.

Each runner keeps its own state from q0 and, untimed after every step, its hand's tracking
error (|p_hand(q_{k+1}) - p*(t_{k+1})|), each foot's slip (distance from where it started)
and the centre of mass's error on x-y (from its start): the figures printed beside its time.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from benchmarks.step.settings import QPSOLVERS_SETTINGS
from benchmarks.whole_body.problem import FEET, HAND, REGULARIZATION, G1Problem, clikqp_stack
from clikqp.configuration import Configuration
from clikqp.resolvers.base import Resolver
from clikqp.resolvers.hierarchical_qp import HierarchicalQP
from clikqp.resolvers.weighted_qp import WeightedQP

Array = np.ndarray


class Errors:
    """The largest hand error, foot slip and CoM error (m) seen since the last clear."""

    def __init__(self, feet0: list[Array], com0: Array) -> None:
        self.feet0, self.com0 = feet0, com0[:2].copy()
        self.clear()

    def clear(self) -> None:
        """Forget every error seen."""
        self.hand = self.slip = self.com = 0.0

    def record(self, hand: float, feet: list[Array], com: Array) -> None:
        """Record one step's hand error (m), feet positions (3,) m and CoM (3,) m."""
        self.hand = max(self.hand, hand)
        for position, start in zip(feet, self.feet0, strict=True):
            self.slip = max(self.slip, float(np.linalg.norm(position - start)))
        self.com = max(self.com, float(np.linalg.norm(com[:2] - self.com0)))


class ClikqpRunner:
    """clikqp's step: the hand's target (position and velocity at t = k dt), the resolver's
    velocity, `Configuration.integrate` (Lie group). `resolver` is "weighted_qp" (feet at
    weight 1e3 among the other tasks) or "hierarchical_qp" (levels: feet, CoM, hand,
    posture)."""

    def __init__(self, problem: G1Problem, resolver: str, solver: str) -> None:
        self.label = {"weighted_qp": "clikqp WQP", "hierarchical_qp": "clikqp HQP"}[resolver]
        self.problem, self.solver = problem, solver
        self.config = Configuration(problem.robot, problem.q0)
        tasks, self.hand = clikqp_stack(problem, self.config)
        self.tasks = tasks
        self.com = tasks[2]
        self.resolver = self._resolver(resolver, tasks, solver)
        com0 = self.com.center_of_mass(self.config).copy()
        self.errors = Errors([self.config.frame_position(f).copy() for f in FEET], com0)
        self.error: str | None = None
        self.rewind()

    def _resolver(self, name: str, tasks: list[Any], solver: str) -> Resolver:
        limits = self.problem.clikqp_limits()
        if name == "weighted_qp":
            return WeightedQP(tasks, [], limits, solver=solver, regularization=REGULARIZATION)
        left, right, com, hand, posture = tasks
        return HierarchicalQP([[left, right], [com], [hand], [posture]], limits, solver=solver)

    def rewind(self) -> None:
        """Go back to q0 (the held targets stay: they were taken at q0) and clear the errors."""
        self.config.update(self.problem.q0)
        self.errors.clear()

    def step(self, k: int) -> None:
        """Run step k from t = k dt."""
        circle, dt = self.problem.circle, self.problem.dt
        self.hand.set_target(circle.position[k], circle.velocity[k])
        self.config.integrate(self.resolver.velocity(self.config, k * dt, dt), dt)

    def after(self, k: int) -> None:
        """Record the errors at q_{k+1} (hand against the target at t_{k+1})."""
        config = self.config
        hand = float(np.linalg.norm(config.frame_position(HAND)
                                    - self.problem.circle.position[k + 1]))
        self.errors.record(hand, [config.frame_position(f) for f in FEET],
                           self.com.center_of_mass(config))

    @property
    def q(self) -> Array:
        """Return the current configuration (nq,)."""
        return self.config.q


class PinkRunner:
    """pink's step: the hand's target (the sample at t + dt), `solve_ik` (feet, CoM, hand,
    posture; ConfigurationLimit gain 1 + VelocityLimit; the benchmark's solver settings),
    `configuration.integrate_inplace(v, dt)` (Lie group, kinematics updated). With
    `constraints=True` the feet are `solve_ik`'s equality constraints instead of costs."""

    def __init__(self, problem: G1Problem, solver: str, constraints: bool = False) -> None:
        import pink
        from pink.limits import ConfigurationLimit, VelocityLimit

        self.label = f"pink {solver}" + (" (feet = constraints)" if constraints else "")
        self.problem, self.solver, self.uses_constraints = problem, solver, constraints
        model = problem.pink_model()
        self.model = model
        self.solve_ik = pink.solve_ik
        self.configuration = pink.Configuration(model, model.createData(), problem.q0)
        feet, com, self.hand, posture = problem.pink_tasks(self.configuration)
        self.options: dict[str, Any] = {
            "solver": solver, "damping": REGULARIZATION, **QPSOLVERS_SETTINGS[solver],
            "limits": [ConfigurationLimit(model, config_limit_gain=1.0), VelocityLimit(model)],
        }
        if constraints:
            self.tasks = [com, self.hand, posture]
            self.options["constraints"] = feet
        else:
            self.tasks = [*feet, com, self.hand, posture]
        self.feet_ids = [model.getFrameId(f) for f in FEET]
        self.hand_id = model.getFrameId(HAND)
        data = self.configuration.data
        self.errors = Errors([data.oMf[i].translation.copy() for i in self.feet_ids],
                             pin.centerOfMass(model, data, problem.q0))
        self.error: str | None = None
        self.rewind()

    def rewind(self) -> None:
        """Go back to q0 and clear the errors."""
        self.configuration.update(self.problem.q0.copy())
        self.errors.clear()

    def step(self, k: int) -> None:
        """Run step k: track the hand's sample of step k + 1."""
        if self.error is not None:
            return
        try:
            self.hand.set_target(pin.SE3(np.eye(3), self.problem.circle.position[k + 1]))
            v = self.solve_ik(self.configuration, self.tasks, self.problem.dt, **self.options)
            self.configuration.integrate_inplace(v, self.problem.dt)
        except Exception as exc:  # pink's failure is reported, the other runners go on
            self.error = f"{type(exc).__name__}: {exc}"

    def after(self, k: int) -> None:
        """Record the errors at q_{k+1} (the configuration pink updated)."""
        if self.error is not None:
            return
        data = self.configuration.data
        hand = float(np.linalg.norm(data.oMf[self.hand_id].translation
                                    - self.problem.circle.position[k + 1]))
        com = pin.centerOfMass(self.model, data, self.configuration.q)
        self.errors.record(hand, [data.oMf[i].translation for i in self.feet_ids], com)

    @property
    def q(self) -> Array:
        """Return the current configuration (nq,)."""
        return np.asarray(self.configuration.q)
