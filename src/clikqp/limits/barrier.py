"""Rows G qdot <= h that keep margins h_i(q) >= 0: velocity dampers or control barriers.

A limit of this kind measures margins m(q) (r,) (m: how far a frame is inside its box, how
much two frames are farther apart than their minimum distance) with their gradients
dm/dq (r, nv) in the tangent space, and bounds how fast each margin may shrink. Two forms:

* "damper" (Faverjon and Tournassoud's velocity damper, as `CollisionLimit`): a margin
  closer than the influence distance d_i (m) gets the row
      -dm/dq qdot <= xi m / d_i      (xi m/s: the approach speed allowed at d_i),
  a margin beyond d_i no row. The rate xi / d_i (1/s) is capped at 1 / dt.
* "barrier" (a control barrier function, the way pink's barriers write it): every margin
  gets the row
      -dm/dq qdot <= gamma alpha(m)   (gamma 1/s, alpha a class-K function, default m),
  gamma capped at 1 / dt. pink's variable is a displacement dq = qdot dt, so its rows are
  -J dq / dt <= gamma alpha(m): the same rows in velocity units.

With either, to first order, m_{k+1} = m_k + dt dm/dq qdot >= (1 - rate dt) m_k >= 0: a
margin that is non-negative stays so, and a violated one (m < 0) is pushed back (the
damper at most at xi m/s). The curvature of m leaves an O(|qdot|^2 dt^2) slack.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from collections.abc import Callable

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits.base import Limit

FORMS = ("damper", "barrier")


def positive_number(value: object, what: str) -> float:
    """Return `value` as a finite float > 0 or raise ModelInputError naming it."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating) \
            or not math.isfinite(value) or value <= 0.0:
        raise ModelInputError(f"{what} must be a finite number > 0, got {value!r}")
    return float(value)


class MarginLimit(Limit):
    """Velocity-damper or control-barrier rows keeping margins m(q) >= 0 (see the module).

    `form` "damper" (default) or "barrier"; `gain` xi (m/s) for a damper, gamma (1/s) for
    a barrier; `influence_distance` d_i (m) of the damper; `class_k` alpha of the barrier
    (default the identity), a function of the margins (r,) m returning (r,) m.
    Subclasses give :meth:`margins`.

    Args:
        form: "damper" or "barrier".
        gain: xi (m/s) of a damper, gamma (1/s) of a barrier, > 0.
        influence_distance: d_i (m, > 0): a damper's margin counts within it.
        class_k: alpha, a function of the margins (r,) m returning (r,) m; None: identity.
    """

    has_box = False

    def __init__(
        self,
        form: str = "damper",
        gain: float = 0.5,
        influence_distance: float = 0.05,
        class_k: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> None:
        if form not in FORMS:
            raise ModelInputError(f"{self.name} limit: form must be one of {FORMS}, got {form!r}")
        self.form = form
        self.gain = positive_number(gain, f"{self.name} limit gain")
        self.influence_distance = positive_number(influence_distance,
                                                  f"{self.name} limit influence_distance")
        if class_k is not None and not callable(class_k):
            raise ModelInputError(f"{self.name} limit: class_k must be callable, got {class_k!r}")
        self.class_k = class_k

    def __repr__(self) -> str:
        """Return the limit's form and gains."""
        return (f"{type(self).__name__}(form={self.form!r}, gain={self.gain:g}, "
                f"influence_distance={self.influence_distance:g})")

    @abstractmethod
    def margins(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return the margins m (r,) m and their gradients dm/dq (r, nv) at config."""

    def inequalities(
        self, config: Configuration, dt: float
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Return (G (r, nv), h (r,)) m/s with G = -dm/dq, or None when no row is active."""
        values, gradients = self.margins(config)
        if self.form == "barrier":
            rate = min(self.gain, 1.0 / dt)
            alpha = values if self.class_k is None else np.asarray(self.class_k(values), float)
            return -gradients, rate * alpha
        close = values < self.influence_distance
        if not close.any():
            return None
        rate = min(self.gain / self.influence_distance, 1.0 / dt)
        # In violation the bound turns positive: push back, at most at xi m/s.
        bound = np.maximum(rate * values[close], -self.gain)
        return -gradients[close], bound
