"""Resolvers: how one control step is solved from a stack of tasks, objectives and limits.

The paper's projected gradient, the weighted and hierarchical QPs, saturation in the null
space, weighted least norm, and `AccelerationResolution`, which runs any of those that can
at the acceleration level. Every resolver returns a joint velocity (nv,) rad/s per step.
"""

from clikqp.resolvers.acceleration import AccelerationResolution
from clikqp.resolvers.base import ObjectiveTerm, Resolver
from clikqp.resolvers.fallback import FallbackResolver
from clikqp.resolvers.frozen import FrozenStack
from clikqp.resolvers.hierarchical_qp import HierarchicalQP
from clikqp.resolvers.projected_gradient import ProjectedGradient
from clikqp.resolvers.sns import SaturationInNullSpace
from clikqp.resolvers.weighted_least_norm import WeightedLeastNorm
from clikqp.resolvers.weighted_qp import WeightedQP

__all__ = [
    "AccelerationResolution",
    "FallbackResolver",
    "FrozenStack",
    "HierarchicalQP",
    "ObjectiveTerm",
    "ProjectedGradient",
    "Resolver",
    "SaturationInNullSpace",
    "WeightedLeastNorm",
    "WeightedQP",
]
