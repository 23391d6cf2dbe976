"""clikqp: closed-loop inverse kinematics for redundant robots, one quadratic program per step.

The library's public names are those of its public modules, each of which lists its own in
``__all__`` (``from clikqp.limits import PositionLimit`` and ``from clikqp import
PositionLimit`` are the same class). They are imported on first use (PEP 562), so ``import
clikqp`` and the command line (``clikqp.app``) start without loading Pinocchio and the QP
solvers first.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

# The modules whose ``__all__`` make up the top-level namespace: the one export list.
PUBLIC_MODULES: tuple[str, ...] = (
    "clikqp.errors",
    "clikqp.models",
    "clikqp.configuration",
    "clikqp.tasks",
    "clikqp.objectives",
    "clikqp.limits",
    "clikqp.resolvers",
    "clikqp.collision",
    "clikqp.posture",
    "clikqp.trajectories",
    "clikqp.tracking",
    "clikqp.ik",
    "clikqp.simulation",
    "clikqp.steppers",
    "clikqp.metrics",
    "clikqp.qp",
)

_index: dict[str, str] | None = None


def _public_index() -> dict[str, str]:
    """Return public name -> defining public module, importing the modules once."""
    global _index
    if _index is None:
        index: dict[str, str] = {}
        for module in PUBLIC_MODULES:
            for name in importlib.import_module(module).__all__:
                index.setdefault(name, module)
        _index = index  # only once complete: a failed import leaves nothing half-read
    return _index


def __getattr__(name: str) -> Any:
    """Return a public name, importing its module on first use."""
    if name == "__all__":
        return sorted(_public_index())
    if name.startswith("__"):
        raise AttributeError(f"module 'clikqp' has no attribute {name!r}")
    if importlib.util.find_spec(f"{__name__}.{name}") is not None:
        # `from clikqp import kernels` while a module is loading: a submodule, not a name
        return importlib.import_module(f"{__name__}.{name}")
    module = _public_index().get(name)
    if module is None:
        raise AttributeError(f"module 'clikqp' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_public_index()])


if TYPE_CHECKING:  # the same names, for type checkers
    from clikqp.collision import *  # noqa: F403
    from clikqp.configuration import *  # noqa: F403
    from clikqp.errors import *  # noqa: F403
    from clikqp.ik import *  # noqa: F403
    from clikqp.limits import *  # noqa: F403
    from clikqp.metrics import *  # noqa: F403
    from clikqp.models import *  # noqa: F403
    from clikqp.objectives import *  # noqa: F403
    from clikqp.posture import *  # noqa: F403
    from clikqp.qp import *  # noqa: F403
    from clikqp.resolvers import *  # noqa: F403
    from clikqp.simulation import *  # noqa: F403
    from clikqp.tasks import *  # noqa: F403
    from clikqp.tracking import *  # noqa: F403
    from clikqp.trajectories import *  # noqa: F403
