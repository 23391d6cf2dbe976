"""Yoshikawa's manipulability of a frame's task Jacobian, as an objective to maximise.

w(q) = sqrt(det(J J^T)), J the chosen rows (m, nv) of the frame's world-aligned Jacobian
(the task's position rows: x-y for the planar case A, x-z for case B). w is the volume of
the velocity ellipsoid, the product of J's singular values, and vanishes at a singularity.

The objective minimised is Phi = -log w (dimensionless), for three reasons:

* scale: multiplying every length by s multiplies w by s^m but only shifts log w, so grad
  Phi = -trace(J+ dJ/dq_i) does not depend on units or arm size, and one gain k0 (1/s) means
  the same on the planar arm, the DH arm and a Panda (the gradient of w itself is in m^m);
* singularities: -log w = -sum_k log sigma_k is a barrier. Its gradient grows like
  1/sigma_min as a singular value falls, so the self-motion pushes harder the nearer the
  arm gets, where the pull of -w stays bounded and fades with the other singular values;
* products: the log turns the product of singular values into a sum, so no single large
  sigma_k hides a small one in the gradient.

The price: Phi is infinite at a singular configuration itself. With `damping` delta > 0 the
objective is -1/2 log det(J J^T + delta^2 I) instead, finite everywhere (its gradient is
bounded by about 1/delta); delta has the unit of the rows (m for position rows).

The gradient is analytic, d log w / dq_i = trace((J J^T)^-1 dJ/dq_i J^T), from the model's
kinematic Hessian (closed form for the planar and DH arms, Pinocchio's for URDF arms). No
Hessian of Phi is given: an exact one needs third derivatives of the kinematics, and the
Gauss-Newton part alone is not the curvature of Phi (use `order = 1`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.linalg.lapack import dposv as _solve_positive

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, NonFiniteError
from clikqp.models.base import RobotModel
from clikqp.objectives.base import Objective
from clikqp.tasks.base import Task

#: Row of the (6, nv) frame Jacobian for each name: linear x, y, z then angular rx, ry, rz.
ROW_INDEX = {"x": 0, "y": 1, "z": 2, "rx": 3, "ry": 4, "rz": 5}

Rows = Sequence[str] | Sequence[int]


def jacobian_rows(rows: Rows) -> np.ndarray:
    """Return the row indices (m,) in 0..5 of axis names ("x", "rz", ...) or indices."""
    if isinstance(rows, str) or not isinstance(rows, Sequence | np.ndarray):
        raise ModelInputError(f"rows must be a list of axis names or indices, got {rows!r}")
    indices = []
    for row in rows:
        if isinstance(row, str) and row in ROW_INDEX:
            indices.append(ROW_INDEX[row])
        elif isinstance(row, int | np.integer) and not isinstance(row, bool) and 0 <= row < 6:
            indices.append(int(row))
        else:
            raise ModelInputError(
                f"rows: {row!r} is neither an axis name ({', '.join(ROW_INDEX)}) nor 0..5"
            )
    if not indices or len(set(indices)) != len(indices):
        raise ModelInputError(f"rows must be a non-empty list without repeats, got {rows!r}")
    return np.array(indices)


def task_rows(task: Task) -> tuple[str, ...]:
    """Return the Jacobian rows a task controls: its axes, rx ry rz, or all six."""
    if not task.frame_rows:
        raise ModelInputError(f"task {type(task).__name__} has no frame rows for manipulability")
    return task.frame_rows


def manipulability(jacobian: np.ndarray) -> float:
    """Return Yoshikawa's w = sqrt(det(J J^T)) of task rows J (m, nv); 0 where J J^T is singular."""
    determinant = float(np.linalg.det(jacobian @ jacobian.T))
    return float(np.sqrt(determinant)) if determinant > 0.0 else 0.0


def manipulability_gradient(
    config: Configuration, frame: str | None = None, rows: Rows = ("x", "y", "z")
) -> np.ndarray:
    """Return dw/dq (nv,) of w = sqrt(det(J J^T)), unit of w per rad: w trace(A^-1 dJ_i J^T)."""
    objective = ManipulabilityObjective(frame, rows)
    return -objective.measure(config) * objective.compute_gradient(config)


