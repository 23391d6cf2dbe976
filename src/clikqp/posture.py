"""A reference posture, the one concept behind the posture task and the posture objective."""

from __future__ import annotations

import numpy as np

from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError

__all__ = ["PostureReference"]


class PostureReference:
    """A reference configuration q_ref (n,) rad that a task or an objective attracts q to.

    One reference can be shared: a `PostureTask` and a `PostureObjective` built on the same
    object follow every `set` of it. `version` counts the changes, so that users of the
    reference can cache what they derive from it.

    Args:
        reference: q_ref (n,) rad.
    """

    def __init__(self, reference: np.ndarray) -> None:
        self.reference = _finite_vector(reference, None)
        self.version = 0

    @property
    def size(self) -> int:
        """Return n, the number of joints of the reference."""
        return self.reference.size

    def set(self, reference: np.ndarray) -> None:
        """Set q_ref (n,) rad in place."""
        self.reference[:] = _finite_vector(reference, self.size)
        self.version += 1

    def set_from_configuration(self, config: Configuration) -> None:
        """Set q_ref to the configuration's q."""
        self.set(config.q)

    def check_size(self, n: int, user: str) -> None:
        """Raise ModelInputError if the reference does not have n joints."""
        if self.size != n:
            raise ModelInputError(
                f"{user}: the posture reference has {self.size} joints, the model {n}"
            )


def as_reference(reference: np.ndarray | PostureReference) -> PostureReference:
    """Return `reference` itself if it is a PostureReference, else a new one holding it."""
    return reference if isinstance(reference, PostureReference) else PostureReference(reference)


def _finite_vector(value: object, size: int | None) -> np.ndarray:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelInputError(f"posture reference must be numbers, got {value!r}") from exc
    if array.ndim != 1 or array.size == 0 or (size is not None and array.size != size):
        expected = f"({size},)" if size is not None else "(n,)"
        raise ModelInputError(
            f"posture reference must have shape {expected}, got shape {array.shape}"
        )
    if not np.all(np.isfinite(array)):
        raise ModelInputError(f"posture reference must be finite, got {array.tolist()}")
    return array
