"""The numpy definition of every step kernel: what the compiled module computes.

Each function has the signature and effect of its compiled twin in `_compiled.c`, and rejects
the same arguments with the same exception types, in the same order: TypeError for a wrong
type or dtype or a read-only output, ValueError for a wrong shape, a misaligned array, an
output overlapping another argument or an integer out of range, OverflowError for an integer
(or real) beyond a C ssize_t (float64). They run when the C module is not built (or with
CLIKQP_PURE_PYTHON=1), and the tests hold the compiled kernels to them.
"""

from __future__ import annotations

import operator
import sys
from functools import lru_cache
from typing import Any

import numpy as np
import pinocchio as pin

from clikqp.kernels.active_set import polish_rounds
from clikqp.models.base import SerialDrift

_FLOAT64 = np.dtype(np.float64)
# The buffer formats the C kernels read as float64 (one optional byte-order prefix, then "d").
_FLOAT64_FORMATS = frozenset({"d", "<d", "=d", "@d"})


# ----------------------------------------------------------------------------------------------
# Argument checks: the numpy mirror of get_array, vector_length, get_double and get_index
# ----------------------------------------------------------------------------------------------


def _export(obj: Any, name: str, writable: bool) -> np.ndarray | memoryview:
    """Return obj as the C kernels see it through the buffer protocol; TypeError if it has none
    (or is read-only when `writable`)."""
    if isinstance(obj, np.ndarray) and obj.dtype == _FLOAT64:
        if writable and not obj.flags.writeable:
            raise TypeError(f"{name} must be a writable float64 array, got a read-only one")
        return obj
    what = "writable float64 array" if writable else "float64 array"
    try:
        view = memoryview(obj)
    except Exception as exc:  # any failure to export is the C TypeError
        raise TypeError(f"{name} must be a {what}, got {type(obj).__name__}") from exc
    if writable and view.readonly:
        raise TypeError(f"{name} must be a {what}, got a read-only buffer")
    return view


def _array(obj: Any, name: str, shape: tuple[int, ...], writable: bool = False) -> np.ndarray:
    """Return obj as a float64 ndarray (sharing its memory) of exactly `shape`, aligned."""
    view = _export(obj, name, writable)
    if isinstance(view, memoryview):
        if view.itemsize != 8 or view.format not in _FLOAT64_FORMATS:
            raise TypeError(f"{name} must have dtype float64")
        array = np.asarray(view)
    else:
        array = view
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    if not array.flags.aligned:
        raise ValueError(f"{name} must be aligned to float64 elements")
    return array


def _length(obj: Any, name: str) -> int:
    """Return the length of a one-dimensional buffer (TypeError: none; ValueError: not 1-D)."""
    view = _export(obj, name, False)
    if view.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional")
    return int(view.shape[0])  # type: ignore[index]


def _real(value: Any, name: str) -> float:
    """Return value as a float the way PyFloat_AsDouble reads it (__float__, else __index__)."""
    if type(value) is float:
        return value
    kind = type(value)
    try:
        if getattr(kind, "__float__", None) is None:
            if getattr(kind, "__index__", None) is None:
                raise TypeError(f"{kind.__name__} has neither __float__ nor __index__")
            return float(operator.index(value))
        return float(value)
    except OverflowError as exc:
        raise OverflowError(f"{name} is too large for a float64") from exc
    except Exception as exc:  # the C kernels report any other failure so
        raise TypeError(f"{name} must be a real number") from exc


def _index(value: Any, name: str) -> int:
    """Return value as an int within a C ssize_t (TypeError: not an integer; OverflowError)."""
    try:
        index = operator.index(value)
    except Exception as exc:  # as PyNumber_Index fails in the C kernels
        raise TypeError(f"{name} must be an integer") from exc
    if not -sys.maxsize - 1 <= index <= sys.maxsize:
        raise OverflowError(f"{name} does not fit in a C ssize_t")
    return index


def _exclusive(outputs: dict[str, np.ndarray], others: dict[str, np.ndarray]) -> None:
    """Raise ValueError if an output's memory overlaps any other argument's (bounds test)."""
    every = {**outputs, **others}
    for name, out in outputs.items():
        for other, array in every.items():
            if other != name and np.may_share_memory(out, array):
                raise ValueError(f"{name} must not overlap {other} in memory")


# ----------------------------------------------------------------------------------------------
# Kernels
# ----------------------------------------------------------------------------------------------


def log3(out: np.ndarray, rotation: np.ndarray, /) -> None:
    """Write the rotation vector (3,) rad of rotation (3, 3), angle in [0, pi], into out."""
    out = _array(out, "out", (3,), writable=True)
    rotation = _array(rotation, "rotation", (3, 3))
    out[...] = pin.log3(np.ascontiguousarray(rotation))


