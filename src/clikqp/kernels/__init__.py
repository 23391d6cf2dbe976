"""Step kernels: small fused array operations of the control step.

The compiled C module (`_compiled`, built at install) is used when present; otherwise, or
when the environment variable CLIKQP_PURE_PYTHON is set to 1, the numpy reference
(`reference`) runs instead, with the same results and a slower step. A missing compiled
module is reported with a RuntimeWarning at import: it is never silent.

Callers use the module attributes (`kernels.pose_velocity(...)`), so that one switch here
changes every call site.
"""

from __future__ import annotations

import importlib
import os
import warnings
from types import ModuleType

from clikqp.kernels import reference

PURE_PYTHON_VARIABLE = "CLIKQP_PURE_PYTHON"

_compiled: ModuleType | None
try:
    _compiled = importlib.import_module("clikqp.kernels._compiled")
except ImportError as _error:  # pragma: no cover - depends on the build
    _compiled = None
    MISSING_REASON = f"clikqp.kernels._compiled could not be imported ({_error})"
    warnings.warn(
        f"{MISSING_REASON}: clikqp runs its numpy reference kernels, about twice as slow per "
        "step. Reinstall with a C compiler available to build them.",
        RuntimeWarning,
        stacklevel=2,
    )
else:
    MISSING_REASON = ""

_KERNEL_NAMES = (
    "log3", "pose_velocity", "axis_velocity", "normal_equations", "affine", "position_bounds",
    "clamp_bounds", "clip_finite", "euler_step", "dh_kinematics", "polish_qp", "qp_check",
    "low_rank_minimiser", "viable_bounds", "position_acceleration", "pose_acceleration",
    "serial_drift", "hold_step", "chain_step", "pose_target",
)
if _compiled is not None:
    _stale = [name for name in _KERNEL_NAMES if not hasattr(_compiled, name)]
    if _stale:  # a build older than this source: never half compiled, half reference
        MISSING_REASON = (f"clikqp.kernels._compiled is older than its source (no {_stale})")
        warnings.warn(
            f"{MISSING_REASON}: clikqp runs its numpy reference kernels. Reinstall "
            "(pip install -e .) to rebuild them.",
            RuntimeWarning,
            stacklevel=2,
        )
        _compiled = None

_PURE = os.environ.get(PURE_PYTHON_VARIABLE, "") == "1"
_implementation: ModuleType = reference if (_compiled is None or _PURE) else _compiled

#: True when the step runs the compiled kernels.
COMPILED: bool = _implementation is not reference

log3 = _implementation.log3
pose_velocity = _implementation.pose_velocity
axis_velocity = _implementation.axis_velocity
normal_equations = _implementation.normal_equations
affine = _implementation.affine
position_bounds = _implementation.position_bounds
clamp_bounds = _implementation.clamp_bounds
clip_finite = _implementation.clip_finite
euler_step = _implementation.euler_step
dh_kinematics = _implementation.dh_kinematics
polish_qp = _implementation.polish_qp
qp_check = _implementation.qp_check
low_rank_minimiser = _implementation.low_rank_minimiser
viable_bounds = _implementation.viable_bounds
position_acceleration = _implementation.position_acceleration
pose_acceleration = _implementation.pose_acceleration
serial_drift = _implementation.serial_drift
hold_step = _implementation.hold_step
chain_step = _implementation.chain_step
pose_target = _implementation.pose_target


def describe() -> str:
    """Return one line saying which kernels the step runs (for benchmark and CLI output)."""
    if COMPILED:
        return "compiled C kernels"
    if _compiled is None:
        return f"numpy reference kernels ({MISSING_REASON})"
    return f"numpy reference kernels ({PURE_PYTHON_VARIABLE}=1)"


__all__ = [
    "COMPILED",
    "affine",
    "axis_velocity",
    "chain_step",
    "clamp_bounds",
    "clip_finite",
    "describe",
    "dh_kinematics",
    "euler_step",
    "hold_step",
    "log3",
    "low_rank_minimiser",
    "normal_equations",
    "polish_qp",
    "pose_acceleration",
    "pose_target",
    "pose_velocity",
    "position_acceleration",
    "position_bounds",
    "qp_check",
    "reference",
    "serial_drift",
    "viable_bounds",
]
