"""Fuzz driver: every kernel, compiled and numpy reference, on the same hostile arguments.

Run in a subprocess by tests/kernels/test_fuzz.py, so that a kernel that crashes the
interpreter fails that test instead of killing pytest:

    python -m tests.kernels.fuzz_kernels KERNEL [--seed N]

with HYPOTHESIS_PROFILE=ci (default, bounded) or thorough. Each example draws the kernel's
arguments: right or wrong shapes (zero-size included), C, Fortran, strided, reversed,
broadcast or misaligned layouts, dtypes float64, float32, int64, complex, object and bool,
non-arrays, read-only outputs, outputs overlapping inputs, and integer or real arguments from
small values to +-2**31, +-2**62, sys.maxsize and beyond. The compiled kernel and the
reference each get their own copy of the same arguments. Every call must return or raise
TypeError, ValueError or OverflowError (MemoryError is allowed too, never drawn); both must
raise the same type or both return, and then return the same value and write the same
outputs (when the inputs are finite). The last line printed is a JSON summary.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import seed as hypothesis_seed
from hypothesis import strategies as st

from clikqp.kernels import _compiled, reference

ALLOWED = (TypeError, ValueError, OverflowError, MemoryError)
PROFILE_EXAMPLES = {"ci": 120, "thorough": 3000}
for _name, _count in PROFILE_EXAMPLES.items():
    settings.register_profile(
        _name, max_examples=_count, deadline=None, database=None,
        suppress_health_check=list(HealthCheck),
    )

OUT, IN, OPT, REAL, INDEX, FLAG, LAYOUT = "out", "in", "opt", "real", "index", "flag", "layout"
CHAIN, TARGETS = "chain", "targets"  # chain_step's frozen tables and its tuple of targets
Shape = tuple[int | str, ...]


@dataclass(frozen=True)
class Param:
    """One argument of a kernel: its name, kind and (for arrays) shape in the symbols n, m, k."""

    name: str
    kind: str
    shape: Shape = ()


def P(name: str, kind: str, *shape: int | str) -> Param:
    return Param(name, kind, shape)


KERNELS: dict[str, list[Param]] = {
    "log3": [P("out", OUT, 3), P("rotation", IN, 3, 3)],
    "pose_velocity": [
        P("out", OUT, 6), P("position", IN, 3), P("rotation", IN, 3, 3),
        P("target_position", IN, 3), P("target_rotation", IN, 3, 3), P("target_twist", IN, 6),
        P("position_gain", REAL), P("orientation_gain", REAL),
    ],
    "axis_velocity": [
        P("out", OUT, "m"), P("target_velocity", IN, 3), P("target", IN, 3), P("actual", IN, 3),
        P("gains", IN, "m"), P("start", INDEX), P("step", INDEX),
    ],
    "normal_equations": [
        P("hessian", OUT, "n", "n"), P("linear", OUT, "n"), P("jacobian", IN, "m", "n"),
        P("velocity", IN, "m"), P("weight", REAL), P("accumulate", FLAG),
    ],
    "affine": [P("out", OUT, "n"), P("slope", IN, "n"), P("x", IN, "n"), P("offset", IN, "n")],
    "position_bounds": [
        P("bounds", OUT, 2, "n"), P("limits", IN, 2, "n"), P("q", IN, "n"), P("scale", REAL),
    ],
    "clamp_bounds": [P("bounds", OUT, 2, "n"), P("limits", IN, 2, "n")],
    "clip_finite": [P("x", OUT, "n"), P("lower", IN, "n"), P("upper", IN, "n")],
    "euler_step": [P("q", OUT, "n"), P("qdot", IN, "n"), P("dt", REAL)],
    "dh_kinematics": [
        P("position", OUT, 3), P("rotation", OUT, 3, 3), P("jacobian", OUT, 6, "n"),
        P("q", IN, "n"), P("table", IN, "n", 5), P("tool", IN, 3),
    ],
    "polish_qp": [
        P("out", OUT, "n"), P("x", IN, "n"), P("P", IN, "n", "n"), P("q", IN, "n"),
        P("G", IN, "m", "n"), P("h", IN, "m"), P("A", IN, "k", "n"), P("b", IN, "k"),
        P("lower", IN, "n"), P("upper", IN, "n"),
        P("guess_tol", REAL), P("feas_tol", REAL), P("dual_tol", REAL),
    ],
    "low_rank_minimiser": [
        P("x", OUT, "n"), P("e", IN, "n"), P("u", IN, "n"), P("jacobian", IN, "m", "n"),
        P("inverse_weights", IN, "m"), P("v", IN, "m"), P("lower", IN, "n"),
        P("upper", IN, "n"),
    ],
    "viable_bounds": [
        P("out", OUT, 2, "n"), P("empty", OUT, "n"), P("q", IN, "n"), P("qdot", IN, "n"),
        P("table", IN, 9, "n"), P("dt", REAL),
    ],
    "position_acceleration": [
        P("out", OUT, "m"), P("frame_jacobian", IN, 6, "n"), P("qdot", IN, "n"),
        P("position", IN, 3), P("target", IN, 3), P("target_velocity", IN, 3),
        P("target_acceleration", IN, 3), P("drift", IN, 6), P("kp", IN, "m"), P("kd", IN, "m"),
        P("start", INDEX), P("step", INDEX),
    ],
    "pose_acceleration": [
        P("out", OUT, 6), P("frame_jacobian", IN, 6, "n"), P("qdot", IN, "n"),
        P("position", IN, 3), P("rotation", IN, 3, 3), P("target_position", IN, 3),
        P("target_rotation", IN, 3, 3), P("target_twist", IN, 6),
        P("target_acceleration", IN, 6), P("drift", IN, 6), P("kp", IN, 6), P("kd", IN, 6),
    ],
    "serial_drift": [P("out", OUT, 6), P("jacobian", IN, 6, "n"), P("qdot", IN, "n")],
    "pose_target": [
        P("out_position", OUT, 3), P("out_rotation", OUT, 3, 3), P("out_twist", OUT, 6),
        P("out_acceleration", OUT, 6), P("position", IN, 3), P("rotation", IN, 3, 3),
        P("twist", IN, 6), P("acceleration", IN, 6), P("tolerance", REAL),
    ],
    "hold_step": [P("q", OUT, "n"), P("qdot", OUT, "n"), P("qddot", IN, "n"), P("dt", REAL)],
    "chain_step": [
        P("out", OUT, "n5", "n"), P("q", IN, "n"), P("frozen", CHAIN), P("targets", TARGETS),
    ],
    "qp_check": [
        P("layout", LAYOUT), P("P", IN, "n", "n"), P("q", IN, "n"), P("G", OPT, "m", "n"),
        P("h", OPT, "m"), P("A", OPT, "k", "n"), P("b", OPT, "k"), P("lower", OPT, "n"),
        P("upper", OPT, "n"),
    ],
}
# Kernels whose result is defined elementwise or by a fixed formula: on finite inputs the two
# implementations must also agree on the numbers and the returned value (log3, pose_velocity,
# pose_acceleration (the log of the non-rotations drawn here is any of several answers),
# polish_qp, whose numpy definition is the general polish rounds, and low_rank_minimiser,
# whose Cholesky on random indefinite or near-singular matrices may decide either way at the
# edge, are held to each other on meaningful inputs by test_compiled.py).
NUMERIC = {"axis_velocity", "normal_equations", "affine", "position_bounds", "clamp_bounds",
           "clip_finite", "euler_step", "dh_kinematics", "qp_check", "viable_bounds",
           "position_acceleration", "serial_drift", "hold_step", "chain_step", "pose_target"}

HUGE = [2**31, -(2**31), 2**31 - 1, 2**62, -(2**62), sys.maxsize, -sys.maxsize - 1,
        sys.maxsize + 1, -sys.maxsize - 2, 2**64, -(2**64), 2**200]
NOT_NUMBERS = [None, "1", b"2", 1j, [1.0], (2,), object(), np.array([1.0, 2.0])]
INDICES = st.one_of(
    st.integers(-2, 4), st.sampled_from(HUGE),
    st.sampled_from([True, np.int64(1), np.int32(2), np.uint64(2**63), 1.0, np.float64(2.0),
                     *NOT_NUMBERS]),
)
REALS = st.one_of(
    st.floats(-1e3, 1e3), st.sampled_from([0.0, 1e-9, 1e-4, float("nan"), float("inf")]),
    st.integers(-5, 5), st.sampled_from(HUGE), st.sampled_from([2**1100, -(2**1100)]),
    st.sampled_from([np.float64(2.5), np.float32(0.5), np.int64(7), True, *NOT_NUMBERS]),
)
FINITE_REALS = st.one_of(st.floats(-1e3, 1e3), st.sampled_from([1e-4, 1e-9, 0.0, 1, 250]))
FLAGS = st.sampled_from([True, False, 0, 1, 2**70, None, np.bool_(True), np.array([1, 2])])
LAYOUTS = st.sampled_from(["C", "C", "C", "F", "strided", "reversed", "broadcast", "misaligned"])
READABLE = st.sampled_from(["C", "F", "strided", "reversed"])
INPUTS = st.sampled_from(["C", "F", "strided", "reversed", "broadcast"])
DTYPES = st.sampled_from(["float32", "int64", "complex128", "object", "bool", ">f8"])
NON_ARRAYS = st.sampled_from([None, 1.0, "abc", [0.0, 1.0, 2.0], (1.0,), b"\x00" * 24])


@dataclass
class Plan:
    """Everything drawn for one example; `build` turns it into arguments (twice, alike)."""

    dims: dict[str, int]
    arrays: dict[str, tuple[Any, ...]]  # name -> (shape, layout, wrong dtype, value seed, bad)
    scalars: dict[str, Any]
    alias: tuple[str, str, int] | None  # (output, input, offset): the input views the output


def _shape(param: Param, dims: dict[str, int]) -> tuple[int, ...]:
    return tuple(dims[s] if isinstance(s, str) else s for s in param.shape)


@st.composite
def plans(draw: st.DrawFn, kernel: str) -> Plan:
    """Draw one example's arguments for `kernel` (mostly well formed, often not)."""
    params = KERNELS[kernel]
    dims = {"n": draw(st.integers(0, 7)), "m": draw(st.integers(0, 6)),
            "k": draw(st.integers(0, 3))}
    # Half the examples are well formed (any layout that is readable), so that the kernels'
    # arithmetic runs on strided, reversed and zero-size arrays too; the others are hostile.
    hostile = draw(st.booleans())
    dims["n5"] = dims["n"] + 5  # chain_step's out: qdot, working set, H (n rows), g, bounds
    if kernel in ("axis_velocity", "position_acceleration"):  # 1 to 3 rows index a 3-vector
        dims["m"] = draw(st.integers(0, 4) if hostile else st.integers(1, 3))
    arrays: dict[str, tuple[Any, ...]] = {}
    scalars: dict[str, Any] = {}
    for param in params:
        if param.kind in (OUT, IN, OPT):
            shape = _shape(param, dims)
            if hostile and draw(st.integers(0, 4)) == 0:  # a wrong shape
                choice = draw(st.integers(0, 3))
                if choice == 0 and shape:
                    axis = draw(st.integers(0, len(shape) - 1))
                    shape = tuple(s + draw(st.sampled_from([-1, 1])) if i == axis else s
                                  for i, s in enumerate(shape))
                    shape = tuple(max(s, 0) for s in shape)
                elif choice == 1:
                    shape = (*shape, 1)
                elif choice == 2:
                    shape = shape[1:]
                else:
                    shape = ()
            bad = draw(st.integers(0, 9)) if hostile else -1
            dtype = draw(DTYPES) if bad == 0 else None
            non_array = draw(NON_ARRAYS) if bad == 1 else None
            read_only = bad == 2
            absent = param.kind == OPT and draw(st.booleans())
            layout = draw(LAYOUTS if hostile else READABLE if param.kind == OUT else INPUTS)
            arrays[param.name] = (shape, layout, dtype, draw(st.integers(0, 2**32 - 1)),
                                  non_array if bad == 1 else ("absent" if absent else None),
                                  read_only, draw(st.integers(0, 6)))
        elif param.kind == REAL:
            scalars[param.name] = draw(REALS if hostile else FINITE_REALS)
        elif param.kind == INDEX:
            low = 1 if param.name == "step" else 0
            scalars[param.name] = draw(INDICES if hostile else st.integers(low, 2))
        elif param.kind == FLAG:
            scalars[param.name] = draw(FLAGS if hostile else st.booleans())
        elif param.kind in (CHAIN, TARGETS):  # (seed, corruption: 0 none, else which one)
            scalars[param.name] = (draw(st.integers(0, 2**32 - 1)),
                                   draw(st.integers(0, 9)) if hostile else 0)
        else:  # the layout of qp_check: mostly the data's own
            own = [dims["n"], dims["m"], dims["k"], draw(st.integers(0, 1)),
                   draw(st.integers(0, 1))]
            for i in range(5):
                if hostile and draw(st.integers(0, 3)) == 0:
                    own[i] = draw(INDICES)
            kind = draw(st.integers(0, 15)) if hostile else 2
            scalars[param.name] = (list(own) if kind == 0 else tuple(own[:4]) if kind == 1
                                   else tuple(own))
    outputs = [p.name for p in params if p.kind == OUT]
    inputs = [p.name for p in params if p.kind in (IN, OPT)]
    alias = None
    if outputs and inputs and draw(st.integers(0, 5)) == 0:
        alias = (draw(st.sampled_from(outputs)), draw(st.sampled_from(inputs)),
                 draw(st.integers(0, 1)))
    return Plan(dims, arrays, scalars, alias)