def pose_velocity(
    out: np.ndarray,
    position: np.ndarray,
    rotation: np.ndarray,
    target_position: np.ndarray,
    target_rotation: np.ndarray,
    target_twist: np.ndarray,
    position_gain: float,
    orientation_gain: float,
    /,
) -> None:
    """Write target_twist + [Kp (p_d - p); Ko log(R_d R^T)] (6,) into out."""
    position_gain = _real(position_gain, "position_gain")
    orientation_gain = _real(orientation_gain, "orientation_gain")
    out = _array(out, "out", (6,), writable=True)
    position = _array(position, "position", (3,))
    rotation = _array(rotation, "rotation", (3, 3))
    target_position = _array(target_position, "target_position", (3,))
    target_rotation = _array(target_rotation, "target_rotation", (3, 3))
    target_twist = _array(target_twist, "target_twist", (6,))
    angular = pin.log3(target_rotation @ rotation.T)
    linear = position_gain * (target_position - position)
    value = np.concatenate(
        (target_twist[:3] + linear, target_twist[3:] + orientation_gain * angular)
    )
    out[...] = value  # out may alias an input: written last


def axis_velocity(
    out: np.ndarray,
    target_velocity: np.ndarray,
    target: np.ndarray,
    actual: np.ndarray,
    gains: np.ndarray,
    start: int,
    step: int,
    /,
) -> None:
    """Write target_velocity[k] + gains (target[k] - actual[k]) (m,) into out, for the axes
    k = start, start + step, ... of the (3,) vectors."""
    m, axes = _axes(start, step, out)
    out = _array(out, "out", (m,), writable=True)
    target_velocity = _array(target_velocity, "target_velocity", (3,))
    target = _array(target, "target", (3,))
    actual = _array(actual, "actual", (3,))
    gains = _array(gains, "gains", (m,))
    out[...] = target_velocity[axes] + gains * (target[axes] - actual[axes])


def _axes(start: Any, step: Any, out: Any) -> tuple[int, slice]:
    """Return the row count m of out and the slice of the 3-vector axes start, start + step,
    ...; TypeError, OverflowError or ValueError as the C kernels' axes checks raise them."""
    start, step = _index(start, "start"), _index(step, "step")
    m = _length(out, "out")
    return m, _axes_slice(start, step, m)


def _axes_slice(start: int, step: int, m: int) -> slice:
    if not (1 <= m <= 3 and 0 <= start <= 2 and 1 <= step <= 2 and start + (m - 1) * step <= 2):
        raise ValueError(
            f"axes start={start}, step={step} for {m} rows do not index a 3-vector"
        )
    return slice(start, start + (m - 1) * step + 1, step)


def normal_equations(
    hessian: np.ndarray,
    linear: np.ndarray,
    jacobian: np.ndarray,
    velocity: np.ndarray,
    weight: float,
    accumulate: bool,
    /,
) -> None:
    """hessian (n, n) = [hessian +] w J^T J; linear (n,) -= w J^T v, for J (m, n), v (m,)."""
    weight = _real(weight, "weight")
    accumulate = bool(accumulate)
    n = _length(linear, "linear")
    m = _length(velocity, "velocity")
    hessian = _array(hessian, "hessian", (n, n), writable=True)
    linear = _array(linear, "linear", (n,), writable=True)
    jacobian = _array(jacobian, "jacobian", (m, n))
    velocity = _array(velocity, "velocity", (m,))
    _exclusive({"hessian": hessian, "linear": linear},
               {"jacobian": jacobian, "velocity": velocity})
    gram = weight * (jacobian.T @ jacobian)
    if accumulate:
        hessian += gram
    else:
        hessian[...] = gram
    linear -= weight * (jacobian.T @ velocity)


def affine(out: np.ndarray, slope: np.ndarray, x: np.ndarray, offset: np.ndarray, /) -> None:
    """Write slope * x - offset (n,) into out."""
    n = _length(out, "out")
    out = _array(out, "out", (n,), writable=True)
    slope = _array(slope, "slope", (n,))
    x = _array(x, "x", (n,))
    offset = _array(offset, "offset", (n,))
    _exclusive({"out": out}, {"slope": slope, "x": x, "offset": offset})
    out[...] = slope * x - offset


def position_bounds(
    bounds: np.ndarray, limits: np.ndarray, q: np.ndarray, scale: float, /
) -> None:
    """Write scale * (limits - q) into bounds (2, n); limits (2, n), q (n,)."""
    scale = _real(scale, "scale")
    n = _length(q, "q")
    bounds = _array(bounds, "bounds", (2, n), writable=True)
    limits = _array(limits, "limits", (2, n))
    q = _array(q, "q", (n,))
    _exclusive({"bounds": bounds}, {"limits": limits, "q": q})
    bounds[...] = scale * (limits - q)


def clamp_bounds(bounds: np.ndarray, limits: np.ndarray, /) -> None:
    """Raise bounds[0] to at least limits[0] and lower bounds[1] to at most limits[1], (2, n).

    A NaN bound stays NaN (for the solver's input check to report); limits are finite or
    infinite, never NaN.
    """
    view = _export(bounds, "bounds", False)
    if view.ndim != 2:
        raise ValueError("bounds must have shape (2, n)")
    n = int(view.shape[1])  # type: ignore[index]
    bounds = _array(bounds, "bounds", (2, n), writable=True)
    limits = _array(limits, "limits", (2, n))
    _exclusive({"bounds": bounds}, {"limits": limits})
    low, high = bounds[0], bounds[1]
    np.copyto(low, limits[0], where=low < limits[0])
    np.copyto(high, limits[1], where=high > limits[1])


