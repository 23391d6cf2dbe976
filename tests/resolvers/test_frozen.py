"""FrozenStack: its one compiled call per step gives the weighted QP's minimiser.

Every compiled step is held to the reference path (WeightedQP solved by daqp, kinematics by
Pinocchio) and to the KKT conditions of its own QP (`clikqp.qp.kkt`), on random states with
bounds active; the box is checked to hold exactly; the numpy reference of the kernel
(`kernels.reference.chain_step`) gives the same answer.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from clikqp import kernels
from clikqp.configuration import Configuration
from clikqp.errors import InfeasibleQPError, ModelInputError, NonFiniteError
from clikqp.kernels import reference
from clikqp.limits import AccelerationLimit, PositionLimit, VelocityLimit
from clikqp.models import PinocchioArm
from clikqp.objectives import LiegeoisObjective, PNormObjective, PostureObjective
from clikqp.posture import PostureReference
from clikqp.qp.kkt import kkt_residuals
from clikqp.resolvers import FrozenStack, ObjectiveTerm, WeightedQP
from clikqp.resolvers.frozen import _TARGETS
from clikqp.rotations import exp3
from clikqp.tasks import PoseTask, PositionTask

needs_compiled = pytest.mark.skipif(not kernels.COMPILED, reason=kernels.describe())


@pytest.fixture(scope="module")
def panda() -> PinocchioArm:
    return PinocchioArm.from_example_robot("panda")


# A tree with every joint kind chain_step compiles: a revolute base, a prismatic joint, an
# unaligned revolute joint, and a branch (two end frames on two branches).
TREE_URDF = """<?xml version="1.0"?>
<robot name="tree">
  <link name="base"/>
  {links}
  {joints}
</robot>
"""
TREE_JOINTS = [
    # name, parent, child, type, axis, origin xyz, origin rpy
    ("j1", "base", "l1", "revolute", "0 0 1", "0 0 0.1", "0 0 0"),
    ("j2", "l1", "l2", "prismatic", "1 0 0", "0 0 0.3", "0.2 0 0"),
    ("j3", "l2", "l3", "revolute", "0.3 0.4 0.866", "0.1 0 0.2", "0 0.3 0.1"),
    ("j4", "l3", "tip", "revolute", "0 1 0", "0 0 0.25", "0 0 0"),
    ("j5", "l1", "arm", "revolute", "1 0 0", "0 0.2 0.1", "0.1 0 0"),
    ("j6", "arm", "hand", "revolute", "0 0 1", "0 0.2 0", "0 0 0"),
]


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory) -> PinocchioArm:
    links = "\n  ".join(
        f'<link name="{child}"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" '
        f'ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>'
        for _, _, child, *_ in TREE_JOINTS
    )
    joints = "\n  ".join(
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<axis xyz="{axis}"/><origin xyz="{xyz}" rpy="{rpy}"/>'
        f'<limit lower="-1.5" upper="1.5" velocity="2" effort="1"/></joint>'
        for name, parent, child, kind, axis, xyz, rpy in TREE_JOINTS
    )
    path = Path(tmp_path_factory.mktemp("tree")) / "tree.urdf"
    path.write_text(TREE_URDF.format(links=links, joints=joints))
    return PinocchioArm.from_urdf(path, end_frame="tip")


def random_state(arm: PinocchioArm, rng: np.random.Generator) -> np.ndarray:
    """Return joint positions inside the limits, some of them near a limit."""
    span = arm.upper - arm.lower
    q = arm.lower + span * rng.uniform(0.02, 0.98, arm.nv)
    near = rng.random(arm.nv) < 0.3
    q[near] = np.where(rng.random(near.sum()) < 0.5, arm.lower[near] + 1e-4 * span[near],
                       arm.upper[near] - 1e-4 * span[near])
    return q


def aim(task: PoseTask, config: Configuration, rng: np.random.Generator) -> None:
    """Set a random target near the task frame's pose, with a random feed-forward twist."""
    rotation = exp3(rng.normal(0.0, 0.3, 3)) @ config.frame_rotation(task.frame)
    task.set_target(config.frame_position(task.frame) + rng.normal(0.0, 0.05, 3), rotation,
                    rng.normal(0.0, 0.2, 6))


