"""The compiled step kernels compute what their numpy reference says, on any strides."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from clikqp import kernels
from clikqp.app.methods import run_method
from clikqp.app.scenario import load_scenario
from clikqp.kernels import _compiled, reference  # an unbuilt extension fails here, loudly
from clikqp.kernels.active_set import polish_rounds
from clikqp.models.base import SerialDrift
from clikqp.rotations import exp3, log3
from tests.qp.test_reference_solver import random_qp, reference_solve

TASKS = Path(__file__).resolve().parents[2] / "tasks"
KERNEL_NAMES = [
    "log3", "pose_velocity", "axis_velocity", "normal_equations", "affine", "position_bounds",
    "clamp_bounds", "clip_finite", "euler_step", "dh_kinematics", "polish_qp", "qp_check",
    "low_rank_minimiser", "viable_bounds", "position_acceleration", "pose_acceleration",
    "serial_drift", "hold_step", "chain_step", "pose_target",
]


def unit_vectors() -> st.SearchStrategy[np.ndarray]:
    return st.lists(
        st.floats(-1.0, 1.0), min_size=3, max_size=3
    ).map(np.array).filter(lambda v: np.linalg.norm(v) > 1e-3).map(lambda v: v / np.linalg.norm(v))


# Angles across (0, pi), with the ends where log3 changes formula well represented.
ANGLES = st.one_of(
    st.floats(1e-12, np.pi - 1e-12),
    st.floats(1e-12, 1e-3),
    st.floats(np.pi - 1e-3, np.pi - 1e-12),
    st.sampled_from([np.arccos(-0.99) - 1e-9, np.arccos(-0.99) + 1e-9, 1e-4, 0.0]),
)


def test_the_step_runs_the_compiled_kernels():
    if os.environ.get(kernels.PURE_PYTHON_VARIABLE) == "1":
        pytest.skip(f"{kernels.PURE_PYTHON_VARIABLE}=1 selects the numpy kernels on purpose")
    assert kernels.COMPILED, kernels.describe()
    for name in KERNEL_NAMES:
        assert getattr(kernels, name) is getattr(_compiled, name)


@given(unit_vectors(), ANGLES)
def test_log3_is_the_inverse_of_exp3_and_agrees_with_pinocchio(axis, angle):
    rotation = exp3(angle * axis)
    out = np.empty(3)
    _compiled.log3(out, rotation)
    assert np.linalg.norm(out) == pytest.approx(angle, abs=1e-12)
    np.testing.assert_allclose(exp3(out), rotation, rtol=0.0, atol=1e-12)
    if angle < np.pi - 1e-6:  # at pi the sign of the axis is a free choice
        # Near pi Pinocchio's own log loses digits (seen: 3e-12 at pi - 0.009), while ours is
        # held to 1e-12 by the two checks above; compare to it within its conditioning.
        tolerance = 1e-12 if angle < np.pi - 0.1 else 1e-9
        np.testing.assert_allclose(out, log3(rotation), rtol=0.0, atol=tolerance)


def test_log3_of_a_half_turn_is_pi_about_the_axis():
    for axis in np.eye(3):
        out = np.empty(3)
        _compiled.log3(out, exp3(np.pi * axis))
        np.testing.assert_allclose(np.abs(out), np.pi * axis, atol=1e-12)


def test_log3_reads_transposed_and_strided_rotations():
    rotation = exp3(np.array([0.3, -1.2, 0.5]))
    expected = log3(rotation.T)
    out = np.empty(3)
    _compiled.log3(out, rotation.T)  # Fortran order
    np.testing.assert_allclose(out, expected, atol=1e-14)
    padded = np.zeros((6, 6))
    padded[::2, ::2] = rotation.T
    _compiled.log3(out, padded[::2, ::2])
    np.testing.assert_allclose(out, expected, atol=1e-14)


def random_pose(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    return rng.normal(size=3), exp3(rng.normal(size=3))


@pytest.mark.parametrize("seed", range(20))
def test_pose_velocity_matches_the_reference(seed):
    rng = np.random.default_rng(seed)
    (p, rotation), (pd, rotation_d) = random_pose(rng), random_pose(rng)
    twist = rng.normal(size=6)
    gains = tuple(rng.uniform(0.0, 300.0, size=2))
    compiled, expected = np.empty(6), np.empty(6)
    _compiled.pose_velocity(compiled, p, rotation, pd, rotation_d, twist, *gains)
    reference.pose_velocity(expected, p, rotation, pd, rotation_d, twist, *gains)
    np.testing.assert_allclose(compiled, expected, rtol=1e-13, atol=1e-12)


def test_pose_velocity_may_write_over_its_twist_input():
    rng = np.random.default_rng(1)
    (p, rotation), (pd, rotation_d) = random_pose(rng), random_pose(rng)
    twist = rng.normal(size=6)
    expected = np.empty(6)
    reference.pose_velocity(expected, p, rotation, pd, rotation_d, twist, 2.0, 3.0)
    _compiled.pose_velocity(twist, p, rotation, pd, rotation_d, twist, 2.0, 3.0)
    np.testing.assert_allclose(twist, expected, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize(("start", "step", "m"), [(0, 1, 3), (0, 1, 2), (1, 1, 2), (0, 2, 2),
                                                  (2, 1, 1), (1, 1, 1)])
def test_axis_velocity_matches_the_reference_on_every_axis_slice(start, step, m):
    rng = np.random.default_rng(start + 3 * step + 7 * m)
    target_velocity, target, actual = rng.normal(size=(3, 3))
    gains = rng.uniform(0.0, 100.0, size=m)
    compiled, expected = np.empty(m), np.empty(m)
    _compiled.axis_velocity(compiled, target_velocity, target, actual, gains, start, step)
    reference.axis_velocity(expected, target_velocity, target, actual, gains, start, step)
    np.testing.assert_array_equal(compiled, expected)
    axes = list(range(start, 3, step))[:m]
    np.testing.assert_allclose(
        compiled, target_velocity[axes] + gains * (target[axes] - actual[axes]), rtol=1e-15
    )


@pytest.mark.parametrize(("start", "step", "m"), [(1, 1, 3), (0, 2, 3), (0, 0, 2), (-1, 1, 1)])
def test_axis_velocity_refuses_axes_outside_a_3_vector(start, step, m):
    for implementation in (_compiled, reference):
        with pytest.raises(ValueError, match="do not index a 3-vector"):
            implementation.axis_velocity(
                np.empty(m), np.zeros(3), np.zeros(3), np.zeros(3), np.ones(m), start, step
            )


@pytest.mark.parametrize("layout", ["C", "F", "strided"])
@pytest.mark.parametrize("accumulate", [False, True])
@pytest.mark.parametrize("shape", [(6, 7), (3, 7), (2, 3), (1, 1), (8, 4)])
def test_normal_equations_match_the_reference(shape, accumulate, layout):
    rng = np.random.default_rng(sum(shape))
    m, n = shape
    jacobian = rng.normal(size=shape)
    if layout == "F":
        jacobian = np.asfortranarray(jacobian)
    elif layout == "strided":
        wide = np.zeros((m, 2 * n))
        wide[:, ::2] = jacobian
        jacobian = wide[:, ::2]
    velocity, weight = rng.normal(size=m), 0.7
    start_hessian, start_linear = rng.normal(size=(n, n)), rng.normal(size=n)
    results = []
    for implementation in (_compiled, reference):
        hessian, linear = start_hessian.copy(), start_linear.copy()
        implementation.normal_equations(hessian, linear, jacobian, velocity, weight, accumulate)
        results.append((hessian, linear))
    np.testing.assert_allclose(results[0][0], results[1][0], rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(results[0][1], results[1][1], rtol=1e-13, atol=1e-13)
    expected = weight * jacobian.T @ jacobian + (start_hessian if accumulate else 0.0)
    np.testing.assert_allclose(results[0][0], expected, rtol=1e-13, atol=1e-13)


def test_affine_and_bounds_match_the_reference():
    rng = np.random.default_rng(3)
    n = 7
    slope, x, offset = rng.normal(size=(3, n))
    limits = np.sort(rng.normal(size=(2, n)), axis=0)
    limits[0, 2], limits[1, 4] = -np.inf, np.inf
    for args, name in (((slope, x, offset), "affine"), ((limits, x, 250.0), "position_bounds")):
        shape = (n,) if name == "affine" else (2, n)
        compiled, expected = np.empty(shape), np.empty(shape)
        getattr(_compiled, name)(compiled, *args)
        getattr(reference, name)(expected, *args)
        np.testing.assert_array_equal(compiled, expected)
    bounds = rng.normal(scale=3.0, size=(2, n))
    bounds[0, 1] = np.nan
    compiled, expected = bounds.copy(), bounds.copy()
    _compiled.clamp_bounds(compiled, limits)
    reference.clamp_bounds(expected, limits)
    np.testing.assert_array_equal(compiled, expected)
    assert np.isnan(compiled[0, 1])  # a NaN bound stays for the solver check to report


@pytest.mark.parametrize("n, m", [(1, 0), (5, 1), (12, 3), (40, 6), (30, 20), (35, 17)])
def test_low_rank_minimiser_is_the_least_squares_minimiser_and_matches_the_reference(n, m):
    rng = np.random.default_rng(n + 100 * m)
    e, u = rng.uniform(0.1, 2.0, n), rng.normal(size=n)
    jacobian, v = rng.normal(size=(m, n)), rng.normal(size=m)
    inverse_weights = rng.uniform(1e-3, 1.0, m)
    # The minimiser of 1/2 ||x - u||_E^2 + 1/2 ||J x - v||_W^2 by QR on the stacked rows.
    rows = np.vstack((np.diag(np.sqrt(e)), jacobian / np.sqrt(inverse_weights)[:, None]))
    rhs = np.concatenate((np.sqrt(e) * u, v / np.sqrt(inverse_weights)))
    expected = np.linalg.lstsq(rows, rhs, rcond=None)[0]
    wide, tight = np.full(n, 1e3), np.abs(expected).min() / 2
    for implementation in (_compiled, reference):
        x = np.empty(n)
        assert implementation.low_rank_minimiser(
            x, e, u, jacobian, inverse_weights, v, -wide, wide) == 1
        np.testing.assert_allclose(x, expected, rtol=0, atol=1e-11)
        assert implementation.low_rank_minimiser(
            x, e, u, jacobian, inverse_weights, v, np.full(n, -tight), np.full(n, tight)) == 0
        np.testing.assert_allclose(x, expected, rtol=0, atol=1e-11)


def test_low_rank_minimiser_reads_a_strided_jacobian_as_its_contiguous_copy():
    # The compiled kernel copies J's rows (any strides) before its Gram products.
    rng = np.random.default_rng(7)
    n, m = 35, 17
    e, u, v = rng.uniform(0.1, 2.0, n), rng.normal(size=n), rng.normal(size=m)
    inverse_weights = rng.uniform(1e-3, 1.0, m)
    strided = np.asfortranarray(rng.normal(size=(2 * m, n)))[::2]
    wide = np.full(n, 1e3)
    expected, x = np.empty(n), np.empty(n)
    assert reference.low_rank_minimiser(
        expected, e, u, np.ascontiguousarray(strided), inverse_weights, v, -wide, wide) == 1
    assert _compiled.low_rank_minimiser(x, e, u, strided, inverse_weights, v, -wide, wide) == 1
    np.testing.assert_allclose(x, expected, rtol=0, atol=1e-12)


def test_low_rank_minimiser_refuses_what_has_no_minimiser_and_leaves_x():
    rng = np.random.default_rng(4)
    e, u, jacobian, v = np.ones(6), np.zeros(6), rng.normal(size=(2, 6)), np.ones(2)
    box = (np.full(6, -10.0), np.full(6, 10.0))
    bad_weights = np.array([-100.0, 1.0])  # J J^T - 100: not positive definite
    zero_e = np.array([0.0, 1, 1, 1, 1, 1])
    nan_v = np.array([np.nan, 1.0])
    # Two rows on one free joint through a 1e-9 diagonal: J E^-1 J^T + 1e-9 I has rank 1 and
    # a pivot 1e-9 of the largest; x would lose ~1e-7 by cancellation.
    one_column = np.zeros((2, 6))
    one_column[:, 0] = [1.0, 2.0]
    for implementation in (_compiled, reference):
        for args in ((e, u, jacobian, bad_weights, v), (zero_e, u, jacobian, np.ones(2), v),
                     (e, u, one_column, np.full(2, 1e-9), v)):
            x = np.full(6, 7.0)
            assert implementation.low_rank_minimiser(x, *args, *box) == -1
            np.testing.assert_array_equal(x, 7.0)
        x = np.empty(6)
        assert implementation.low_rank_minimiser(x, e, u, jacobian, np.ones(2), nan_v, *box) == -1


def viable_table(lower, upper, vmax, amax, dt):
    """The table (9, n) of kernels.viable_bounds for a step of dt s, row by row as its
    docstring defines it."""
    sides = np.vstack((upper, -lower))
    return np.vstack((
        np.where(np.isfinite(sides), sides, 0.0) / dt**2,
        np.where(np.isfinite(sides), -np.inf, np.inf),
        2.0 / amax,
        np.where(np.isfinite(amax), amax / 2.0, 0.0),
        np.isfinite(amax).astype(float),
        vmax / dt,
        amax,
    ))


def random_joints(rng, n):
    """Limits with infinite entries mixed in, and states inside, beyond and far beyond them."""
    lower = rng.uniform(-2.0, 1.0, n)
    upper = lower + rng.uniform(1e-3, 3.0, n)
    lower[rng.random(n) < 0.2], upper[rng.random(n) < 0.2] = -np.inf, np.inf
    vmax = np.where(rng.random(n) < 0.25, np.inf, rng.uniform(0.05, 3.0, n))
    amax = np.where(rng.random(n) < 0.25, np.inf, rng.uniform(0.5, 80.0, n))
    low, high = np.where(np.isfinite(lower), lower, -3.0), np.where(np.isfinite(upper), upper, 3.0)
    q = rng.uniform(low - 0.2, high + 0.2)
    qdot = rng.uniform(-5.0, 5.0, n) * rng.choice([1.0, 0.01, 0.0], n)
    return (lower, upper, vmax, amax), q, qdot


def both_viable_bounds(q, qdot, table, dt):
    """Return (out, empty, count) of the compiled kernel and of the reference, each."""
    results = []
    for implementation in (_compiled, reference):
        out, empty = np.full((2, q.size), 7.0), np.full(q.size, 7.0)
        count = implementation.viable_bounds(out, empty, q, qdot, table, dt)
        results.append((out, empty, count))
    return results


@pytest.mark.parametrize("seed", range(8))
def test_viable_bounds_equals_the_reference_bit_for_bit(seed):
    """Random limits (some infinite), states inside and outside V, several step lengths:
    the same bounds to the last bit (signed zeros included), flags and count."""
    rng = np.random.default_rng(seed)
    empty_boxes = 0
    for _ in range(200):
        n = int(rng.integers(1, 10))
        limits, q, qdot = random_joints(rng, n)
        dt = float(rng.choice([1e-3, 4e-3, 0.02, rng.uniform(1e-5, 0.2)]))
        table = viable_table(*limits, dt)
        with np.errstate(all="raise"):  # the formula meets no invalid operation on inf limits
            (out, empty, count), expected = both_viable_bounds(q, qdot, table, dt)
        np.testing.assert_array_equal(out, expected[0])
        np.testing.assert_array_equal(np.signbit(out), np.signbit(expected[0]))
        np.testing.assert_array_equal(empty, expected[1])
        assert count == expected[2] == int(empty.sum()) and set(np.unique(empty)) <= {0.0, 1.0}
        assert not np.isnan(out).any()
        empty_boxes += count
    assert empty_boxes > 100  # the non-viable branch ran, not only the box


def flips(predicate, low, high):
    """Return x in [low, high] (floats) where predicate(x) changes, to the last ulp."""
    assert predicate(low) != predicate(high)
    while np.nextafter(low, high) != high:
        middle = 0.5 * (low + high)
        if middle in (low, high):
            break
        if predicate(middle) == predicate(low):
            low = middle
        else:
            high = middle
    return high


@pytest.mark.parametrize("amax", [5.0, math.inf])
def test_viable_bounds_agrees_with_the_reference_at_the_edges_of_an_empty_box(amax):
    """Past the upper limit at rest the box empties at one position, and is reported beyond
    the gap tolerance at another: the two agree on 50 ulps either side of each."""
    lower, upper, vmax, dt = np.array([-1.0]), np.array([1.0]), np.array([0.1]), 1e-3
    table = viable_table(lower, upper, vmax, np.array([amax]), dt)
    qdot = np.array([0.0])

    def result(x, which):
        out, empty = np.empty((2, 1)), np.empty(1)
        count = reference.viable_bounds(out, empty, np.array([x]), qdot, table, dt)
        return out[0, 0] == out[1, 0] if which == "equal" else count == 1

    for which in ("equal", "reported"):
        edge = flips(lambda x, which=which: result(x, which), 1.0, 1.1)
        x = edge
        for _ in range(50):
            x = np.nextafter(x, 0.0)
        for _ in range(100):
            (out, empty, count), expected = both_viable_bounds(np.array([x]), qdot, table, dt)
            np.testing.assert_array_equal(out, expected[0])
            assert count == expected[2] and empty[0] == expected[1][0]
            x = np.nextafter(x, 2.0)


def test_viable_bounds_reads_strided_and_reversed_arrays():
    rng = np.random.default_rng(11)
    limits, q, qdot = random_joints(rng, 6)
    table = viable_table(*limits, 2e-3)
    expected = both_viable_bounds(q, qdot, table, 2e-3)[1]
    wide_q, wide_table = np.zeros(12), np.zeros((9, 12))
    wide_q[::2], wide_table[:, ::2] = q, table
    out = np.zeros((2, 12))[:, ::-2]
    empty = np.zeros(6)
    count = _compiled.viable_bounds(out, empty, wide_q[::2], qdot[::-1].copy()[::-1],
                                    np.asfortranarray(wide_table[:, ::2]), 2e-3)
    np.testing.assert_array_equal(out, expected[0])
    np.testing.assert_array_equal(empty, expected[1])
    assert count == expected[2]


def strided(array: np.ndarray, layout: str) -> np.ndarray:
    """Return a copy of array laid out as "C", "F", "strided" (every other element of a wider
    array) or "reversed" (negative strides), equal to it."""
    if layout == "F":
        return np.array(array, order="F")  # a copy, even of a vector
    if layout == "strided":
        wide = np.zeros(tuple(2 * s for s in array.shape))
        view = wide[(slice(None, None, 2),) * array.ndim]
        view[...] = array
        return view
    if layout == "reversed":
        flipped = (slice(None, None, -1),) * array.ndim
        return array[flipped].copy()[flipped]
    return array.copy()


LAYOUTS = ["C", "F", "strided", "reversed"]
ACCELERATION_AXES = [(0, 1, 3), (0, 1, 2), (1, 1, 2), (0, 2, 2), (2, 1, 1), (1, 1, 1)]


def acceleration_inputs(rng: np.random.Generator, n: int, m: int, layout: str) -> dict:
    """Random arguments of the acceleration kernels (m gains of each kind), laid out."""
    values = {
        "frame_jacobian": rng.normal(size=(6, n)), "qdot": rng.normal(size=n),
        "position": rng.normal(size=3), "rotation": exp3(rng.normal(size=3)),
        "target_position": rng.normal(size=3), "target_rotation": exp3(rng.normal(size=3)),
        "target_velocity": rng.normal(size=6), "target_acceleration": rng.normal(size=6),
        "drift": rng.normal(size=6), "kp": rng.uniform(0.0, 1e4, m), "kd": rng.uniform(0.0, 200, m),
    }
    return {name: strided(value, layout) for name, value in values.items()}


@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize(("start", "step", "m"), ACCELERATION_AXES)
def test_position_acceleration_is_the_clik_acceleration_of_the_axes(start, step, m, layout):
    rng = np.random.default_rng(start + 3 * step + 7 * m)
    for n in (0, 1, 3, 7, 12):
        x = acceleration_inputs(rng, n, m, layout)
        args = (x["frame_jacobian"], x["qdot"], x["position"], x["target_position"],
                x["target_velocity"][:3], x["target_acceleration"][:3], x["drift"], x["kp"],
                x["kd"], start, step)
        compiled, expected = np.full(m, np.nan), np.full(m, np.nan)
        _compiled.position_acceleration(compiled, *args)
        reference.position_acceleration(expected, *args)
        np.testing.assert_allclose(compiled, expected, rtol=1e-13, atol=1e-12)
        axes = list(range(start, 3, step))[:m]
        formula = (x["target_acceleration"][axes]
                   + x["kd"] * (x["target_velocity"][axes] - x["frame_jacobian"][axes] @ x["qdot"])
                   + x["kp"] * (x["target_position"][axes] - x["position"][axes])
                   - x["drift"][axes])
        np.testing.assert_allclose(compiled, formula, rtol=1e-12, atol=1e-10)


# Relative rotations R_d R^T across (0, pi), where log3 changes formula included.
RELATIVE_ANGLES = [1e-9, 1e-5, 0.3, 2.0, np.arccos(-0.99) - 1e-9, np.arccos(-0.99) + 1e-9,
                   np.pi - 1e-4, np.pi - 0.05]


@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize("angle", RELATIVE_ANGLES)
def test_pose_acceleration_is_the_clik_acceleration_with_the_log_error(angle, layout):
    rng = np.random.default_rng(int(1e3 * angle))
    for n in (0, 4, 7):
        x = acceleration_inputs(rng, n, 6, "C")
        axis = rng.normal(size=3)
        x["target_rotation"] = exp3(angle * axis / np.linalg.norm(axis)) @ x["rotation"]
        x = {name: strided(value, layout) for name, value in x.items()}
        args = (x["frame_jacobian"], x["qdot"], x["position"], x["rotation"],
                x["target_position"], x["target_rotation"], x["target_velocity"],
                x["target_acceleration"], x["drift"], x["kp"], x["kd"])
        compiled, expected = np.full(6, np.nan), np.full(6, np.nan)
        _compiled.pose_acceleration(compiled, *args)
        reference.pose_acceleration(expected, *args)
        # Within the conditioning of log3 near pi (see the log3 test): kp 1e4 times 1e-12.
        tolerance = 1e-10 if angle < np.pi - 0.1 else 1e-8
        np.testing.assert_allclose(compiled, expected, rtol=1e-13, atol=tolerance)
        error = np.r_[x["target_position"] - x["position"],
                      log3(x["target_rotation"] @ x["rotation"].T)]
        formula = (x["target_acceleration"]
                   + x["kd"] * (x["target_velocity"] - x["frame_jacobian"] @ x["qdot"])
                   + x["kp"] * error - x["drift"])
        np.testing.assert_allclose(compiled, formula, rtol=1e-12, atol=tolerance)


def cross_sum_drift(jacobian: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """Jdot qdot of a serial chain by the double sum over joint pairs (the kinematic Hessian
    contracted twice with qdot): sum_{i<j} w_i x (v_j, w_j) + sum_{i>=j} w_j x v_i, rates."""
    n = qdot.size
    v, w = jacobian[:3] * qdot, jacobian[3:] * qdot
    out = np.zeros(6)
    for i in range(n):
        for j in range(n):
            if i < j:
                out[:3] += np.cross(w[:, i], v[:, j])
                out[3:] += np.cross(w[:, i], w[:, j])
            else:
                out[:3] += np.cross(w[:, j], v[:, i])
    return out


@pytest.mark.parametrize("layout", LAYOUTS)
def test_serial_drift_is_serial_drifts_numpy_closed_form(layout):
    rng = np.random.default_rng(LAYOUTS.index(layout))
    for n in (0, 1, 2, 3, 7, 12, 30):
        for _ in range(5):
            jacobian, qdot = rng.normal(size=(6, n)), rng.normal(scale=2.0, size=n)
            jacobian[3:, rng.random(n) < 0.2] = 0.0  # prismatic joints: no angular column
            expected = np.full(6, np.nan)
            SerialDrift(n)(jacobian, qdot, expected)
            scale = 1.0 + np.abs(jacobian).sum() * np.abs(qdot).sum() ** 2
            for implementation in (_compiled, reference):
                out = np.full(6, np.nan)
                implementation.serial_drift(out, strided(jacobian, layout), strided(qdot, layout))
                np.testing.assert_allclose(out, expected, rtol=0.0, atol=1e-14 * scale)
            np.testing.assert_allclose(out, cross_sum_drift(jacobian, qdot), rtol=0.0,
                                       atol=1e-13 * scale)


@pytest.mark.parametrize("layout", LAYOUTS)
def test_hold_step_is_the_zero_order_hold_bit_for_bit(layout):
    rng = np.random.default_rng(5 + LAYOUTS.index(layout))
    for n in (0, 1, 7, 20):
        q, qdot, qddot = rng.normal(size=n), rng.normal(size=n), rng.normal(scale=50.0, size=n)
        for dt in (1e-3, 0.01, 0.37):
            # What Configuration.integrate_acceleration did in numpy: q moves at the step's
            # mean velocity qdot + dt/2 qddot, qdot gains dt qddot.
            expected_q = q + (qdot + (0.5 * dt) * qddot) * dt
            expected_qdot = qdot + dt * qddot
            for implementation in (_compiled, reference):
                q_out, qdot_out = strided(q, layout), strided(qdot, layout)
                assert implementation.hold_step(q_out, qdot_out, strided(qddot, layout), dt)
                np.testing.assert_array_equal(q_out, expected_q)
                np.testing.assert_array_equal(qdot_out, expected_qdot)


@pytest.mark.parametrize("kernel", [_compiled, reference], ids=["compiled", "reference"])
def test_hold_step_refuses_what_would_not_be_finite_and_leaves_the_state(kernel):
    q, qdot = np.array([0.1, 0.2, 0.3]), np.array([1.0, -1.0, 1e300])
    cases = [
        (np.array([0.0, np.nan, 0.0]), 0.01),  # a NaN acceleration
        (np.array([np.inf, 0.0, 0.0]), 0.01),
        (np.array([0.0, 0.0, 1e308]), 10.0),  # finite, but qdot + dt qddot overflows
        (np.zeros(3), np.inf),
        (np.zeros(3), np.nan),
    ]
    for qddot, dt in cases:
        q_out, qdot_out = q.copy(), qdot.copy()
        assert kernel.hold_step(q_out, qdot_out, qddot, dt) is False
        np.testing.assert_array_equal(q_out, q)
        np.testing.assert_array_equal(qdot_out, qdot)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_clip_finite_and_euler_step_refuse_non_finite_vectors_and_leave_them(bad):
    lower, upper = -np.ones(4), np.ones(4)
    for implementation in (_compiled, reference):
        x = np.array([0.5, -3.0, 2.0, bad])
        before = x.copy()
        assert implementation.clip_finite(x, lower, upper) is False
        np.testing.assert_array_equal(x, before)
        q = np.zeros(4)
        assert implementation.euler_step(q, x, 0.1) is False
        np.testing.assert_array_equal(q, 0.0)


def test_clip_finite_and_euler_step_match_the_reference_on_finite_vectors():
    x = np.array([0.5, -3.0, 2.0, 1.0])
    lower, upper = -np.ones(4), np.array([1.0, 1.0, 1.0, np.inf])
    compiled, expected = x.copy(), x.copy()
    assert _compiled.clip_finite(compiled, lower, upper) is True
    assert reference.clip_finite(expected, lower, upper) is True
    np.testing.assert_array_equal(compiled, [0.5, -1.0, 1.0, 1.0])
    np.testing.assert_array_equal(compiled, expected)
    q_compiled, q_expected = np.ones(4), np.ones(4)
    assert _compiled.euler_step(q_compiled, x, 0.01) is True
    assert reference.euler_step(q_expected, x, 0.01) is True
    np.testing.assert_array_equal(q_compiled, q_expected)


@pytest.mark.parametrize("seed", range(10))
def test_dh_kinematics_matches_the_reference_with_revolute_and_prismatic_joints(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 9))
    table = np.column_stack((
        rng.uniform(-np.pi, np.pi, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n),
        rng.uniform(-np.pi, np.pi, n), (rng.random(n) < 0.3).astype(float),
    ))
    q, tool = rng.uniform(-np.pi, np.pi, n), rng.normal(size=3)
    outputs = []
    for implementation in (_compiled, reference):
        position, rotation, jacobian = np.empty(3), np.empty((3, 3)), np.empty((6, n))
        implementation.dh_kinematics(position, rotation, jacobian, q, table, tool)
        outputs.append((position, rotation, jacobian))
    for compiled, expected in zip(*outputs, strict=True):
        np.testing.assert_allclose(compiled, expected, rtol=0.0, atol=1e-13)


NO_ROWS = {n: (np.empty((0, n)), np.empty(0)) for n in (2, 3)}


def polish_args(qp, x):
    n = qp.q.size
    lower = np.full(n, -np.inf) if qp.lb is None else qp.lb
    upper = np.full(n, np.inf) if qp.ub is None else qp.ub
    rows, values = (np.empty((0, n)), np.empty(0)) if qp.A is None else (qp.A, qp.b)
    ineq, rhs = (np.empty((0, n)), np.empty(0)) if qp.G is None else (qp.G, qp.h)
    return x, qp.P, qp.q, ineq, rhs, rows, values, lower, upper, 1e-4, 1e-9, 1e-9


@pytest.mark.parametrize("n_ineq", [0, 2, 6], ids=["box", "2-rows", "6-rows"])
@pytest.mark.parametrize("n_eq", [0, 1, 2])
def test_polish_qp_finds_the_exact_optimum_from_rough_solutions(n_eq, n_ineq):
    rng = np.random.default_rng(21 + n_eq + 10 * n_ineq)
    certified = 0
    for _ in range(200):
        qp = random_qp(rng, n_ineq=n_ineq, n_eq=n_eq, box=True)
        exact = reference_solve(qp)
        rough = exact + 1e-6 * rng.standard_normal(exact.size)
        out = np.empty(exact.size)
        ok = _compiled.polish_qp(out, *polish_args(qp, rough))
        general = polish_rounds(rough, qp.P, qp.q, (qp.G, qp.h, qp.A, qp.b, qp.lb, qp.ub))
        if ok:
            certified += 1
            np.testing.assert_allclose(out, exact, rtol=0.0, atol=1e-10)
        if ok and general is not None:
            np.testing.assert_allclose(out, general, rtol=0.0, atol=1e-10)
    assert certified >= 195


def test_polish_qp_adds_a_missed_bound_and_drops_a_wrong_one():
    P, q = np.eye(2), np.array([-0.5, -2.0])  # optimum (0.5, 1) under x <= 1
    lower, upper = np.array([0.0, -np.inf]), np.array([1.0, 1.0])
    out = np.empty(2)
    # Starts with x0 wrongly at its upper bound and x1 free, whose free optimum (2) is beyond
    # its upper bound.
    start = np.array([1.0, 0.0])
    assert _compiled.polish_qp(out, start, P, q, *NO_ROWS[2], *NO_ROWS[2], lower, upper, 1e-3,
                              1e-9, 1e-9)
    np.testing.assert_allclose(out, [0.5, 1.0], atol=1e-15)


def test_polish_qp_fixes_a_variable_whose_bounds_are_equal():
    P, q = np.eye(3), np.array([1.0, -1.0, 0.3])
    lower, upper = np.array([-1.0, 0.2, -1.0]), np.array([1.0, 0.2, 1.0])
    out = np.empty(3)
    assert _compiled.polish_qp(out, np.array([-1.0, 0.2, -0.3]), P, q, *NO_ROWS[3], *NO_ROWS[3],
                              lower, upper, 1e-4, 1e-9, 1e-9)
    np.testing.assert_allclose(out, [-1.0, 0.2, -0.3], atol=1e-15)


def test_polish_qp_refuses_a_free_block_that_is_not_positive_definite():
    P, q = np.diag([1.0, -1.0]), np.zeros(2)
    out = np.full(2, 7.0)
    inf = np.full(2, np.inf)
    assert _compiled.polish_qp(
        out, np.zeros(2), P, q, *NO_ROWS[2], *NO_ROWS[2], -inf, inf, 1e-4, 1e-9, 1e-9
    ) is False


@pytest.mark.parametrize(
    ("call", "error", "message"),
    [
        (lambda: _compiled.log3(np.empty(3), np.eye(3, dtype=np.float32)), TypeError,
         "rotation must have dtype float64"),
        (lambda: _compiled.log3(np.empty(4), np.eye(3)), ValueError, r"out must have shape \(3,\)"),
        (lambda: _compiled.log3(np.empty(3)[::-1].copy(), np.eye(2)), ValueError,
         r"rotation must have shape \(3, 3\)"),
        (lambda: _compiled.log3([0.0, 0.0, 0.0], np.eye(3)), TypeError, "out must be a writable"),
        (lambda: _compiled.affine(np.empty(3), np.empty(3), np.empty(2), np.empty(3)), ValueError,
         r"x must have shape \(3,\)"),
        (lambda: _compiled.normal_equations(np.empty((7, 7)), np.empty(7), np.empty((6, 6)),
                                            np.empty(6), 1.0, False), ValueError,
         r"jacobian must have shape \(6, 7\)"),
        (lambda: _compiled.position_bounds(np.empty((2, 3)), np.empty((2, 3)), np.empty(3), "x"),
         TypeError, "scale must be a real number"),
        (lambda: _compiled.euler_step(np.empty(3), np.empty(3)), TypeError, "takes 3 arguments"),
        (lambda: _compiled.clamp_bounds(np.empty(3), np.empty((2, 3))), ValueError,
         r"bounds must have shape \(2, n\)"),
        (lambda: _compiled.dh_kinematics(np.empty(3), np.empty((3, 3)), np.empty((6, 2)),
                                         np.empty(2), np.empty((2, 4)), np.empty(3)), ValueError,
         r"table must have shape \(2, 5\)"),
    ],
)
def test_kernels_reject_bad_arguments_by_name(call, error, message):
    with pytest.raises(error, match=message):
        call()


def test_read_only_outputs_are_refused_and_left_unchanged():
    out = np.zeros(3)
    out.flags.writeable = False
    with pytest.raises(TypeError, match="out must be a writable"):
        _compiled.log3(out, np.eye(3))
    np.testing.assert_array_equal(out, 0.0)


@pytest.mark.parametrize(
    ("file_name", "method"),
    [
        ("panda_pose.toml", "WQP OM A + bounds"),
        ("panda_position.toml", "HQP OM A + bounds"),
        ("xarm7_pose.toml", "WQP repeatable + bounds"),
        ("paper_planar3.toml", "WQP OM A + bounds"),
        ("paper_spatial4.toml", "OM B p=6"),
    ],
)
def test_a_run_with_compiled_kernels_equals_the_numpy_reference_run(
    file_name, method, monkeypatch
):
    assert_reference_run_equal(file_name, method, 0.5, monkeypatch)


def assert_reference_run_equal(file_name, method, duration, monkeypatch):
    """Run a row of a scenario file for `duration` s with the compiled kernels, then with the
    numpy reference ones: the same joint path to 1e-10 rad and errors to 1e-12 m."""
    scenario = load_scenario(TASKS / file_name)
    scenario = replace(scenario, duration=duration)
    spec = next(s for s in scenario.methods if s.name == method)
    fast, _ = run_method(scenario, spec, "daqp")
    for name in KERNEL_NAMES:
        monkeypatch.setattr(kernels, name, getattr(reference, name))
    slow, _ = run_method(scenario, spec, "daqp")
    np.testing.assert_allclose(fast.q, slow.q, rtol=0.0, atol=1e-10)
    np.testing.assert_allclose(fast.position_error, slow.position_error, rtol=0.0, atol=1e-12)


@pytest.mark.parametrize(
    ("file_name", "method"),
    [
        ("panda_pose.toml", "acc WQP OM A + bounds"),
        ("paper_planar3.toml", "acc WQP OM A + bounds"),
        ("paper_spatial4.toml", "acc PG OM A"),
    ],
)
def test_an_acceleration_level_run_with_compiled_kernels_equals_the_numpy_reference_run(
    file_name, method, monkeypatch
):
    assert_reference_run_equal(file_name, method, 0.3, monkeypatch)


def test_without_the_compiled_module_the_numpy_kernels_run_and_say_so():
    # A fresh interpreter in which importing the C module fails, as after a build without a
    # compiler: clikqp must warn, report it, and still run a step with the numpy kernels.
    script = """