def clip_finite(x: np.ndarray, lower: np.ndarray, upper: np.ndarray, /) -> bool:
    """Clip x (n,) into [lower, upper] in place and return True; False (x untouched) if x
    has a NaN or infinite entry."""
    n = _length(x, "x")
    x = _array(x, "x", (n,), writable=True)
    lower = _array(lower, "lower", (n,))
    upper = _array(upper, "upper", (n,))
    _exclusive({"x": x}, {"lower": lower, "upper": upper})
    if not np.isfinite(x).all():
        return False
    # Elementwise as the C loop: the lower bound wins where lower > upper.
    np.copyto(x, np.where(x < lower, lower, np.where(x > upper, upper, x)))
    return True


def euler_step(q: np.ndarray, qdot: np.ndarray, dt: float, /) -> bool:
    """Advance q (n,) by qdot (n,) dt in place and return True; False (q untouched) if qdot
    has a NaN or infinite entry."""
    dt = _real(dt, "dt")
    n = _length(q, "q")
    q = _array(q, "q", (n,), writable=True)
    qdot = _array(qdot, "qdot", (n,))
    _exclusive({"q": q}, {"qdot": qdot})
    if not np.isfinite(qdot).all():
        return False
    q += qdot * dt
    return True


def dh_kinematics(
    position: np.ndarray,
    rotation: np.ndarray,
    jacobian: np.ndarray,
    q: np.ndarray,
    table: np.ndarray,
    tool: np.ndarray,
    /,
) -> None:
    """Write the tool position (3,) m, rotation (3, 3) and Jacobian (6, n) of a modified-DH arm.

    Row i of table (n, 5) is [alpha_{i-1}, a_{i-1}, d_i, theta_offset_i, prismatic_i]; link i
    is RotX(alpha) TransX(a) RotZ(theta) TransZ(d), then the tool offset (3,) in the last frame.
    """
    n = _length(q, "q")
    position = _array(position, "position", (3,), writable=True)
    rotation = _array(rotation, "rotation", (3, 3), writable=True)
    jacobian = _array(jacobian, "jacobian", (6, n), writable=True)
    q = _array(q, "q", (n,))
    table = _array(table, "table", (n, 5))
    tool = _array(tool, "tool", (3,))
    _exclusive({"position": position, "rotation": rotation, "jacobian": jacobian},
               {"q": q, "table": table, "tool": tool})
    alpha, length, d, theta = (table[:, k].copy() for k in range(4))
    prismatic = table[:, 4] != 0.0
    d[prismatic] += q[prismatic]
    theta[~prismatic] += q[~prismatic]
    frame = np.eye(4)
    axes, origins = np.empty((n, 3)), np.empty((n, 3))
    for i in range(n):
        c, s, ca, sa = np.cos(theta[i]), np.sin(theta[i]), np.cos(alpha[i]), np.sin(alpha[i])
        link = np.array((
            (c, -s, 0.0, length[i]),
            (s * ca, c * ca, -sa, -sa * d[i]),
            (s * sa, c * sa, ca, ca * d[i]),
            (0.0, 0.0, 0.0, 1.0),
        ))
        frame = frame @ link
        axes[i], origins[i] = frame[:3, 2], frame[:3, 3]
    tip = frame[:3, 3] + frame[:3, :3] @ tool
    linear = np.cross(axes, tip - origins)
    jacobian[:3] = np.where(prismatic, axes.T, linear.T)
    jacobian[3:] = np.where(prismatic, 0.0, axes.T)
    position[...] = tip
    rotation[...] = frame[:3, :3]


# The C kernel's scratch limit: n + size^2 + 2 size + 1 doubles, size = n + mi + me, must fit.
_SCRATCH_LIMIT = sys.maxsize // 8 // 4


def polish_qp(
    out: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    q: np.ndarray,
    G: np.ndarray,
    h: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    guess_tol: float,
    feas_tol: float,
    dual_tol: float,
    /,
) -> bool:
    """Write the KKT-certified optimum near x of the QP with rows G x <= h (G (mi, n)),
    A x = b (A (me, n)) and lower <= x <= upper into out (n,) and return True, or return False:
    the general polishing rounds of `active_set.polish_rounds`."""
    guess_tol = _real(guess_tol, "guess_tol")
    feas_tol = _real(feas_tol, "feas_tol")
    dual_tol = _real(dual_tol, "dual_tol")
    n = _length(x, "x")
    mi = _length(h, "h")
    me = _length(b, "b")
    out = _array(out, "out", (n,), writable=True)
    x = _array(x, "x", (n,))
    P = _array(P, "P", (n, n))
    q = _array(q, "q", (n,))
    G = _array(G, "G", (mi, n))
    h = _array(h, "h", (mi,))
    A = _array(A, "A", (me, n))
    b = _array(b, "b", (me,))
    lower = _array(lower, "lower", (n,))
    upper = _array(upper, "upper", (n,))
    limit = _SCRATCH_LIMIT
    size = n + mi + me
    if n > limit or mi > limit - n or me > limit - n - mi or (
        size > 0 and size > (limit - 1) // size
    ):
        raise OverflowError(f"polish_qp: n + mi + me = {n} + {mi} + {me} is too large")
    constraints = (G if mi else None, h if mi else None, A if me else None, b if me else None,
                   lower, upper)
    polished = polish_rounds(x, P, q, constraints, guess_tol, feas_tol, dual_tol)
    if polished is None:
        return False
    out[...] = polished
    return True


