"""One finite-difference checker for any objective on any model, and the tangent differences
it is built on (perturbations through the model's `integrate`, so continuous joints work)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from clikqp.configuration import Configuration
from clikqp.models.base import RobotModel
from clikqp.objectives.base import Objective


def tangent_differences(
    model: RobotModel, q: np.ndarray, f: Callable[[Configuration], np.ndarray | float],
    h: float = 1e-6,
) -> np.ndarray:
    """Return the central differences of f along each velocity coordinate, shape (nv, *f's)."""
    rows = []
    for i in range(model.nv):
        step = np.zeros(model.nv)
        step[i] = h
        plus = f(Configuration(model, model.integrate(q, step, 1.0)))
        minus = f(Configuration(model, model.integrate(q, -step, 1.0)))
        rows.append((np.asarray(plus, dtype=float) - np.asarray(minus, dtype=float)) / (2 * h))
    return np.array(rows)


def check_objective_derivatives(
    objective: Objective, model: RobotModel, q: np.ndarray,
    rtol: float = 1e-6, atol: float = 1e-7,
) -> None:
    """Assert compute_gradient = FD of compute_value and, if it has one, the Hessian = FD of
    the gradient (symmetric), at q (nq,) on the model."""
    config = Configuration(model, q)
    gradient = objective.compute_gradient(config)
    assert gradient.shape == (model.nv,)
    np.testing.assert_allclose(
        gradient, tangent_differences(model, q, objective.compute_value),
        rtol=rtol, atol=atol, err_msg=f"gradient of {objective.name} at q = {q.tolist()}",
    )
    if not getattr(objective, "has_hessian", True):
        return
    hessian = objective.compute_hessian(config)
    fd_hessian = tangent_differences(model, q, objective.compute_gradient)
    np.testing.assert_allclose(
        hessian, fd_hessian, rtol=100 * rtol, atol=100 * atol,
        err_msg=f"Hessian of {objective.name} at q = {q.tolist()}",
    )
    np.testing.assert_allclose(hessian, hessian.T, rtol=0.0, atol=1e-12)
