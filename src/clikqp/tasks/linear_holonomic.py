"""Linear constraints on the joints: A (q (-) q_ref) = b, and joint coupling as its special case."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.models.base import RobotModel
from clikqp.tasks.base import Task, target_vector


class LinearHolonomicTask(Task):
    """Rows A (q (-) q_ref) = b on the tangent space: m linear relations between the joints.

    q (-) q_ref = ``pin.difference(q_ref, q)`` (nv,) (q - q_ref on a vector space), so the
    current value is c(q) = A (q (-) q_ref), the error e = b - c(q) (rad or m by row) and
    J = A d(q (-) q_ref)/dq (m, nv): A itself wherever the model is a vector space. `matrix`
    A is (m, nv), `offset` b (m,), `reference` q_ref (nq,) (default: the model's
    configuration at zero joint positions). v = K e. The acceleration level takes the task
    when J is constant (A has no column on a free-flyer, planar or spherical joint):
    a = K_D (0 - J qdot) + K_P e.

    Args:
        model: the robot model (its nv, its Lie-group difference).
        matrix: A (m, nv).
        offset: b (m,), or a scalar for every row.
        reference: q_ref (nq,); None: the configuration at zero joint positions.
        gain: K (1/s), a scalar or (m,).
        weight: scale (>= 0) of the task's squared residual in weighted QPs; 0 disables it.
        cost: weight (>= 0) of each row's squared residual, a scalar or (m,).
    """

    def __init__(
        self,
        model: RobotModel,
        matrix: np.ndarray,
        offset: np.ndarray | float = 0.0,
        reference: np.ndarray | None = None,
        gain: float | np.ndarray = 1.0,
        weight: float = 1.0,
        cost: float | np.ndarray = 1.0,
    ) -> None:
        try:
            matrix = np.atleast_2d(np.array(matrix, dtype=float))
        except (TypeError, ValueError) as exc:
            raise ModelInputError(f"linear holonomic task: A must be numbers, got {matrix!r}"
                                  ) from exc
        if matrix.ndim != 2 or matrix.shape[1] != model.nv or not np.isfinite(matrix).all():
            raise ModelInputError(
                f"linear holonomic task: A must be a finite matrix (m, {model.nv}), got shape "
                f"{matrix.shape}"
            )
        self.dim = matrix.shape[0]
        super().__init__(gain, weight, cost)
        self.model = model
        self.matrix = matrix
        self.offset = target_vector(np.broadcast_to(offset, (self.dim,)), self.dim, "b")
        self.reference = (model.from_joint_positions(np.zeros(model.nv)) if reference is None
                          else model.check_configuration(reference).copy())
        used = np.any(matrix != 0.0, axis=0)
        self._constant = not np.any(used & model.curved_coordinates)

    def __repr__(self) -> str:
        """Return the task's A, b and gain."""
        return (f"{type(self).__name__}(A={self.matrix.tolist()}, b={self.offset.tolist()}, "
                f"gain={self.gain.tolist()})")

    def set_target(self, offset: np.ndarray | float) -> None:
        """Set b (m,) (rad or m by row)."""
        self.offset[:] = target_vector(np.broadcast_to(offset, (self.dim,)), self.dim, "b")

    def set_target_from_configuration(self, config: Configuration) -> None:
        """Set b to the current value A (q (-) q_ref)."""
        self.offset[:] = self.matrix @ self.model.difference(self.reference, config.q)

    def _tangent_jacobian(self, config: Configuration) -> np.ndarray:
        if self._constant:
            return self.matrix
        return self.matrix @ self.model.difference_jacobian(self.reference, config.q, 1)

    def compute(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return J (m, nv) and v = K (b - A (q (-) q_ref)) (m,)."""
        jacobian, velocity = self._buffers(config.nv)
        jacobian[...] = self._tangent_jacobian(config)
        np.multiply(self.compute_error(config), self.gain, out=velocity)
        return self._scaled(jacobian, velocity)

    def acceleration_problem(self) -> str | None:
        """Return why there are no acceleration rows (a column on a curved joint), or None."""
        if self._constant:
            return None
        return (f"{type(self).__name__} touches a free-flyer, planar or spherical joint: its "
                "Jacobian's drift is not built, no acceleration-level rows")

    def compute_acceleration(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return J = A (m, nv) and a = K_D (0 - A qdot) + K_P e (m,), constant J only."""
        problem = self.acceleration_problem()
        if problem:
            raise ModelInputError(problem)
        jacobian, _ = self._buffers(config.nv)
        jacobian[...] = self.matrix
        acceleration = self._acceleration
        acceleration[:] = self.kp * self.compute_error(config) - self.kd * (
            self.matrix @ config.velocity)
        return self._scaled(jacobian, acceleration)

    def compute_error(self, config: Configuration) -> np.ndarray:
        """Return b - A (q (-) q_ref), shape (m,)."""
        return self.offset - self.matrix @ self.model.difference(self.reference, config.q)


class JointCouplingTask(LinearHolonomicTask):
    """One row sum_i r_i q_i = b over named joints: q_1 = 0.5 q_2 is joints (j1, j2), ratios
    (1, -0.5). Positions are measured from the model's zero joint positions (rad or m).

    Args:
        model: the robot model.
        joints: two or more joint names (velocity coordinates of `model.joint_names`).
        ratios: r_i, one per joint.
        offset: b (rad or m).
        gain: K (1/s).
        weight: scale (>= 0) of the task's squared residual in weighted QPs; 0 disables it.
        cost: weight (>= 0) of the row's squared residual.
    """

    def __init__(
        self,
        model: RobotModel,
        joints: Sequence[str],
        ratios: Sequence[float],
        offset: float = 0.0,
        gain: float = 1.0,
        weight: float = 1.0,
        cost: float = 1.0,
    ) -> None:
        joints, ratios = list(joints), list(ratios)
        if len(joints) < 2 or len(joints) != len(ratios):
            raise ModelInputError(
                f"joint coupling: give two or more joints and one ratio each, got {joints} and "
                f"{ratios}"
            )
        unknown = [j for j in joints if j not in model.joint_names]
        if unknown:
            raise ModelInputError(f"joint coupling: unknown joints {unknown}; the model has "
                                  f"{list(model.joint_names)}")
        row = np.zeros((1, model.nv))
        for joint, ratio in zip(joints, ratios, strict=True):
            row[0, model.joint_names.index(joint)] += float(ratio)
        self.joints = tuple(joints)
        super().__init__(model, row, offset, gain=gain, weight=weight, cost=cost)