def _qp_argument(obj: Any, shape: tuple[int, ...], contiguous: bool) -> np.ndarray | None:
    """Return obj as an aligned float64 array of `shape` (C-contiguous if asked), else None."""
    try:
        array = _array(obj, "", shape)
    except (TypeError, ValueError):
        return None
    return array if not contiguous or array.flags.c_contiguous else None


_LAYOUT_NAMES = ("n", "m_in", "m_eq", "has_lower", "has_upper")


def qp_check(
    layout: tuple[int, int, int, int, int],
    P: Any, q: Any, G: Any, h: Any, A: Any, b: Any, lower: Any, upper: Any, /,
) -> bool:
    """Return True if the QP data has `layout` (n, m_in, m_eq, has_lower, has_upper) and is
    usable as it is (see the compiled qp_check's docstring); False otherwise."""
    if not isinstance(layout, tuple) or len(layout) != 5:
        raise TypeError("layout must be a tuple of 5 integers")
    dims = []
    for k, (value, name) in enumerate(zip(layout, _LAYOUT_NAMES, strict=True)):
        dim = _index(value, name)
        if dim < 0 or (k >= 3 and dim > 1):
            raise ValueError(f"layout {name} must be {'0 or 1' if k >= 3 else '>= 0'}, got {dim}")
        dims.append(dim)
    n, m_in, m_eq, has_lower, has_upper = dims
    arguments = (
        (P, (n, n), True, True), (q, (n,), True, True),
        (G, (m_in, n), False, m_in > 0), (h, (m_in,), True, m_in > 0),
        (A, (m_eq, n), False, m_eq > 0), (b, (m_eq,), True, m_eq > 0),
        (lower, (n,), True, has_lower == 1), (upper, (n,), True, has_upper == 1),
    )
    arrays: list[np.ndarray] = []
    for k, (value, shape, contiguous, present) in enumerate(arguments):
        if (value is not None) != present:
            return False
        if not present:
            continue
        array = _qp_argument(value, shape, contiguous)
        if array is None or (k < 6 and not np.isfinite(array).all()):
            return False
        arrays.append(array)
    lo = arrays[-1 - has_upper] if has_lower else np.full(n, -np.inf)
    hi = arrays[-1] if has_upper else np.full(n, np.inf)
    return bool(np.all((lo <= hi) & (lo < np.inf) & (hi > -np.inf)))


LOW_RANK_MAX_ROWS = 4096  # the compiled kernel's bound on m (m * m doubles of workspace)
# The smallest Cholesky pivot L_ii^2, relative to the largest, below which the m x m matrix
# counts as nearly singular: rows the free joints cannot span, met only through a tiny
# diagonal, would lose up to cond * eps in x by cancellation.
LOW_RANK_PIVOT_RATIO = 1e-5


def low_rank_minimiser(
    x: np.ndarray, e: np.ndarray, u: np.ndarray, jacobian: np.ndarray,
    inverse_weights: np.ndarray, v: np.ndarray, lower: np.ndarray, upper: np.ndarray, /,
) -> int:
    """Write x = u + (J E^-1)' (diag(inverse_weights) + J E^-1 J')^-1 (v - J u) (n,), E = diag(e);
    return 1 if x is finite and within [lower, upper], 0 if finite and outside, -1 if the
    m x m matrix is not finite and positive definite or nearly singular (x untouched: see
    LOW_RANK_PIVOT_RATIO) or x is not finite."""
    n = _length(x, "x")
    m = _length(v, "v")
    x = _array(x, "x", (n,), writable=True)
    e = _array(e, "e", (n,))
    u = _array(u, "u", (n,))
    jacobian = _array(jacobian, "jacobian", (m, n))
    inverse_weights = _array(inverse_weights, "inverse_weights", (m,))
    v = _array(v, "v", (m,))
    lower = _array(lower, "lower", (n,))
    upper = _array(upper, "upper", (n,))
    _exclusive({"x": x}, {"e": e, "u": u, "jacobian": jacobian,
                          "inverse_weights": inverse_weights, "v": v, "lower": lower,
                          "upper": upper})
    if m > LOW_RANK_MAX_ROWS:
        raise ValueError(f"v must have at most {LOW_RANK_MAX_ROWS} rows")
    with np.errstate(all="ignore"):
        scaled = jacobian / e
        gram = scaled @ jacobian.T + np.diag(inverse_weights)
        if not np.isfinite(gram).all():
            return -1
        try:
            factor = np.linalg.cholesky(gram)
        except np.linalg.LinAlgError:
            return -1
        pivots = np.diagonal(factor) ** 2
        if m and pivots.min() < LOW_RANK_PIVOT_RATIO * pivots.max():
            return -1
        y = np.linalg.solve(factor.T, np.linalg.solve(factor, v - jacobian @ u)) if m else v
        x[...] = u + scaled.T @ y
    if not np.isfinite(x).all():
        return -1
    return int(bool(np.all((x >= lower) & (x <= upper))))


# The rows of viable_bounds' table, built once per step length (ViableBounds._set_step).
VIABLE_UPPER_DT2, VIABLE_LOWER_DT2, VIABLE_OPEN_UPPER, VIABLE_OPEN_LOWER = 0, 1, 2, 3
VIABLE_TWO_OVER_A, VIABLE_HALF_A, VIABLE_NEXT_COUNT, VIABLE_VMAX_DT, VIABLE_A = 4, 5, 6, 7, 8
VIABLE_TABLE_ROWS = 9
# A box emptier than this, relative to A + |v| / dt + 1 rad/s^2, is rounding, not a state
# outside V (the bounds are differences of terms of that size).
VIABLE_GAP_TOLERANCE = 1e-9
_SIDE_SIGNS = np.array([[1.0], [-1.0]])  # row 0 the upper side, row 1 the lower one (q -> -q)


