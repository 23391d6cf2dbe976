"""Dense QP backends for one control step: one solve loop over six solvers, KKT checks.

``make_backend(name, fast=True)`` returns a backend whose ``solve(P, q, G=None, h=None,
A=None, b=None, lb=None, ub=None)`` returns the minimiser; the solvers are those of the
registry (``available_solvers()``).
"""

from clikqp.qp.backend import QPBackend, make_backend
from clikqp.qp.kkt import kkt_residuals
from clikqp.qp.problem import QP, check_qp
from clikqp.qp.registry import SOLVER_SETTINGS, SOLVERS, available_solvers

__all__ = [
    "QP",
    "SOLVERS",
    "SOLVER_SETTINGS",
    "QPBackend",
    "available_solvers",
    "check_qp",
    "kkt_residuals",
    "make_backend",
]