def manipulability_series(
    model: RobotModel, q_series: np.ndarray, frame: str | None = None, rows: Rows = ("x", "y", "z")
) -> np.ndarray:
    """Return w (N,) at each configuration of q_series (N, nq), e.g. a run's samples."""
    q_series = np.asarray(q_series, dtype=float)
    if q_series.ndim != 2 or q_series.shape[1] != model.nq:
        raise ModelInputError(
            f"q_series must have shape (N, {model.nq}), got shape {q_series.shape}"
        )
    selected = jacobian_rows(rows)
    name = model.check_frame(frame)
    position, rotation, jacobian = np.empty(3), np.empty((3, 3)), np.empty((6, model.nv))
    out = np.empty(q_series.shape[0])
    if name == model.end_frame:  # the hot path's kinematics: a compiled kernel or one call
        for k, q in enumerate(q_series):
            model.kinematics(q, position, rotation, jacobian)
            out[k] = manipulability(jacobian[selected])
        return out
    for k, q in enumerate(q_series):
        model.frame_kinematics(q, name, position, rotation, jacobian)
        out[k] = manipulability(jacobian[selected])
    return out


class ManipulabilityObjective(Objective):
    """Phi = -log w, w = sqrt(det(J J^T + damping^2 I)) of the frame's Jacobian rows.

    frame None is the model's end frame; rows are axis names ("x", "y", "z", "rx", "ry",
    "rz") or indices 0..5 of the world-aligned Jacobian; damping (unit of the rows, m for
    position rows) >= 0 keeps Phi finite at singularities. Minimising Phi maximises w.

    Args:
        frame: the frame whose Jacobian rows count; None: the model's end frame.
        rows: the rows, axis names ("x", "y", "z", "rx", "ry", "rz") or indices 0..5.
        damping: the damping (>= 0, in the rows' units) that keeps Phi finite.
    """

    name = "manipulability"
    has_hessian = False

    def __init__(
        self, frame: str | None = None, rows: Rows = ("x", "y", "z"), damping: float = 0.0
    ) -> None:
        if frame is not None and not isinstance(frame, str):
            raise ModelInputError(f"frame must be a frame name or None, got {frame!r}")
        if isinstance(damping, bool) or not (
            isinstance(damping, int | float | np.floating) and np.isfinite(damping)
            and damping >= 0.0
        ):
            raise ModelInputError(f"damping must be a finite number >= 0, got {damping!r}")
        self.frame = frame
        self.rows = jacobian_rows(rows)
        self.damping = float(damping)

    def _gram(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return the rows J (m, nv) and A = J J^T + damping^2 I (m, m) at the configuration."""
        jacobian = config.frame_jacobian(self.frame)[self.rows]
        gram = jacobian @ jacobian.T
        gram.flat[:: gram.shape[0] + 1] += self.damping**2
        return jacobian, gram

    def measure(self, config: Configuration) -> float:
        """Return w = sqrt(det(J J^T + damping^2 I)) at the configuration (m^m, m position rows)."""
        return manipulability(np.hstack(
            (config.frame_jacobian(self.frame)[self.rows],
             self.damping * np.eye(self.rows.size))
        ))

    def compute_value(self, config: Configuration) -> float:
        """Return Phi = -log w (dimensionless); inf at a singular configuration (damping 0)."""
        _, gram = self._gram(config)
        sign, log_det = np.linalg.slogdet(gram)
        return -0.5 * float(log_det) if sign > 0.0 else float("inf")

    def compute_gradient(self, config: Configuration) -> np.ndarray:
        """Return grad Phi = -trace((J J^T)^-1 dJ/dq_i J^T) for each i, shape (nv,), per rad.

        Raises NonFiniteError at a singular configuration when damping is 0.
        """
        jacobian, gram = self._gram(config)
        factor, weighted, info = _solve_positive(gram, jacobian)  # weighted = A^-1 J (m, nv)
        diagonal = np.diagonal(factor)
        if info != 0 or diagonal.min() <= 1e-12 * diagonal.max():
            frame = config.model.check_frame(self.frame)
            raise NonFiniteError(
                f"manipulability of frame {frame!r} is 0 at q = {np.round(config.q, 6).tolist()}"
                " (a singular configuration): -log w has no gradient there; set damping > 0"
            )
        hessian = config.model.frame_kinematic_hessian(
            config.q, self.frame, config.frame_jacobian(self.frame)
        )
        # trace(A^-1 dJ_i J^T) = sum(A^-1 J * dJ_i), A symmetric.
        return -np.einsum("iaj,aj->i", hessian[:, self.rows, :], weighted)

    def compute_hessian(self, config: Configuration) -> np.ndarray:
        """Raise ModelInputError: manipulability gives no Hessian (use order 1)."""
        raise ModelInputError(
            "objective 'manipulability' has no Hessian (it would need third derivatives of "
            "the kinematics): use it with order = 1"
        )