def viable_bounds(
    out: np.ndarray, empty: np.ndarray, q: np.ndarray, qdot: np.ndarray, table: np.ndarray,
    dt: float, /,
) -> int:
    """Write the viable acceleration box [a_min; a_max] (2, n) rad/s^2 at q (n,) rad, qdot (n,)
    rad/s over dt s into out, empty (n,) = 1.0 where the box was empty beyond rounding (then
    both bounds are its braking value), else 0.0; return the count of 1.0 entries. table
    (VIABLE_TABLE_ROWS, n) holds the constants of dt (clikqp.limits.viability)."""
    dt = _real(dt, "dt")
    if not 0.0 < dt < np.inf:
        raise ValueError("dt must be a positive finite number")
    n = _length(q, "q")
    out = _array(out, "out", (2, n), writable=True)
    empty = _array(empty, "empty", (n,), writable=True)
    q = _array(q, "q", (n,))
    qdot = _array(qdot, "qdot", (n,))
    table = _array(table, "table", (VIABLE_TABLE_ROWS, n))
    _exclusive({"out": out, "empty": empty}, {"q": q, "qdot": qdot, "table": table})
    step = np.float64(dt)  # 1 / dt^2 is inf, not ZeroDivisionError, when dt^2 underflows
    limits, open_sides = table[VIABLE_UPPER_DT2:VIABLE_OPEN_UPPER], table[VIABLE_OPEN_UPPER:4]
    two_over_a, half_a, next_count, vmax_dt, a = table[VIABLE_TWO_OVER_A:]
    # Everything in rad/s^2: d = distance to the limit / dt^2, w = speed toward it / dt.
    d = limits - (_SIDE_SIGNS * (1.0 / (step * step))) * q
    w = (_SIDE_SIGNS * (1.0 / step)) * qdot
    # (b): 2 (d - v dt) / dt^2
    position = d - w
    position = position + position
    # (d): c = (d - v dt / 2) / dt^2; m* = sqrt(2 c / A); h(m) = c / m - w + A (m - 1) / 2
    # at m = max(floor(m*), 1) and the next integer (only when A < inf)
    c = d - w * 0.5
    low = np.maximum(np.floor(np.sqrt(np.maximum(c, 0.0) * two_over_a)), 1.0)
    counts = np.stack((low, low + next_count))
    h = c / counts + half_a * counts - (w + half_a)
    position = np.maximum(np.minimum(np.minimum(position, h[0]), h[1]), open_sides)
    # (a) and (c): min(A, (vmax - v) / dt); rows as `position`: a_max, -a_min
    actuation = np.minimum(vmax_dt - w, a)
    box = np.minimum(position, actuation)
    out[0], out[1] = -box[1], box[0]
    gap = -(box[0] + box[1])
    flagged = np.zeros(n, dtype=bool)
    where = np.flatnonzero(gap > 0.0)
    if where.size:  # empty boxes: the side with less room in [lo, hi] wins; or the speed
        hi, lo = actuation[0, where], -actuation[1, where]
        up, down = position[0, where], -position[1, where]  # a_max and a_min of (b), (d)
        v, limit = qdot[where], a[where]
        value = np.where(up - lo < hi - down, np.clip(up, lo, hi), np.clip(down, lo, hi))
        value = np.where(lo > hi, np.where(v > 0.0, -limit, limit), value)
        out[:, where] = value
        scale = np.abs(v) / step + 1.0 + np.where(np.isfinite(limit), limit, 0.0)
        flagged[where] = gap[where] > VIABLE_GAP_TOLERANCE * scale
    empty[...] = flagged
    return int(flagged.sum())


def _row_acceleration(
    velocity: np.ndarray, jqdot: np.ndarray, kd: np.ndarray, error: np.ndarray, kp: np.ndarray,
    feedforward: np.ndarray, drift: np.ndarray,
) -> np.ndarray:
    """Return the CLIK acceleration (K_D (v_ff - J qdot) + K_P e + a_ff) - Jdot qdot, rowwise,
    in the operation order of the tasks' numpy code (and of the C kernels)."""
    acceleration = (velocity - jqdot) * kd
    acceleration += error * kp
    acceleration += feedforward
    return acceleration - drift


