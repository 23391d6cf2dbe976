"""Per-solver settings that make each QP solver return the true optimum (to well below 1e-6).

The defaults of several solvers stop far too early for inverse kinematics: on random dense QPs
with active box bounds and inequality rows, with their default settings, OSQP was off by up to
3.3 (in the infinity norm of x), ProxQP by up to 1.3, PIQP by 2.5e-4 and Clarabel by 6e-5,
while each reported success.  The values below were chosen by comparing against an exact
active-set reference on several thousand random problems (n = 2..8, rank-deficient J'J + damping
Hessians, box bounds and rows cutting through the free optimum, some bounds infinite); the worst
error obtained with them is noted per solver.  Keys are the keyword names of qpsolvers 4.13's
``solve_problem`` for each solver, which forwards them to the solver.
"""

from __future__ import annotations

from typing import Any

SOLVER_SETTINGS: dict[str, dict[str, Any]] = {
    # ADMM: the default 1e-3 tolerances are useless here.  1e-11 (absolute and relative) reaches
    # ~3e-8.  Polishing would be more accurate, but OSQP 1.1 then prints "Polishing not needed"
    # to stdout on every problem without an active constraint, so it stays off.  Adaptive rho
    # every 25 iterations (default: 50) avoids a stall seen on 1 in ~5000 problems (max_iter hit
    # with a 3e-3 error).  raise_error=False keeps OSQP from warning about its future default.
    "osqp": {
        "eps_abs": 1e-11,
        "eps_rel": 1e-11,
        "polishing": False,
        "adaptive_rho_interval": 25,
        "max_iter": 100_000,
        "raise_error": False,
    },
    # Augmented Lagrangian: without the duality-gap check it stops with errors up to 1e-4 even at
    # eps_abs = 1e-9.  With the gap check at 1e-10 the worst error is ~1e-9.  qpsolvers can only
    # forward proxsuite's ``dense.solve`` keywords; the infeasibility thresholds, which need to be
    # tighter (see PROXQP_NATIVE_SETTINGS), are only reachable through the native backend.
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
    # from 3e-10 to ~4e-12 at no measurable cost.
    "daqp": {
        "primal_tol": 1e-9,
    },
    # Goldfarb-Idnani dual active-set: exact (worst error ~1e-11) with its only settings.
    "quadprog": {},
    # Interior point: 1e-12 gap and feasibility tolerances are needed for 1e-6 in x when a
    # constraint is nearly (but not) active (1e-10 gives 9e-6).  Its Ruiz equilibration made it
    # cycle without converging (MaxIterations, error 3.5) on 1 problem in 3000; disabling it
    # fixed that and every other case (worst error 4.6e-7).
    "clarabel": {
        "tol_gap_abs": 1e-12,
        "tol_gap_rel": 1e-12,
        "tol_feas": 1e-12,
        "equilibrate_enable": False,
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

# Extra ProxQP settings for the native dense backend (attributes of ``QP.settings``).  With the
# default 1e-4 infeasibility thresholds ProxQP declares about 1 feasible problem in 1000 primal
# infeasible (badly scaled ones, |x| ~ 100) after a handful of iterations; 1e-8 removed them all.
PROXQP_NATIVE_SETTINGS: dict[str, Any] = {
    **SOLVER_SETTINGS["proxqp"],
    "eps_primal_inf": 1e-12,
}
