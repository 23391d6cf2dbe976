"""Hard limits: joint boxes and inequality rows `G qdot <= h` for one step (see `Limit`).

`MarginLimit` rows keep margins of frames (a box, a minimum distance) or of the centre of
mass (`ComPolygonLimit`, a support polygon) as velocity dampers or control barriers;
`FloatingBaseVelocityLimit` bounds a floating base's world velocity.

`AccelerationLimit` and the viable acceleration box (`ViableBounds`,
`viable_acceleration_bounds`) are the acceleration level's.
"""

from clikqp.limits.acceleration import AccelerationLimit, acceleration_limit_of
from clikqp.limits.barrier import MarginLimit
from clikqp.limits.base import Limit
from clikqp.limits.collision import CollisionLimit
from clikqp.limits.com_polygon import ComPolygonLimit
from clikqp.limits.floating_base import FloatingBaseVelocityLimit
from clikqp.limits.frame_distance import FrameDistanceLimit
from clikqp.limits.frame_position import FramePositionLimit
from clikqp.limits.position import PositionLimit
from clikqp.limits.velocity import VelocityLimit
from clikqp.limits.viability import ViableBounds, viable_acceleration_bounds

__all__ = [
    "AccelerationLimit",
    "CollisionLimit",
    "ComPolygonLimit",
    "FloatingBaseVelocityLimit",
    "FrameDistanceLimit",
    "FramePositionLimit",
    "Limit",
    "MarginLimit",
    "PositionLimit",
    "VelocityLimit",
    "ViableBounds",
    "acceleration_limit_of",
    "viable_acceleration_bounds",
]
