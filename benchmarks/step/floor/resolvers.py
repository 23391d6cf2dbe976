"""The floor's resolvers: the same QP (or projected-gradient, SNS or weighted-least-norm step) as
clikqp's, a few numpy calls.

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
        c2 = np.subtract(q, self.middle, out=self.c2)
        c2 *= self.grad_scale
        return self.levels(jacobian, v, lb, ub, self.p2, c2)

    def levels(self, jacobian: Array, v: Array, lb: Array, ub: Array, p2: Array, c2: Array
               ) -> Array:
        """Return the two levels' solution (n,): J x = v in the box, then 1/2 x'P2 x + c2'x
        with J's row space held at level 1's (level 1 alone if J has full column rank)."""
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
        return self.level2.solve(p2, c2, lb, ub, basis, basis @ np.clip(x1, lb, ub))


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
        return self.project(jacobian, v, self.coefficient * (q - self.middle))

    def project(self, jacobian: Array, v: Array, qdot0: Array) -> Array:
        """Return J#(v - J qdot0) + qdot0 (n,), J# the (damped) pseudoinverse."""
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


SNS_BOUND_TOLERANCE = 1e-10  # rad/s: a joint this close outside its box counts as inside


def _inside(qdot: Array, lb: Array, ub: Array) -> bool:
    """Return whether qdot is within [lb, ub] up to SNS_BOUND_TOLERANCE."""
    return bool(np.all((qdot >= lb - SNS_BOUND_TOLERANCE) & (qdot <= ub + SNS_BOUND_TOLERANCE)))


class SaturationInNullSpace:
    """SNS (Flacco, De Luca, Khatib), the basic algorithm with best-scale memory: from the
    projected-gradient step (qdot_0 as the projected gradient's), while a joint leaves the box,
    saturate the most critical one (the smallest feasible task scale among the joints outside)
    and re-solve with the others; when they cannot meet the task (fewer than m, or J_free
    rank deficient), scale the task by the best scale found. If qdot_0 itself cannot be kept
    in the box, again with qdot_0 = 0. numpy: one m x m solve when no bound binds."""

    def __init__(self, joints: JointSpec, spec: ResolverSpec, dt: float) -> None:
        om = OmA(joints, spec, dt)
        self.middle = om.middle
        self.coefficient = -spec.k0 * om.h / (1.0 + om.curvature)
        self.rank_tolerance = spec.rank_tolerance
        self.bounds = Bounds(joints, dt)
        self.lb, self.ub = self.bounds.lb, self.bounds.ub

    def velocity(self, q: Array, jacobian: Array, v: Array) -> Array:
        """Return qdot (n,) rad/s within the box."""
        lb, ub = self.bounds(q)
        qdot0 = self.coefficient * (q - self.middle)
        qdot = qdot0 + jacobian.T @ np.linalg.solve(jacobian @ jacobian.T, v - jacobian @ qdot0)
        if not _inside(qdot, lb, ub):
            qdot, inside = self._saturate(jacobian, v, qdot0, lb, ub)
            if not inside:
                qdot, inside = self._saturate(jacobian, v, np.zeros_like(qdot0), lb, ub)
                if not inside:  # no scale fits the box: its point nearest 0
                    qdot = np.zeros_like(qdot0)
        return np.clip(qdot, lb, ub)

    def _saturate(self, jacobian: Array, v: Array, qdot0: Array, lb: Array, ub: Array
                  ) -> tuple[Array, bool]:
        """Return (qdot, whether it is inside the box) of the saturation loop from qdot0."""
        m, n = jacobian.shape
        free = np.ones(n, dtype=bool)
        nominal = qdot0.copy()
        reference = float(np.linalg.svd(jacobian, compute_uv=False)[0])
        best: tuple[Array, Array, float] | None = None
        while True:
            pinv = self._pinv(jacobian[:, free], m, reference)
            if pinv is None:  # the free joints cannot meet the task: scale it
                if free.all():  # the whole J has lost rank
                    raise ValueError("singular task Jacobian")
                if best is None:  # no set had a feasible scale
                    return nominal, False
                free, nominal, scale = best
                pinv = self._pinv(jacobian[:, free], m, reference)
                assert pinv is not None
                qdot = nominal.copy()
                qdot[free] += pinv @ (scale * v - jacobian @ nominal)
                return qdot, _inside(qdot, lb, ub)
            a = pinv @ v
            qdot = nominal.copy()
            qdot[free] -= pinv @ (jacobian @ nominal)
            b = qdot[free].copy()
            qdot[free] += a
            if _inside(qdot, lb, ub):
                return qdot, True
            enter, leave = _scale_window(a, b, lb[free], ub[free])
            scale = min(float(leave.min()), 1.0)
            if max(float(enter.max()), 0.0) <= scale + 1e-12 and (
                best is None or scale > best[2]
            ):
                best = (free.copy(), nominal.copy(), max(scale, 0.0))
            outside = (qdot[free] < lb[free]) | (qdot[free] > ub[free])
            joint = int(np.flatnonzero(free)[np.argmin(np.where(outside, leave, np.inf))])
            free[joint] = False
            nominal[joint] = min(max(qdot[joint], lb[joint]), ub[joint])

    def _pinv(self, block: Array, m: int, reference: float) -> Array | None:
        """Return the pseudoinverse (k, m) of J's free columns, None if they lose rank."""
        if block.shape[1] < m:
            return None
        u, singular, vt = np.linalg.svd(block, full_matrices=False)
        if singular[-1] <= self.rank_tolerance * reference:
            return None
        return (vt.T / singular) @ u.T


