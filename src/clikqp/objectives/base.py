"""The objective interface: a scalar criterion to optimise in the redundancy.

Resolvers read an objective through the configuration (`compute_value`, `compute_gradient`,
`compute_hessian`), so a criterion may use any frame's kinematics (manipulability uses the
Jacobian). A criterion of the joints alone implements `value`, `gradient` and `hessian` of
q instead; the configuration methods then call them with the configuration's q.
"""

from __future__ import annotations

import numpy as np

from clikqp.configuration import Configuration


class Objective:
    """A twice-differentiable scalar Phi to minimise by self-motion (dimensionless)."""

    name: str = "objective"
    # True when the Hessian does not depend on q, so resolvers may compute it once.
    constant_hessian: bool = False
    # False when the objective gives no Hessian (it can then only be used with order 1).
    has_hessian: bool = True

    def __repr__(self) -> str:
        """Return e.g. LiegeoisObjective('om_a', joints=7), with the frame and the p or
        weights where the objective has them."""
        parts = [repr(self.name)]
        for attribute in ("frame", "rows", "p", "weights", "cost"):
            value = getattr(self, attribute, None)
            if value is not None and not callable(value):
                shown = (np.array2string(np.asarray(value), precision=4, separator=", ")
                         if isinstance(value, np.ndarray)
                         else f"{value:g}" if isinstance(value, float) else repr(value))
                parts.append(f"{attribute}={shown}")
        size = next((getattr(self, a).size for a in ("lower", "reference", "middle")
                     if isinstance(getattr(self, a, None), np.ndarray)), None)
        if size is not None:
            parts.append(f"joints={size}")
        return f"{type(self).__name__}({', '.join(parts)})"

    def diagonal_affine_gradient(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Return (d, c) with grad Phi(q) = d * (q - c) for every q, or None if not of that form."""
        return None

    def compute_value(self, config: Configuration) -> float:
        """Return Phi at the configuration."""
        return self.value(config.joint_positions)

    def compute_gradient(self, config: Configuration) -> np.ndarray:
        """Return grad Phi at the configuration, shape (nv,), per rad."""
        return self.gradient(config.joint_positions)

    def compute_hessian(self, config: Configuration) -> np.ndarray:
        """Return the Hessian of Phi at the configuration, shape (nv, nv), per rad^2."""
        return self.hessian(config.joint_positions)

    def value(self, q: np.ndarray) -> float:
        """Return Phi(q) for a criterion of the joints alone."""
        raise NotImplementedError(f"{type(self).__name__} is evaluated through a Configuration")

    def gradient(self, q: np.ndarray) -> np.ndarray:
        """Return grad Phi(q), shape (n,), per rad, for a criterion of the joints alone."""
        raise NotImplementedError(f"{type(self).__name__} is evaluated through a Configuration")

    def hessian(self, q: np.ndarray) -> np.ndarray:
        """Return the Hessian of Phi at q, shape (n, n), for a criterion of the joints alone."""
        raise NotImplementedError(f"{type(self).__name__} is evaluated through a Configuration")
