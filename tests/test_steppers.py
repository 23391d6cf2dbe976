"""One stepper per resolution level: chosen from the resolver's level, each advancing the
state as its integration rule says (checked against the rule written out here)."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

import clikqp.simulation
from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.resolvers.base import Resolver
from clikqp.steppers import AccelerationStepper, VelocityStepper, stepper_for
from tests.helpers import paper_planar_arm

START = np.deg2rad([180.0, -90.0, -90.0])
DT = 1e-3


class Constant(Resolver):
    """Gives the same qdot (rad/s) or, at the acceleration level, qddot (rad/s^2)."""

    name = "constant"

    def __init__(self, value, level="velocity", initial=(0.0, 0.0, 0.0)):
        self.value, self.level, self.events = np.asarray(value, float), level, []
        self.initial = np.asarray(initial, float)

    def velocity(self, config, t, dt):
        return self.value.copy()

    def acceleration(self, config, t, dt):
        return self.value.copy()

    def initial_velocity(self, config, t, dt):
        return self.initial.copy()


def test_the_stepper_is_chosen_by_the_resolvers_level():
    assert stepper_for(Constant([0, 0, 0])) is VelocityStepper
    assert stepper_for(Constant([0, 0, 0], level="acceleration")) is AccelerationStepper
    with pytest.raises(ModelInputError, match=r"level 'jerk'.*\['velocity', 'acceleration'\]"):
        stepper_for(Constant([0, 0, 0], level="jerk"))


def test_the_velocity_stepper_is_explicit_euler():
    model, qdot = paper_planar_arm(), np.array([0.3, -0.2, 0.1])
    config = Configuration(model, START)
    stepper = VelocityStepper(Constant(qdot), model, 10)
    np.testing.assert_array_equal(stepper.motion(config, 0.0, DT), qdot)
    stepper.advance(config, DT)
    np.testing.assert_allclose(config.q, START + DT * qdot, rtol=0, atol=1e-15)
    assert stepper.joint_velocity is None and VelocityStepper.stored_per_sample(model) == 0


def test_the_acceleration_stepper_is_the_zero_order_hold_from_the_initial_velocity():
    model = paper_planar_arm()
    qddot, v0 = np.array([2.0, -1.0, 0.5]), np.array([0.1, 0.2, -0.3])
    config = Configuration(model, START)
    stepper = AccelerationStepper(Constant(qddot, "acceleration", v0), model, 10)
    stepper.start(config, [], DT, lambda qdot, k: None, np.inf)
    np.testing.assert_array_equal(config.velocity, v0)
    mean = stepper.motion(config, 0.0, DT)
    np.testing.assert_allclose(mean, v0 + 0.5 * DT * qddot, rtol=0, atol=1e-15)
    stepper.record(0, config)
    stepper.advance(config, DT)
    np.testing.assert_allclose(config.q, START + DT * v0 + 0.5 * DT**2 * qddot, atol=1e-15)
    np.testing.assert_allclose(config.velocity, v0 + DT * qddot, atol=1e-15)
    np.testing.assert_array_equal(stepper.joint_velocity[0], v0)
    assert stepper.joint_velocity.shape == (11, model.nv)
    assert AccelerationStepper.stored_per_sample(model) == model.nv


def test_an_acceleration_level_resolver_without_its_methods_is_refused_by_name():
    class Half(Resolver):
        name, level, events = "half", "acceleration", []

        def velocity(self, config, t, dt):
            return np.zeros(3)

    with pytest.raises(ModelInputError, match=r"'half'.*no acceleration\(config, t, dt\)"):
        AccelerationStepper(Half(), paper_planar_arm(), 1)


def test_simulate_holds_no_resolution_level_branch():
    """The level is the stepper's: simulate's source names neither level nor its methods."""
    source = inspect.getsource(clikqp.simulation.simulate)
    body = source[source.index('"""', source.index('"""') + 3) + 3:]  # after the docstring
    for word in ('"acceleration"', "accelerating", ".acceleration(", "integrate_acceleration",
                 "initial_velocity", ".velocity("):
        assert word not in body, word