def _scale_window(a: Array, b: Array, lb: Array, ub: Array) -> tuple[Array, Array]:
    """Return per joint the s at which s a + b enters and leaves [lb, ub] (enter > leave: never
    inside).

    Moving along a, joint i enters through the bound behind it and leaves through the one
    ahead (ub_i if a_i > 0, lb_i if a_i < 0), at s = (bound - b_i) / a_i; with a_i = 0 it is
    inside for every s or for none.
    """
    ahead, behind = np.where(a > 0.0, ub, lb), np.where(a > 0.0, lb, ub)
    moving = a != 0.0
    safe = np.where(moving, a, 1.0)
    still_in = (b >= lb - SNS_BOUND_TOLERANCE) & (b <= ub + SNS_BOUND_TOLERANCE)
    enter = np.where(moving, (behind - b) / safe, np.where(still_in, -np.inf, np.inf))
    leave = np.where(moving, (ahead - b) / safe, np.where(still_in, np.inf, -np.inf))
    return enter, leave


class WeightedLeastNorm:
    """Chan and Dubey: qdot = W^-1 J' (J W^-1 J' + d^2 I)^-1 v, w_i = 1 + |dH/dq_i| while
    |dH/dq_i| grows (W = I on the first step), H = sum r^2 / (4 (q_max - q)(q - q_min))."""

    def __init__(self, joints: JointSpec, spec: ResolverSpec) -> None:
        self.lower, self.upper = joints.lower, joints.upper
        self.range2 = (joints.upper - joints.lower) ** 2
        self.damping2 = spec.damping**2
        self.previous: Array | None = None
        self.lb = self.ub = None

    def velocity(self, q: Array, jacobian: Array, v: Array) -> Array:
        """Return qdot (n,) rad/s."""
        above, below = self.upper - q, q - self.lower
        gradient = self.range2 * (2.0 * q - self.upper - self.lower) / (4.0 * above**2 * below**2)
        magnitude = np.abs(gradient)
        weights = (np.ones_like(q) if self.previous is None
                   else np.where(magnitude > np.abs(self.previous), 1.0 + magnitude, 1.0))
        self.previous = gradient
        scaled = jacobian / weights
        gram = scaled @ jacobian.T
        if self.damping2:
            gram.flat[:: gram.shape[0] + 1] += self.damping2
        return scaled.T @ np.linalg.solve(gram, v)


FloorResolver = (WeightedQP | HierarchicalQP | ProjectedGradient | SaturationInNullSpace
                 | WeightedLeastNorm)
NATIVES_PER_RESOLVER = {"weighted_qp": 1, "hierarchical_qp": 2, "projected_gradient": 0,
                        "sns": 0, "weighted_least_norm": 0}


def make_resolver(joints: JointSpec, spec: ResolverSpec, dt: float,
                  natives: list[NativeSolver], rows: int) -> FloorResolver:
    """Return the floor resolver of `spec.kind` on its native solvers (`rows` task rows)."""
    if spec.kind == "weighted_qp":
        return WeightedQP(joints, spec, dt, natives)
    if spec.kind == "hierarchical_qp":
        return HierarchicalQP(joints, spec, dt, natives)
    if spec.kind == "projected_gradient":
        return ProjectedGradient(joints, spec, dt, rows)
    if spec.kind == "sns":
        return SaturationInNullSpace(joints, spec, dt)
    if spec.kind == "weighted_least_norm":
        return WeightedLeastNorm(joints, spec)
    raise ValueError(f"the floor has no resolver {spec.kind!r}")
