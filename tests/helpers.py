"""Shared test helpers: finite differences and the paper's two arms."""

from __future__ import annotations

from functools import cache

import numpy as np

from clikqp.configuration import Configuration
from clikqp.models.base import RobotModel
from clikqp.models.dh import DHLink, ModifiedDHArm
from clikqp.models.pinocchio_arm import PinocchioRobot
from clikqp.models.planar import PlanarArm
from clikqp.rotations import log3


def paper_planar_arm() -> PlanarArm:
    return PlanarArm([0.5, 0.4, 0.3], np.deg2rad([-360, -160, -160]), np.deg2rad([360, 160, 160]))


def paper_spatial_arm() -> ModifiedDHArm:
    links = [DHLink(0.0, 0.0), DHLink(-np.pi / 2, 0.1), DHLink(0.0, 0.25), DHLink(0.0, 0.2)]
    return ModifiedDHArm(
        links, np.deg2rad([-360, -120, -100, -160]), np.deg2rad([360, 90, 90, 160]),
        tool=(0.2, 0.0, 0.0),
    )


@cache
def g1_robot() -> PinocchioRobot:
    """The Unitree G1 humanoid on a free-flyer base (36 coordinates, 35 velocities)."""
    return PinocchioRobot.from_example_robot("g1", root_joint="free_flyer")


@cache
def tiago_robot() -> PinocchioRobot:
    """The TIAGo mobile manipulator on a planar base, its wheels locked (nv = 13)."""
    return PinocchioRobot.from_example_robot("tiago", root_joint="planar")


def random_whole_body_q(model: RobotModel, seed: int) -> np.ndarray:
    """A configuration (nq,) inside the limits, unbounded coordinates within +-1 (rad or m)."""
    rng = np.random.default_rng(seed)
    lower = np.where(np.isfinite(model.lower), model.lower, -1.0)
    upper = np.where(np.isfinite(model.upper), model.upper, 1.0)
    return model.from_joint_positions(rng.uniform(lower, upper))


def random_configuration(model: RobotModel, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(model.lower, model.upper)


def finite_difference_jacobian(model: RobotModel, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central differences: linear rows from positions, angular rows from log(R+ R-^T)."""
    n = q.size
    jac = np.empty((6, n))
    for i in range(n):
        step = np.zeros(n)
        step[i] = h
        plus, minus = Configuration(model, q + step), Configuration(model, q - step)
        jac[:3, i] = (plus.position - minus.position) / (2 * h)
        jac[3:, i] = log3(plus.rotation @ minus.rotation.T) / (2 * h)
    return jac


def finite_difference_gradient(f, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    grad = np.empty(q.size)
    for i in range(q.size):
        step = np.zeros(q.size)
        step[i] = h
        grad[i] = (f(q + step) - f(q - step)) / (2 * h)
    return grad


def following(trajectory, **options):
    """Return a PositionTask whose `tracking` feeds it `trajectory`'s target (tests' shorthand).

    Library users write `task = PositionTask(...)` and pass `Tracking(task, trajectory)` to
    simulate; tests that also step a resolver directly set the target with `at(task, t)`.
    """
    from clikqp.tasks.position import PositionTask
    from clikqp.tracking import Tracking

    task = PositionTask(**options)
    task.tracking = Tracking(task, trajectory)
    return task


def at(task, t: float):
    """Set a `following` task's target to its trajectory's at time t (s); return the task."""
    task.tracking.update(t)
    return task
