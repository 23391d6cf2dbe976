"""solve_ik, one call per step, held to the tests a pink or mink user brings along.

Each test is one of those users' own checks ported to clikqp: a target at the current pose
gives zero velocity; the error falls and converges in as many steps as pink needs on the same
arm and limits; limits hold after integration; a zero-weight task changes nothing; no task
gives zero motion; wrong shapes raise ModelInputError naming the argument; every solver gives
the same step.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from clikqp import kernels
from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.ik import clear_cache, solve_ik, stack_resolver
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.models.pinocchio_arm import PinocchioArm
from clikqp.qp import available_solvers
from clikqp.rotations import exp3
from clikqp.tasks.pose import PoseTask
from clikqp.tasks.posture import PostureTask

DT = 1e-2
FRAME = "panda_hand_tcp"


@pytest.fixture(scope="module")
def panda() -> PinocchioArm:
    return PinocchioArm.from_example_robot("panda")


def start(panda) -> Configuration:
    return Configuration(panda, panda.middle + np.array([0.0, 0.3, 0.0, -0.4, 0.0, 0.5, 0.0]))


def limits(panda):
    return [PositionLimit(panda.lower, panda.upper), VelocityLimit(panda.velocity_limit)]


def moved_target(config, task):
    task.set_target(
        config.frame_position(FRAME) + np.array([0.05, -0.03, 0.04]),
        exp3(np.array([0.2, -0.1, 0.15])) @ config.frame_rotation(FRAME),
    )


@pytest.mark.parametrize("solver", available_solvers())
def test_a_target_at_the_current_pose_gives_zero_velocity(panda, solver):
    config = start(panda)
    task = PoseTask(FRAME, position_gain=10.0, orientation_gain=10.0)
    task.set_target_from_configuration(config)
    qdot = solve_ik(config, [task], DT, limits=limits(panda), solver=solver)
    np.testing.assert_allclose(qdot, 0.0, atol=1e-7)


def test_the_error_converges_in_no_more_steps_than_pink_needs(panda):
    pink = pytest.importorskip("pink", reason="pink (pin-pink) is in the test extra")
    from pink.limits import ConfigurationLimit
    from pink.limits import VelocityLimit as PinkVelocityLimit
    from pink.tasks import FrameTask

    fraction = 0.5  # pink's gain: the share of the error a step corrects
    ours_config = start(panda)
    ours = PoseTask(FRAME, position_gain=fraction / DT, orientation_gain=fraction / DT)
    moved_target(ours_config, ours)
    target = pin.SE3(ours.target_rotation.copy(), ours.target_position.copy())
    theirs_config = pink.Configuration(panda.model, panda.model.createData(), ours_config.q.copy())
    theirs = FrameTask(FRAME, position_cost=1.0, orientation_cost=1.0, gain=fraction)
    theirs.set_target(target)
    pink_limits = [ConfigurationLimit(panda.model), PinkVelocityLimit(panda.model)]

    def steps_to_converge(step, error, tolerance=1e-6, most=200):
        for k in range(most):
            if error() < tolerance:
                return k
            step()
        return most

    def our_step():
        qdot = solve_ik(ours_config, [ours], DT, limits=limits(panda), regularization=1e-9)
        ours_config.integrate(qdot, DT)

    def their_step():
        velocity = pink.solve_ik(theirs_config, [theirs], DT, solver="quadprog",
                                 limits=pink_limits, damping=1e-9)
        theirs_config.integrate_inplace(velocity, DT)

    ours_steps = steps_to_converge(
        our_step, lambda: np.linalg.norm(ours.compute_error(ours_config))
    )
    pink_steps = steps_to_converge(
        their_step, lambda: np.linalg.norm(theirs.compute_error(theirs_config))
    )
    assert pink_steps < 200, "pink must converge for the comparison to mean something"
    assert ours_steps <= pink_steps, (ours_steps, pink_steps)


def test_position_and_velocity_limits_hold_after_integration(panda):
    config = start(panda)
    task = PoseTask(FRAME, position_gain=50.0, orientation_gain=50.0)
    far = config.frame_position(FRAME) + np.array([2.0, 2.0, -2.0])
    task.set_target(far, config.frame_rotation(FRAME))
    speed = 0.5 * panda.velocity_limit
    bounds = [PositionLimit(panda.lower, panda.upper), VelocityLimit(speed)]
    for _ in range(300):
        before = config.q.copy()
        config.integrate(solve_ik(config, [task], DT, limits=bounds), DT)
        assert np.all(config.q >= panda.lower - 1e-9) and np.all(config.q <= panda.upper + 1e-9)
        assert np.all(np.abs(config.q - before) <= speed * DT + 1e-9)
    assert np.any(np.isclose(config.q, panda.lower, atol=1e-6) |
                  np.isclose(config.q, panda.upper, atol=1e-6)), "a limit must be reached"


def test_a_zero_weight_task_changes_nothing_and_no_task_gives_zero_motion(panda):
    config = start(panda)
    task = PoseTask(FRAME, position_gain=10.0, orientation_gain=10.0)
    moved_target(config, task)
    posture = PostureTask(panda.middle, gain=5.0, weight=0.0)
    alone = solve_ik(config, [task], DT)
    np.testing.assert_allclose(solve_ik(config, [task, posture], DT), alone, atol=1e-10)
    np.testing.assert_allclose(solve_ik(config, [], DT), 0.0, atol=1e-12)
    task.set_weight(0.0)
    np.testing.assert_allclose(solve_ik(config, [task], DT, limits=limits(panda)), 0.0,
                               atol=1e-12)


def test_every_solver_gives_the_same_step(panda):
    config = start(panda)
    task = PoseTask(FRAME, position_gain=30.0, orientation_gain=30.0)
    moved_target(config, task)
    slow = [PositionLimit(panda.lower, panda.upper), VelocityLimit(0.2 * panda.velocity_limit)]
    steps = {s: solve_ik(config, [task], DT, limits=slow, solver=s) for s in available_solvers()}
    reference = steps["quadprog"]
    assert np.any(np.isclose(np.abs(reference), 0.2 * panda.velocity_limit, atol=1e-7))
    for solver, qdot in steps.items():
        np.testing.assert_allclose(qdot, reference, atol=1e-6, err_msg=solver)


def test_the_solver_object_is_kept_warm_between_calls(panda):
    clear_cache()
    config = start(panda)
    task = PoseTask(FRAME, position_gain=10.0, orientation_gain=10.0)
    moved_target(config, task)
    bounds = limits(panda)
    first = stack_resolver([task], bounds)
    solve_ik(config, [task], DT, limits=bounds)
    assert stack_resolver([task], bounds) is first
    assert stack_resolver([task], bounds, solver="quadprog") is not first


@pytest.mark.parametrize(("call", "names"), [
    (lambda c, t: solve_ik(c.q, [t], DT), "configuration"),
    (lambda c, t: solve_ik(c, [t], 0.0), "dt"),
    (lambda c, t: solve_ik(c, [t.target_position], DT), "tasks"),
    (lambda c, t: solve_ik(c, [t], DT, limits=[PositionLimit(np.zeros(3), np.ones(3))]),
     "limit"),
    (lambda c, t: solve_ik(c, [PostureTask(np.zeros(3))], DT), "posture|joints"),
    (lambda c, t: c.update(np.zeros(6)), "shape"),
], ids=["q for a configuration", "dt = 0", "not a task", "limit size", "posture size",
        "short q"])
def test_wrong_inputs_raise_model_input_error_naming_the_argument(panda, call, names):
    config = start(panda)
    task = PoseTask(FRAME)
    task.set_target_from_configuration(config)
    with pytest.raises(ModelInputError, match=names):
        call(config, task)


# ----------------------------------------------------------------------------------------------
# Defaults a pink or mink user expects, and misuse (issues 19 and 21)
# ----------------------------------------------------------------------------------------------


def test_without_limits_the_models_position_and_velocity_limits_apply(panda):
    config = start(panda)
    task = PoseTask(FRAME, position_gain=200.0, orientation_gain=200.0)
    task.set_target(config.frame_position(FRAME) + np.array([1.0, 1.0, -1.0]),
                    config.frame_rotation(FRAME))  # far: the velocity limits bind
    default = solve_ik(config, [task], DT)
    explicit = solve_ik(config, [task], DT, limits=limits(panda))
    free = solve_ik(config, [task], DT, limits=())
    np.testing.assert_allclose(default, explicit, rtol=0, atol=1e-12)
    assert np.any(np.abs(free) > panda.velocity_limit * (1 + 1e-6)), "the free step must exceed"
    assert np.all(np.abs(default) <= panda.velocity_limit * (1 + 1e-9))
    # the bounds of the QP solve_ik built are the model's (independent of PositionLimit's code)
    resolver = stack_resolver([task], ik_model_limits(panda))
    qp = resolver.build_qp(config, DT)
    expected_upper = np.minimum(panda.velocity_limit, (panda.upper - config.q) / DT)
    expected_lower = np.maximum(-panda.velocity_limit, (panda.lower - config.q) / DT)
    np.testing.assert_allclose(qp.ub, expected_upper, rtol=1e-12)
    np.testing.assert_allclose(qp.lb, expected_lower, rtol=1e-12)


def ik_model_limits(model):
    from clikqp.ik import model_limits

    return list(model_limits(model))


def test_the_public_step_equals_the_fast_path_step_after_step(panda):
    """set_target + solve_ik(solver="daqp") + integrate gives bit for bit the trajectory of a
    WeightedQP fed the same samples (the weighted-QP fast path)."""
    from clikqp.objectives.joint_range import LiegeoisObjective
    from clikqp.resolvers.base import ObjectiveTerm
    from clikqp.resolvers.weighted_qp import WeightedQP
    from clikqp.trajectories import ClosedCurve, Sample

    public, fast = start(panda), start(panda)
    task, fed = PoseTask(FRAME, 50.0, 50.0), PoseTask(FRAME, 50.0, 50.0)
    centre = public.frame_position(FRAME)
    curve = ClosedCurve(1.0, centre, cos=[[0.0, 0.05, 0.0]], sin=[[0.0, 0.0, 0.05]],
                        rotation=public.frame_rotation(FRAME), rotation_amplitude=0.2,
                        rotation_axis=[0.0, 0.0, 1.0])
    terms = [ObjectiveTerm(LiegeoisObjective(panda.lower, panda.upper), 50.0, 2)]
    bounds = limits(panda)
    resolver = WeightedQP([fed], terms, bounds)
    for k in range(200):
        sample: Sample = curve.sample(k * DT)
        task.set_target(sample.position, sample.rotation,
                        np.r_[sample.velocity, sample.angular_velocity])
        fed.feed(sample)
        public.integrate(solve_ik(public, [task], DT, limits=bounds, objectives=terms,
                                  solver="daqp"), DT)
        fast.integrate(resolver.velocity(fast, k * DT, DT), DT)
        np.testing.assert_array_equal(public.q, fast.q)


@pytest.mark.parametrize(("arguments", "fragment"), [
    ({"tasks": "one"}, r"got one Task .*: pass \[task\]"),
    ({"tasks": None}, "tasks must be a list of Task objects, got None"),
    ({"dt": np.array([DT, DT])}, r"dt must be a number of seconds, got array"),
    ({"dt": np.nan}, "dt must be positive and finite"),
    ({"dt": -DT}, "dt must be positive and finite"),
    ({"dt": np.inf}, "dt must be positive and finite"),
    ({"solver": ["daqp"]}, r"solver must be a solver's name, got \['daqp'\]"),
    ({"limits": "one"}, r"got one Limit .*: pass \[limit\]"),
    ({"objectives": "one"}, r"got one ObjectiveTerm .*: pass \[objective\]"),
    ({"regularization": "1e-6"}, "regularization must be a positive number, got '1e-6'"),
    ({"regularization": np.nan}, "regularization must be positive and finite"),
], ids=["one task", "tasks None", "array dt", "nan dt", "negative dt", "inf dt", "list solver",
        "one limit", "one objective", "string regularization", "nan regularization"])
def test_misused_arguments_raise_model_input_error_naming_argument_and_value(panda, arguments,
                                                                             fragment):
    from clikqp.objectives.joint_range import LiegeoisObjective
    from clikqp.resolvers.base import ObjectiveTerm

    clear_cache()
    config = start(panda)
    task = PoseTask(FRAME)
    task.set_target_from_configuration(config)
    one = {"tasks": task, "limits": limits(panda)[0],
           "objectives": ObjectiveTerm(LiegeoisObjective(panda.lower, panda.upper), 1.0)}
    call = {"tasks": [task], "dt": DT}
    call.update({k: one[k] if isinstance(v, str) and v == "one" else v
                 for k, v in arguments.items()})
    with pytest.raises(ModelInputError, match=fragment):
        solve_ik(config, call.pop("tasks"), call.pop("dt"), **call)
    # a good call afterwards is not disturbed by the refused one (nothing cached)
    np.testing.assert_allclose(solve_ik(config, [task], DT), 0.0, atol=1e-12)


def test_a_task_whose_target_was_never_set_raises_naming_it_before_any_nan(panda):
    from clikqp.errors import TargetNotSetError

    clear_cache()
    task = PoseTask(FRAME, position_gain=3.0)
    with pytest.raises(TargetNotSetError, match=r"PoseTask\(frame='panda_hand_tcp', gain=\[3, "
                                                r"3, 3, 1, 1, 1\].*target not set\)"):
        solve_ik(start(panda), [task], DT)
    assert isinstance(TargetNotSetError(task), ModelInputError)


def test_a_list_mutated_between_calls_gets_its_own_resolver(panda):
    clear_cache()
    config = start(panda)
    task, posture = PoseTask(FRAME, 10.0, 10.0), PostureTask(panda.middle, gain=5.0)
    moved_target(config, task)
    tasks = [task]
    alone = solve_ik(config, tasks, DT).copy()
    tasks.append(posture)
    both = solve_ik(config, tasks, DT).copy()
    assert stack_resolver(tasks, ik_model_limits(panda)).tasks == (task, posture)
    assert np.abs(both - alone).max() > 1e-6
    tasks.pop()
    np.testing.assert_allclose(solve_ik(config, tasks, DT), alone, rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------------------------
# The default path: the compiled FrozenStack where it compiles the stack (issue 20)
# ----------------------------------------------------------------------------------------------

needs_compiled = pytest.mark.skipif(not kernels.COMPILED, reason=kernels.describe())


def om_a(panda):
    from clikqp.objectives.joint_range import LiegeoisObjective
    from clikqp.resolvers.base import ObjectiveTerm

    return [ObjectiveTerm(LiegeoisObjective(panda.lower, panda.upper), 50.0, 2)]


def slow_limits(panda, gain=1.0):
    return [PositionLimit(panda.lower, panda.upper, gain=gain),
            VelocityLimit(0.05 * panda.velocity_limit)]


def assert_the_weighted_qp_step(config, qdot, resolver, dt=DT):
    """qdot is the weighted QP's minimiser at config (daqp, 1e-8 relative) and meets the
    KKT conditions of its QP; return how many bounds bind."""
    from clikqp.qp.kkt import kkt_residuals

    expected = resolver.velocity(config, 0.0, dt)
    scale = max(1.0, float(np.abs(expected).max()))
    np.testing.assert_allclose(qdot, expected, rtol=0.0, atol=1e-8 * scale)
    qp = resolver.build_qp(config, dt)
    residuals = kkt_residuals(np.asarray(qdot), qp.P, qp.q, lb=qp.lb, ub=qp.ub)
    assert residuals["stationarity"] <= 1e-8 * max(1.0, float(np.abs(qp.q).max()))
    assert residuals["primal"] <= 1e-12 and residuals["complementarity"] <= 1e-8
    return int(np.sum(np.isclose(qdot, qp.lb, atol=1e-12) | np.isclose(qdot, qp.ub, atol=1e-12)))


@needs_compiled
def test_the_default_path_is_the_compiled_stack_and_the_weighted_qp_minimiser(panda):
    from clikqp.ik import stack_entry
    from clikqp.resolvers.weighted_qp import WeightedQP

    clear_cache()
    config = start(panda)
    task = PoseTask(FRAME, 50.0, 50.0)
    terms, bounds = om_a(panda), slow_limits(panda)
    reference = WeightedQP([task], terms, bounds, solver="daqp")
    active = 0
    for k in range(60):
        if k % 20 == 0:
            moved_target(config, task)
        qdot = solve_ik(config, [task], DT, limits=bounds, objectives=terms)
        active += assert_the_weighted_qp_step(config, qdot, reference)
        config.integrate(qdot, DT)
    entry = stack_entry([task], bounds, terms, None, 1e-6)
    assert entry.frozen is entry.stack is not None  # the steps ran on the compiled stack
    assert active > 60, "the velocity bounds must bind along the run"


@needs_compiled
def test_a_weight_or_a_position_gain_changed_between_calls_takes_effect(panda):
    from clikqp.resolvers.weighted_qp import WeightedQP

    clear_cache()
    config = start(panda)
    task = PoseTask(FRAME, 20.0, 20.0)
    posture = PoseTask("panda_link4", 5.0, 5.0, weight=1.0)
    moved_target(config, task)
    posture.set_target_from_configuration(config)
    posture.set_target(posture.target_position + 0.05, posture.target_rotation)
    terms = om_a(panda)
    bounds = [PositionLimit(panda.lower, panda.upper, gain=0.5),
              VelocityLimit(panda.velocity_limit)]
    tasks = [task, posture]
    reference = WeightedQP(tasks, terms, bounds, solver="daqp")
    before = np.array(solve_ik(config, tasks, DT, limits=bounds, objectives=terms))
    assert_the_weighted_qp_step(config, before, reference)
    for change in (lambda: posture.set_weight(30.0), lambda: setattr(task, "weight", 0.2),
                   lambda: setattr(bounds[0], "gain", 0.001), lambda: posture.set_weight(0.0),
                   lambda: posture.set_weight(2.0)):
        change()
        qdot = np.array(solve_ik(config, tasks, DT, limits=bounds, objectives=terms))
        assert np.abs(qdot - before).max() > 1e-6, "the change must move the step"
        assert_the_weighted_qp_step(config, qdot, reference)
        before = qdot


def test_a_stack_the_compiled_path_refuses_goes_to_the_weighted_qp_unchanged(panda):
    import warnings

    from clikqp.ik import stack_entry
    from clikqp.resolvers.weighted_qp import WeightedQP
    from clikqp.tasks.orientation import OrientationTask

    clear_cache()
    config = start(panda)
    task = PoseTask(FRAME, 10.0, 10.0)
    moved_target(config, task)
    hand = OrientationTask(FRAME, gain=5.0, weight=0.5)
    hand.set_target(task.target_rotation)
    euler = PoseTask(FRAME, 10.0, 10.0, error="euler")
    euler.set_target(task.target_position, task.target_rotation)
    bounds = limits(panda)
    for tasks in ([task, hand], [euler]):
        reference = WeightedQP(tasks, (), bounds, solver="daqp")
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # silently: no warning either
            qdot = solve_ik(config, tasks, DT, limits=bounds)
        assert stack_entry(tasks, bounds, (), None, 1e-6).stack is None
        np.testing.assert_array_equal(qdot, reference.velocity(config, 0.0, DT))


@needs_compiled
def test_a_solver_name_runs_the_weighted_qp_and_the_default_the_compiled_stack(panda):
    from clikqp.ik import stack_entry

    clear_cache()
    config = start(panda)
    task = PoseTask(FRAME, 10.0, 10.0)
    moved_target(config, task)
    bounds = limits(panda)
    named = np.array(solve_ik(config, [task], DT, limits=bounds, solver="daqp"))
    assert stack_entry([task], bounds, (), "daqp", 1e-6).stack is None
    default = solve_ik(config, [task], DT, limits=bounds)
    assert stack_entry([task], bounds, (), None, 1e-6).frozen is not None
    assert not default.flags.writeable  # the compiled stack's own (read-only) array
    np.testing.assert_allclose(default, named, rtol=0.0, atol=1e-8 * max(1.0, abs(named).max()))
    # another model with the same stack objects: decided again for that model
    other = PinocchioArm.from_example_robot("panda")
    other_config = Configuration(other, config.q)
    np.testing.assert_allclose(solve_ik(other_config, [task], DT, limits=bounds), default,
                               rtol=0.0, atol=1e-12)
    assert stack_entry([task], bounds, (), None, 1e-6).model is other


def test_without_the_compiled_kernels_solve_ik_runs_the_weighted_qp(tmp_path):
    import os
    import subprocess
    import sys
    from pathlib import Path

    script = tmp_path / "pure.py"
    script.write_text(
        "import warnings\n"
        "import numpy as np\n"
        "from clikqp import kernels\n"
        "from clikqp.configuration import Configuration\n"
        "from clikqp.ik import solve_ik, stack_entry\n"
        "from clikqp.limits import PositionLimit, VelocityLimit\n"
        "from clikqp.models import PinocchioArm\n"
        "from clikqp.resolvers import WeightedQP\n"
        "from clikqp.tasks import PoseTask\n"
        "assert not kernels.COMPILED\n"
        "arm = PinocchioArm.from_example_robot('panda')\n"
        "config = Configuration(arm, arm.middle)\n"
        "task = PoseTask(position_gain=10.0, orientation_gain=10.0)\n"
        "task.set_target(config.position + 0.05, config.rotation)\n"
        "bounds = [PositionLimit(arm.lower, arm.upper), VelocityLimit(0.05 * arm.velocity_limit)]\n"
        "reference = WeightedQP([task], (), bounds)\n"
        "with warnings.catch_warnings():\n"
        "    warnings.simplefilter('error')\n"
        "    for _ in range(5):\n"
        "        qdot = solve_ik(config, [task], 0.01, limits=bounds)\n"
        "        assert np.array_equal(qdot, reference.velocity(config, 0.0, 0.01))\n"
        "        config.integrate(qdot, 0.01)\n"
        "assert stack_entry([task], bounds, (), None, 1e-6).stack is None\n"
        "print('ok', np.abs(qdot).max())\n"
    )
    src = Path(__file__).resolve().parents[1] / "src"
    env = {**os.environ, kernels.PURE_PYTHON_VARIABLE: "1",
           "PYTHONPATH": os.pathsep.join([str(src), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, str(script)], env=env, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("ok") and float(done.stdout.split()[1]) > 0.0
