"""One stepper per resolution level: how `simulate` asks a resolver for a step and advances
the state by it.

- `VelocityStepper`: the resolver gives qdot (nv,) rad/s; q advances by explicit Euler,
  q += dt qdot (Configuration.integrate).
- `AccelerationStepper`: the resolver gives qddot (nv,) rad/s^2; the state (q, qdot) advances
  by the zero-order hold q += dt qdot + dt^2/2 qddot, qdot += dt qddot
  (Configuration.integrate_acceleration), from qdot = the resolver's `initial_velocity` at
  t = 0; the joint velocity of every sample is kept.

`stepper_for(resolver)` picks the stepper of the resolver's `level` ("velocity" unless the
resolver says otherwise), once per run.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import ClassVar

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, NonFiniteError, StepError
from clikqp.models.base import RobotModel
from clikqp.resolvers.base import Resolver
from clikqp.tracking import Tracking

__all__ = ["AccelerationStepper", "Stepper", "VelocityStepper", "stepper_for"]

# Called with the step's mean joint velocity (nv,) rad/s and the step index when its norm
# exceeds the joint-motion guard; raises if a joint would move too far.
MotionCheck = Callable[[np.ndarray, int], None]


class Stepper:
    """Asks a resolver for one step and advances a configuration by it.

    Args:
        resolver: the resolver of the run.
        model: the robot.
        steps: the run's number of steps N (the stepper may keep N + 1 samples).
    """

    level: ClassVar[str] = ""
    what: ClassVar[str] = ""  # what the resolver returns, as an error names it

    def __init__(self, resolver: Resolver, model: RobotModel, steps: int) -> None:
        self.resolver = resolver
        self.model = model

    @classmethod
    def stored_per_sample(cls, model: RobotModel) -> int:
        """Return the floats per sample the stepper keeps beyond the run's own."""
        return 0

    def start(
        self, config: Configuration, trackings: Sequence[Tracking], dt: float,
        check: MotionCheck, guard: float,
    ) -> None:
        """Prepare the state at t = 0 before the first step (nothing by default)."""

    def record(self, k: int, config: Configuration) -> None:
        """Keep what the stepper stores of sample k (nothing by default)."""

    def motion(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return the step's mean joint velocity (nv,) rad/s, asking the resolver at t (s)."""
        raise NotImplementedError

    def advance(self, config: Configuration, dt: float) -> None:
        """Advance the configuration by the last step over dt (s)."""
        raise NotImplementedError

    def returned(self) -> np.ndarray:
        """Return what the resolver gave for the last step (for error messages)."""
        raise NotImplementedError

    @property
    def joint_velocity(self) -> np.ndarray | None:
        """Return the kept joint velocities (N+1, nv) rad/s, or None if none are kept."""
        return None


class VelocityStepper(Stepper):
    """The velocity level: qdot from `resolver.velocity`, q += dt qdot (explicit Euler).

    Args:
        resolver: the resolver of the run (its `velocity` gives qdot).
        model: the robot.
        steps: the run's number of steps N.
    """

    level = "velocity"
    what = "velocity"

    def __init__(self, resolver: Resolver, model: RobotModel, steps: int) -> None:
        super().__init__(resolver, model, steps)
        self._qdot = np.empty(0)

    def motion(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return the resolver's qdot (nv,) rad/s, held over the step."""
        self._qdot = self.resolver.velocity(config, t, dt)
        return self._qdot

    def advance(self, config: Configuration, dt: float) -> None:
        """q += dt qdot; q is unchanged (NonFiniteError) if qdot is not finite."""
        config.integrate(self._qdot, dt)

    def returned(self) -> np.ndarray:
        """Return the last qdot (nv,) rad/s."""
        return self._qdot


class AccelerationStepper(Stepper):
    """The acceleration level: qddot from `resolver.acceleration`, the zero-order hold on
    (q, qdot), from the resolver's `initial_velocity` at t = 0.

    Args:
        resolver: the resolver of the run, with `acceleration(config, t, dt)` and
            `initial_velocity(config, t, dt)` (ModelInputError otherwise).
        model: the robot.
        steps: the run's number of steps N; the joint velocity of its N + 1 samples is kept.
    """

    level = "acceleration"
    what = "acceleration"

    def __init__(self, resolver: Resolver, model: RobotModel, steps: int) -> None:
        super().__init__(resolver, model, steps)
        for method in ("acceleration", "initial_velocity"):
            if not callable(getattr(resolver, method, None)):
                raise ModelInputError(
                    f"resolver '{resolver.name}' says level 'acceleration' but has no "
                    f"{method}(config, t, dt)"
                )
        self._velocities = np.empty((steps + 1, model.nv))
        self._qddot = np.empty(0)

    @classmethod
    def stored_per_sample(cls, model: RobotModel) -> int:
        """Return nv: the joint velocity of every sample."""
        return model.nv

    def start(
        self, config: Configuration, trackings: Sequence[Tracking], dt: float,
        check: MotionCheck, guard: float,
    ) -> None:
        """Set the configuration's velocity to the resolver's initial velocity at t = 0."""
        try:
            for item in trackings:
                item.update(0.0)
            qdot = self.resolver.initial_velocity(config, 0.0, dt)  # type: ignore[attr-defined]
        except StepError as exc:
            raise exc.at(0, 0.0) from exc
        if qdot.dot(qdot) > guard:
            check(qdot, 0)
        try:
            config.set_velocity(qdot)
        except NonFiniteError as exc:
            raise NonFiniteError(
                f"resolver '{self.resolver.name}' returned a non-finite initial velocity "
                f"{qdot.tolist()}"
            ).at(0, 0.0) from exc

    def record(self, k: int, config: Configuration) -> None:
        """Keep sample k's joint velocity."""
        self._velocities[k] = config.velocity

    def motion(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return the step's mean velocity qdot + dt/2 qddot (nv,) rad/s."""
        self._qddot = self.resolver.acceleration(config, t, dt)  # type: ignore[attr-defined]
        return config.velocity + (0.5 * dt) * self._qddot

    def advance(self, config: Configuration, dt: float) -> None:
        """The zero-order hold of qddot over dt on (q, qdot)."""
        config.integrate_acceleration(self._qddot, dt)

    def returned(self) -> np.ndarray:
        """Return the last qddot (nv,) rad/s^2."""
        return self._qddot

    @property
    def joint_velocity(self) -> np.ndarray:
        """Return the joint velocity of every sample (N+1, nv) rad/s."""
        return self._velocities


STEPPERS: dict[str, type[Stepper]] = {
    VelocityStepper.level: VelocityStepper,
    AccelerationStepper.level: AccelerationStepper,
}


def stepper_for(resolver: Resolver) -> type[Stepper]:
    """Return the stepper class of the resolver's `level` ("velocity" if it has none).

    Args:
        resolver: the resolver of the run.

    Returns:
        VelocityStepper or AccelerationStepper (the class; `simulate` builds it).

    Raises:
        ModelInputError: for a level no stepper has, naming the known ones.
    """
    level = getattr(resolver, "level", "velocity")
    try:
        return STEPPERS[level]
    except (KeyError, TypeError):
        raise ModelInputError(
            f"resolver '{getattr(resolver, 'name', resolver)}' has level {level!r}; expected "
            f"one of {list(STEPPERS)}"
        ) from None
