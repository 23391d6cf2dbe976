"""Solver settings of the floor and of pink: the accuracy every side of the benchmark is held to.

They are the benchmark's own copy of the values clikqp's backends use (so that no side stops
earlier than another); ``report.settings_mismatches`` compares them with clikqp's at run time
and the header says loudly if they have drifted apart.
"""

from __future__ import annotations

from typing import Any

# Keyword settings of each solver's own API (daqp.Model.settings, osqp.OSQP.setup,
# clarabel.DefaultSettings, piqp.DenseSolver.settings, proxqp.dense.QP.settings).
NATIVE_SETTINGS: dict[str, dict[str, Any]] = {
    "daqp": {"primal_tol": 1e-9},
    "proxqp": {
        "eps_abs": 1e-10, "eps_rel": 0.0, "check_duality_gap": True,
        "eps_duality_gap_abs": 1e-10, "eps_duality_gap_rel": 0.0, "default_mu_in": 1e-2,
        "eps_primal_inf": 0.0, "eps_dual_inf": 0.0, "max_iter": 500,
    },
    "quadprog": {},
    "osqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "polishing": False, "max_iter": 20_000,
             "raise_error": False},
    "clarabel": {"tol_gap_abs": 1e-13, "tol_gap_rel": 1e-13, "tol_feas": 1e-13, "max_iter": 500},
    "piqp": {
        "eps_abs": 1e-12, "eps_rel": 1e-12, "eps_duality_gap_abs": 1e-12,
        "eps_duality_gap_rel": 1e-12, "reg_lower_limit": 1e-14, "max_iter": 500,
    },
}

# Keyword settings through qpsolvers.solve_problem (pink's path): ProxQP's differ from its
# native ones (qpsolvers forwards no infeasibility thresholds).
QPSOLVERS_SETTINGS: dict[str, dict[str, Any]] = {
    **NATIVE_SETTINGS,
    "proxqp": {
        "eps_abs": 1e-10, "eps_rel": 0.0, "check_duality_gap": True,
        "eps_duality_gap_abs": 1e-10, "eps_duality_gap_rel": 0.0, "max_iter": 1_000,
    },
}
