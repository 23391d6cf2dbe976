"""A minimum distance between the origins of two frames (a hand and the head, two hands)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits.barrier import MarginLimit, positive_number


class FrameDistanceLimit(MarginLimit):
    """``|p_A(q) - p_B(q)| >= min_distance`` (m), one margin row.

    The margin is m = d - d_min, d = ``|p_A - p_B|``, its gradient n^T (Jv_A - Jv_B) with
    n = (p_A - p_B) / d (undefined at d = 0: refused there). See :class:`MarginLimit` for
    `form`, `gain` (xi m/s or gamma 1/s) and `influence_distance` (m).

    Args:
        frame_a: one frame.
        frame_b: the other frame.
        min_distance: d_min (m, > 0).
        form: "damper" or "barrier" (see :class:`MarginLimit`).
        gain: xi (m/s) of a damper, gamma (1/s) of a barrier.
        influence_distance: d_i (m) of a damper.
        class_k: alpha of a barrier; None: identity.
    """

    name = "frame_distance"

    def __init__(
        self,
        frame_a: str,
        frame_b: str,
        min_distance: float,
        form: str = "damper",
        gain: float = 0.5,
        influence_distance: float = 0.05,
        class_k: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> None:
        super().__init__(form, gain, influence_distance, class_k)
        for what, frame in (("frame_a", frame_a), ("frame_b", frame_b)):
            if not isinstance(frame, str):
                raise ModelInputError(f"frame_distance limit: {what} must be a name, "
                                      f"got {frame!r}")
        if frame_a == frame_b:
            raise ModelInputError(f"frame_distance limit: both frames are {frame_a!r}")
        self.frame_a, self.frame_b = frame_a, frame_b
        self.min_distance = positive_number(min_distance, "frame_distance limit min_distance")

    def distance(self, config: Configuration) -> float:
        """Return the distance ``|p_A - p_B|`` (m) at config."""
        return float(np.linalg.norm(config.frame_position(self.frame_a)
                                    - config.frame_position(self.frame_b)))

    def margins(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return [d - d_min] (1,) m and its gradient (1, nv)."""
        offset = config.frame_position(self.frame_a) - config.frame_position(self.frame_b)
        distance = float(np.linalg.norm(offset))
        if distance < 1e-12:
            raise ModelInputError(f"frame_distance limit: frames {self.frame_a!r} and "
                                  f"{self.frame_b!r} coincide; the distance has no gradient")
        normal = offset / distance
        gradient = normal @ (config.frame_jacobian(self.frame_a)[:3]
                             - config.frame_jacobian(self.frame_b)[:3])
        return np.array([distance - self.min_distance]), gradient[None, :]