def stacks(arm: PinocchioArm, tasks: list[PoseTask], velocity_scale: float,
           posture: PostureReference | None = None):
    objectives = [ObjectiveTerm(LiegeoisObjective(arm.lower, arm.upper), 50.0, order=2)]
    if posture is not None:
        objectives.append(ObjectiveTerm(PostureObjective(posture), 2.0, order=2))
    limits = [PositionLimit(arm.lower, arm.upper, gain=0.5),
              VelocityLimit(arm.velocity_limit, scale=velocity_scale)]
    return (FrozenStack(arm, tasks, objectives, limits),
            WeightedQP(tasks, objectives, limits, solver="daqp"))


def check_step(frozen: FrozenStack, wqp: WeightedQP, config: Configuration, dt: float) -> int:
    """Assert the compiled step equals the reference path and its QP's KKT conditions;
    return how many bounds bind."""
    qdot = np.array(frozen.step(config.q, dt))
    expected = wqp.velocity(config, 0.0, dt)
    qp, own = wqp.build_qp(config, dt), frozen.last_qp()
    np.testing.assert_allclose(own.P, qp.P, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(own.q, qp.q, rtol=1e-11, atol=1e-11)
    np.testing.assert_array_equal(own.lb, qp.lb)
    np.testing.assert_array_equal(own.ub, qp.ub)
    scale = max(1.0, float(np.abs(expected).max()))
    np.testing.assert_allclose(qdot, expected, rtol=0.0, atol=1e-8 * scale)
    residuals = kkt_residuals(qdot, own.P, own.q, lb=own.lb, ub=own.ub)
    assert residuals["stationarity"] <= 1e-9 * max(1.0, float(np.abs(own.q).max()))
    assert residuals["primal"] == 0.0 and residuals["dual"] <= 1e-12
    assert residuals["complementarity"] <= 1e-9
    assert np.all(own.lb <= qdot) and np.all(qdot <= own.ub)  # the box holds exactly
    assert not frozen.events  # the compiled active set settled: no step fell back
    return int(np.sum((qdot == own.lb) | (qdot == own.ub)))


@needs_compiled
@pytest.mark.parametrize("velocity_scale", [1.0, 0.02])
def test_the_compiled_step_is_the_weighted_qp_on_the_panda(panda, velocity_scale):
    rng = np.random.default_rng(7)
    task = PoseTask(position_gain=100.0, orientation_gain=50.0, position_cost=[1.0, 2.0, 0.5],
                    orientation_cost=0.3)
    frozen, wqp = stacks(panda, [task], velocity_scale)
    active = 0
    for _ in range(60):
        config = Configuration(panda, random_state(panda, rng))
        aim(task, config, rng)
        active += check_step(frozen, wqp, config, float(rng.uniform(1e-3, 1e-2)))
    assert active > (60 if velocity_scale < 1.0 else 5)  # bounds were active, many of them


@needs_compiled
def test_the_compiled_step_follows_a_run_warm_started(panda):
    rng = np.random.default_rng(3)
    task = PoseTask(position_gain=100.0, orientation_gain=100.0)
    frozen, wqp = stacks(panda, [task], 0.05)
    config = Configuration(panda, np.deg2rad([0, -45, 0, -135, 0, 90, 45]))
    aim(task, config, rng)
    for _ in range(40):
        check_step(frozen, wqp, config, 1e-3)
        config.integrate(wqp.velocity(config, 0.0, 1e-3), 1e-3)


@needs_compiled
@pytest.mark.parametrize("second", ["pose", "position"])
def test_a_tree_with_prismatic_and_unaligned_joints_and_two_tasks(tree, second):
    rng = np.random.default_rng(11)
    tip = PoseTask("tip", position_gain=20.0, orientation_gain=10.0)
    hand = (PoseTask("hand", position_gain=30.0, orientation_gain=5.0, weight=0.5,
                     orientation_cost=[0.0, 1.0, 2.0]) if second == "pose" else
            PositionTask("hand", axes=("z", "x"), gain=[30.0, 12.0], weight=0.5,
                         cost=[2.0, 0.5]))
    posture = PostureReference(np.zeros(tree.nv))
    frozen, wqp = stacks(tree, [tip, hand], 0.2, posture)
    for _ in range(40):
        config = Configuration(tree, random_state(tree, rng))
        aim(tip, config, rng)
        if second == "pose":
            aim(hand, config, rng)
        else:
            hand.set_target(config.frame_position("hand") + rng.normal(0.0, 0.05, 3),
                            rng.normal(0.0, 0.2, 3))
        posture.set(random_state(tree, rng))  # a moved reference is read at the next step
        check_step(frozen, wqp, config, 5e-3)


@needs_compiled
def test_the_compiled_kernel_equals_its_numpy_reference(tree):
    rng = np.random.default_rng(5)
    tip, hand = PoseTask("tip", 20.0, 10.0), PoseTask("hand", 30.0, 5.0, weight=0.5)
    frozen, _ = stacks(tree, [tip, hand], 0.1)
    frozen._set_dt(1e-2)  # the dt rows of the frozen data
    for trial in range(30):
        config = Configuration(tree, random_state(tree, rng))
        aim(tip, config, rng)
        aim(hand, config, rng)
        q = config.q.copy()
        if trial % 10 == 9:
            q[trial % tree.nv] = np.nan  # status 1
        elif trial % 10 == 8:
            q[0] = tree.upper[0] + 1.0  # outside its limits: status 2 (the box conflicts)
        outs = [np.zeros((tree.nv + 5, tree.nv)) for _ in range(2)]
        warm = rng.choice([-1.0, 0.0, 1.0], tree.nv)
        for out in outs:
            out[1] = warm
        targets = tuple(map(_TARGETS, frozen.tasks))
        statuses = [kernel(out, q, frozen._frozen, targets)
                    for kernel, out in zip((kernels.chain_step, reference.chain_step), outs,
                                           strict=True)]
        assert statuses[0] == statuses[1] == (1 if trial % 10 == 9 else 2 if trial % 10 == 8
                                              else 0)
        np.testing.assert_allclose(outs[0], outs[1], rtol=1e-11, atol=1e-12)


def test_the_kernels_refuse_bad_tables_by_name():
    out, q = np.zeros((7, 2)), np.zeros(2)
    frozen = np.zeros(2 + 50)
    for kernel in (kernels.chain_step, reference.chain_step):
        with pytest.raises(ValueError, match="frozen must be"):
            kernel(out, q, frozen, ())
        frozen[:2] = 2, 0
        frozen[2] = 5.0  # joint 0's parent must be the world (-1)
        with pytest.raises(ValueError, match="joints parent of row 0"):
            kernel(out, q, frozen, ())
        frozen[2] = -1.0
        frozen[2 + 17] = 0.0
        frozen[2 + 17 + 1] = 3.0  # joint 1's type
        with pytest.raises(ValueError, match="joints type of row 1"):
            kernel(out, q, frozen, ())
        with pytest.raises(TypeError, match="targets"):
            kernel(out, q, frozen, ((q, q, q),))
        frozen[:2] = 0.0


@needs_compiled
def test_bad_steps_raise_typed_errors(panda):
    task = PoseTask(position_gain=10.0)
    frozen, _ = stacks(panda, [task], 1.0)
    q = np.deg2rad([0, -45, 0, -135, 0, 90, 45])
    task.set_target_from_configuration(Configuration(panda, q))
    with pytest.raises(ModelInputError, match="shape"):
        frozen.step(q[:3], 1e-3)
    with pytest.raises(ModelInputError):
        frozen.step("seven joints", 1e-3)
    np.testing.assert_array_equal(frozen.step(q.tolist(), 1e-3), frozen.step(q, 1e-3))
    np.testing.assert_array_equal(frozen.step(Configuration(panda, q), 1e-3),
                                  frozen.step(q, 1e-3))
    with pytest.raises(ModelInputError, match="writable float64"):
        frozen.advance(q.tolist(), 1e-3)
    with pytest.raises(NonFiniteError, match="joint positions q"):
        frozen.step(np.full(7, np.nan), 1e-3)
    outside = q.copy()
    outside[3] = panda.upper[3] + 1.0  # beyond the limit by more than a step can undo
    with pytest.raises(InfeasibleQPError, match="panda_joint4"):
        frozen.step(outside, 1e-3)
    with pytest.raises(ModelInputError, match="time step"):
        frozen.step(q, -1.0)
    task.target_position[0] = np.inf
    with pytest.raises(NonFiniteError, match="task 0"):
        frozen.step(q, 1e-3)


@pytest.mark.parametrize("what", ["task", "limit", "objective", "two velocity limits"])
def test_stacks_it_cannot_compile_are_refused_by_name(panda, what):
    tasks = [PoseTask(error="euler")] if what == "task" else [PoseTask()]
    objectives = ([ObjectiveTerm(PNormObjective(panda.lower, panda.upper), 1.0)]
                  if what == "objective" else [])
    limits = {"limit": [AccelerationLimit(panda.acceleration_limit)],
              "two velocity limits": [VelocityLimit(panda.velocity_limit)] * 2}.get(what, [])
    with pytest.raises(ModelInputError, match="FrozenStack"):
        FrozenStack(panda, tasks, objectives, limits)


def test_without_the_compiled_kernels_it_warns_and_runs_the_weighted_qp(panda, monkeypatch):
    monkeypatch.setattr(kernels, "COMPILED", False)
    task = PoseTask(position_gain=100.0)
    with pytest.warns(RuntimeWarning, match="weighted QP"):
        frozen, wqp = stacks(panda, [task], 0.05)
    assert not frozen.compiled
    config = Configuration(panda, np.deg2rad([0, -45, 0, -135, 0, 90, 45]))
    aim(task, config, np.random.default_rng(1))
    np.testing.assert_allclose(frozen.step(config.q, 1e-3), wqp.velocity(config, 0.0, 1e-3),
                               atol=1e-12)


@needs_compiled
def test_an_unsettled_active_set_falls_back_to_the_weighted_qp(panda, monkeypatch):
    task = PoseTask(position_gain=100.0)
    frozen, wqp = stacks(panda, [task], 0.05)
    config = Configuration(panda, np.deg2rad([0, -45, 0, -135, 0, 90, 45]))
    aim(task, config, np.random.default_rng(2))
    monkeypatch.setattr(frozen, "_kernel", lambda *args: 3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        qdot = frozen.step(config.q, 1e-3)
    np.testing.assert_allclose(qdot, wqp.velocity(config, 0.0, 1e-3), atol=1e-12)
    assert frozen.events[-1]["kind"] == "compiled_fallback"
    assert "iteration limit" in frozen.events[-1]["reason"]


@needs_compiled
def test_advance_moves_q_by_the_steps_velocity_in_place(panda):
    task = PoseTask(position_gain=100.0)
    frozen, _ = stacks(panda, [task], 0.05)
    q = np.deg2rad([0, -45, 0, -135, 0, 90, 45])
    aim(task, Configuration(panda, q), np.random.default_rng(4))
    before = q.copy()
    qdot = np.array(frozen.step(before, 1e-3))
    returned = frozen.advance(q, 1e-3)
    np.testing.assert_array_equal(returned, qdot)
    np.testing.assert_array_equal(q, before + 1e-3 * qdot)
    assert not returned.flags.writeable


@needs_compiled
def test_refresh_reads_the_weights_and_the_position_gain_again(panda):
    """Without refresh the stack keeps the weights and gain of construction; after it, the
    step is the weighted QP's with the new ones (which WeightedQP reads at every step)."""
    rng = np.random.default_rng(5)
    task = PoseTask(position_gain=60.0, orientation_gain=60.0)
    frozen, wqp = stacks(panda, [task], 1.0)
    config = Configuration(panda, random_state(panda, rng))
    aim(task, config, rng)
    before = np.array(frozen.step(config.q, 1e-2))
    check_step(frozen, wqp, config, 1e-2)
    task.set_weight(0.05)
    frozen.limits[0].gain = 0.02
    np.testing.assert_array_equal(frozen.step(config.q, 1e-2), before)  # frozen until refresh
    frozen.refresh()
    assert np.abs(frozen.step(config.q, 1e-2) - before).max() > 1e-3
    check_step(frozen, wqp, config, 1e-2)
