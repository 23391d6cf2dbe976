"""Per-solver settings that make each QP solver return the true optimum (to well below 1e-6).

The defaults of several solvers stop far too early for inverse kinematics.  On 7500 random
dense QPs (n = 2..8, P = J'J + damping with J possibly rank deficient, box bounds and rows
cutting through the free optimum, some bounds infinite, some equalities), compared with an
exact active-set reference, the worst error in x (infinity norm) with default settings was:
OSQP 0.17, ProxQP 2.2, Clarabel 1.7e-4, PIQP 5e-5 (each reporting success), DAQP 5e-12 and
quadprog 5e-13.  With the settings below every solver stays below 5e-8 on the same problems
(below 3e-7 relative to max(1, |x|) with the cost or x scaled by 1e-3..1e3).  Keys are the
keyword names that qpsolvers 4.13's ``solve_problem`` forwards to each solver (checked in
qpsolvers/solvers/*.py); the native OSQP, Clarabel and PIQP backends pass the same names to
``osqp.OSQP.setup``, ``clarabel.DefaultSettings`` and ``piqp.DenseSolver.settings``.

Settings alone cannot make an iterative solver (OSQP, ProxQP, Clarabel, PIQP) exact when P is
nearly singular (P = J'J + 1e-6 I: errors up to 1e-3 with the settings below): the backends
therefore polish their answers to the exact optimum of the active set they identify, certified
by the KKT conditions (kkt.polish).  The settings make that active set right.
"""

from __future__ import annotations

from typing import Any

SOLVER_SETTINGS: dict[str, dict[str, Any]] = {
    # ADMM: the default 1e-3 tolerances are useless here (errors up to 0.17).  1e-10 (absolute
    # and relative) gives ~2e-8.  Polishing would be more accurate, but OSQP 1.1 then prints
    # "Polishing not needed" to stdout on every problem without an active constraint, so it stays
    # off.  About 1 problem in 2500 stalls (rho pinned at its maximum, max_iter reached, error
    # ~3e-3): those are retried once with SOLVER_FALLBACK_SETTINGS.  Solved problems took at most
    # ~9000 iterations.  raise_error=False silences OSQP's warning about its future default.
    "osqp": {
        "eps_abs": 1e-10,
        "eps_rel": 1e-10,
        "polishing": False,
        "max_iter": 20_000,
        "raise_error": False,
    },
    # Augmented Lagrangian: without the duality-gap check it stops with errors up to 1e-4 even at
    # eps_abs = 1e-9; with the gap check at 1e-10 the worst error is ~2e-9.  Solved problems take
    # < 40 iterations; 1000 keeps the failure of an infeasible problem quick.  Through qpsolvers
    # ProxQP wrongly declares ~0.6% of these feasible problems primal infeasible (~10% when the
    # cost or x is scaled by 1e-3 / 10), and qpsolvers cannot pass the threshold that governs
    # this (proxsuite's dense.solve takes no eps_primal_inf): no keyword tried removes it.  Such a
    # claim is retried once with a smaller initial mu_in (SOLVER_FALLBACK_SETTINGS), leaving 0.2%
    # (raised as SolverFailureError); the native backend (PROXQP_NATIVE_SETTINGS) has 0 in 7500.
    "proxqp": {
        "eps_abs": 1e-10,
        "eps_rel": 0.0,
        "check_duality_gap": True,
        "eps_duality_gap_abs": 1e-10,
        "eps_duality_gap_rel": 0.0,
        "max_iter": 1_000,
    },
    # Dual active-set: exact for its final active set.  primal_tol (default 1e-6) is how far a
    # constraint may be violated before it enters the active set; 1e-9 takes the worst error
    # from ~4e-11 to ~1e-12 at no measurable cost.
    "daqp": {
        "primal_tol": 1e-9,
    },
    # Goldfarb-Idnani dual active-set: exact (worst error ~1e-12) with its defaults.
    "quadprog": {},
    # Interior point: tolerances of 1e-13 are needed for 1e-6 in x when a constraint is nearly
    # (but not) active (1e-10 gives 9e-6), and when the cost is scaled down (cost x 1e-3 with
    # 1e-12 still gives 1e-6).  Its Ruiz equilibration helps badly scaled problems but made it
    # cycle without converging (MaxIterations, error 3.5) on ~1 problem in 3000: such failures
    # are retried with equilibration off (SOLVER_FALLBACK_SETTINGS).
    "clarabel": {
        "tol_gap_abs": 1e-13,
        "tol_gap_rel": 1e-13,
        "tol_feas": 1e-13,
        "max_iter": 500,
    },
    # Proximal interior point: its proximal regularisation floor (reg_lower_limit, default 1e-10)
    # limits accuracy to ~2e-6 even with 1e-12 tolerances; a 1e-14 floor gives ~1e-7.
    "piqp": {
        "eps_abs": 1e-12,
        "eps_rel": 1e-12,
        "eps_duality_gap_abs": 1e-12,
        "eps_duality_gap_rel": 1e-12,
        "reg_lower_limit": 1e-14,
        "max_iter": 500,
    },
}

# Settings (merged over SOLVER_SETTINGS) for one retry after a failure, through qpsolvers.  The
# retry is skipped when the solver reports primal infeasibility, except for ProxQP whose claim is
# unreliable.  OSQP's rare stalls (~1 in 2500: rho pinned at its maximum, error ~3e-3) depend on
# when rho adapts: the problems that stall with the default interval (50) and with 25 were
# disjoint in 10000 random problems.
SOLVER_FALLBACK_SETTINGS: dict[str, dict[str, Any]] = {
    "osqp": {"adaptive_rho_interval": 25},
    "proxqp": {"mu_in": 1e-2},
    "clarabel": {
        "equilibrate_enable": False,
        "tol_gap_abs": 1e-12,
        "tol_gap_rel": 1e-12,
        "tol_feas": 1e-12,
    },
}

# Settings of the native ProxQP backend (attributes of ``proxqp.dense.QP.settings``).  ProxQP's
# own infeasibility test is unreliable here: at its default threshold (1e-4) it declared ~1% of
# these feasible problems primal infeasible after a few iterations, and still ~0.1% at 1e-12.
# It is switched off (0): an infeasible QP then stops at max_iter and raise_failure's LP decides.
# Solved problems took at most 33 iterations (also with the cost or x scaled by 1e-3..1e3), so
# 500 keeps failures quick (< ~20 ms).  An initial mu_in of 1e-2 (default 1e-1) helps as well.
PROXQP_NATIVE_SETTINGS: dict[str, Any] = {
    "eps_abs": 1e-10,
    "eps_rel": 0.0,
    "check_duality_gap": True,
    "eps_duality_gap_abs": 1e-10,
    "eps_duality_gap_rel": 0.0,
    "default_mu_in": 1e-2,
    "eps_primal_inf": 0.0,
    "eps_dual_inf": 0.0,
    "max_iter": 500,
}