def position_acceleration(
    out: np.ndarray,
    frame_jacobian: np.ndarray,
    qdot: np.ndarray,
    position: np.ndarray,
    target: np.ndarray,
    target_velocity: np.ndarray,
    target_acceleration: np.ndarray,
    drift: np.ndarray,
    kp: np.ndarray,
    kd: np.ndarray,
    start: int,
    step: int,
    /,
) -> None:
    """Write a_ff + kd (v_ff - J qdot) + kp (target - position) - drift (m,) m/s^2 into out for
    the axes k = start, start + step, ... of the 3-vectors, J the linear rows of
    frame_jacobian (6, n), drift (6,) the frame's Jdot qdot, gains kp, kd (m,)."""
    start, step = _index(start, "start"), _index(step, "step")
    m = _length(out, "out")
    n = _length(qdot, "qdot")
    axes = _axes_slice(start, step, m)
    out = _array(out, "out", (m,), writable=True)
    frame_jacobian = _array(frame_jacobian, "frame_jacobian", (6, n))
    qdot = _array(qdot, "qdot", (n,))
    vectors = [
        _array(value, name, (3,)) for value, name in (
            (position, "position"), (target, "target"), (target_velocity, "target_velocity"),
            (target_acceleration, "target_acceleration"),
        )
    ]
    position, target, target_velocity, target_acceleration = vectors
    drift = _array(drift, "drift", (6,))
    kp = _array(kp, "kp", (m,))
    kd = _array(kd, "kd", (m,))
    _exclusive({"out": out}, {
        "frame_jacobian": frame_jacobian, "qdot": qdot, "position": position, "target": target,
        "target_velocity": target_velocity, "target_acceleration": target_acceleration,
        "drift": drift, "kp": kp, "kd": kd,
    })
    jqdot = frame_jacobian[:3][axes] @ qdot
    out[...] = _row_acceleration(
        target_velocity[axes], jqdot, kd, target[axes] - position[axes], kp,
        target_acceleration[axes], drift[:3][axes],
    )


def pose_acceleration(
    out: np.ndarray,
    frame_jacobian: np.ndarray,
    qdot: np.ndarray,
    position: np.ndarray,
    rotation: np.ndarray,
    target_position: np.ndarray,
    target_rotation: np.ndarray,
    target_twist: np.ndarray,
    target_acceleration: np.ndarray,
    drift: np.ndarray,
    kp: np.ndarray,
    kd: np.ndarray,
    /,
) -> None:
    """Write a_ff + kd (v_ff - J qdot) + kp [p_d - p; log(R_d R^T)] - drift (6,) [m/s^2;
    rad/s^2] into out, J = frame_jacobian (6, n), drift (6,) the frame's Jdot qdot."""
    n = _length(qdot, "qdot")
    out = _array(out, "out", (6,), writable=True)
    frame_jacobian = _array(frame_jacobian, "frame_jacobian", (6, n))
    qdot = _array(qdot, "qdot", (n,))
    position = _array(position, "position", (3,))
    rotation = _array(rotation, "rotation", (3, 3))
    target_position = _array(target_position, "target_position", (3,))
    target_rotation = _array(target_rotation, "target_rotation", (3, 3))
    target_twist = _array(target_twist, "target_twist", (6,))
    target_acceleration = _array(target_acceleration, "target_acceleration", (6,))
    drift = _array(drift, "drift", (6,))
    kp = _array(kp, "kp", (6,))
    kd = _array(kd, "kd", (6,))
    _exclusive({"out": out}, {
        "frame_jacobian": frame_jacobian, "qdot": qdot, "position": position,
        "rotation": rotation, "target_position": target_position,
        "target_rotation": target_rotation, "target_twist": target_twist,
        "target_acceleration": target_acceleration, "drift": drift, "kp": kp, "kd": kd,
    })
    error = np.concatenate(
        (target_position - position, pin.log3(target_rotation @ rotation.T))
    )
    out[...] = _row_acceleration(
        target_twist, frame_jacobian @ qdot, kd, error, kp, target_acceleration, drift
    )


@lru_cache(maxsize=16)
def _serial_drift(n: int) -> SerialDrift:
    """Return the numpy closed form of serial_drift for n joints (it holds its buffers)."""
    return SerialDrift(n)


def serial_drift(out: np.ndarray, jacobian: np.ndarray, qdot: np.ndarray, /) -> None:
    """Write Jdot qdot (6,) [m/s^2; rad/s^2] of a frame of a serial chain of 1-DoF joints from
    its world-aligned Jacobian (6, n) and qdot (n,) into out: SerialDrift's closed form."""
    n = _length(qdot, "qdot")
    out = _array(out, "out", (6,), writable=True)
    jacobian = _array(jacobian, "jacobian", (6, n))
    qdot = _array(qdot, "qdot", (n,))
    _exclusive({"out": out}, {"jacobian": jacobian, "qdot": qdot})
    _serial_drift(n)(jacobian, qdot, out)


def hold_step(q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray, dt: float, /) -> bool:
    """Advance q (n,) by (qdot + dt/2 qddot) dt and qdot (n,) by dt qddot in place (the
    zero-order hold) and return True; False (both untouched) if qddot or the stepped state has
    a NaN or infinite entry."""
    dt = _real(dt, "dt")
    n = _length(q, "q")
    q = _array(q, "q", (n,), writable=True)
    qdot = _array(qdot, "qdot", (n,), writable=True)
    qddot = _array(qddot, "qddot", (n,))
    _exclusive({"q": q, "qdot": qdot}, {"qddot": qddot})
    with np.errstate(all="ignore"):
        stepped_q = q + (qdot + (0.5 * dt) * qddot) * dt
        stepped_qdot = qdot + dt * qddot
    if not (np.isfinite(qddot).all() and np.isfinite(stepped_q).all()
            and np.isfinite(stepped_qdot).all()):
        return False
    q[...] = stepped_q
    qdot[...] = stepped_qdot
    return True


