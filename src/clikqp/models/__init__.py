"""Robot models: the kinematics of every frame, for the paper's arms and any URDF.

`PlanarArm` and `ModifiedDHArm` are closed-form serial arms; `PinocchioRobot` (alias
`PinocchioArm`) reads a URDF (or a robot shipped by example-robot-data, found in the installed
package) through Pinocchio, with a fixed, planar or free-flyer base.
"""

from clikqp.models.base import RobotModel
from clikqp.models.dh import DHLink, ModifiedDHArm
from clikqp.models.pinocchio_arm import (
    PinocchioArm,
    PinocchioRobot,
    load_urdf_model,
    lock_joints,
)
from clikqp.models.planar import PlanarArm
from clikqp.models.robot_data import example_robot_urdf, list_example_robots

__all__ = [
    "DHLink",
    "ModifiedDHArm",
    "PinocchioArm",
    "PinocchioRobot",
    "PlanarArm",
    "RobotModel",
    "example_robot_urdf",
    "list_example_robots",
    "load_urdf_model",
    "lock_joints",
]