import importlib.abc, sys, warnings

class NoCompiledKernels(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name == "clikqp.kernels._compiled":
            raise ImportError("no C compiler at install")
        return None

sys.meta_path.insert(0, NoCompiledKernels())
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    from clikqp import kernels
assert not kernels.COMPILED
assert any(issubclass(w.category, RuntimeWarning) and "numpy reference kernels" in str(w.message)
           for w in caught), [str(w.message) for w in caught]
assert "no C compiler at install" in kernels.describe()
import numpy as np
q = np.zeros(3)
assert kernels.euler_step(q, np.ones(3), 0.5) and q.tolist() == [0.5, 0.5, 0.5]
print("ok")
"""
    result = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=False
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "ok"


# --- argument safety: both implementations refuse the same calls with the same types --------

IMPLEMENTATIONS = pytest.mark.parametrize("kernel", [_compiled, reference],
                                          ids=["compiled", "reference"])
AXIS_ARGS = (np.zeros(3), np.zeros(3), np.zeros(3))


@IMPLEMENTATIONS
@pytest.mark.parametrize("step", [2**62, -(2**62), 2**31, sys.maxsize, -sys.maxsize - 1])
def test_axis_velocity_refuses_huge_steps_without_overflowing(kernel, step):
    with pytest.raises(ValueError, match="do not index a 3-vector"):
        kernel.axis_velocity(np.empty(2), *AXIS_ARGS, np.ones(2), 0, step)


@IMPLEMENTATIONS
@pytest.mark.parametrize("value", [sys.maxsize + 1, 2**64, -(2**70)])
def test_integers_beyond_ssize_t_raise_overflow_error(kernel, value):
    with pytest.raises(OverflowError, match="start"):
        kernel.axis_velocity(np.empty(1), *AXIS_ARGS, np.ones(1), value, 1)
    with pytest.raises(OverflowError, match="n"):
        kernel.qp_check((value, 0, 0, 0, 0), np.eye(1), np.zeros(1), *[None] * 6)


@IMPLEMENTATIONS
@pytest.mark.parametrize("value", [1.0, "1", None, [1]])
def test_integer_arguments_must_be_integers(kernel, value):
    with pytest.raises(TypeError, match="step must be an integer"):
        kernel.axis_velocity(np.empty(1), *AXIS_ARGS, np.ones(1), 0, value)


@IMPLEMENTATIONS
def test_reals_too_large_for_a_float64_raise_overflow_error(kernel):
    with pytest.raises(OverflowError, match="dt"):
        kernel.euler_step(np.zeros(2), np.ones(2), 2**1100)


@IMPLEMENTATIONS
def test_a_zero_size_matrix_is_not_taken_for_a_vector(kernel):
    empty = np.empty(0)
    with pytest.raises(ValueError, match="P must have shape"):
        kernel.polish_qp(empty.copy(), empty, empty, empty, np.empty((0, 0)), empty,
                         np.empty((0, 0)), empty, empty, empty, 1e-4, 1e-9, 1e-9)
    assert kernel.polish_qp(empty.copy(), empty, np.empty((0, 0)), empty, np.empty((0, 0)),
                            empty, np.empty((0, 0)), empty, empty, empty, 1e-4, 1e-9,
                            1e-9) is True


@IMPLEMENTATIONS
def test_outputs_overlapping_their_inputs_are_refused(kernel):
    buffer = np.arange(8.0)
    with pytest.raises(ValueError, match="out must not overlap x"):
        kernel.affine(buffer[1:5], np.ones(4), buffer[:4], np.zeros(4))
    with pytest.raises(ValueError, match="linear must not overlap velocity"):
        kernel.normal_equations(np.zeros((2, 2)), buffer[:2], np.ones((2, 2)), buffer[1:3], 1.0,
                                False)
    np.testing.assert_array_equal(buffer, np.arange(8.0))


@IMPLEMENTATIONS
def test_misaligned_arrays_are_refused(kernel):
    misaligned = np.zeros(8 * 3 + 1, dtype=np.uint8)[1:].view(np.float64)
    assert not misaligned.flags.aligned
    with pytest.raises(ValueError, match="aligned"):
        kernel.clip_finite(misaligned, -np.ones(3), np.ones(3))


@IMPLEMENTATIONS
def test_negative_strides_and_transposes_are_read_correctly(kernel):
    rng = np.random.default_rng(4)
    jacobian = rng.normal(size=(5, 3))[::-2].T.copy().T  # (3, 3) from a reversed stride view
    velocity = rng.normal(size=6)[::-2]
    hessian, linear = np.zeros((3, 3)), np.zeros(3)
    kernel.normal_equations(hessian, linear, jacobian, velocity, 2.0, False)
    np.testing.assert_allclose(hessian, 2.0 * jacobian.T @ jacobian, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(linear, -2.0 * jacobian.T @ velocity, rtol=1e-13, atol=1e-13)


@IMPLEMENTATIONS
def test_the_acceleration_kernels_refuse_bad_arguments_by_name(kernel):
    qdot, jacobian, v3, v6, r = np.zeros(4), np.zeros((6, 4)), np.zeros(3), np.zeros(6), np.eye(3)
    pose = (jacobian, qdot, v3, r, v3, r, v6, v6, v6, np.ones(6), np.ones(6))
    buffer = np.zeros(8)
    cases = [
        (lambda: kernel.position_acceleration(np.empty(2), np.zeros((3, 4)), qdot, v3, v3, v3,
                                              v3, v6, np.ones(2), np.ones(2), 0, 1),
         ValueError, r"frame_jacobian must have shape \(6, 4\)"),
        (lambda: kernel.position_acceleration(np.empty(2), jacobian, qdot, v3, v3, v3, v3, v6,
                                              np.ones(2), np.ones(2), 1, 2),
         ValueError, "do not index a 3-vector"),
        (lambda: kernel.position_acceleration(np.empty(2), jacobian, qdot, v3, v3, v3, v3,
                                              v3, np.ones(2), np.ones(2), 0, 1),
         ValueError, r"drift must have shape \(6,\)"),
        (lambda: kernel.position_acceleration(v3, jacobian, qdot, v3, v3, v3, v3, v6, v3, v3,
                                              0, 1.0),
         TypeError, "step must be an integer"),
        (lambda: kernel.position_acceleration(buffer[:3], jacobian, qdot, buffer[2:5], v3, v3,
                                              v3, v6, v3, v3, 0, 1),
         ValueError, "out must not overlap position"),
        (lambda: kernel.pose_acceleration(np.empty(6), *pose[:3], r.astype(np.float32),
                                          *pose[4:]),
         TypeError, "rotation must have dtype float64"),
        (lambda: kernel.pose_acceleration(np.empty(6), *pose[:-1], np.ones(3)),
         ValueError, r"kd must have shape \(6,\)"),
        (lambda: kernel.pose_acceleration(v6, *pose[:6], v6, v6, v6, v6, v6),
         ValueError, "out must not overlap"),
        (lambda: kernel.serial_drift(np.empty(6), np.zeros((6, 3)), qdot),
         ValueError, r"jacobian must have shape \(6, 4\)"),
        (lambda: kernel.serial_drift(np.empty(3), jacobian, qdot),
         ValueError, r"out must have shape \(6,\)"),
        (lambda: kernel.serial_drift(buffer[:6], jacobian, buffer[2:6]),
         ValueError, "out must not overlap qdot"),
        (lambda: kernel.hold_step(buffer[:4], buffer[3:7], qdot, 0.1),
         ValueError, "q must not overlap qdot"),
        (lambda: kernel.hold_step(np.zeros(4), np.zeros(3), qdot, 0.1),
         ValueError, r"qdot must have shape \(4,\)"),
        (lambda: kernel.hold_step(np.zeros(4), np.zeros(4), qdot, "0.1"),
         TypeError, "dt must be a real number"),
    ]
    for call, error, message in cases:
        with pytest.raises(error, match=message):
            call()
    np.testing.assert_array_equal(buffer, 0.0)
    frozen = np.zeros(4)
    frozen.flags.writeable = False
    with pytest.raises(TypeError, match="qdot must be a writable"):
        kernel.hold_step(np.zeros(4), frozen, np.ones(4), 0.1)


@IMPLEMENTATIONS
@pytest.mark.parametrize("dt", [0.0, -1e-3, math.inf, math.nan])
def test_viable_bounds_refuses_a_step_that_is_not_positive_and_finite(kernel, dt):
    out, empty = np.zeros((2, 2)), np.zeros(2)
    with pytest.raises(ValueError, match="dt must be a positive finite number"):
        kernel.viable_bounds(out, empty, np.zeros(2), np.zeros(2), np.zeros((9, 2)), dt)
    np.testing.assert_array_equal(out, 0.0)


@IMPLEMENTATIONS
def test_viable_bounds_refuses_overlapping_outputs_and_a_wrong_table(kernel):
    buffer = np.zeros(6)
    with pytest.raises(ValueError, match="out must not overlap empty"):
        kernel.viable_bounds(buffer[:4].reshape(2, 2), buffer[3:5], np.zeros(2), np.zeros(2),
                             np.zeros((9, 2)), 1e-3)
    with pytest.raises(ValueError, match=r"table must have shape \(9, 2\)"):
        kernel.viable_bounds(np.zeros((2, 2)), np.zeros(2), np.zeros(2), np.zeros(2),
                             np.zeros((8, 2)), 1e-3)


def test_the_stale_build_check_knows_every_kernel():
    import inspect
    import re

    source = inspect.getsource(kernels)
    assigned = set(re.findall(r"^(\w+) = _implementation\.\1$", source, re.M))
    assert assigned == set(kernels._KERNEL_NAMES)
    for name in assigned:
        assert callable(getattr(kernels.reference, name)), name


def test_pose_target_checks_and_copies_as_the_reference_does():
    """pose_target copies a finite target whose rotation passes the orthonormality residual
    (tasks.base.rotation_residual's formula) and refuses anything else untouched, in both
    implementations; strided inputs are read as they are."""
    from clikqp.tasks.base import ROTATION_TOLERANCE, rotation_residual

    rng = np.random.default_rng(11)
    for k in range(200):
        rotation = exp3(rng.normal(size=3))
        if k % 4 == 1:  # near the tolerance, either side
            rotation = rotation + rng.choice([0.2, 5.0]) * ROTATION_TOLERANCE * rng.normal(
                size=(3, 3)) / 3
        elif k % 4 == 2:
            rotation = rotation * np.array([1.0, 1.0, -1.0])  # a reflection
        transform = np.zeros((4, 4))
        transform[:3, :3], transform[:3, 3] = rotation, rng.normal(size=3)
        twist, acceleration = rng.normal(size=6), rng.normal(size=6)
        if k % 7 == 3:
            twist[k % 6] = [np.nan, np.inf, -np.inf][k % 3]
        results = []
        for implementation in (_compiled, reference):
            outs = [np.full(3, 7.0), np.full((3, 3), 7.0), np.full(6, 7.0), np.full(6, 7.0)]
            done = implementation.pose_target(*outs, transform[:3, 3], transform[:3, :3], twist,
                                              acceleration, ROTATION_TOLERANCE)
            results.append((done, outs))
        expected = bool(np.isfinite(twist).all()
                        and rotation_residual(rotation) <= ROTATION_TOLERANCE)
        for done, outs in results:
            assert done is expected
            if done:
                for out, value in zip(outs, (transform[:3, 3], rotation, twist, acceleration),
                                      strict=True):
                    np.testing.assert_array_equal(out, value)
            else:
                assert all(np.all(out == 7.0) for out in outs)


def test_pose_target_refuses_overlapping_and_wrong_arguments_with_the_same_errors():
    eye = np.eye(3)
    for implementation in (_compiled, reference):
        position, rotation, twist = np.zeros(3), np.eye(3), np.zeros(6)
        with pytest.raises(ValueError, match="overlap"):
            implementation.pose_target(position, rotation, twist, np.zeros(6), position, eye,
                                       twist, twist, 1e-6)
        with pytest.raises(TypeError):
            implementation.pose_target(position, rotation, twist, np.zeros(6),
                                       [0.0, 0.0, 0.0], eye, np.zeros(6), np.zeros(6), 1e-6)
        with pytest.raises(ValueError):
            implementation.pose_target(position, rotation, twist, np.zeros(6), np.zeros(4),
                                       eye, np.zeros(6), np.zeros(6), 1e-6)
