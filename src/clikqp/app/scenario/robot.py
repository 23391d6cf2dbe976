"""The `[robot]` table: one reader per robot type, each building the model once.

The model is the one library object a scenario file is read against (its joint count sizes
`[start] q` and the limits, its frames check the tasks'), so it is built while reading.
A new robot type is one function `(robot, path) -> RobotModel` added to ROBOT_READERS; a
field shared by every type (limits, acceleration_limit) is read by `read_robot` itself.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from clikqp.app.scenario.reader import FieldReader
from clikqp.models.base import RobotModel

RobotReader = Callable[[FieldReader, Path], RobotModel]


def read_robot(robot: FieldReader, path: Path) -> RobotModel:
    """Return the model `[robot]` describes, its limits and acceleration limit set.

    Args:
        robot: the reader of the `[robot]` table.
        path: the scenario file (relative URDF paths start from its folder).

    Returns:
        The robot model.

    Raises:
        ScenarioError: naming the file and the `robot.` field.
    """
    kind = robot.choice("type", tuple(ROBOT_READERS))
    model = ROBOT_READERS[kind](robot, path)
    _set_acceleration_limit(robot, model)
    robot.check_unknown()
    return model


def _urdf(robot: FieldReader, path: Path) -> RobotModel:
    from clikqp.models.pinocchio_arm import PinocchioArm

    name = robot.get("name", str, "urdf")
    locked = tuple(robot.get("locked_joints", list, []))
    end_frame = robot.get("end_frame", str, None)
    root_joint = robot.get("root_joint", str, None)  # "free_flyer" or "planar"
    model: RobotModel
    if robot.has("example_robot"):
        model = PinocchioArm.from_example_robot(
            robot.get("example_robot", str), end_frame=end_frame, locked_joints=locked or None,
            root_joint=root_joint,
        )
    else:
        urdf = Path(robot.get("urdf", str, what="a path (or set example_robot)"))
        if not urdf.is_absolute():
            urdf = path.parent / urdf
        if end_frame is None:
            raise robot.fail("end_frame", "missing; expected the end frame's name")
        model = PinocchioArm.from_urdf(urdf, end_frame, locked_joints=locked, name=name,
                                       root_joint=root_joint)
    lower, upper, velocity = read_joint_limits(
        robot, model.nv, (model.lower, model.upper, model.velocity_limit)
    )
    model.set_limits(model.joint_names, lower, upper, velocity)
    return model


def _planar(robot: FieldReader, path: Path) -> RobotModel:
    from clikqp.models.planar import PlanarArm

    name = robot.get("name", str, "planar")
    lengths = robot.vector("link_lengths")
    lower, upper, velocity = read_joint_limits(robot, lengths.size)
    return PlanarArm(lengths, lower, upper, velocity, name=name)


def _dh(robot: FieldReader, path: Path) -> RobotModel:
    from clikqp.models.dh import DHLink, ModifiedDHArm

    name = robot.get("name", str, "dh")
    rows = robot.get("links", list, what="a list of {alpha, a, d, theta_offset} tables")
    links = []
    for i, row in enumerate(rows):
        if not isinstance(row, dict):
            raise robot.fail(f"links[{i}]", "expected a table {alpha, a, d}", row)
        link = FieldReader(path, row, f"{robot.field('links')}[{i}].", robot.angle_scale)
        links.append(DHLink(
            alpha=link.number("alpha") * robot.angle_scale,
            a=link.number("a"),
            d=link.number("d", 0.0),
            theta_offset=link.number("theta_offset", 0.0) * robot.angle_scale,
            prismatic=link.get("prismatic", bool, False),
        ))
        link.check_unknown()
    lower, upper, velocity = read_joint_limits(robot, len(links))
    return ModifiedDHArm(
        links, lower, upper, tool=robot.vector("tool", 3, default=[0.0, 0.0, 0.0]),
        velocity_limit=velocity, name=name,
    )


ROBOT_READERS: dict[str, RobotReader] = {"planar": _planar, "dh": _dh, "urdf": _urdf}
ROBOT_TYPES = tuple(ROBOT_READERS)


def _set_acceleration_limit(robot: FieldReader, model: RobotModel) -> None:
    """Give the model the file's `acceleration_limit` (nv,) rad/s^2, if it has one."""
    limit = robot.vector("acceleration_limit", model.nv, angles=True, default=None,
                         infinite=True)
    if limit is None:
        return
    if np.any(limit <= 0.0):
        raise robot.fail("acceleration_limit", "must be > 0 for every joint (inf: none)",
                         robot.table["acceleration_limit"])
    model.set_limits(model.joint_names, model.lower, model.upper, model.velocity_limit,
                     acceleration_limit=limit)


def read_joint_limits(
    robot: FieldReader, n: int, defaults: tuple[Any, Any, Any] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Return lower, upper (n,) rad and velocity limits (n,) rad/s (or None), each checked;
    `defaults` (the URDF's) make every field optional."""
    given = defaults is not None
    lower = robot.vector("lower", n, angles=True, default=None if given else ..., infinite=True)
    upper = robot.vector("upper", n, angles=True, default=None if given else ..., infinite=True)
    velocity = robot.vector("velocity_limit", n, angles=True, default=None)
    if defaults is not None:
        lower = defaults[0] if lower is None else lower
        upper = defaults[1] if upper is None else upper
        velocity = defaults[2] if velocity is None else velocity
    if np.any(lower >= upper):
        bad = np.flatnonzero(lower >= upper).tolist()
        raise robot.fail("lower", f"must be below 'upper' for every joint (not joints {bad})")
    if velocity is not None and np.any(velocity <= 0.0):
        raise robot.fail("velocity_limit", "must be > 0 for every joint", velocity.tolist())
    return lower, upper, velocity
