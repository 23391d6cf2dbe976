"""A :class:`RobotModel` backed by a Pinocchio kinematic model built from a URDF file."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path

import numpy as np
import pinocchio as pin

from clikqp.errors import ModelInputError
from clikqp.models.base import RobotModel
from clikqp.models.robot_data import example_robot_urdf

_LOCAL_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_compute_frame_jacobian = pin.computeFrameJacobian


class PinocchioArm(RobotModel):
    """An arm whose joints are all 1-DoF (revolute or prismatic), end frame chosen by name.

    Limits come from the model (URDF): position limits in rad (m for prismatic joints), velocity
    limits in rad/s (m/s); a non-positive URDF velocity limit means "not given" and becomes inf.
    Joints that do not move the end frame (another branch of a tree) get zero Jacobian columns.
    """

    def __init__(self, model: pin.Model, end_frame: str, name: str | None = None) -> None:
        _check_one_dof_joints(model)
        self._model = model
        self._data = model.createData()
        self.end_frame = end_frame
        self.frame_id = _frame_id(model, end_frame)
        self.name = name or model.name or "pinocchio_arm"
        names = [str(n) for n in list(model.names)[1:]]
        lower = np.array(model.lowerPositionLimit, dtype=float)
        upper = np.array(model.upperPositionLimit, dtype=float)
        unbounded = [n for n, lo, hi in zip(names, lower, upper, strict=True)
                     if not (math.isfinite(lo) and math.isfinite(hi))]
        if unbounded:
            raise ModelInputError(f"joints without finite position limits: {unbounded}")
        velocity = np.array(model.velocityLimit, dtype=float)
        velocity[velocity <= 0.0] = np.inf
        self.set_limits(names, lower.tolist(), upper.tolist(), velocity.tolist())
        self._single_joint = self.nq == 1
        self._frame_ids = {
            str(f.name): _frame_id(model, str(f.name)) for f in model.frames
        }
        self._frames_q = np.full(self.nq, np.nan)  # q of the last all-frames kinematics
        self._translation: np.ndarray | None = None
        self._rotation: np.ndarray | None = None
        self._bind_placement_views()

    def __getstate__(self) -> dict[str, object]:
        """Return the picklable state: everything but the Data and the views into it."""
        state = self.__dict__.copy()
        for key in ("_data", "_translation", "_rotation"):
            del state[key]
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        """Restore from :meth:`__getstate__` with a fresh Data (copies never share one)."""
        self.__dict__.update(state)
        self._data = self._model.createData()
        self._frames_q = np.full(self.nq, np.nan)
        self._bind_placement_views()

    def _bind_placement_views(self) -> None:
        """Keep live numpy views of data.oMf[frame_id] if the bindings give views (4.1 does).

        computeFrameJacobian refreshes that placement, so the hot path then copies it out with
        no updateFramePlacement call and no new Python objects.
        """
        placement = self._data.oMf[self.frame_id]
        translation, rotation = placement.translation, placement.rotation
        live = self._views_follow_kinematics(translation, rotation)
        self._translation = translation if live else None
        self._rotation = rotation if live else None

    @property
    def model(self) -> pin.Model:
        """Return the Pinocchio model (only the joints of this arm; locked joints removed)."""
        return self._model

    @property
    def data(self) -> pin.Data:
        """Return the Pinocchio data that :meth:`kinematics` writes into."""
        return self._data

    def kinematics(
        self, q: np.ndarray, position: np.ndarray, rotation: np.ndarray, jacobian: np.ndarray
    ) -> None:
        """Fill the end-frame position (3,) m, rotation (3, 3) and Jacobian (6, n) at q (n,)."""
        frame_jacobian = _compute_frame_jacobian(
            self._model, self._data, q, self.frame_id, _LOCAL_WORLD_ALIGNED
        )
        if self._single_joint:  # the bindings return a (6,) vector for a 6 x 1 matrix
            jacobian[:, 0] = frame_jacobian
        else:
            jacobian[...] = frame_jacobian
        if self._translation is not None and self._rotation is not None:
            position[...] = self._translation
            rotation[...] = self._rotation
        else:
            placement = pin.updateFramePlacement(self._model, self._data, self.frame_id)
            position[...] = placement.translation
            rotation[...] = placement.rotation

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Return the name of every frame of the model (links, joints, fixed frames)."""
        return tuple(self._frame_ids)

    def frame_kinematics(
        self,
        q: np.ndarray,
        frame: str,
        position: np.ndarray,
        rotation: np.ndarray,
        jacobian: np.ndarray,
    ) -> None:
        """Fill a frame's position (3,) m, rotation (3, 3) and world-aligned Jacobian (6, n).

        The joint Jacobians and frame placements are computed once per q for all frames.
        """
        frame_id = self._frame_ids.get(frame)
        if frame_id is None:
            self.check_frame(frame)  # raises, naming the frames
            return
        if not np.array_equal(q, self._frames_q):
            pin.computeJointJacobians(self._model, self._data, q)
            pin.updateFramePlacements(self._model, self._data)
            self._frames_q[:] = q
        frame_jacobian = pin.getFrameJacobian(
            self._model, self._data, frame_id, _LOCAL_WORLD_ALIGNED
        )
        jacobian[...] = frame_jacobian.reshape(6, self.nv)
        placement = self._data.oMf[frame_id]
        position[...] = placement.translation
        rotation[...] = placement.rotation

    def _views_follow_kinematics(self, translation: np.ndarray, rotation: np.ndarray) -> bool:
        """Return whether the cached placement views track computeFrameJacobian (bindings)."""
        q = self.middle + 0.25 * (self.upper - self.lower)
        _compute_frame_jacobian(self._model, self._data, q, self.frame_id, _LOCAL_WORLD_ALIGNED)
        reference = self._model.createData()
        pin.framesForwardKinematics(self._model, reference, q)
        expected = reference.oMf[self.frame_id]
        return bool(
            np.allclose(translation, expected.translation, rtol=0.0, atol=1e-12)
            and np.allclose(rotation, expected.rotation, rtol=0.0, atol=1e-12)
        )

    @classmethod
    def from_urdf(
        cls,
        path: str | PathLike[str],
        end_frame: str,
        locked_joints: Sequence[str] = (),
        locked_values: Mapping[str, float] | None = None,
        name: str | None = None,
        *,
        lock_off_chain: bool = False,
    ) -> PinocchioArm:
        """Return the arm of a URDF file, with ``locked_joints`` fixed (default value: neutral).

        ``locked_values`` gives the locked position (rad or m) of some locked joints; with
        ``lock_off_chain`` every joint that does not move ``end_frame`` is locked too.
        """
        return cls.from_full_model(
            load_urdf_model(path), end_frame, locked_joints, locked_values, name,
            lock_off_chain=lock_off_chain,
        )

    @classmethod
    def from_full_model(
        cls,
        full: pin.Model,
        end_frame: str,
        locked_joints: Sequence[str] = (),
        locked_values: Mapping[str, float] | None = None,
        name: str | None = None,
        *,
        lock_off_chain: bool = False,
    ) -> PinocchioArm:
        """Return the arm of a Pinocchio model after locking joints as in :meth:`from_urdf`."""
        frame_id = _frame_id(full, end_frame)
        locked = list(dict.fromkeys(locked_joints))
        if lock_off_chain:
            chain = set(full.supports[full.frames[frame_id].parentJoint])
            locked += [str(full.names[j]) for j in range(1, full.njoints)
                       if j not in chain and str(full.names[j]) not in locked]
        return cls(lock_joints(full, locked, locked_values), end_frame, name=name)

    @classmethod
    def from_example_robot(
        cls,
        name: str,
        end_frame: str | None = None,
        locked_joints: Sequence[str] | None = None,
    ) -> PinocchioArm:
        """Return an example-robot-data arm with per-robot default end frame and locked joints.

        ``locked_joints`` replaces the robot's default list; robots that are trees (Baxter,
        TIAGo, TALOS) also lock every joint off the chain of the end frame.
        """
        defaults = EXAMPLE_ARMS.get(name, ArmDefaults(()))
        full = load_urdf_model(example_robot_urdf(name))
        if end_frame is None:
            if not defaults.end_frames:
                raise ModelInputError(f"no default end frame for robot {name!r}; pass end_frame")
            end_frame = next(
                (f for f in defaults.end_frames if full.existFrame(f)), defaults.end_frames[0]
            )
        locked = defaults.locked_joints if locked_joints is None else tuple(locked_joints)
        values = {j: v for j, v in defaults.locked_values.items() if j in locked}
        return cls.from_full_model(
            full, end_frame, locked, values, name=name, lock_off_chain=defaults.lock_off_chain
        )


