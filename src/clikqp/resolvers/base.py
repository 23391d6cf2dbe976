"""The resolver interface: turn the task stack at one configuration into a joint velocity."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from clikqp import kernels
from clikqp.configuration import Configuration
from clikqp.errors import InfeasibleQPError, ModelInputError
from clikqp.limits.base import Limit
from clikqp.objectives.base import Objective
from clikqp.tasks.base import Task


@dataclass
class ObjectiveTerm:
    """An objective descended in the redundancy at rate `gain` (the paper's k0, 1/s).

    order 1 uses the gradient only (the paper); order 2 adds the Hessian, so that the step
    minimises the second-order model of Phi(q + qdot dt) and cannot overshoot the minimum.
    """

    objective: Objective
    gain: float
    order: int = 1

    def __post_init__(self) -> None:
        if not (np.isfinite(self.gain) and self.gain >= 0.0):
            raise ModelInputError(f"objective gain k0 must be finite and >= 0, got {self.gain}")
        if self.order not in (1, 2):
            raise ModelInputError(f"objective model order must be 1 or 2, got {self.order}")

    def descent_velocity(self, q: np.ndarray) -> np.ndarray:
        """Return qdot_0 = -k0 grad Phi(q), shape (n,), rad/s."""
        return -self.gain * self.objective.gradient(q)


class ObjectiveCost:
    """The objective part of a QP cost, with what does not depend on q computed once:

    hessian = diagonal I + scale sum_o k0_o dt H_o (order-2 terms),
    linear  = scale sum_o k0_o grad Phi_o(q).
    """

    def __init__(
        self, terms: Sequence[ObjectiveTerm], n: int, scale: float, diagonal: float
    ) -> None:
        self.terms = tuple(terms)
        self.size = n
        self.scale, self.diagonal = float(scale), float(diagonal)
        self._hessian = np.empty((n, n))
        self._constant_hessian = all(
            term.order == 1 or term.objective.constant_hessian for term in self.terms
        )
        self._dt = np.nan
        self._minimiser_dt = np.nan
        self._minimiser_slope = self._minimiser_offset = np.zeros(n)
        # scale sum k0 grad Phi = slope * q - offset when every gradient is diagonal-affine.
        self._slope, self._offset = np.zeros(n), np.zeros(n)
        self._affine = True
        for term in self.terms:
            form = term.objective.diagonal_affine_gradient()
            if form is None:
                self._affine = False
                break
            self._slope += self.scale * term.gain * form[0]
            self._offset += self.scale * term.gain * form[0] * form[1]

    @property
    def diagonal_hessian(self) -> bool:
        """Return True if the objective Hessian is a constant diagonal matrix."""
        return self._affine and self._constant_hessian

    def minimiser(self, q: np.ndarray, dt: float) -> np.ndarray:
        """Return -hessian^-1 linear (n,): the step that minimises this cost alone."""
        out = np.empty(q.size)
        self.write_minimiser(q, dt, out)
        return out

    def write_minimiser(self, q: np.ndarray, dt: float, out: np.ndarray) -> None:
        """Overwrite out (n,) with -hessian^-1 linear, the step that minimises this cost alone.

        With a constant diagonal Hessian and an affine gradient the step is affine in q too,
        slope' q - offset' with slope' = -slope / diag and offset' = -offset / diag, computed
        once per dt: one kernel call per step.
        """
        if self.diagonal_hessian:
            if dt != self._minimiser_dt:
                self._update_hessian(q, dt)
                diagonal = np.diagonal(self._hessian)
                self._minimiser_slope = -self._slope / diagonal
                self._minimiser_offset = -self._offset / diagonal
                self._minimiser_dt = dt
            kernels.affine(out, self._minimiser_slope, q, self._minimiser_offset)
            return
        hessian, linear = np.empty((self.size, self.size)), np.empty(self.size)
        self.write(q, dt, hessian, linear)
        out[...] = -np.linalg.solve(hessian, linear)

    def write(self, q: np.ndarray, dt: float, hessian: np.ndarray, linear: np.ndarray) -> None:
        """Overwrite hessian (n, n) and linear (n,) with the objective part of the cost."""
        self._update_hessian(q, dt)
        hessian[...] = self._hessian
        self.write_linear(q, linear)

    def add_hessian(self, q: np.ndarray, dt: float, hessian: np.ndarray) -> None:
        """Add the objective part of the Hessian to hessian (n, n) in place."""
        self._update_hessian(q, dt)
        hessian += self._hessian

    def _update_hessian(self, q: np.ndarray, dt: float) -> None:
        if not self._constant_hessian or dt != self._dt:
            own = self._hessian
            own.fill(0.0)
            for term in self.terms:
                if term.order == 2:
                    own += (term.gain * dt) * term.objective.hessian(q)
            own *= self.scale
            own.flat[:: own.shape[0] + 1] += self.diagonal
            self._dt = dt

    def write_linear(self, q: np.ndarray, linear: np.ndarray) -> None:
        """Overwrite linear (n,) with scale sum k0 grad Phi(q)."""
        if self._affine:
            kernels.affine(linear, self._slope, q, self._offset)
            return
        linear.fill(0.0)
        for term in self.terms:
            linear += (self.scale * term.gain) * term.objective.gradient(q)


class Resolver(ABC):
    """Solves one CLIK step: returns qdot for the tasks, objectives and limits it was built with.

    `events` lists what the resolver did out of the ordinary (relaxed bounds, solver
    fallbacks), one dict per event with at least "time" (s) and "kind".
    """

    name: str = "resolver"
    events: list[dict]

    @abstractmethod
    def velocity(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return the joint velocity qdot (n,) rad/s for the step from time t (s) of length dt."""

    def reset(self) -> None:  # noqa: B027 - resolvers without state need not override it
        """Forget any state kept between steps (warm starts)."""


def stack_tasks(
    tasks: Sequence[Task], config: Configuration, t: float, jacobian: np.ndarray, v: np.ndarray
) -> None:
    """Fill the stacked Jacobian (sum m, n) and task velocity (sum m,) of the tasks in place."""
    row = 0
    for task in tasks:
        j, vt = task.compute(config, t)
        jacobian[row : row + task.dim] = j
        v[row : row + task.dim] = vt
        row += task.dim


class BoxBounds:
    """The intersection of every limit's velocity bounds, in preallocated arrays.

    Bounds conflict only when q is outside its position limits and the velocity limit is too
    small to come back in one step. With `relax`, each conflicting joint then gets the bound
    nearer zero on both sides (it returns at its velocity limit) and an event is recorded.
    Without it the bounds go to the solver unchecked (q inside its limits cannot conflict, and
    the hot path stays short); a solver that reports them infeasible is answered by
    `explain`, which names the joints.
    """

    def __init__(
        self, limits: Sequence[Limit], n: int, relax: bool = False, events: list | None = None
    ) -> None:
        self.limits = tuple(limits)
        self._first: Limit | None = self.limits[0] if self.limits else None
        self._others: tuple[Limit, ...] = self.limits[1:]
        self.bounds = np.vstack((np.full(n, -np.inf), np.full(n, np.inf)))
        self.lower, self.upper = self.bounds[0], self.bounds[1]
        self._conflict = np.empty(n, dtype=bool)
        self.relax = relax
        self.events = [] if events is None else events

    def __bool__(self) -> bool:
        return bool(self.limits)

    def update(
        self, config: Configuration, dt: float, t: float = float("nan")
    ) -> tuple[np.ndarray, np.ndarray]:
        """Return (lower, upper) velocity bounds (n,) rad/s, relaxed where they conflict."""
        if self._first is not None:
            self._first.write(config, dt, self.bounds)
        for limit in self._others:
            limit.intersect(config, dt, self.bounds)
        if self.relax and np.greater(self.lower, self.upper, out=self._conflict).any():
            bad = np.flatnonzero(self._conflict)
            nearer_zero = np.where(
                np.abs(self.lower[bad]) < np.abs(self.upper[bad]), self.lower[bad], self.upper[bad]
            )
            self.lower[bad] = self.upper[bad] = nearer_zero
            self.events.append({
                "time": t, "kind": "relaxed_bounds",
                "joints": [config.model.joint_names[i] for i in bad],
            })
        return self.lower, self.upper

    def explain(self, config: Configuration) -> None:
        """Raise InfeasibleQPError naming the joints whose bounds conflict, if any do."""
        if np.greater(self.lower, self.upper, out=self._conflict).any():
            bad = np.flatnonzero(self._conflict)
            names = [config.model.joint_names[i] for i in bad]
            raise InfeasibleQPError(
                "joint velocity bounds conflict (lower > upper) for "
                + ", ".join(
                    f"{nm}: [{self.lower[i]:.6g}, {self.upper[i]:.6g}] rad/s"
                    for nm, i in zip(names, bad, strict=True)
                )
                + f" at q = {np.round(config.q, 6).tolist()} rad"
            )
