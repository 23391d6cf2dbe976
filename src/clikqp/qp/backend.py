"""The QP backend interface, the one solve loop every backend runs, and the factory.

    min 1/2 x'Px + q'x   s.t.   G x <= h,   A x = b,   lb <= x <= ub      (dense, small)

`QPBackend.solve` is the whole life of a call: check the data (problem.check_qp, or the
compiled one-call check against the cached structure), set the solver up for a new structure
or update its data, solve warm (the live solver object) and, if that fails, cold (a fresh one),
then once more with the solver's fallback settings; polish an iterative solver's answer to the
exact optimum of its active set and keep it only when the KKT conditions certify it; clip an
answer into the box; raise InfeasibleQPError or SolverFailureError carrying the problem when
nothing is left to try.  A backend module supplies only `_allocate` (buffers for a structure),
`_load` (this call's data into them) and `_solve_once` (update or set up, and solve).
"""

from __future__ import annotations

import importlib
import math
from abc import ABC, abstractmethod
from collections.abc import Hashable, Mapping
from typing import Any, ClassVar

import numpy as np

from clikqp import kernels
from clikqp.errors import SolverFailureError
from clikqp.qp.diagnosis import raise_failure, with_problem
from clikqp.qp.kkt import UNCONVERGED_DUAL_TOL, polish
from clikqp.qp.problem import QP, Array, Layout, check_qp
from clikqp.qp.registry import NATIVE_SETTINGS, SOLVERS, available_solvers, lookup

# What one solver call reports: (status for messages, x (n,) the caller may keep, or None,
# solved, claims the QP primal infeasible).
Outcome = tuple[object, Array | None, bool, bool]