def pose_target(
    out_position: np.ndarray, out_rotation: np.ndarray, out_twist: np.ndarray,
    out_acceleration: np.ndarray, position: np.ndarray, rotation: np.ndarray,
    twist: np.ndarray, acceleration: np.ndarray, tolerance: float, /,
) -> bool:
    """Copy a pose target (position (3,), rotation (3, 3), twist (6,), acceleration (6,))
    into the outputs of the same shapes and return True if every entry is finite and the
    rotation's orthonormality residual (|c0.c0 - 1| + |c1.c1 - 1| + |c0.c1| + the entries'
    |c0 x c1 - c2|, c_i its columns) is at most tolerance; else False, outputs untouched."""
    tolerance = _real(tolerance, "tolerance")
    outs = {"out_position": _array(out_position, "out_position", (3,), writable=True),
            "out_rotation": _array(out_rotation, "out_rotation", (3, 3), writable=True),
            "out_twist": _array(out_twist, "out_twist", (6,), writable=True),
            "out_acceleration": _array(out_acceleration, "out_acceleration", (6,),
                                       writable=True)}
    ins = {"position": _array(position, "position", (3,)),
           "rotation": _array(rotation, "rotation", (3, 3)),
           "twist": _array(twist, "twist", (6,)),
           "acceleration": _array(acceleration, "acceleration", (6,))}
    _exclusive(outs, ins)
    r = np.asarray(ins["rotation"], dtype=float)
    c0, c1, c2 = r[:, 0], r[:, 1], r[:, 2]
    with np.errstate(all="ignore"):
        residual = (abs(c0 @ c0 - 1.0) + abs(c1 @ c1 - 1.0) + abs(c0 @ c1)
                    + np.abs(np.cross(c0, c1) - c2).sum())
    if not (all(np.isfinite(array).all() for array in ins.values())
            and residual <= tolerance):
        return False
    for (_, out), value in zip(outs.items(), ins.values(), strict=True):
        out[...] = value
    return True


# ----------------------------------------------------------------------------------------------
# chain_step: the whole velocity-level step of a frozen stack (clikqp.resolvers.frozen)
# ----------------------------------------------------------------------------------------------

CHAIN_JOINT_COLS = 17
CHAIN_TASK_COLS = 25
CHAIN_MAX_JOINTS = 64
CHAIN_MAX_TASKS = 8


def _table_index(value: float, low: int, high: int, what: str, row: int) -> int:
    if not (low <= value <= high) or value != np.floor(value):
        raise ValueError(f"{what} of row {row} must be an integer in [{low}, {high}]")
    return int(value)


