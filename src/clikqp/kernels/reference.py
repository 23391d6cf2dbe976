"""The numpy definition of every step kernel: what the compiled module computes.

Each function has the signature and effect of its compiled twin in `_compiled.c`. They run
when the C module is not built (or with CLIKQP_PURE_PYTHON=1), and the tests hold the
compiled kernels to them.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def log3(out: np.ndarray, rotation: np.ndarray) -> None:
    """Write the rotation vector (3,) rad of rotation (3, 3), angle in [0, pi], into out."""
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
) -> None:
    """Write target_twist + [Kp (p_d - p); Ko log(R_d R^T)] (6,) into out."""
    angular = pin.log3(target_rotation @ rotation.T)
    linear = position_gain * (target_position - position)
    out[:3] = target_twist[:3] + linear
    out[3:] = target_twist[3:] + orientation_gain * angular


def axis_velocity(
    out: np.ndarray,
    target_velocity: np.ndarray,
    target: np.ndarray,
    actual: np.ndarray,
    gains: np.ndarray,
    start: int,
    step: int,
) -> None:
    """Write target_velocity[k] + gains (target[k] - actual[k]) (m,) into out, for the axes
    k = start, start + step, ... of the (3,) vectors."""
    m = out.shape[0]
    if m < 1 or start < 0 or step < 1 or start + (m - 1) * step > 2:
        raise ValueError(
            f"axes start={start}, step={step} for {m} rows do not index a 3-vector"
        )
    axes = slice(start, start + (m - 1) * step + 1, step)
    out[...] = target_velocity[axes] + gains * (target[axes] - actual[axes])


def normal_equations(
    hessian: np.ndarray,
    linear: np.ndarray,
    jacobian: np.ndarray,
    velocity: np.ndarray,
    weight: float,
    accumulate: bool,
) -> None:
    """hessian (n, n) = [hessian +] w J^T J; linear (n,) -= w J^T v, for J (m, n), v (m,)."""
    gram = weight * (jacobian.T @ jacobian)
    if accumulate:
        hessian += gram
    else:
        hessian[...] = gram
    linear -= weight * (jacobian.T @ velocity)


def affine(out: np.ndarray, slope: np.ndarray, x: np.ndarray, offset: np.ndarray) -> None:
    """Write slope * x - offset (n,) into out."""
    out[...] = slope * x - offset


def position_bounds(bounds: np.ndarray, limits: np.ndarray, q: np.ndarray, scale: float) -> None:
    """Write scale * (limits - q) into bounds (2, n); limits (2, n), q (n,)."""
    bounds[...] = scale * (limits - q)


def clamp_bounds(bounds: np.ndarray, limits: np.ndarray) -> None:
    """Raise bounds[0] to at least limits[0] and lower bounds[1] to at most limits[1], (2, n).

    A NaN bound stays NaN (for the solver's input check to report); limits are finite or
    infinite, never NaN.
    """
    low, high = bounds[0], bounds[1]
    np.copyto(low, limits[0], where=low < limits[0])
    np.copyto(high, limits[1], where=high > limits[1])


def clip_finite(x: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> bool:
    """Clip x (n,) into [lower, upper] in place and return True; False (x untouched) if x
    has a NaN or infinite entry."""
    if not np.isfinite(x).all():
        return False
    np.minimum(x, upper, out=x)
    np.maximum(x, lower, out=x)
    return True


def euler_step(q: np.ndarray, qdot: np.ndarray, dt: float) -> bool:
    """Advance q (n,) by qdot (n,) dt in place and return True; False (q untouched) if qdot
    has a NaN or infinite entry."""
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
) -> None:
    """Write the tool position (3,) m, rotation (3, 3) and Jacobian (6, n) of a modified-DH arm.

    Row i of table (n, 5) is [alpha_{i-1}, a_{i-1}, d_i, theta_offset_i, prismatic_i]; link i
    is RotX(alpha) TransX(a) RotZ(theta) TransZ(d), then the tool offset (3,) in the last frame.
    """
    alpha, length, d, theta = (table[:, k].copy() for k in range(4))
    prismatic = table[:, 4] != 0.0
    d[prismatic] += q[prismatic]
    theta[~prismatic] += q[~prismatic]
    frame = np.eye(4)
    axes, origins = np.empty((q.size, 3)), np.empty((q.size, 3))
    for i in range(q.size):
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


def polish_box(
    out: np.ndarray,
    x: np.ndarray,
    P: np.ndarray,
    q: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    guess_tol: float,
    feas_tol: float,
    dual_tol: float,
) -> bool:
    """Write the KKT-certified optimum near x of the QP with equality rows A x = b (A (me, n))
    and lower <= x <= upper into out (n,) and return True, or return False: clikqp.qp.kkt's
    general polishing rounds."""
    from clikqp.qp.kkt import polish_rounds  # kkt calls this module: import at call time

    box = (None, None, A if A.shape[0] else None, b if b.shape[0] else None, lower, upper)
    polished = polish_rounds(x, P, q, box, guess_tol, feas_tol, dual_tol)
    if polished is None:
        return False
    out[...] = polished
    return True