@dataclass(frozen=True)
class ArmDefaults:
    """Default end frames (first existing one wins) and joint locking of an example robot."""

    end_frames: tuple[str, ...]
    locked_joints: tuple[str, ...] = ()
    lock_off_chain: bool = False
    locked_values: Mapping[str, float] = field(default_factory=dict)


EXAMPLE_ARMS: dict[str, ArmDefaults] = {
    "panda": ArmDefaults(
        ("panda_hand_tcp", "panda_hand"), ("panda_finger_joint1", "panda_finger_joint2")
    ),
    "xarm7": ArmDefaults(("link_eef",)),
    "kinova": ArmDefaults(("j2s6s200_end_effector",)),
    "ur3": ArmDefaults(("tool0",)),
    "ur5": ArmDefaults(("tool0",)),
    "ur10": ArmDefaults(("tool0",)),
    "z1": ArmDefaults(("gripperStator",), ("jointGripper",)),
    "baxter": ArmDefaults(("left_gripper",), lock_off_chain=True),
    "tiago": ArmDefaults(("arm_tool_link",), ("torso_lift_joint",), lock_off_chain=True),
    "talos": ArmDefaults(
        ("gripper_left_base_link",), ("torso_1_joint", "torso_2_joint"), lock_off_chain=True
    ),
    "talos_arm": ArmDefaults(("gripper_left_base_link",), ("gripper_left_joint",)),
}


