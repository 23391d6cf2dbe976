"""Joint posture: drive q towards a reference configuration."""

from __future__ import annotations

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.models.base import RobotModel
from clikqp.posture import PostureReference, as_reference
from clikqp.tasks.base import Task, target_vector


class PostureTask(Task):
    """n rows J = I, v = v_ref + K (q_ref - q) (rad/s); a regulariser or a low-priority task.

    `reference` is an array (nq,) rad or a `PostureReference` shared with other users. On a
    model whose configurations are not a vector space (a floating base, continuous or
    spherical joints: pass it as `model`), the task has nv rows, its error is the Lie-group
    difference q_ref (-) q = ``pin.difference(q, q_ref)`` (nv,) and its Jacobian the exact
    derivative -d difference / dq (the identity at q = q_ref); give the root's rows cost 0
    to leave a floating base free. The acceleration level takes vector spaces only.

    Args:
        reference: q_ref, an array (nq,) rad or a shared :class:`~clikqp.posture.PostureReference`.
        gain: K (1/s), a scalar or one value per row.
        weight: scale (>= 0) of the task's squared residual in weighted QPs; 0 disables it.
        cost: weight (>= 0) of each row's squared residual, a scalar or one value per row.
        model: the robot model, needed when its configurations are not a vector space
            (then the task has nv rows); None: nq rows, q_ref - q.
    """

    def __init__(
        self,
        reference: np.ndarray | PostureReference,
        gain: float | np.ndarray = 1.0,
        weight: float = 1.0,
        cost: float | np.ndarray = 1.0,
        model: RobotModel | None = None,
    ) -> None:
        self.posture = as_reference(reference)
        self.model = model
        self._on_group = model is not None and not getattr(model, "vector_space", True)
        if model is not None:
            self.posture.check_size(model.nq, "posture task")
        self.dim = model.nv if model is not None else self.posture.size
        super().__init__(gain, weight, cost)
        self.target_velocity = np.zeros(self.dim)
        identity = np.eye(self.dim)
        self._identity = identity if self.row_scale is None else identity * self.row_scale[:, None]
        self._diagonal: np.ndarray | None = None  # the diagonal of the last compute's J
        self._vector_diagonal = np.ones(self.dim) if self.row_scale is None else self.row_scale
        self._free_root: np.ndarray | None = None  # diag J where the curved rows cost 0
        if self._on_group and self.row_scale is not None:
            curved = np.asarray(getattr(model, "curved_coordinates", np.zeros(self.dim, bool)))
            if curved.shape == (self.dim,) and not np.any(self.row_scale[curved]):
                # -d difference / dq is I on every coordinate but the curved joints' blocks
                # (Pinocchio's dDifference is block diagonal): with those rows at cost 0 the
                # scaled Jacobian is diag(row_scale), the same at every q.
                self._free_root = self.row_scale.copy()
                self._free_root[curved] = 0.0
                self._free_root_jacobian = np.diag(self._free_root)

    @property
    def reference(self) -> np.ndarray:
        """Return q_ref (n,) rad (the shared reference's array)."""
        return self.posture.reference

    def set_target(self, reference: np.ndarray, velocity: np.ndarray | None = None) -> None:
        """Set q_ref (n,) rad and its velocity (n,) rad/s."""
        self.posture.set(reference)
        self.target_velocity[:] = (
            0.0 if velocity is None else target_vector(velocity, self.dim, "posture velocity")
        )

    def set_target_from_configuration(self, config: Configuration) -> None:
        """Set q_ref to the configuration's q, at rest."""
        self.posture.check_size(config.nq, "posture task")
        self.posture.set_from_configuration(config)
        self.target_velocity.fill(0.0)

    @property
    def jacobian_is_diagonal(self) -> bool:
        """Return True on a vector space, and on a group when the curved joints' rows cost 0
        (for configurations of the task's own model)."""
        return not self._on_group or self._free_root is not None

    def diagonal_jacobian(self) -> np.ndarray | None:
        """Return the diagonal (n,) of the last `compute`'s Jacobian when it is diagonal: on
        a vector space always (the row scales), on a group when the curved joints' rows
        (a floating base) cost 0; else None."""
        return self._diagonal

    def compute(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return the identity (n, n) and v = v_ref + K (q_ref - q), (n,) rad/s."""
        if self._on_group:
            if self._free_root is not None and config.model is self.model:
                return self._compute_free_root(config)
            self._diagonal = None
            return self._compute_on_group(config)
        self._diagonal = self._vector_diagonal
        if config.nq != self.dim:
            self.posture.check_size(config.nq, "posture task")
        velocity = self._velocity
        np.subtract(self.posture.reference, config.q, out=velocity)
        velocity *= self.gain
        velocity += self.target_velocity
        if self.row_scale is not None:
            velocity *= self.row_scale
        return self._identity, velocity

    def _compute_free_root(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return diag(row_scale) with the curved rows 0, and v, on a group whose curved
        coordinates' rows cost 0 (no Jacobian to compute: it is the same at every q)."""
        self.posture.check_size(config.nq, "posture task")
        velocity = self._velocity
        np.multiply(config.model.difference(config.q, self.posture.reference), self.gain,
                    out=velocity)
        velocity += self.target_velocity
        assert self.row_scale is not None and self._free_root is not None
        velocity *= self.row_scale
        self._diagonal = self._free_root
        return self._free_root_jacobian, velocity

    def _compute_on_group(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return J = -d(q_ref (-) q)/dq (nv, nv) and v = v_ref + K (q_ref (-) q) on a group."""
        self.posture.check_size(config.nq, "posture task")
        model = config.model
        reference = self.posture.reference
        jacobian, velocity = self._buffers(config.nv)
        np.negative(model.difference_jacobian(config.q, reference, 0), out=jacobian)
        np.multiply(model.difference(config.q, reference), self.gain, out=velocity)
        velocity += self.target_velocity
        return self._scaled(jacobian, velocity)

    def compute_acceleration(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return the identity (n, n) and a = K_D (v_ref - qdot) + K_P (q_ref - q), rad/s^2."""
        if self._on_group:
            raise ModelInputError(
                "posture task: the acceleration level takes vector-space models only (this "
                "model has a floating base, continuous or spherical joints)"
            )
        if config.nq != self.dim:
            self.posture.check_size(config.nq, "posture task")
        acceleration = self._acceleration
        np.subtract(self.target_velocity, config.velocity, out=acceleration)
        acceleration *= self.kd
        acceleration += self.kp * (self.posture.reference - config.q)
        if self.row_scale is not None:
            acceleration *= self.row_scale
        return self._identity, acceleration

    def compute_error(self, config: Configuration) -> np.ndarray:
        """Return q_ref - q, shape (n,), rad (the Lie-group difference on a group, (nv,))."""
        if self._on_group:
            return config.model.difference(config.q, self.posture.reference)
        return self.posture.reference - config.q