def _rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Return Rot(axis, angle) (3, 3) for a unit axis (Rodrigues)."""
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def _box_qp(
    H: np.ndarray, g: np.ndarray, lo: np.ndarray, hi: np.ndarray, side: np.ndarray
) -> tuple[int, np.ndarray]:
    """Return (status, x) of min 1/2 x'Hx + g'x in lo <= x <= hi by the primal active set of
    chain_step (side: the warm working set, updated); status 0 solved, 3 iteration limit, 4 H
    not positive definite on the free set."""
    n = g.shape[0]
    fixed = lo == hi
    side[:] = np.where(fixed, 2, np.where((side == -1) & np.isfinite(lo), -1,
                                          np.where((side == 1) & np.isfinite(hi), 1, 0)))
    x = np.where((side == -1) | (side == 2), lo, np.where(side == 1, hi, np.clip(0.0, lo, hi)))
    scale = max(1.0, float(np.max(np.abs(g))), float(np.max(np.diagonal(H))))
    dual_tol = 1e-13 * scale
    at_minimum = False
    for _ in range(4 * n + 20):
        if not at_minimum:
            free = np.flatnonzero(side == 0)
            bound = side != 0
            if free.size:
                block = H[np.ix_(free, free)]
                rhs = -(g[free] + H[np.ix_(free, bound)] @ x[bound])
                try:
                    target = np.linalg.solve(np.linalg.cholesky(block).T,
                                             np.linalg.solve(np.linalg.cholesky(block), rhs))
                except np.linalg.LinAlgError:
                    return 4, x
            else:
                target = np.empty(0)
            alpha, blocking, blocking_side = 1.0, -1, 0
            for a, i in enumerate(free):
                p = target[a] - x[i]
                if p < 0.0 and target[a] < lo[i]:
                    s = (lo[i] - x[i]) / p
                    if s < alpha:
                        alpha, blocking, blocking_side = s, int(i), -1
                elif p > 0.0 and target[a] > hi[i]:
                    s = (hi[i] - x[i]) / p
                    if s < alpha:
                        alpha, blocking, blocking_side = s, int(i), 1
            alpha = max(alpha, 0.0)
            x[free] = target if blocking < 0 else x[free] + alpha * (target - x[free])
            x[free] = np.minimum(np.maximum(x[free], lo[free]), hi[free])
            if blocking >= 0:
                side[blocking] = blocking_side
                x[blocking] = lo[blocking] if blocking_side < 0 else hi[blocking]
                continue
            at_minimum = True
        gradient = H @ x + g
        multipliers = np.where(side == -1, gradient, np.where(side == 1, -gradient, np.inf))
        worst = int(np.argmin(multipliers))
        if not multipliers[worst] < -dual_tol:
            return 0, x
        side[worst] = 0
        at_minimum = False
    return 3, x


def chain_step(out: np.ndarray, q: np.ndarray, frozen: np.ndarray, targets: tuple, /) -> int:
    """One velocity-level step of a frozen stack on a tree of n 1-DoF joints and t pose tasks:
    write qdot, the working set and the QP [H; g; lower; upper] into out (n + 5, n); return 0
    solved, 1 q or a target not finite, 2 conflicting bounds, 3 active-set iteration limit,
    4 H not positive definite. The layout of frozen (2 + 25 n + 25 t,) is chain_step_doc's in
    `_compiled.c`; clikqp.resolvers.frozen builds it."""
    n = _length(q, "q")
    if not 1 <= n <= CHAIN_MAX_JOINTS:
        raise ValueError(f"q must have 1 to {CHAIN_MAX_JOINTS} joints, got {n}")
    size = _length(frozen, "frozen")
    nt, rest = divmod(size - 2 - 25 * n, 25)
    if size < 2 + 25 * n or rest or nt > CHAIN_MAX_TASKS:
        raise ValueError(f"frozen must have 2 + 25 n + 25 t values (n = {n} joints, t <= "
                         f"{CHAIN_MAX_TASKS} tasks), got {size}")
    if not isinstance(targets, tuple) or len(targets) != nt:
        raise TypeError(f"targets must be a tuple of {nt} tuples")
    out = _array(out, "out", (n + 5, n), writable=True)
    q = _array(q, "q", (n,))
    frozen = _array(frozen, "frozen", (size,))
    _exclusive({"out": out}, {"q": q, "frozen": frozen})
    if not (frozen.strides[0] == 8 and frozen[0] == n and frozen[1] == nt):
        raise ValueError(f"frozen must be contiguous and start with n = {n} and t = {nt}")
    names, shapes = ("target position", "target rotation", "target twist"), ((3,), (3, 3), (6,))
    target_arrays: list[list[np.ndarray]] = []
    for s, item in enumerate(targets):
        if not isinstance(item, tuple) or len(item) != 3:
            raise TypeError(f"targets[{s}] must be a tuple of 3 arrays")
        target_arrays.append([_array(a, names[k], shapes[k]) for k, a in enumerate(item)])
    joints = frozen[2:2 + 17 * n].reshape(n, CHAIN_JOINT_COLS)
    tasks = frozen[2 + 17 * n:2 + 17 * n + 25 * nt].reshape(nt, CHAIN_TASK_COLS)
    objective = frozen[2 + 17 * n + 25 * nt:2 + 20 * n + 25 * nt].reshape(3, n)
    box = frozen[2 + 20 * n + 25 * nt:].reshape(5, n)
    parents = [_table_index(joints[k, 0], -1, k - 1, "joints parent", k) for k in range(n)]
    prismatic = [_table_index(joints[k, 1], 0, 1, "joints type", k) for k in range(n)]
    if not (np.isfinite(q).all() and all(np.isfinite(a).all() for t in target_arrays for a in t)):
        return 1
    rotations, origins, axes = np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
    for k in range(n):
        place, shift = joints[k, 5:14].reshape(3, 3), joints[k, 14:17]
        p = parents[k]
        base = place if p < 0 else rotations[p] @ place
        origins[k] = shift if p < 0 else origins[p] + rotations[p] @ shift
        axes[k] = base @ joints[k, 2:5]
        if prismatic[k]:
            rotations[k] = base
            origins[k] += q[k] * axes[k]
        else:
            rotations[k] = base @ _rotation_about(joints[k, 2:5], q[k])
    H, g = np.zeros((n, n)), np.zeros(n)
    for s in range(nt):
        p = _table_index(tasks[s, 0], -1, n - 1, "tasks parent", s)
        place, shift = tasks[s, 1:10].reshape(3, 3), tasks[s, 10:13]
        rotation = place if p < 0 else rotations[p] @ place
        position = shift if p < 0 else origins[p] + rotations[p] @ shift
        target_position, target_rotation, twist = target_arrays[s]
        error = np.r_[target_position - position,
                      pin.log3(np.ascontiguousarray(target_rotation @ rotation.T))]
        v = twist + tasks[s, 13:19] * error
        J = np.zeros((6, n))
        j = p
        while j >= 0:
            if prismatic[j]:
                J[:3, j] = axes[j]
            else:
                J[:3, j] = np.cross(axes[j], position - origins[j])
                J[3:, j] = axes[j]
            j = parents[j]
        weights = tasks[s, 19:25]
        H += J.T @ (weights[:, None] * J)
        g -= J.T @ (weights * v)
    H[np.diag_indices(n)] += objective[0]
    g += objective[1] * q - objective[2]
    lower = box[4] * (box[0] - q)
    upper = box[4] * (box[1] - q)
    lower = np.where(box[2] > lower, box[2], lower)  # a NaN bound stays NaN
    upper = np.where(box[3] < upper, box[3], upper)
    out[2:n + 2], out[n + 2], out[n + 3], out[n + 4] = H, g, lower, upper
    if not np.isfinite(g).all():
        return 1
    if not (lower <= upper).all():
        return 2
    side = np.where(out[1] == -1.0, -1, np.where(out[1] == 1.0, 1, 0))
    status, x = _box_qp(H, g, lower, upper, side)
    if status == 0:
        out[0], out[1] = x, side
    return status