def load_urdf_model(path: str | PathLike[str]) -> pin.Model:
    """Return the fixed-base kinematic Pinocchio model of a URDF file (no geometry, no mimic)."""
    urdf = Path(path)
    if not urdf.is_file():
        raise ModelInputError(f"URDF file not found: {urdf}")
    try:
        return pin.buildModelFromUrdf(str(urdf))
    except (ValueError, RuntimeError) as exc:
        raise ModelInputError(f"cannot build a model from URDF {urdf}: {exc}") from exc


def lock_joints(
    model: pin.Model, joints: Sequence[str], values: Mapping[str, float] | None = None
) -> pin.Model:
    """Return ``model`` with ``joints`` fixed at ``values`` (rad or m; default: neutral)."""
    values = dict(values or {})
    known = [str(n) for n in list(model.names)[1:]]
    unknown = [j for j in [*joints, *values] if j not in known]
    if unknown:
        raise ModelInputError(f"unknown joints {unknown}; the model has joints {known}")
    not_locked = [j for j in values if j not in joints]
    if not_locked:
        raise ModelInputError(f"locked_values given for joints that are not locked: {not_locked}")
    if not joints:
        return model
    reference = pin.neutral(model)
    for joint, value in values.items():
        jm = model.joints[model.getJointId(joint)]
        i = jm.idx_q
        if not math.isfinite(value):
            raise ModelInputError(f"locked value of joint {joint!r} is not finite: {value!r}")
        if jm.nq == 1:
            lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
            if not lo <= value <= hi:
                raise ModelInputError(
                    f"locked value {value:.6g} of joint {joint!r} is outside its limits "
                    f"[{lo:.6g}, {hi:.6g}]"
                )
            reference[i] = value
        elif jm.nq == 2 and jm.nv == 1:  # unbounded revolute stored as (cos, sin)
            reference[i : i + 2] = (math.cos(value), math.sin(value))
        else:
            raise ModelInputError(
                f"joint {joint!r} ({jm.shortname()}, nq={jm.nq}) cannot be locked at a number"
            )
    ids = [model.getJointId(j) for j in dict.fromkeys(joints)]
    return pin.buildReducedModel(model, ids, reference)


def _check_one_dof_joints(model: pin.Model) -> None:
    if model.njoints <= 1:
        raise ModelInputError(f"model {model.name!r} has no joints")
    bad = [
        f"{model.names[j]} ({model.joints[j].shortname()}, nq={model.joints[j].nq}, "
        f"nv={model.joints[j].nv})"
        for j in range(1, model.njoints)
        if model.joints[j].nq != 1 or model.joints[j].nv != 1
    ]
    if bad:
        raise ModelInputError(
            "only 1-DoF revolute/prismatic joints are supported (nq == nv == 1 per joint; "
            "continuous joints have nq=2); lock or remove: " + ", ".join(bad)
        )


def _frame_id(model: pin.Model, frame: str) -> int:
    matches = [i for i, f in enumerate(model.frames) if f.name == frame]
    if not matches:
        names = [str(f.name) for f in model.frames if f.type == pin.FrameType.BODY]
        raise ModelInputError(
            f"unknown frame {frame!r} in model {model.name!r}; it has {len(names)} body "
            f"frames, the last ones: {', '.join(names[-8:])}"
        )
    # A URDF fixed joint and its child link share a name in some files (same placement).
    bodies = [i for i in matches if model.frames[i].type == pin.FrameType.BODY]
    return (bodies or matches)[0]
