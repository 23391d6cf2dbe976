"""The solver registry: every QP solver clikqp supports, declared once, in one block each.

A block names the solver (its qpsolvers name), the package that must import for it to be
usable, its native backend class, the settings that make it accurate, the settings of its one
retry after a failure, and what it can do.  ``available_solvers()``, ``make_backend``, the
qpsolvers path and the tests all read this table; no other module lists solver names.

Why these settings: the defaults of several solvers stop far too early for inverse kinematics.
On 7500 random dense QPs (n = 2..8, P = J'J + damping with J possibly rank deficient, box
bounds and rows cutting through the free optimum, some bounds infinite, some equalities),
compared with an exact active-set reference, the worst error in x (infinity norm) with default
settings was: OSQP 0.17, ProxQP 2.2, Clarabel 1.7e-4, PIQP 5e-5 (each reporting success), DAQP
5e-12 and quadprog 5e-13.  With the settings below every solver stays below 5e-8 on the same
problems (below 3e-7 relative to max(1, |x|) with the cost or x scaled by 1e-3..1e3).  Keys are
the keyword names that qpsolvers 4.13's ``solve_problem`` forwards to each solver (checked in
qpsolvers/solvers/*.py); the native OSQP, Clarabel and PIQP backends pass the same names to
``osqp.OSQP.setup``, ``clarabel.DefaultSettings`` and ``piqp.DenseSolver.settings``.

Settings alone cannot make an iterative solver (OSQP, ProxQP, Clarabel, PIQP) exact when P is
nearly singular (P = J'J + 1e-6 I: errors up to 1e-3 with the settings below): their answers
are therefore polished to the exact optimum of the active set they identify, certified by the
KKT conditions (kkt.polish); the settings make that active set right.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from types import MappingProxyType
from typing import Any

from clikqp.errors import SolverNotAvailableError


@dataclass(frozen=True)
class Solver:
    """One registered QP solver and what the solve loop needs to know about it."""

    name: str  # qpsolvers' name for it, also clikqp's
    module: str  # the package that must import for the solver to be usable
    backend: str  # "module:Class" of its native backend
    settings: Mapping[str, Any]  # qpsolvers keyword names, see the module docstring
    # Settings (merged over `settings`) of one retry after a failed cold solve; the retry is
    # skipped when the solver claims primal infeasibility, unless that claim is unreliable.
    fallback: Mapping[str, Any] = field(default_factory=dict)
    # Settings of the native backend, and of its retry, when they differ from the qpsolvers
    # ones (None: the same).
    native_settings: Mapping[str, Any] | None = None
    native_fallback: Mapping[str, Any] | None = None
    exact: bool = False  # exact for its final active set: no polish needed
    warm_start: bool = False  # starts from the previous solution (natively and via initvals)
    sparse: bool = False  # takes CSC matrices (qpsolvers would convert dense ones each call)
    unreliable_infeasibility: bool = False  # its "primal infeasible" is worth a retry

    @property
    def needs_polish(self) -> bool:
        """Return True for iterative solvers, whose answers are polished and certified."""
        return not self.exact


SOLVERS: dict[str, Solver] = {}


def register(solver: Solver) -> Solver:
    """Return `solver` after adding it to the registry (a name registers once)."""
    if solver.name in SOLVERS:
        raise ValueError(f"QP solver {solver.name!r} is registered twice")
    SOLVERS[solver.name] = solver
    return solver


def _frozen(settings: dict[str, Any]) -> Mapping[str, Any]:
    return MappingProxyType(settings)


# OSQP ------------------------------------------------------------------------------------------
# ADMM: the default 1e-3 tolerances are useless here (errors up to 0.17).  1e-10 (absolute and
# relative) gives ~2e-8.  Polishing would be more accurate, but OSQP 1.1 then prints "Polishing
# not needed" to stdout on every problem without an active constraint, so it stays off.  About 1
# problem in 2500 stalls (rho pinned at its maximum, max_iter reached, error ~3e-3): those are
# retried with a different adaptive_rho_interval (the problems that stall with the default
# interval, 50, and with 25 were disjoint in 10000 random problems).  Solved problems took at
# most ~9000 iterations.  raise_error=False silences OSQP's warning about its future default.
register(Solver(
    "osqp", "osqp", "clikqp.qp.osqp_backend:OsqpBackend",
    _frozen({"eps_abs": 1e-10, "eps_rel": 1e-10, "polishing": False, "max_iter": 20_000,
             "raise_error": False}),
    fallback=_frozen({"adaptive_rho_interval": 25}),
    warm_start=True, sparse=True,
))

# ProxQP ----------------------------------------------------------------------------------------
# Augmented Lagrangian: without the duality-gap check it stops with errors up to 1e-4 even at
# eps_abs = 1e-9; with the gap check at 1e-10 the worst error is ~2e-9.  Solved problems take
# < 40 iterations; 1000 keeps the failure of an infeasible problem quick.  Through qpsolvers
# ProxQP wrongly declares ~0.6% of these feasible problems primal infeasible (~10% when the cost
# or x is scaled by 1e-3 / 10), and qpsolvers cannot pass the threshold that governs this
# (proxsuite's dense.solve takes no eps_primal_inf): such a claim is retried with a smaller
# initial mu_in, leaving 0.2% (raised as SolverFailureError).  The native backend switches
# ProxQP's own infeasibility test off (eps_primal_inf = 0; at its default threshold, 1e-4, it
# declared ~1% of these feasible problems infeasible, still ~0.1% at 1e-12): an infeasible QP
# then stops at max_iter and the failure diagnosis's LP decides.  Natively, solved problems took
# at most 33 iterations (also with the cost or x scaled by 1e-3..1e3), so 500 keeps failures
# quick (< ~20 ms); 0 false claims in 7500.
register(Solver(
    "proxqp", "proxsuite", "clikqp.qp.proxqp_backend:ProxqpBackend",
    _frozen({"eps_abs": 1e-10, "eps_rel": 0.0, "check_duality_gap": True,
             "eps_duality_gap_abs": 1e-10, "eps_duality_gap_rel": 0.0, "max_iter": 1_000}),
    fallback=_frozen({"mu_in": 1e-2}),
    native_settings=_frozen({
        "eps_abs": 1e-10, "eps_rel": 0.0, "check_duality_gap": True,
        "eps_duality_gap_abs": 1e-10, "eps_duality_gap_rel": 0.0, "default_mu_in": 1e-2,
        "eps_primal_inf": 0.0, "eps_dual_inf": 0.0, "max_iter": 500,
    }),
    native_fallback=_frozen({}),  # no false infeasibility to retry natively
    warm_start=True, unreliable_infeasibility=True,
))

# DAQP ------------------------------------------------------------------------------------------
# Dual active-set: exact for its final active set.  primal_tol (default 1e-6) is how far a
# constraint may be violated before it enters the active set; 1e-9 takes the worst error from
# ~4e-11 to ~1e-12 at no measurable cost.
register(Solver(
    "daqp", "daqp", "clikqp.qp.daqp_backend:DaqpBackend", _frozen({"primal_tol": 1e-9}),
    exact=True, warm_start=True,
))

# quadprog --------------------------------------------------------------------------------------
# Goldfarb-Idnani dual active-set: exact (worst error ~1e-12) with its defaults.
register(Solver(
    "quadprog", "quadprog", "clikqp.qp.quadprog_backend:QuadprogBackend", _frozen({}),
    exact=True,
))

# Clarabel --------------------------------------------------------------------------------------
# Interior point: tolerances of 1e-13 are needed for 1e-6 in x when a constraint is nearly (but
# not) active (1e-10 gives 9e-6), and when the cost is scaled down (cost x 1e-3 with 1e-12 still
# gives 1e-6).  Its Ruiz equilibration helps badly scaled problems but made it cycle without
# converging (MaxIterations, error 3.5) on ~1 problem in 3000: such failures are retried with
# equilibration off.
register(Solver(
    "clarabel", "clarabel", "clikqp.qp.clarabel_backend:ClarabelBackend",
    _frozen({"tol_gap_abs": 1e-13, "tol_gap_rel": 1e-13, "tol_feas": 1e-13, "max_iter": 500}),
    fallback=_frozen({"equilibrate_enable": False, "tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12,
                      "tol_feas": 1e-12}),
    sparse=True,
))

# PIQP ------------------------------------------------------------------------------------------
# Proximal interior point: its proximal regularisation floor (reg_lower_limit, default 1e-10)
# limits accuracy to ~2e-6 even with 1e-12 tolerances; a 1e-14 floor gives ~1e-7.
register(Solver(
    "piqp", "piqp", "clikqp.qp.piqp_backend:PiqpBackend",
    _frozen({"eps_abs": 1e-12, "eps_rel": 1e-12, "eps_duality_gap_abs": 1e-12,
             "eps_duality_gap_rel": 1e-12, "reg_lower_limit": 1e-14, "max_iter": 500}),
))


@lru_cache(maxsize=1)
def _importable() -> tuple[str, ...]:
    """Return the registered solvers whose package imports and that qpsolvers provides."""
    try:
        import qpsolvers
    except ImportError:
        return ()
    found = []
    for name, solver in SOLVERS.items():
        try:
            importlib.import_module(solver.module)
        except ImportError:
            continue
        if name in qpsolvers.available_solvers:
            found.append(name)
    return tuple(found)


def available_solvers() -> list[str]:
    """Return the names of the registered solvers that are installed, in registry order."""
    return list(_importable())


def lookup(name: str) -> Solver:
    """Return the registered, installed solver called `name` (case-insensitive); raise
    SolverNotAvailableError listing the installed ones otherwise."""
    key = name.strip().lower()
    if key not in _importable():
        raise SolverNotAvailableError(name, available_solvers())
    return SOLVERS[key]


#: Each solver's accurate settings (qpsolvers keyword names), read-only: for benchmarks and
#: callers that build their own solver objects.
SOLVER_SETTINGS: Mapping[str, Mapping[str, Any]] = MappingProxyType(
    {name: s.settings for name, s in SOLVERS.items()}
)

#: The settings each native backend starts from (a solver's `native_settings`, else its
#: `settings`), read-only.
NATIVE_SETTINGS: Mapping[str, Mapping[str, Any]] = MappingProxyType(
    {name: s.settings if s.native_settings is None else s.native_settings
     for name, s in SOLVERS.items()}
)