def _values(shape: tuple[int, ...], seed: int, special: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    values = rng.uniform(-3.0, 3.0, size=shape)
    if values.size and special < 2:  # a NaN or an infinity somewhere
        values.flat[rng.integers(values.size)] = (np.nan, np.inf)[special]
    return values


def _laid_out(values: np.ndarray, layout: str, read_only: bool) -> np.ndarray:
    """Return an array equal to `values` in the given memory layout (a view when strided)."""
    if layout == "F":
        array = np.asfortranarray(values)
    elif layout == "strided" and values.ndim:
        wide = np.zeros(tuple(2 * s for s in values.shape))
        index = tuple(slice(None, None, 2) for _ in values.shape)
        wide[index] = values
        array = wide[index]
    elif layout == "reversed" and values.ndim:
        array = np.ascontiguousarray(values[(slice(None, None, -1),) * values.ndim])
        array = array[(slice(None, None, -1),) * values.ndim]
    elif layout == "broadcast" and values.ndim and values.size:
        array = np.broadcast_to(values.flat[0], values.shape)  # zero strides, read-only
    elif layout == "misaligned":
        raw = np.zeros(values.size * 8 + 8, dtype=np.uint8)[1:1 + values.size * 8]
        array = raw.view(np.float64).reshape(values.shape) if values.size else raw[:0].view(
            np.float64).reshape(values.shape)
        array[...] = values
    else:
        array = values.copy()
    if read_only and array.flags.writeable:
        array.flags.writeable = False
    return array


def _rotation(rng: np.random.Generator) -> np.ndarray:
    """Return a random rotation matrix (3, 3) (log3 of a non-rotation has several answers)."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diagonal(r))
    return q if np.linalg.det(q) > 0 else -q


def _chain_frozen(n: int, tasks: int, seed: int, corruption: int) -> Any:
    """Return chain_step's frozen vector for n joints and `tasks` tasks: well formed (random
    tree, placements, gains, weights, objective and box), or corrupted one way."""
    rng = np.random.default_rng(seed)
    frozen = np.zeros(2 + 25 * n + 25 * tasks)
    frozen[:2] = n, tasks
    joints = frozen[2:2 + 17 * n].reshape(n, 17)
    for k in range(n):
        axis = rng.normal(size=3)
        joints[k, 0] = rng.integers(-1, k) if k else -1
        joints[k, 1] = rng.integers(0, 2)
        joints[k, 2:5] = axis / np.linalg.norm(axis)
        joints[k, 5:14] = _rotation(rng).reshape(9)
        joints[k, 14:17] = rng.uniform(-1.0, 1.0, 3)
    rows = frozen[2 + 17 * n:2 + 17 * n + 25 * tasks].reshape(tasks, 25)
    for s in range(tasks):
        rows[s, 0] = rng.integers(-1, n) if n else -1
        rows[s, 1:10] = _rotation(rng).reshape(9)
        rows[s, 10:19] = rng.uniform(-1.0, 1.0, 9)
        rows[s, 19:25] = rng.uniform(0.0, 2.0, 6)
    objective = frozen[2 + 17 * n + 25 * tasks:2 + 20 * n + 25 * tasks].reshape(3, n)
    objective[0] = rng.uniform(0.1, 2.0, n)
    objective[1:] = rng.uniform(-1.0, 1.0, (2, n))
    box = frozen[2 + 20 * n + 25 * tasks:].reshape(5, n)
    box[0], box[1] = rng.uniform(-3.0, -1.0, n), rng.uniform(1.0, 3.0, n)
    box[2], box[3], box[4] = rng.uniform(-2.0, 0.0, n), rng.uniform(0.0, 2.0, n), 10.0
    where = int(rng.integers(frozen.size))
    if corruption == 1:
        frozen[where] = (np.nan, np.inf, -np.inf, 0.5, 1e300, -7.0)[int(rng.integers(6))]
    elif corruption == 2 and n:
        joints[int(rng.integers(n)), int(rng.integers(2))] = rng.choice([-2.0, 2.0, 0.5, 99.0])
    elif corruption == 3 and tasks:
        rows[int(rng.integers(tasks)), 0] = rng.choice([-2.0, float(n), 0.5, np.nan])
    elif corruption == 4:
        frozen[int(rng.integers(2))] += rng.choice([-1.0, 1.0, 0.5])
    elif corruption == 5:
        return frozen[:-1] if frozen.size else frozen
    elif corruption == 6:
        wide = np.zeros(2 * frozen.size)
        wide[::2] = frozen
        return wide[::2]  # the values, not contiguous
    elif corruption == 7:
        return list(frozen)
    return frozen


def _chain_targets(tasks: int, seed: int, corruption: int) -> Any:
    """Return chain_step's targets: a tuple of `tasks` (position, rotation, twist) tuples,
    well formed or corrupted one way."""
    rng = np.random.default_rng(seed)
    targets = [[rng.uniform(-1, 1, 3), _rotation(rng), rng.uniform(-1, 1, 6)]
               for _ in range(tasks)]
    if tasks and corruption:
        item = targets[int(rng.integers(tasks))]
        k = int(rng.integers(3))
        if corruption == 1:
            item[k].flat[0] = rng.choice([np.nan, np.inf])
        elif corruption == 2:
            item[k] = item[k].reshape(-1)[:-1]
        elif corruption == 3:
            item[k] = None
        elif corruption == 4:
            item.pop()
        elif corruption == 5:
            item[k] = item[k].astype(np.float32)
    if corruption == 6:
        return [tuple(item) for item in targets]
    if corruption == 7:
        targets.append(targets[0] if targets else [])
    return tuple(tuple(item) for item in targets)


def build(kernel: str, plan: Plan) -> tuple[list[Any], dict[str, np.ndarray]]:
    """Return the argument list for `kernel` from the plan, and its ndarray arguments."""
    arguments: dict[str, Any] = {}
    for name, (shape, layout, dtype, value_seed, special_value, read_only, special) in (
        plan.arrays.items()
    ):
        if special_value == "absent":
            arguments[name] = None
            continue
        if special_value is not None:
            arguments[name] = special_value
            continue
        values = _values(shape, value_seed, special)
        if kernel == "polish_qp" and name == "P" and values.ndim == 2 and (
            values.shape[0] == values.shape[1]
        ):
            values = values @ values.T + np.eye(values.shape[0])  # SPD: the rounds run
        if dtype is not None:
            arguments[name] = values.astype(dtype)
            if read_only:
                arguments[name].flags.writeable = False
            continue
        arguments[name] = _laid_out(values, layout, read_only)
    if plan.alias is not None:
        output, target, offset = plan.alias
        base = arguments.get(output)
        if isinstance(base, np.ndarray) and base.size > offset:
            flat = base.reshape(-1) if base.flags.c_contiguous else None
            if flat is not None and offset:
                arguments[target] = flat[offset:offset + base.size - offset]
            else:
                arguments[target] = base
    if kernel == "chain_step":
        n = plan.dims["n"]
        tasks = plan.dims["k"] if plan.scalars["frozen"][1] != 8 else 9  # 9 > the 8 allowed
        arguments["frozen"] = _chain_frozen(n, tasks, *plan.scalars["frozen"])
        arguments["targets"] = _chain_targets(tasks, *plan.scalars["targets"])
    values_in_order = [
        arguments[p.name] if p.name in arguments else plan.scalars[p.name]
        for p in KERNELS[kernel]
    ]
    return values_in_order, {k: v for k, v in arguments.items() if isinstance(v, np.ndarray)
                             and not (kernel == "chain_step" and k == "frozen")}


def _finite(arrays: dict[str, np.ndarray], scalars: dict[str, Any]) -> bool:
    for array in arrays.values():
        if array.dtype.kind != "f" or not np.isfinite(array).all():
            return False
    return all(
        isinstance(v, bool | int | float) and abs(v) < 1e6 for v in scalars.values()
        if not isinstance(v, tuple)
    )


def call(function: Callable[..., Any], arguments: list[Any]) -> tuple[str, Any]:
    """Return ("returned", value) or ("raised", exception type name); re-raise the others."""
    try:
        return "returned", function(*arguments)
    except ALLOWED as exc:
        return "raised", type(exc).__name__


def run(kernel: str, seed: int) -> dict[str, Any]:
    """Fuzz one kernel under the loaded profile; return the summary (raise on a mismatch)."""
    outcomes: Counter[str] = Counter()
    outputs = [p.name for p in KERNELS[kernel] if p.kind == OUT]

    @hypothesis_seed(seed)
    @given(plans(kernel))
    def check(plan: Plan) -> None:
        compiled_args, compiled_arrays = build(kernel, plan)
        reference_args, reference_arrays = build(kernel, plan)
        compiled = call(getattr(_compiled, kernel), compiled_args)
        expected = call(getattr(reference, kernel), reference_args)
        outcomes["examples"] += 1
        outcomes[compiled[0] if compiled[0] == "returned" else f"raised {compiled[1]}"] += 1
        assert compiled[0] == expected[0], (compiled, expected)
        if compiled[0] == "raised":
            assert compiled[1] == expected[1], (compiled, expected)
            return
        if kernel in NUMERIC and _finite(reference_arrays, plan.scalars):
            assert compiled[1] == expected[1], (compiled, expected)
            for name in outputs:
                np.testing.assert_allclose(
                    compiled_arrays[name], reference_arrays[name], rtol=1e-9, atol=1e-9,
                    err_msg=name,
                )

    check()
    return {"kernel": kernel, "seed": seed,
            "profile": os.environ.get("HYPOTHESIS_PROFILE", "ci"), **outcomes}


def main() -> None:
    """Fuzz the kernel named on the command line and print its JSON summary."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("kernel", choices=sorted(KERNELS))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
    print(json.dumps(run(args.kernel, args.seed)))


if __name__ == "__main__":
    main()
