"""Dense QP backends for one control step: a common interface over six solvers, KKT checks."""

from clikqp.qp.backend import QPBackend, available_solvers, make_backend
from clikqp.qp.kkt import kkt_residuals
from clikqp.qp.settings import SOLVER_SETTINGS

__all__ = ["SOLVER_SETTINGS", "QPBackend", "available_solvers", "kkt_residuals", "make_backend"]
