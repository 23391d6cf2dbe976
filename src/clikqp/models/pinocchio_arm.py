"""A :class:`RobotModel` backed by a Pinocchio kinematic model built from a URDF file."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from os import PathLike
from pathlib import Path

import numpy as np
import pinocchio as pin

from clikqp.errors import ModelInputError
from clikqp.models.base import RobotModel, Vector
from clikqp.models.robot_data import example_robot_urdf

_LOCAL_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_compute_frame_jacobian = pin.computeFrameJacobian
_forward_kinematics = pin.forwardKinematics
_frame_classical_acceleration = pin.getFrameClassicalAcceleration
#: How far from 1 the (cos, sin) pair of a continuous joint in q may be.
UNIT_NORM_TOLERANCE = 1e-6


class PinocchioArm(RobotModel):
    """An arm of 1-DoF joints (revolute, prismatic, continuous), end frame chosen by name.

    Limits come from the model (URDF): position limits in rad (m for prismatic joints), velocity
    limits in rad/s (m/s); a non-positive URDF velocity limit means "not given" and becomes inf.
    A continuous joint (URDF "continuous", Pinocchio's unbounded revolute) has two coordinates
    (cos, sin) in q and one velocity: nq > nv, its position limits are -inf and inf, and q
    moves through :meth:`integrate` (Pinocchio's) so that the angle can pass +-pi.
    Joints that do not move the end frame (another branch of a tree) get zero Jacobian columns.

    Args:
        model: a fixed-base Pinocchio model of 1-DoF joints (:func:`load_urdf_model`,
            :func:`lock_joints`).
        end_frame: the name of the frame that the tasks use by default.
        name: the model's name; None: the Pinocchio model's.
    """

    def __init__(self, model: pin.Model, end_frame: str, name: str | None = None) -> None:
        _check_one_dof_joints(model)
        self._model = model
        self._data = model.createData()
        self._drift_data = model.createData()  # frame_drift's: the hot path's data stays intact
        self._zero_acceleration = np.zeros(model.nv)
        self.end_frame = end_frame
        self.frame_id = _frame_id(model, end_frame)
        self.name = name or model.name or "pinocchio_arm"
        joints = list(model.joints)[1:]
        names = [str(n) for n in list(model.names)[1:]]
        # q index of each velocity coordinate's joint (its cos for a continuous joint).
        self._q_index = np.array([joint.idx_q for joint in joints])
        continuous = np.array([joint.nq == 2 for joint in joints])
        self._cos_index = self._q_index[continuous]
        self._continuous = np.flatnonzero(continuous)
        lower = np.array(model.lowerPositionLimit, dtype=float)[self._q_index]
        upper = np.array(model.upperPositionLimit, dtype=float)[self._q_index]
        lower[continuous], upper[continuous] = -np.inf, np.inf
        velocity = np.array(model.velocityLimit, dtype=float)
        velocity[velocity <= 0.0] = np.inf
        self.set_limits(names, lower.tolist(), upper.tolist(), velocity.tolist())
        self._single_joint = self.nv == 1
        self._frame_ids = {
            str(f.name): _frame_id(model, str(f.name)) for f in model.frames
        }
        self._translation: np.ndarray | None = None
        self._rotation: np.ndarray | None = None
        self._bind_placement_views()

    def __getstate__(self) -> dict[str, object]:
        """Return the picklable state: everything but the Data and the views into it."""
        state = self.__dict__.copy()
        for key in ("_data", "_drift_data", "_translation", "_rotation"):
            del state[key]
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        """Restore from :meth:`__getstate__` with a fresh Data (copies never share one)."""
        self.__dict__.update(state)
        self._data = self._model.createData()
        self._drift_data = self._model.createData()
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
    def nq(self) -> int:
        """Return the number of joint coordinates (nv plus one per continuous joint)."""
        return int(self._model.nq)

    @property
    def nv(self) -> int:
        """Return the number of velocity coordinates, one per joint."""
        return int(self._model.nv)

    def integrate(self, q: np.ndarray, qdot: np.ndarray, dt: float) -> np.ndarray:
        """Return q (nq,) moved by qdot (nv,) rad/s over dt s on the model's configuration space."""
        return np.asarray(pin.integrate(self._model, q, qdot * dt))

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Return each joint's position (nv,): q's entry, atan2(sin, cos) in [-pi, pi] rad for
        a continuous joint (q itself when there is none)."""
        if self._continuous.size == 0:
            return q
        positions = q[self._q_index]
        positions[self._continuous] = np.arctan2(q[self._cos_index + 1], q[self._cos_index])
        return positions

    def from_joint_positions(self, positions: Vector) -> np.ndarray:
        """Return q (nq,) with these joint positions (nv,) rad or m; (cos, sin) if continuous."""
        values = super().from_joint_positions(positions)
        q = np.empty(self.nq)
        q[self._q_index] = values
        angles = values[self._continuous]
        q[self._cos_index], q[self._cos_index + 1] = np.cos(angles), np.sin(angles)
        return q

    def joint_position_series(self, q_series: np.ndarray) -> np.ndarray:
        """Return the joint positions (N, nv) along configurations (N, nq) of a run, each
        continuous joint's angle unwrapped over the series (no 2 pi jumps)."""
        q_series = np.asarray(q_series, dtype=float)
        positions = q_series[:, self._q_index]
        if self._continuous.size:
            angles = np.arctan2(q_series[:, self._cos_index + 1], q_series[:, self._cos_index])
            positions[:, self._continuous] = np.unwrap(angles, axis=0)
        return positions

    def check_configuration(self, q: np.ndarray) -> np.ndarray:
        """Return q as a float array (nq,) or raise ModelInputError; (cos, sin) pairs of unit
        norm (to 1e-6) for continuous joints."""
        if (q.__class__ is not np.ndarray or q.shape != (self.nq,)) and np.ndim(q) == 1 \
                and np.shape(q) != (self.nq,):  # a vector of another size: name the joints
            raise ModelInputError(self._size_problem(np.shape(q)))
        q = super().check_configuration(q)
        if not self._cos_index.size:  # no continuous joint: nothing more to check
            return q
        norms = np.hypot(q[self._cos_index], q[self._cos_index + 1])
        bad = np.flatnonzero(np.abs(norms - 1.0) > UNIT_NORM_TOLERANCE)
        if bad.size:
            joints = [
                f"{self.joint_names[self._continuous[k]]} (q[{self._cos_index[k]}], "
                f"q[{self._cos_index[k] + 1}]) has norm {norms[k]:.6g}"
                for k in bad
            ]
            raise ModelInputError(
                "configuration q: a continuous joint takes (cos, sin) of unit norm: "
                + "; ".join(joints)
            )
        return q

    def _size_problem(self, shape: tuple[int, ...]) -> str:
        """Return why a q of this shape does not fit, naming the joints off the end frame's
        chain (a URDF loaded with its fingers or other branches left on) and the way out."""
        model = self.model
        chain = set(model.supports[model.frames[self.frame_id].parentJoint])
        extra = [str(model.names[j]) for j in range(1, model.njoints) if j not in chain]
        message = (f"configuration q must have shape ({self.nq},) for the {self.nq} coordinates "
                   f"of {list(self.joint_names)}, got shape {shape}")
        if extra:
            message += (
                f"; joints {extra} do not move the end frame {self.end_frame!r}: lock them "
                f"with from_urdf(..., locked_joints={extra}) or from_urdf(..., "
                "lock_off_chain=True)"
            )
        return message

    def frame_kinematic_hessian(
        self, q: np.ndarray, frame: str | None = None, jacobian: np.ndarray | None = None
    ) -> np.ndarray:
        """Return dJ/dq (nv, 6, nv) of the frame's world-aligned Jacobian from Pinocchio's
        kinematic Hessians: [i] = dJ/dq_i (`jacobian` is not needed)."""
        name = self.check_frame(frame)
        # Always recomputed: kinematics() at another q overwrites part of the data.
        pin.computeJointJacobians(self._model, self._data, q)
        pin.computeJointKinematicHessians(self._model, self._data)
        pin.updateFramePlacements(self._model, self._data)
        raw = pin.getFrameKinematicHessian(
            self._model, self._data, self._frame_ids[name], _LOCAL_WORLD_ALIGNED
        )
        return _hessian_from_pinocchio(np.asarray(raw), self.nv)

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

        One `computeFrameJacobian` (the forward kinematics of the frame's chain and its
        Jacobian) and one `updateFramePlacement`, as for the end frame: nothing is kept from
        an earlier q, so no comparison of q is needed (it cost more than the kinematics).
        """
        frame_id = self._frame_ids.get(frame)
        if frame_id is None:
            self.check_frame(frame)  # raises, naming the frames
            return
        frame_jacobian = _compute_frame_jacobian(
            self._model, self._data, q, frame_id, _LOCAL_WORLD_ALIGNED
        )
        if self._single_joint:  # the bindings return a (6,) vector for a 6 x 1 matrix
            jacobian[:, 0] = frame_jacobian
        else:
            jacobian[...] = frame_jacobian
        placement = pin.updateFramePlacement(self._model, self._data, frame_id)
        position[...] = placement.translation
        rotation[...] = placement.rotation

    def frame_drift(
        self, q: np.ndarray, qdot: np.ndarray, frame: str | None, out: np.ndarray
    ) -> None:
        """Write Jdot qdot (6,) [m/s^2; rad/s^2] of a frame (None: the end frame), world-aligned:
        Pinocchio's classical acceleration of the frame at (q, qdot) and zero qddot."""
        self.check_drift_arguments(q, qdot, out)
        if frame is not None and (not isinstance(frame, str) or frame not in self._frame_ids):
            self.check_frame(frame)  # raises, naming the frames
        self.frame_drift_unchecked(q, qdot, frame, out)

    def frame_drift_unchecked(
        self, q: np.ndarray, qdot: np.ndarray, frame: str | None, out: np.ndarray
    ) -> None:
        """Write Jdot qdot (6,) like :meth:`frame_drift` without its argument check (which
        costs about as much as the drift): q (nq,), qdot (nv,) and out (6,) must be valid
        float64 arrays and frame None or one of :attr:`frame_names`."""
        frame_id = self.frame_id if frame is None else self._frame_ids[frame]
        _forward_kinematics(self._model, self._drift_data, q, qdot, self._zero_acceleration)
        out[...] = _frame_classical_acceleration(
            self._model, self._drift_data, frame_id, _LOCAL_WORLD_ALIGNED
        ).vector

    def _views_follow_kinematics(self, translation: np.ndarray, rotation: np.ndarray) -> bool:
        """Return whether the cached placement views track computeFrameJacobian (bindings)."""
        bounded = np.isfinite(self.lower) & np.isfinite(self.upper)
        probe = np.full(self.nv, 0.3)  # any generic configuration inside the limits
        probe[bounded] = self.lower[bounded] + 0.625 * (self.upper - self.lower)[bounded]
        q = self.from_joint_positions(np.clip(probe, self.lower, self.upper))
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
    """Return the fixed-base kinematic Pinocchio model of a URDF file (no geometry, no mimic).

    Args:
        path: the URDF file.

    Returns:
        The Pinocchio model.
    """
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
    """Return ``model`` with ``joints`` fixed at ``values`` (rad or m; default: neutral).

    Args:
        model: the Pinocchio model.
        joints: the names of the joints to fix.
        values: each locked joint's value (rad or m); None or a missing name: neutral.

    Returns:
        The reduced model.
    """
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
        if model.joints[j].nv != 1 or model.joints[j].nq not in (1, 2)
    ]
    if bad:
        raise ModelInputError(
            "only 1-DoF joints are supported (revolute, prismatic: nq = nv = 1; continuous: "
            "nq = 2, nv = 1); lock or remove: " + ", ".join(bad)
        )


def _hessian_from_pinocchio(raw: np.ndarray, nv: int) -> np.ndarray:
    """Return Pinocchio's kinematic Hessian (6, nv, nv) as (nv, 6, nv), [i][:, j] = dJ_j/dq_i.

    Pinocchio's tensor is column-major with [:, j, i] = dJ_j/dq_i; pin 4.1's bindings hand
    its buffer over as a C-ordered array of that shape. Which reading applies is found once.
    """
    raw = np.ascontiguousarray(raw).reshape(6, nv, nv)
    if _hessian_buffer_is_column_major():
        return raw.reshape(nv, nv, 6).transpose(0, 2, 1)
    return raw.transpose(2, 0, 1)


@lru_cache(maxsize=1)
def _hessian_buffer_is_column_major() -> bool:
    """Return whether getJointKinematicHessian's array holds the column-major buffer as is.

    Found on Pinocchio's sample manipulator (non-parallel axes), where only the right
    reading has dw_j/dq_i = 0 for i >= j (a joint turns neither its own axis nor those
    before it) while w_i x w_j != 0 for some i < j.
    """
    model = pin.buildSampleModelManipulator()
    data = model.createData()
    q = np.linspace(0.3, 1.1, model.nq)
    pin.computeJointJacobians(model, data, q)
    pin.computeJointKinematicHessians(model, data)
    raw = np.ascontiguousarray(
        pin.getJointKinematicHessian(model, data, model.njoints - 1, pin.ReferenceFrame.WORLD)
    )
    nv = model.nv
    later = np.tril(np.ones((nv, nv), dtype=bool))  # [i, j]: i >= j
    fits = []
    for reading in (raw.reshape(nv, nv, 6), raw.transpose(2, 1, 0)):  # [i, j, :] = dJ_j/dq_i
        angular = reading[..., 3:]
        fits.append(bool(np.abs(angular[later]).max() < 1e-12 < np.abs(angular).max()))
    if fits.count(True) != 1:
        raise ModelInputError("cannot tell the layout of Pinocchio's kinematic Hessian")
    return fits[0]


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
