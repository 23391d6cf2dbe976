"""The floor's resolvers: the same QP (or projected-gradient step) as clikqp's, a few numpy calls.

OM A, the joint-range objective: Phi = sum ((q - middle) / range)^2 / n, gradient h (q - middle)
with the Hessian diagonal h = 2 / (n range^2); order 2 adds its curvature (k0 dt h) to P.
"""

from __future__ import annotations

import numpy as np

from benchmarks.step.floor.solvers import NativeSolver
from benchmarks.step.floor.spec import JointSpec, ResolverSpec

Array = np.ndarray


class Bounds:
    """lb = max(g (q_min - q) / dt, -v_max), ub = min(g (q_max - q) / dt, v_max), in place."""

    def __init__(self, joints: JointSpec, dt: float) -> None:
        self.lower = joints.lower + joints.margin
        self.upper = joints.upper - joints.margin
        self.scale = joints.position_gain / dt
        self.vmax = joints.velocity_limit
        self.minus_vmax = -self.vmax
        self.lb = np.empty(joints.n)
        self.ub = np.empty(joints.n)

    def __call__(self, q: Array) -> tuple[Array, Array]:
        """Return (lb, ub) (n,) rad/s at q."""
        lb, ub = self.lb, self.ub
        np.subtract(self.lower, q, out=lb)
        lb *= self.scale
        np.maximum(lb, self.minus_vmax, out=lb)
        np.subtract(self.upper, q, out=ub)
        ub *= self.scale
        np.minimum(ub, self.vmax, out=ub)
        return lb, ub


class OmA:
    """OM A's Hessian diagonal h, the middle of the ranges and the order-2 curvature k0 dt h."""

    def __init__(self, joints: JointSpec, spec: ResolverSpec, dt: float) -> None:
        span = joints.upper - joints.lower
        self.h = 2.0 / (joints.n * span**2)
        self.middle = 0.5 * (joints.lower + joints.upper)
        self.curvature = (spec.k0 * dt if spec.order == 2 else 0.0) * self.h


class WeightedQP:
    """P = J'J + lam (I + k0 dt H), c = lam k0 grad - J'v, box bounds; one native solve."""

    def __init__(self, joints: JointSpec, spec: ResolverSpec, dt: float,
                 natives: list[NativeSolver]) -> None:
        om = OmA(joints, spec, dt)
        lam, self.middle = spec.regularization, om.middle
        self.p_const = lam * np.diag(1.0 + om.curvature)
        self.grad_scale = lam * spec.k0 * om.h
        self.bounds = Bounds(joints, dt)
        (self.native,) = natives
        self.P = np.empty((joints.n, joints.n))
        self.c = np.empty(joints.n)
        self.lb, self.ub = self.bounds.lb, self.bounds.ub

    def velocity(self, q: Array, jacobian: Array, v: Array) -> Array:
        """Return qdot (n,) rad/s."""
        P, c = self.P, self.c
        np.matmul(jacobian.T, jacobian, out=P)
        P += self.p_const
        np.subtract(q, self.middle, out=c)
        c *= self.grad_scale
        c -= v @ jacobian
        lb, ub = self.bounds(q)
        return self.native.solve(P, c, lb, ub)


class HierarchicalQP:
    """Level 1: the task (J'J + reg I) in the box; level 2: OM A with J's row space kept."""

    def __init__(self, joints: JointSpec, spec: ResolverSpec, dt: float,
                 natives: list[NativeSolver]) -> None:
        om = OmA(joints, spec, dt)
        self.n, self.middle = joints.n, om.middle
        self.reg = spec.level_regularization
        self.rank_tolerance = spec.rank_tolerance
        self.p2 = np.diag(self.reg + 1.0 + om.curvature)
        self.grad_scale = spec.k0 * om.h
        self.bounds = Bounds(joints, dt)
        self.level1, self.level2 = natives
        self.P1 = np.empty((self.n, self.n))
        self.c1 = np.empty(self.n)
        self.c2 = np.empty(self.n)
        self.lb, self.ub = self.bounds.lb, self.bounds.ub

    def velocity(self, q: Array, jacobian: Array, v: Array) -> Array:
        """Return qdot (n,) rad/s: the level-2 solution (level 1 if J has full column rank)."""
        lb, ub = self.bounds(q)
        P1 = np.matmul(jacobian.T, jacobian, out=self.P1)
        P1.flat[:: self.n + 1] += self.reg
        c1 = np.matmul(v, jacobian, out=self.c1)
        np.negative(c1, out=c1)
        x1 = self.level1.solve(P1, c1, lb, ub)
        _, singular, vt = np.linalg.svd(jacobian, full_matrices=False)
        rank = int(np.count_nonzero(singular > self.rank_tolerance * max(1.0, singular[0])))
        if rank == self.n:
            return x1
        basis = vt[:rank]
        c2 = np.subtract(q, self.middle, out=self.c2)
        c2 *= self.grad_scale
        return self.level2.solve(self.p2, c2, lb, ub, basis, basis @ np.clip(x1, lb, ub))


class ProjectedGradient:
    """qdot = J'(JJ')^-1 (v - J qdot0) + qdot0, qdot0 = -k0 h (q - mid) / (1 + dt k0 h)."""

    def __init__(self, joints: JointSpec, spec: ResolverSpec, dt: float, rows: int) -> None:
        om = OmA(joints, spec, dt)
        self.middle = om.middle
        self.coefficient = -spec.k0 * om.h / (1.0 + om.curvature)
        self.damping2 = spec.damping**2
        self.rhs = np.empty((rows, 2))
        self.lb = self.ub = None

    def velocity(self, q: Array, jacobian: Array, v: Array) -> Array:
        """Return qdot (n,) rad/s."""
        qdot0 = self.coefficient * (q - self.middle)
        gram = jacobian @ jacobian.T
        if self.damping2:
            gram.flat[:: gram.shape[0] + 1] += self.damping2
        rhs = self.rhs
        rhs[:, 0] = v
        rhs[:, 1] = jacobian @ qdot0
        y = np.linalg.solve(gram, rhs)
        qdot = (y[:, 0] - y[:, 1]) @ jacobian
        qdot += qdot0
        return qdot


FloorResolver = WeightedQP | HierarchicalQP | ProjectedGradient
NATIVES_PER_RESOLVER = {"weighted_qp": 1, "hierarchical_qp": 2, "projected_gradient": 0}


def make_resolver(joints: JointSpec, spec: ResolverSpec, dt: float,
                  natives: list[NativeSolver], rows: int) -> FloorResolver:
    """Return the floor resolver of `spec.kind` on its native solvers (`rows` task rows)."""
    if spec.kind == "weighted_qp":
        return WeightedQP(joints, spec, dt, natives)
    if spec.kind == "hierarchical_qp":
        return HierarchicalQP(joints, spec, dt, natives)
    if spec.kind == "projected_gradient":
        return ProjectedGradient(joints, spec, dt, rows)
    raise ValueError(f"the floor has no resolver {spec.kind!r}")
