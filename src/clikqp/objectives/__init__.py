"""Objectives: what to optimise in the redundancy (a gradient, optionally a Hessian).

An objective enters a resolver through `clikqp.ObjectiveTerm` with its gain k0 and order.
"""

from clikqp.objectives.base import Objective
from clikqp.objectives.joint_range import LiegeoisObjective, PNormObjective
from clikqp.objectives.manipulability import ManipulabilityObjective
from clikqp.objectives.posture import PostureObjective, equilibrium_reference

__all__ = [
    "LiegeoisObjective",
    "ManipulabilityObjective",
    "Objective",
    "PNormObjective",
    "PostureObjective",
    "equilibrium_reference",
]
