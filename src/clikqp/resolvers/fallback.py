"""A resolver that survives solver failures: retry with a second solver, or hold the position."""

from __future__ import annotations

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import InfeasibleQPError, ModelInputError, SolverFailureError
from clikqp.resolvers.base import Resolver

#: The failure policies: retry with the fallback resolver, or (after it, if any) hold still.
FALLBACK_MODES = ("fallback_solver", "hold")

#: The errors a step may recover from; every other error (bad input, NaN target) propagates.
RECOVERABLE_ERRORS = (SolverFailureError, InfeasibleQPError)


class FallbackResolver(Resolver):
    """Wrap a primary resolver so that a failed step falls back instead of ending the run.

    When the primary's step raises :class:`SolverFailureError` or :class:`InfeasibleQPError`,
    or returns a non-finite velocity (treated as a solver failure):

    - the ``fallback`` resolver (the same method built with another solver), if given, solves
      the step instead;
    - if there is no fallback, or it fails too, mode ``"hold"`` returns qdot = 0 (hold the
      position: the last configuration the run reached is the last safe one), while mode
      ``"fallback_solver"`` re-raises the last error.

    Every recovery appends one dict to :attr:`events`: ``time`` (s), ``kind``
    (``"fallback_solver"`` or ``"hold"``), ``error`` and ``error_type`` (the primary's
    exception), plus ``fallback_error`` / ``fallback_error_type`` when the fallback failed too.
    Events the wrapped resolvers record themselves (say, relaxed bounds) are forwarded to
    :attr:`events` in the order they happen, so the wrapper hides none of them.
    The step index is not known here; the simulation can add it. :meth:`reset` resets both
    resolvers and starts a new, empty events list, since a reset marks the start of a new run
    (``simulate`` calls it first); a list taken from an earlier run keeps its events.

    Args:
        primary: the resolver that solves each step first.
        fallback: the resolver that solves a step the primary failed; None: none.
        mode: ``"fallback_solver"`` (re-raise when no fallback succeeds) or ``"hold"``.
    """

    def __init__(
        self, primary: Resolver, fallback: Resolver | None = None, mode: str = "fallback_solver"
    ) -> None:
        if mode not in FALLBACK_MODES:
            raise ModelInputError(f"fallback mode must be one of {FALLBACK_MODES}, got {mode!r}")
        if mode == "fallback_solver" and fallback is None:
            raise ModelInputError("fallback mode 'fallback_solver' needs a fallback resolver")
        self.primary = primary
        self.fallback = fallback
        self.mode = mode
        self.name = primary.name
        self.events: list[dict[str, object]] = []

    def velocity(self, config: Configuration, t: float, dt: float) -> np.ndarray:
        """Return qdot (n,) rad/s from the primary, else the fallback, else zeros (mode hold)."""
        try:
            return self._attempt(self.primary, config, t, dt)
        except RECOVERABLE_ERRORS as exc:
            primary_error: SolverFailureError | InfeasibleQPError = exc
        # A failed solve may leave a poisoned warm start behind: the next step starts cold.
        self.primary.reset()
        event: dict[str, object] = {
            "time": float(t),
            "kind": "fallback_solver",
            "error": str(primary_error),
            "error_type": type(primary_error).__name__,
        }
        if self.fallback is not None:
            try:
                qdot = self._attempt(self.fallback, config, t, dt)
            except RECOVERABLE_ERRORS as exc:
                self.fallback.reset()
                if self.mode != "hold":
                    raise
                event["fallback_error"] = str(exc)
                event["fallback_error_type"] = type(exc).__name__
            else:
                self.events.append(event)
                return qdot
        if self.mode != "hold":  # pragma: no cover - the constructor forbids this combination
            raise primary_error
        event["kind"] = "hold"
        self.events.append(event)
        return np.zeros(config.nv)

    def _attempt(
        self, resolver: Resolver, config: Configuration, t: float, dt: float
    ) -> np.ndarray:
        """Return one resolver's qdot (n,) rad/s; forward the events it recorded meanwhile."""
        own: list[dict[str, object]] = getattr(resolver, "events", [])
        seen = len(own)
        try:
            return _finite_or_raise(resolver, config, t, dt)
        finally:
            # Its own events (relaxed bounds, say) would otherwise be lost behind the wrapper.
            self.events.extend(own[seen:])

    def reset(self) -> None:
        """Forget both resolvers' warm starts and start a new :attr:`events` list (a new run)."""
        self.primary.reset()
        if self.fallback is not None:
            self.fallback.reset()
        # A new list, not clear(): a list handed out with an earlier run keeps its events.
        self.events = []


def _finite_or_raise(resolver: Resolver, config: Configuration, t: float, dt: float) -> np.ndarray:
    """Return the resolver's qdot (n,) rad/s; raise SolverFailureError if it is not finite."""
    qdot = resolver.velocity(config, t, dt)
    if not np.all(np.isfinite(qdot)):
        raise SolverFailureError(
            f"resolver '{resolver.name}' returned a non-finite velocity {np.asarray(qdot).tolist()}"
        )
    return qdot
