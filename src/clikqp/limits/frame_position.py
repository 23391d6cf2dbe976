"""A frame's origin kept inside an axis-aligned box of the world."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError
from clikqp.limits.barrier import MarginLimit


class FramePositionLimit(MarginLimit):
    """lower <= p(q) <= upper (m, world axes) for a frame's origin, as margin rows.

    `lower` and `upper` (3,) m may hold -inf / inf (no bound on that side of that axis):
    the margins are upper - p and p - lower on the bounded sides, their gradients -+ the
    frame's linear Jacobian rows. See :class:`MarginLimit` for `form`, `gain` (xi m/s or
    gamma 1/s) and `influence_distance` (m).

    Args:
        frame: the frame whose origin stays in the box.
        lower: the box's lower corner (3,) m, world axes; -inf: no bound.
        upper: the box's upper corner (3,) m; inf: no bound.
        form: "damper" or "barrier" (see :class:`MarginLimit`).
        gain: xi (m/s) of a damper, gamma (1/s) of a barrier.
        influence_distance: d_i (m) of a damper.
        class_k: alpha of a barrier; None: identity.
    """

    name = "frame_position"

    def __init__(
        self,
        frame: str,
        lower: np.ndarray | Sequence[float],
        upper: np.ndarray | Sequence[float],
        form: str = "damper",
        gain: float = 0.5,
        influence_distance: float = 0.05,
        class_k: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> None:
        super().__init__(form, gain, influence_distance, class_k)
        if not isinstance(frame, str):
            raise ModelInputError(f"frame_position limit: frame must be a name, got {frame!r}")
        bounds = []
        for what, value in (("lower", lower), ("upper", upper)):
            try:
                array = np.array(value, dtype=float)
            except (TypeError, ValueError) as exc:
                raise ModelInputError(f"frame_position limit: {what} must be 3 numbers (m), "
                                      f"got {value!r}") from exc
            if array.shape != (3,) or np.isnan(array).any():
                raise ModelInputError(f"frame_position limit: {what} must be 3 numbers (m), "
                                      f"got {value!r}")
            bounds.append(array)
        self.lower, self.upper = bounds
        if np.any(self.lower >= self.upper):
            raise ModelInputError(f"frame_position limit: empty box, lower {self.lower.tolist()}"
                                  f" >= upper {self.upper.tolist()} on some axis")
        self.frame = frame
        self._upper_axes = np.flatnonzero(np.isfinite(self.upper))
        self._lower_axes = np.flatnonzero(np.isfinite(self.lower))
        if not (self._upper_axes.size or self._lower_axes.size):
            raise ModelInputError("frame_position limit: no finite bound")

    def margins(self, config: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Return [upper - p; p - lower] on the bounded sides (r,) m and gradients (r, nv)."""
        position = config.frame_position(self.frame)
        linear = config.frame_jacobian(self.frame)[:3]
        values = np.concatenate((self.upper[self._upper_axes] - position[self._upper_axes],
                                 position[self._lower_axes] - self.lower[self._lower_axes]))
        gradients = np.vstack((-linear[self._upper_axes], linear[self._lower_axes]))
        return values, gradients
