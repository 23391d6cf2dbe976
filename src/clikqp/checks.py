"""Checks of plain arguments that several layers share (one check, one message)."""

from __future__ import annotations

import math

import numpy as np

from clikqp.errors import ModelInputError


def check_seconds(dt: object, what: str = "time step dt") -> float:
    """Return `dt` as a float if it is a positive, finite number of seconds.

    Args:
        dt: the value to check (a Python or numpy number; bool is refused).
        what: how the message names it, e.g. "solve_ik: dt".

    Returns:
        dt as a float, s.

    Raises:
        ModelInputError: naming `what` and the value.
    """
    if isinstance(dt, bool) or not isinstance(dt, int | float | np.integer | np.floating):
        raise ModelInputError(
            f"{what} must be a number of seconds, got {dt!r} ({type(dt).__name__})")
    value = float(dt)
    if not 0.0 < value < math.inf:
        raise ModelInputError(f"{what} must be positive and finite (s), got {value}")
    return value