class QPBackend(ABC):
    """Solves  min 1/2 x'Px + q'x  s.t.  Gx <= h, Ax = b, lb <= x <= ub  (dense, small) by the
    solve loop (module docstring) over one solver's setup, update and solve hooks.

    ``_solver`` is the live solver object (None: the next attempt is cold); subclasses whose
    solver objects depend on more than the layout (which bound entries are finite) set
    ``keyed`` and define ``_structure_key``.

    Args:
        settings: the solver's settings; None: its registry entry's (the accurate ones).
        polish: polish each answer on its active set; None: as the registry entry says.
        name: the solver's registry name, for a backend class shared by several solvers.
    """

    name: str
    keyed: ClassVar[bool] = False

    def __init__(
        self, settings: Mapping[str, Any] | None = None, polish: bool | None = None,
        *, name: str | None = None,
    ) -> None:
        if name is not None:
            self.name = name
        info = SOLVERS[self.name]
        self.info = info
        self.polish = info.needs_polish if polish is None else polish
        start = self._default_settings() if settings is None else settings
        self._settings = dict(start)
        fallback = self._default_fallback()
        self._fallback = {**self._settings, **fallback} if fallback else None
        self._solver: Any = None
        self._layout: Layout | None = None
        self._key: Hashable = None
        self._status: object = None
        self._claims_infeasible = False
        self._unusable: str | None = None  # why the last solved attempt's answer was unusable
        self._clip_only = False

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r})"

    def _default_settings(self) -> Mapping[str, Any]:
        """Return the settings this backend starts from (the native ones by default)."""
        return NATIVE_SETTINGS[self.name]

    def _default_fallback(self) -> Mapping[str, Any]:
        """Return the settings changed for the retry after a failed cold solve ({}: none)."""
        info = self.info
        return info.fallback if info.native_fallback is None else info.native_fallback

    def reset(self) -> None:
        """Drop the solver object so the next solve sets up afresh (cold start)."""
        self._solver = None

    # --- the hooks a backend module supplies -------------------------------------------------

    @abstractmethod
    def _allocate(self, qp: QP) -> None:
        """Size the buffers for the structure of this problem (a new layout or key)."""

    def _load(self, qp: QP) -> None:  # noqa: B027 - backends reading qp directly skip it
        """Copy this call's data into the buffers (in the solver's layout)."""

    @abstractmethod
    def _solve_once(self, qp: QP, warm: bool, settings: dict[str, Any]) -> Outcome:
        """Return the outcome of updating the live solver and solving (warm) or of setting up
        a fresh one with `settings` and solving (cold, which sets ``_solver``)."""

    def _structure_key(self, qp: QP) -> Hashable:
        """Return what the solver object depends on beyond the layout (keyed backends)."""
        return None

    # --- the loop ------------------------------------------------------------------------------

    def solve(self, P: Array, q: Array, G: Array | None = None, h: Array | None = None,
              A: Array | None = None, b: Array | None = None, lb: Array | None = None,
              ub: Array | None = None) -> Array:
        """Return the minimiser x (n,); raise ModelInputError, InfeasibleQPError or
        SolverFailureError (the last two with the problem as ``error.problem``)."""
        layout = self._layout
        if layout is not None and kernels.qp_check(layout, P, q, G, h, A, b, lb, ub):
            qp = QP(P, q, G, h, A, b, lb, ub)  # the cached structure, clean data: as given
        else:
            qp = check_qp(self.name, P, q, G, h, A, b, lb, ub)
            if qp.layout != layout:
                self._layout = None  # until _allocate has succeeded
                self._key = self._structure_key(qp) if self.keyed else None
                self._allocate(qp)
                self._layout, self._solver = qp.layout, None
                # An exact solver's answer on a box QP needs only a clip (see _into_box).
                self._clip_only = (self.info.exact and not self.polish and qp.lb is not None
                                   and qp.ub is not None)
        if self.keyed:
            key = self._structure_key(qp)
            if key != self._key:
                self._layout = None
                self._allocate(qp)
                self._layout, self._key, self._solver = qp.layout, key, None
        self._load(qp)
        if self._solver is not None:
            x = self._attempt(qp, True, self._settings)
            if x is not None:
                return x
        return self._retry(qp)

    def _retry(self, qp: QP) -> Array:
        """Return the answer of a cold solve, else of one with the fallback settings; raise."""
        x = self._attempt(qp, False, self._settings)
        if x is not None:
            return x
        fallback = self._fallback
        if fallback is not None and (
            not self._claims_infeasible or self.info.unreliable_infeasibility
        ):
            x = self._attempt(qp, False, fallback)
            if x is not None:
                self._solver = None  # the next call starts afresh with the usual settings
                return x
        self._solver = None
        if self._unusable is not None:
            raise with_problem(SolverFailureError(f"QP solver {self.name} {self._unusable}"), qp)
        raise_failure(self.name, self._describe(self._status), qp, self._claims_infeasible)

    def _attempt(self, qp: QP, warm: bool, settings: dict[str, Any]) -> Array | None:
        """Return the accepted answer of one solver call, or None (its status kept)."""
        try:
            status, x, solved, infeasible = self._solve_once(qp, warm, settings)
        except Exception as exc:
            self._solver = None
            error = SolverFailureError(f"QP solver {self.name} raised {type(exc).__name__}: {exc}")
            raise with_problem(error, qp) from exc
        if solved and self._clip_only:
            # The hot path of an exact solver on a box QP: one call checks that x is a finite,
            # writable (n,) array and clips it (it raises for any other x, which the general
            # checks below then describe).
            try:
                if kernels.clip_finite(x, qp.lb, qp.ub):
                    return x
            except (TypeError, ValueError):
                pass
        self._status, self._claims_infeasible, self._unusable = status, infeasible, None
        if x is None or x.shape != qp.q.shape or not math.isfinite(x.dot(x)):
            if solved:  # a success without a usable answer: said so if nothing else works
                said = f"(status {self._describe(status)})"
                self._unusable = (
                    f"returned no solution {said}" if x is None
                    else f"returned a solution of shape {x.shape} for n = {qp.n} {said}"
                    if x.shape != qp.q.shape
                    else f"returned a non-finite solution {said}: {x}"
                )
            return None
        if self.polish:
            # Unconverged: only a near-exact sign certificate is trusted (see kkt.py).
            polished = polish(x, qp, dual_tol=1e-9 if solved else UNCONVERGED_DUAL_TOL)
            if polished is not None:
                return self._into_box(polished, qp)
        return self._into_box(x, qp) if solved else None

    def _into_box(self, x: Array, qp: QP) -> Array:
        """Return x (n,) clipped in place into [lb, ub]; raise SolverFailureError if far out.

        Solvers satisfy bounds only to their tolerance (DAQP, OSQP: ~1e-11 here): a returned
        step that crossed a joint limit by that much would still cross it.  Violations up to
        1e-6 * max(1, |x|) are clipped away (the optimum moves by as much), larger ones mean
        the solver's answer is not a solution.
        """
        lb, ub = qp.lb, qp.ub
        if not x.flags.writeable:  # e.g. piqp hands out a read-only view on its own memory
            x = x.copy()
        if lb is not None and ub is not None and self.info.exact:
            kernels.clip_finite(x, lb, ub)  # exact solvers: a clip of rounding errors, one call
            return x
        worst = 0.0
        if ub is not None:
            worst = float((x - ub).max(initial=0.0))
        if lb is not None:
            worst = max(worst, float((lb - x).max(initial=0.0)))
        if worst > 0.0:
            if worst > 1e-6 * max(1.0, float(np.abs(x).max())):
                error = SolverFailureError(
                    f"QP solver {self.name} returned a point {worst:.3g} outside its box bounds"
                )
                raise with_problem(error, qp)
            if ub is not None:
                np.minimum(x, ub, out=x)
            if lb is not None:
                np.maximum(x, lb, out=x)
        return x

    def _describe(self, status: object) -> object:
        """Return the solver status as the failure message shows it."""
        return status


def _backend_class(path: str) -> type[QPBackend]:
    module, cls = path.split(":")
    found: type[QPBackend] = getattr(importlib.import_module(module), cls)
    return found


def make_backend(solver: str, fast: bool = True) -> QPBackend:
    """Return a backend for `solver` (case-insensitive): its native one when `fast`, else the
    general qpsolvers one; raise SolverNotAvailableError listing the installed solvers.

    Args:
        solver: the solver's name (case-insensitive; see :func:`available_solvers`).
        fast: True for the solver's native backend, False for the qpsolvers path.

    Returns:
        A backend whose ``solve(P, q, G, h, A, b, lb, ub)`` returns x.
    """
    info = lookup(solver)
    if fast:
        return _backend_class(info.backend)()
    from clikqp.qp.qpsolvers_backend import QpsolversBackend

    return QpsolversBackend(info.name)


__all__ = ["Outcome", "QPBackend", "available_solvers", "make_backend"]
