"""Hard limits: joint boxes and inequality rows `G qdot <= h` for one step (see `Limit`).

`AccelerationLimit` and the viable acceleration box (`ViableBounds`,
`viable_acceleration_bounds`) are the acceleration level's.
"""

from clikqp.limits.acceleration import AccelerationLimit, acceleration_limit_of
from clikqp.limits.base import Limit
from clikqp.limits.collision import CollisionLimit
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.limits.viability import ViableBounds, viable_acceleration_bounds

__all__ = [
    "AccelerationLimit",
    "CollisionLimit",
    "Limit",
    "PositionLimit",
    "VelocityLimit",
    "ViableBounds",
    "acceleration_limit_of",
    "viable_acceleration_bounds",
]
