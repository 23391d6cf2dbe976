"""Manipulability: its value against independent formulas, its gradient and the kinematic
Hessians under it against finite differences, on planar, DH and Pinocchio arms."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, NonFiniteError
from clikqp.models.base import RobotModel, serial_kinematic_hessian
from clikqp.models.dh import DHLink, ModifiedDHArm
from clikqp.models.pinocchio_arm import PinocchioArm
from clikqp.models.planar import PlanarArm
from clikqp.objectives.joint_range import LiegeoisObjective, PNormObjective
from clikqp.objectives.manipulability import (
    ManipulabilityObjective,
    jacobian_rows,
    manipulability,
    manipulability_gradient,
    manipulability_series,
    task_rows,
)
from clikqp.resolvers.base import ObjectiveTerm
from clikqp.resolvers.hierarchical_qp import HierarchicalQP
from clikqp.resolvers.projected_gradient import ProjectedGradient
from clikqp.resolvers.weighted_qp import WeightedQP
from clikqp.rotations import log3
from clikqp.tasks.orientation import OrientationTask
from clikqp.tasks.pose import PoseTask
from clikqp.tasks.position import PositionTask
from clikqp.tasks.posture import PostureTask
from tests.helpers import paper_planar_arm, paper_spatial_arm
from tests.objectives.derivative_check import check_objective_derivatives, tangent_differences


def prismatic_dh_arm() -> ModifiedDHArm:
    links = [DHLink(0.0, 0.0), DHLink(-np.pi / 2, 0.1, d=0.05, prismatic=True),
             DHLink(0.0, 0.25, 0.0, 0.3), DHLink(np.pi / 2, 0.2)]
    return ModifiedDHArm(links, [-np.pi, -0.2, -2.0, -2.5], [np.pi, 0.4, 2.0, 2.5],
                         tool=(0.15, 0.02, 0.0))


@cache
def model(name: str) -> RobotModel:
    if name == "planar":
        return paper_planar_arm()
    if name == "dh":
        return paper_spatial_arm()
    if name == "dh_prismatic":
        return prismatic_dh_arm()
    return PinocchioArm.from_example_robot(name)


def random_q(arm: RobotModel, rng: np.random.Generator) -> np.ndarray:
    """Return a random configuration (nq,) inside the limits (angles in +-pi if unbounded)."""
    low = np.where(np.isfinite(arm.lower), arm.lower, -np.pi)
    high = np.where(np.isfinite(arm.upper), arm.upper, np.pi)
    return arm.from_joint_positions(rng.uniform(low, high))


# (model, task rows) as the scenarios use them; the Panda also with all six rows.
CASES = [("planar", ("x", "y")), ("dh", ("x", "z")), ("dh_prismatic", ("x", "y", "z")),
         ("panda", ("x", "y", "z")), ("panda", (0, 1, 2, 3, 4, 5)), ("kinova", ("x", "y", "z"))]
FRAMES = {"planar": (None, "link3"), "dh": (None, "link4", "link2"),
          "dh_prismatic": (None, "link2", "link3"), "panda": (None, "panda_link4"),
          "kinova": (None, "j2s6s200_link_4")}


def test_two_link_planar_manipulability_is_l1_l2_abs_sin_q2():
    arm = PlanarArm([0.7, 0.45], [-np.pi, -np.pi], [np.pi, np.pi])
    objective = ManipulabilityObjective(rows=("x", "y"))
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 2)
        config = Configuration(arm, q)
        expected = 0.7 * 0.45 * abs(np.sin(q[1]))
        assert objective.measure(config) == pytest.approx(expected, rel=1e-12)
        assert objective.compute_value(config) == pytest.approx(-np.log(expected), rel=1e-12)
        # d w / d q2 = l1 l2 cos(q2) sign(sin q2); w does not depend on q1.
        gradient = manipulability_gradient(config, rows=("x", "y"))
        np.testing.assert_allclose(
            gradient, [0.0, 0.7 * 0.45 * np.cos(q[1]) * np.sign(np.sin(q[1]))], atol=1e-12
        )


@pytest.mark.parametrize(("name", "rows"), CASES[:4])
def test_manipulability_is_the_product_of_singular_values_of_a_difference_jacobian(name, rows):
    arm, rng = model(name), np.random.default_rng(1)
    selected = jacobian_rows(rows)
    objective = ManipulabilityObjective(rows=rows)
    for _ in range(5):
        q = random_q(arm, rng)
        # The end frame's linear rows by differences of positions, independent of the model's
        # Jacobian code; the product of singular values is sqrt(det(J J^T)) for m <= n rows.
        linear = tangent_differences(arm, q, lambda c: c.position.copy()).T
        expected = np.prod(np.linalg.svd(linear[selected], compute_uv=False))
        assert objective.measure(Configuration(arm, q)) == pytest.approx(expected, rel=1e-7)
        assert manipulability(linear[selected]) == pytest.approx(expected, rel=1e-9)


def _frame_jacobian(frame: str | None):
    return lambda config: config.frame_jacobian(frame).copy()


@pytest.mark.parametrize("name", list(FRAMES))
def test_kinematic_hessian_matches_differences_of_the_frame_jacobian(name):
    arm, rng = model(name), np.random.default_rng(2)
    for frame in FRAMES[name]:
        for _ in range(3):
            q = random_q(arm, rng)
            hessian = arm.frame_kinematic_hessian(q, frame)
            assert hessian.shape == (arm.nv, 6, arm.nv)
            np.testing.assert_allclose(
                hessian, tangent_differences(arm, q, _frame_jacobian(frame)),
                rtol=1e-6, atol=1e-7, err_msg=f"{name}, frame {frame}",
            )


@pytest.mark.parametrize("name", ["panda", "kinova", "xarm7"])
def test_pinocchio_kinematic_hessian_equals_the_closed_form(name):
    arm, rng = model(name), np.random.default_rng(3)
    for frame in (None, *FRAMES.get(name, ())[1:]):
        for _ in range(5):
            q = random_q(arm, rng)
            jacobian = Configuration(arm, q).frame_jacobian(frame)
            np.testing.assert_allclose(
                arm.frame_kinematic_hessian(q, frame), serial_kinematic_hessian(jacobian),
                rtol=0.0, atol=1e-12,
            )


@pytest.mark.parametrize("name", list(FRAMES))
def test_frame_jacobian_matches_differences_of_positions_and_rotations(name):
    # The Hessian tests above differentiate the Jacobian; this checks the Jacobian itself,
    # on every arm and frame, with perturbations through the model's integrate (Kinova).
    arm, rng = model(name), np.random.default_rng(4)
    for frame in FRAMES[name]:
        q = random_q(arm, rng)
        config = Configuration(arm, q)
        linear = tangent_differences(arm, q, lambda c, f=frame: c.frame_position(f).copy())
        h = 1e-6
        angular = []
        for i in range(arm.nv):
            step = np.zeros(arm.nv)
            step[i] = h
            plus = Configuration(arm, arm.integrate(q, step, 1.0)).frame_rotation(frame)
            minus = Configuration(arm, arm.integrate(q, -step, 1.0)).frame_rotation(frame)
            angular.append(log3(plus @ minus.T) / (2 * h))
        expected = np.vstack((linear.T, np.array(angular).T))
        np.testing.assert_allclose(config.frame_jacobian(frame), expected, atol=1e-8)


@pytest.mark.parametrize(("name", "rows"), CASES, ids=lambda v: str(v))
@pytest.mark.parametrize("damping", [0.0, 0.05])
def test_manipulability_objective_passes_the_derivative_check(name, rows, damping):
    arm, rng = model(name), np.random.default_rng(5)
    for frame in FRAMES[name][:2]:
        objective = ManipulabilityObjective(frame, rows, damping)
        for _ in range(4):
            q = random_q(arm, rng)
            if objective.measure(Configuration(arm, q)) < 1e-3:
                continue  # too near a singularity for differences of -log w
            check_objective_derivatives(objective, arm, q, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize(("name", "rows"), CASES, ids=lambda v: str(v))
def test_gradient_of_w_matches_differences_of_w(name, rows):
    arm, rng = model(name), np.random.default_rng(6)
    objective = ManipulabilityObjective(rows=rows)
    for _ in range(4):
        q = random_q(arm, rng)
        np.testing.assert_allclose(
            manipulability_gradient(Configuration(arm, q), rows=rows),
            tangent_differences(arm, q, objective.measure), rtol=1e-6, atol=1e-9,
        )


def test_joint_range_objectives_ignore_joints_without_finite_limits():
    lower, upper = [-np.inf, -2.0, -2.5, 0.0], [np.inf, 2.0, 1.5, np.inf]
    arm = PlanarArm([0.4, 0.3, 0.2, 0.1], lower, upper)
    bounded = np.array([False, True, True, False])
    rng = np.random.default_rng(7)
    for objective in (LiegeoisObjective(lower, upper), PNormObjective(lower, upper, 2),
                      PNormObjective(lower, upper, 6)):
        for _ in range(5):
            q = np.array([rng.uniform(-20, 20), *rng.uniform(-1.5, 1.5, 2), rng.uniform(0, 9)])
            check_objective_derivatives(objective, arm, q)
            gradient, hessian = objective.gradient(q), objective.hessian(q)
            assert np.all(gradient[~bounded] == 0.0) and np.isfinite(hessian).all()
            assert np.all(hessian[~bounded] == 0.0) and np.all(hessian[:, ~bounded] == 0.0)
            # Independently: u over the bounded joints only (OM A divides by every joint).
            u = (q[bounded] - np.array([0.0, -0.5])) / np.array([4.0, 4.0])
            if isinstance(objective, LiegeoisObjective):
                assert objective.value(q) == pytest.approx(np.sum(u**2) / 4, rel=1e-12)
            else:
                p = objective.p
                assert objective.value(q) == pytest.approx(np.sum(np.abs(u) ** p) ** (1 / p))


def test_a_joint_range_objective_still_refuses_an_empty_or_nan_range():
    with pytest.raises(ModelInputError, match="non-empty"):
        LiegeoisObjective([0.0, 1.0], [1.0, 1.0])
    with pytest.raises(ModelInputError, match="NaN"):
        PNormObjective([0.0, np.nan], [1.0, 1.0])


def test_at_a_singularity_the_value_is_infinite_and_the_gradient_a_typed_error():
    arm = paper_planar_arm()
    stretched = Configuration(arm, np.zeros(3))  # every link along x: rank 1 in x-y
    objective = ManipulabilityObjective(rows=("x", "y"))
    assert objective.compute_value(stretched) == np.inf
    assert objective.measure(stretched) == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(NonFiniteError, match=r"singular.*set damping > 0"):
        objective.compute_gradient(stretched)
    damped = ManipulabilityObjective(rows=("x", "y"), damping=0.01)
    assert np.isfinite(damped.compute_value(stretched))
    check_objective_derivatives(damped, arm, np.zeros(3), rtol=1e-5, atol=1e-6)


def test_the_objective_has_no_hessian_and_says_to_use_order_1():
    objective = ManipulabilityObjective(rows=("x", "y"))
    with pytest.raises(ModelInputError, match="order = 1"):
        objective.compute_hessian(Configuration(paper_planar_arm(), np.ones(3)))


@pytest.mark.parametrize(
    ("kwargs", "argument"),
    [({"rows": ("w",)}, "rows"), ({"rows": ()}, "rows"), ({"rows": (0, 0)}, "rows"),
     ({"rows": (6,)}, "rows"), ({"rows": "xy"}, "rows"), ({"rows": (True,)}, "rows"),
     ({"damping": -1.0}, "damping"), ({"damping": np.nan}, "damping"),
     ({"damping": True}, "damping"), ({"frame": 3}, "frame")],
)
def test_bad_arguments_raise_model_input_errors_naming_them(kwargs, argument):
    with pytest.raises(ModelInputError, match=argument):
        ManipulabilityObjective(**kwargs)


def test_an_unknown_frame_is_named_at_the_first_evaluation():
    objective = ManipulabilityObjective("nowhere", ("x", "y"))
    with pytest.raises(ModelInputError, match="unknown frame 'nowhere'"):
        objective.compute_gradient(Configuration(paper_planar_arm(), np.ones(3)))


def test_series_is_the_measure_at_each_sample_and_checks_its_shape():
    arm, rng = paper_spatial_arm(), np.random.default_rng(8)
    qs = np.array([random_q(arm, rng) for _ in range(6)])
    objective = ManipulabilityObjective("link4", ("x", "z"))
    expected = [objective.measure(Configuration(arm, q)) for q in qs]
    np.testing.assert_allclose(
        manipulability_series(arm, qs, "link4", ("x", "z")), expected, rtol=1e-14
    )
    with pytest.raises(ModelInputError, match="q_series"):
        manipulability_series(arm, qs[:, :3], "link4", ("x", "z"))


@pytest.mark.parametrize(("name", "rows"), [("planar", ("x", "y")), ("dh", ("x", "z"))])
def test_the_qp_resolvers_give_the_projected_gradient_step_without_active_bounds(name, rows):
    # As a QP cost (weighted QP, order 1) and as a level (hierarchical QP [task], [objective])
    # the term is the paper's null-space step -k0 grad Phi, as OM A is; the weighted QP up to
    # its regularisation's leak lambda / sigma^2, hence lambda = 1e-9 and sigma_min > 0.1.
    arm, rng = model(name), np.random.default_rng(9)
    found = 0
    while found < 5:
        config = Configuration(arm, random_q(arm, rng))
        if np.linalg.svd(config.jacobian[jacobian_rows(rows)], compute_uv=False).min() < 0.1:
            continue
        found += 1
        task = PositionTask(axes=rows, gain=1.0)
        task.set_target(config.position + rng.normal(0.0, 0.1, 3), rng.normal(0.0, 0.1, 3))
        terms = [ObjectiveTerm(ManipulabilityObjective(rows=rows), 5.0),
                 ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), 10.0)]
        expected = ProjectedGradient([task], terms).velocity(config, 0.0, 1e-3)
        for resolver in (WeightedQP([task], terms, regularization=1e-9),
                         HierarchicalQP([[task], terms])):
            np.testing.assert_allclose(resolver.velocity(config, 0.0, 1e-3), expected, rtol=0,
                                       atol=1e-6 * max(1.0, np.abs(expected).max()))


def test_order_2_is_refused_when_the_term_is_built_with_a_typed_error():
    with pytest.raises(ModelInputError, match=r"no Hessian.*order = 1"):
        ObjectiveTerm(ManipulabilityObjective(rows=("x", "y")), 2.0, order=2)


def test_task_rows_are_the_rows_each_tracking_task_controls():
    assert task_rows(PositionTask(axes=("x", "z"))) == ("x", "z")
    assert task_rows(OrientationTask()) == ("rx", "ry", "rz")
    assert task_rows(PoseTask()) == ("x", "y", "z", "rx", "ry", "rz")
    with pytest.raises(ModelInputError, match="PostureTask"):
        task_rows(PostureTask(np.zeros(3)))
