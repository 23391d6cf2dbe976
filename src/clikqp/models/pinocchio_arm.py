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
#: A position or velocity bound of this magnitude or more means "no bound" (Pinocchio's
#: defaults for a root joint are +-1.797e308, the largest float, which overflows in a sum).
UNBOUNDED = 1e300
#: The root joints `load_urdf_model` can add: name -> Pinocchio joint model factory.
ROOT_JOINTS = {"free_flyer": pin.JointModelFreeFlyer, "planar": pin.JointModelPlanar}


class PinocchioRobot(RobotModel):
    """Any Pinocchio kinematic model: arms, mobile bases, humanoids; end frame chosen by name.

    Joints: revolute, prismatic, continuous (Pinocchio's unbounded revolute, (cos, sin) in q),
    spherical (a unit quaternion (x, y, z, w) in q, an angular velocity (3,) rad/s), planar
    (q = (x, y, cos, sin), qdot = (vx, vy, w) in the joint's moving frame), free flyer (q =
    (x, y, z, qx, qy, qz, qw), qdot = (linear m/s, angular rad/s) in the root's own frame),
    translation, mixed in one model. q has nq coordinates and qdot nv; q moves through
    :meth:`integrate` (Pinocchio's ``integrate`` on the configuration Lie group) and
    configurations compare through :meth:`difference` (``pin.difference``, in the tangent
    space, nv).

    Limits are per velocity coordinate (nv,), from the model (URDF): position limits in rad (m
    for prismatic joints and translations), velocity limits in rad/s (m/s). Coordinates with
    no limit get -inf / inf: every rotation of a free flyer, a spherical or planar joint, a
    continuous joint, a revolute joint whose URDF limits are lower = upper = 0 (the URDF way
    of writing "no limit"), and any bound of magnitude 1e300 or more (Pinocchio's
    +-1.8e308 defaults for a root joint). A non-positive URDF velocity limit means "not
    given" and becomes inf. :meth:`joint_positions` gives each velocity coordinate a position
    (a chart: translations as they are, angles atan2(sin, cos), a quaternion's rotation
    vector), what joint limits and joint-space objectives compare; unbounded coordinates
    have infinite limits, so no limit and no joint-range objective acts on them.
    Joints that do not move the end frame (another branch of a tree) get zero Jacobian columns.
    Models with masses (URDF inertials) give their centre of mass (:meth:`center_of_mass`).

    Args:
        model: a Pinocchio model of the joints above (:func:`load_urdf_model`,
            :func:`lock_joints`).
        end_frame: the name of the frame that the tasks use by default.
        name: the model's name; None: the Pinocchio model's.
    """

    def __init__(self, model: pin.Model, end_frame: str, name: str | None = None) -> None:
        _check_one_dof_joints(model)
        self._model = model
        self._data = model.createData()
        self._drift_data = model.createData()  # frame_drift's: the hot path's data stays intact
        self._com_data = model.createData()  # center_of_mass's
        self._zero_acceleration = np.zeros(model.nv)
        self.end_frame = end_frame
        self.frame_id = _frame_id(model, end_frame)
        self.name = name or model.name or "pinocchio_arm"
        charts = _joint_charts(model)
        self._plain_q, self._plain_v = charts.plain
        self._cos_index, self._continuous = charts.angle
        self._quat_q, self._quat_v = charts.quaternion
        self._plain_slices = (_as_slice(self._plain_v), _as_slice(self._plain_q))
        self._quat_starts = tuple(zip(self._quat_q.tolist(), self._quat_v.tolist(), strict=True))
        self._vector_space = charts.vector_space
        self._curved = charts.curved
        self.root_joint: str | None = charts.root_joint
        lower, upper = charts.lower, charts.upper
        velocity = np.array(model.velocityLimit, dtype=float)
        velocity[(velocity <= 0.0) | (velocity >= UNBOUNDED)] = np.inf
        self.set_limits(charts.names, lower.tolist(), upper.tolist(), velocity.tolist())
        self._single_joint = self.nv == 1
        self._frame_ids = {
            str(f.name): _frame_id(model, str(f.name)) for f in model.frames
        }
        self._translation: np.ndarray | None = None
        self._rotation: np.ndarray | None = None
        self._frame_views: dict[int, tuple[np.ndarray, ...]] = {}  # frame id -> live views
        self._bind_placement_views()

    def __getstate__(self) -> dict[str, object]:
        """Return the picklable state: everything but the Data and the views into it."""
        state = self.__dict__.copy()
        for key in ("_data", "_drift_data", "_com_data", "_translation", "_rotation"):
            del state[key]
        state.pop("_com_view", None)  # a view into the centre of mass's Data
        state["_frame_views"] = {}  # views into the Data: bound again after a copy
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        """Restore from :meth:`__getstate__` with a fresh Data (copies never share one)."""
        self.__dict__.update(state)
        self._data = self._model.createData()
        self._drift_data = self._model.createData()
        self._com_data = self._model.createData()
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

    def difference(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        """Return the tangent vector (nv,) that moves q0 (nq,) to q1 in unit time: Pinocchio's
        ``difference`` (q1 - q0 on a vector space), rad or m by coordinate."""
        if self._vector_space:
            return q1 - q0
        return np.asarray(pin.difference(self._model, q0, q1))

    def difference_jacobian(self, q0: np.ndarray, q1: np.ndarray, argument: int) -> np.ndarray:
        """Return d difference(q0, q1) / d q_argument (nv, nv) in the tangent space (argument
        0 or 1): -I and I on a vector space, Pinocchio's ``dDifference`` otherwise."""
        if self._vector_space:
            return (-1.0 if argument == 0 else 1.0) * np.eye(self.nv)
        position = pin.ArgumentPosition.ARG0 if argument == 0 else pin.ArgumentPosition.ARG1
        return np.asarray(pin.dDifference(self._model, q0, q1, position))

    @property
    def curved_coordinates(self) -> np.ndarray:
        """Return the mask (nv,) of the velocity coordinates of free-flyer, planar and
        spherical joints (where d difference / dq is not constant)."""
        return self._curved.copy()

    @property
    def vector_space(self) -> bool:
        """Return True if q moves as q + qdot dt (only revolute, prismatic, translation joints)."""
        return self._vector_space

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Return each velocity coordinate's position (nv,): q's entry for a revolute, prismatic
        or translation coordinate, atan2(sin, cos) in [-pi, pi] rad for a continuous joint or
        a planar joint's angle, the rotation vector (3,) rad of a quaternion (q itself when
        the model is a vector space)."""
        if self._vector_space:
            return q
        # The hot path of every update on a floating base: slices where the plain
        # coordinates are contiguous, each quaternion's rotation vector in scalar arithmetic.
        positions = np.empty(self.nv)
        plain_v, plain_q = self._plain_slices
        positions[plain_v] = q[plain_q]
        if self._continuous.size:
            positions[self._continuous] = np.arctan2(q[self._cos_index + 1],
                                                     q[self._cos_index])
        for start_q, start_v in self._quat_starts:
            x, y, z, w = q[start_q : start_q + 4].tolist()
            # three scalar writes: a tuple into a slice costs twice as much
            positions[start_v], positions[start_v + 1], positions[start_v + 2] = (
                _rotation_vector_of(x, y, z, w))
        return positions

    def from_joint_positions(self, positions: Vector) -> np.ndarray:
        """Return q (nq,) with these joint positions (nv,) rad or m (the inverse of
        :meth:`joint_positions`): (cos, sin) pairs and unit quaternions where q has them."""
        values = super().from_joint_positions(positions)
        if self._vector_space:
            return values
        q = np.empty(self.nq)
        q[self._plain_q] = values[self._plain_v]
        angles = values[self._continuous]
        q[self._cos_index], q[self._cos_index + 1] = np.cos(angles), np.sin(angles)
        for start_q, start_v in zip(self._quat_q, self._quat_v, strict=True):
            q[start_q : start_q + 4] = quaternion_of_rotation_vector(values[start_v : start_v + 3])
        return q

    def joint_position_series(self, q_series: np.ndarray) -> np.ndarray:
        """Return the joint positions (N, nv) along configurations (N, nq) of a run, each
        continuous joint's angle unwrapped over the series (no 2 pi jumps)."""
        q_series = np.asarray(q_series, dtype=float)
        if self._vector_space:
            return q_series
        positions = np.empty((len(q_series), self.nv))
        positions[:, self._plain_v] = q_series[:, self._plain_q]
        if self._continuous.size:
            angles = np.arctan2(q_series[:, self._cos_index + 1], q_series[:, self._cos_index])
            positions[:, self._continuous] = np.unwrap(angles, axis=0)
        for start_q, start_v in zip(self._quat_q, self._quat_v, strict=True):
            positions[:, start_v : start_v + 3] = rotation_vector(
                q_series[:, start_q : start_q + 4]
            )
        return positions

    def check_configuration(self, q: np.ndarray) -> np.ndarray:
        """Return q as a float array (nq,) or raise ModelInputError; (cos, sin) pairs and
        quaternions of unit norm (to 1e-6)."""
        if (q.__class__ is not np.ndarray or q.shape != (self.nq,)) and np.ndim(q) == 1 \
                and np.shape(q) != (self.nq,):  # a vector of another size: name the joints
            raise ModelInputError(self._size_problem(np.shape(q)))
        q = super().check_configuration(q)
        if self._vector_space:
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
        for start in self._quat_q:
            norm = float(np.linalg.norm(q[start : start + 4]))
            if abs(norm - 1.0) > UNIT_NORM_TOLERANCE:
                raise ModelInputError(
                    f"configuration q: the quaternion q[{start}:{start + 4}] (x, y, z, w) has "
                    f"norm {norm:.6g}, not 1"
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

    def center_of_mass(self, q: np.ndarray, position: np.ndarray, jacobian: np.ndarray) -> None:
        """Fill the centre of mass's world position (3,) m and its Jacobian (3, nv) at q."""
        if self._total_mass() <= 0.0:
            raise ModelInputError(f"model {self.name!r} has no mass: no centre of mass")
        data = self._com_data
        jacobian[...] = pin.jacobianCenterOfMass(self._model, data, q, False)
        # data.com[0] is a live view of the Data (taken once per Data: ~0.8 us a look-up).
        view = self.__dict__.get("_com_view")
        if view is None or view[0] is not data:
            view = self._com_view = (data, data.com[0])
        position[...] = view[1]

    def center_of_mass_drift(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Return Jdot qdot (3,) m/s^2 of the centre of mass: its acceleration at qddot = 0."""
        if self._total_mass() <= 0.0:
            raise ModelInputError(f"model {self.name!r} has no mass: no centre of mass")
        pin.centerOfMass(self._model, self._com_data, q, qdot, self._zero_acceleration, False)
        return np.array(self._com_data.acom[0])

    def _total_mass(self) -> float:
        # Summed once: the model's inertias are fixed once it is loaded (32 bodies on the G1
        # cost ~15 us a sum, twice a step).
        mass = self.__dict__.get("_mass")
        if mass is None:
            mass = self._mass = float(sum(inertia.mass for inertia in self._model.inertias))
        return mass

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
        views = self._frame_views.get(frame_id)
        if views is None:
            views = self._frame_views[frame_id] = self._live_views(frame_id)
            # The probe of the views moved the data: this q's kinematics once more.
            _compute_frame_jacobian(self._model, self._data, q, frame_id, _LOCAL_WORLD_ALIGNED)
        if views:  # computeFrameJacobian refreshed data.oMf[frame_id]: copy it out
            position[...] = views[0]
            rotation[...] = views[1]
            return
        placement = pin.updateFramePlacement(self._model, self._data, frame_id)
        position[...] = placement.translation
        rotation[...] = placement.rotation

    def _live_views(self, frame_id: int) -> tuple[np.ndarray, ...]:
        """Return (translation, rotation), live views of data.oMf[frame_id], if the bindings
        give views that computeFrameJacobian refreshes; () otherwise."""
        placement = self._data.oMf[frame_id]
        translation, rotation = placement.translation, placement.rotation
        if self._views_follow_kinematics(translation, rotation, frame_id):
            return translation, rotation
        return ()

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

    def _views_follow_kinematics(self, translation: np.ndarray, rotation: np.ndarray,
                                 frame_id: int | None = None) -> bool:
        """Return whether the cached placement views of a frame (the end frame for None) track
        computeFrameJacobian (bindings)."""
        frame_id = self.frame_id if frame_id is None else frame_id
        bounded = np.isfinite(self.lower) & np.isfinite(self.upper)
        probe = np.full(self.nv, 0.3)  # any generic configuration inside the limits
        probe[bounded] = self.lower[bounded] + 0.625 * (self.upper - self.lower)[bounded]
        q = self.from_joint_positions(np.clip(probe, self.lower, self.upper))
        _compute_frame_jacobian(self._model, self._data, q, frame_id, _LOCAL_WORLD_ALIGNED)
        reference = self._model.createData()
        pin.framesForwardKinematics(self._model, reference, q)
        expected = reference.oMf[frame_id]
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
        root_joint: str | None = None,
    ) -> PinocchioArm:
        """Return the arm of a URDF file, with ``locked_joints`` fixed (default value: neutral).

        ``locked_values`` gives the locked position (rad or m) of some locked joints; with
        ``lock_off_chain`` every joint that does not move ``end_frame`` is locked too.
        ``root_joint`` attaches the URDF's root link to the world by a "free_flyer" (a
        humanoid, a legged robot: q gains (x, y, z, qx, qy, qz, qw), qdot 6 coordinates) or a
        "planar" joint (a mobile base: q gains (x, y, cos, sin), qdot (vx, vy, w)); None
        (default) fixes it.

        Args:
            path: the URDF file.
            end_frame: the frame the tasks use by default.
            locked_joints: joints fixed at their neutral value or `locked_values`.
            locked_values: locked positions (rad or m) by joint name.
            name: the model's name; None: the URDF's.
            lock_off_chain: also lock every joint that does not move `end_frame`.
            root_joint: None, "free_flyer" or "planar".

        Returns:
            The robot model.
        """
        return cls.from_full_model(
            load_urdf_model(path, root_joint), end_frame, locked_joints, locked_values, name,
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
        """Return the arm of a Pinocchio model after locking joints as in :meth:`from_urdf`.

        Args:
            full: the Pinocchio model before locking.
            end_frame: the frame the tasks use by default.
            locked_joints: joints fixed at their neutral value or `locked_values`.
            locked_values: locked positions (rad or m) by joint name.
            name: the model's name.
            lock_off_chain: also lock every joint that does not move `end_frame`.

        Returns:
            The robot model.
        """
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
        root_joint: str | None = None,
    ) -> PinocchioArm:
        """Return an example-robot-data arm with per-robot default end frame and locked joints.

        ``locked_joints`` replaces the robot's default list; robots that are trees (Baxter,
        TIAGo, TALOS) also lock every joint off the chain of the end frame. With a
        ``root_joint`` ("free_flyer" or "planar", see :meth:`from_urdf`) the whole robot is
        kept: nothing is locked off the chain and the default locked joints are the robot's
        `floating_locked` ones (TIAGo's wheels, which a planar base replaces).

        Args:
            name: the robot's short name (:func:`clikqp.models.list_example_robots`).
            end_frame: the frame the tasks use; None: the robot's default.
            locked_joints: joints to lock instead of the robot's default list.
            root_joint: None, "free_flyer" or "planar".

        Returns:
            The robot model.
        """
        defaults = EXAMPLE_ARMS.get(name, ArmDefaults(()))
        full = load_urdf_model(example_robot_urdf(name), root_joint)
        if end_frame is None:
            if not defaults.end_frames:
                raise ModelInputError(f"no default end frame for robot {name!r}; pass end_frame")
            end_frame = next(
                (f for f in defaults.end_frames if full.existFrame(f)), defaults.end_frames[0]
            )
        floating = root_joint is not None
        default_locked = defaults.floating_locked if floating else defaults.locked_joints
        locked = default_locked if locked_joints is None else tuple(locked_joints)
        values = {j: v for j, v in defaults.locked_values.items() if j in locked}
        return cls.from_full_model(
            full, end_frame, locked, values, name=name,
            lock_off_chain=defaults.lock_off_chain and not floating,
        )


@dataclass(frozen=True)
class ArmDefaults:
    """Default end frames (first existing one wins) and joint locking of an example robot."""

    end_frames: tuple[str, ...]
    locked_joints: tuple[str, ...] = ()
    lock_off_chain: bool = False
    locked_values: Mapping[str, float] = field(default_factory=dict)
    # Locked by default when the robot is loaded with a root joint (whole body).
    floating_locked: tuple[str, ...] = ()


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
    "tiago": ArmDefaults(
        ("arm_tool_link",), ("torso_lift_joint",), lock_off_chain=True,
        floating_locked=("wheel_left_joint", "wheel_right_joint"),
    ),
    "g1": ArmDefaults(("right_rubber_hand", "right_wrist_yaw_link")),
    "talos": ArmDefaults(
        ("gripper_left_base_link",), ("torso_1_joint", "torso_2_joint"), lock_off_chain=True
    ),
    "talos_arm": ArmDefaults(("gripper_left_base_link",), ("gripper_left_joint",)),
}


def load_urdf_model(path: str | PathLike[str], root_joint: str | None = None) -> pin.Model:
    """Return the kinematic Pinocchio model of a URDF file (no geometry, no mimic).

    ``root_joint``: None (the root link fixed to the world), "free_flyer" or "planar" (a
    Pinocchio free-flyer or planar joint named "root_joint" between world and root link).

    Args:
        path: the URDF file.
        root_joint: None, "free_flyer" or "planar".

    Returns:
        The Pinocchio model.
    """
    urdf = Path(path)
    if root_joint is not None and root_joint not in ROOT_JOINTS:
        raise ModelInputError(
            f"root_joint must be None, {' or '.join(map(repr, ROOT_JOINTS))}, got {root_joint!r}"
        )
    if not urdf.is_file():
        raise ModelInputError(f"URDF file not found: {urdf}")
    try:
        if root_joint is not None:
            return pin.buildModelFromUrdf(str(urdf), ROOT_JOINTS[root_joint]())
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
    """Raise ModelInputError unless every joint is of a kind :class:`PinocchioRobot` reads."""
    if model.njoints <= 1:
        raise ModelInputError(f"model {model.name!r} has no joints")
    bad = [
        f"{model.names[j]} ({model.joints[j].shortname()}, nq={model.joints[j].nq}, "
        f"nv={model.joints[j].nv})"
        for j in range(1, model.njoints)
        if model.joints[j].shortname() not in _JOINT_KINDS
    ]
    if bad:
        raise ModelInputError(
            "supported joints: revolute, prismatic, continuous, spherical (quaternion), planar, "
            "free flyer, translation; lock or remove: " + ", ".join(bad)
        )


# Pinocchio joint model -> how its q maps to positions per velocity coordinate:
# "plain" (q entry = position), "angle" ((cos, sin) -> atan2), and the chart of multi-DoF ones.
_JOINT_KINDS: dict[str, str] = {
    **{f"JointModel{k}": "revolute" for k in ("RX", "RY", "RZ", "RevoluteUnaligned")},
    **{f"JointModel{k}": "prismatic" for k in ("PX", "PY", "PZ", "PrismaticUnaligned")},
    **{f"JointModel{k}": "continuous"
       for k in ("RUBX", "RUBY", "RUBZ", "RevoluteUnboundedUnaligned")},
    "JointModelFreeFlyer": "free_flyer",
    "JointModelPlanar": "planar",
    "JointModelSpherical": "spherical",
    "JointModelTranslation": "translation",
}
# Velocity-coordinate name suffixes of the multi-DoF joints.
_SUFFIXES = {
    "free_flyer": ("x", "y", "z", "rx", "ry", "rz"),
    "planar": ("x", "y", "theta"),
    "spherical": ("rx", "ry", "rz"),
    "translation": ("x", "y", "z"),
}


@dataclass(frozen=True)
class _Charts:
    """Where each joint's q coordinates go among the positions per velocity coordinate."""

    names: tuple[str, ...]
    lower: np.ndarray  # (nv,), -inf where unbounded
    upper: np.ndarray
    plain: tuple[np.ndarray, np.ndarray]  # (q indices, v indices) copied as they are
    angle: tuple[np.ndarray, np.ndarray]  # (q index of the cos, v index) of angle pairs
    quaternion: tuple[np.ndarray, np.ndarray]  # (q index of x, v index of rx) of quaternions
    vector_space: bool  # only plain coordinates: q moves as q + qdot dt
    root_joint: str | None  # name of a free-flyer or planar joint on the world, if any
    curved: np.ndarray  # (nv,) bool: coordinates of free-flyer, planar and spherical joints


def _joint_charts(model: pin.Model) -> _Charts:
    """Return the charts and the per-velocity-coordinate names and limits of a model."""
    names: list[str] = []
    lower, upper = np.full(model.nv, -np.inf), np.full(model.nv, np.inf)
    model_lower = np.array(model.lowerPositionLimit, dtype=float)
    model_upper = np.array(model.upperPositionLimit, dtype=float)
    plain_q: list[int] = []
    plain_v: list[int] = []
    angle_q: list[int] = []
    angle_v: list[int] = []
    quat_q: list[int] = []
    quat_v: list[int] = []
    root = None
    curved = np.zeros(model.nv, dtype=bool)
    for j in range(1, model.njoints):
        joint, name = model.joints[j], str(model.names[j])
        kind, iq, iv = _JOINT_KINDS[joint.shortname()], joint.idx_q, joint.idx_v
        names += [name] if joint.nv == 1 else [f"{name}:{s}" for s in _SUFFIXES[kind]]
        if kind in ("free_flyer", "planar") and model.parents[j] == 0:
            root = name
        if kind in ("free_flyer", "planar", "spherical"):
            curved[iv : iv + joint.nv] = True
        if kind == "continuous":
            angle_q.append(iq)
            angle_v.append(iv)
            continue
        # Translations and 1-DoF coordinates are plain; rotations of multi-DoF joints are not.
        count = {"free_flyer": 3, "planar": 2, "spherical": 0}.get(kind, joint.nq)
        plain_q += range(iq, iq + count)
        plain_v += range(iv, iv + count)
        lower[iv : iv + count] = model_lower[iq : iq + count]
        upper[iv : iv + count] = model_upper[iq : iq + count]
        if kind == "revolute" and model_lower[iq] == 0.0 == model_upper[iq]:
            lower[iv], upper[iv] = -np.inf, np.inf  # URDF lower = upper = 0: no limit
        if kind == "planar":
            angle_q.append(iq + 2)
            angle_v.append(iv + 2)
        elif kind in ("free_flyer", "spherical"):
            quat_q.append(iq + count)
            quat_v.append(iv + count)
    lower[lower <= -UNBOUNDED] = -np.inf
    upper[upper >= UNBOUNDED] = np.inf
    def index(values: list[int]) -> np.ndarray:
        return np.array(values, dtype=int)
    return _Charts(
        tuple(names), lower, upper, (index(plain_q), index(plain_v)),
        (index(angle_q), index(angle_v)), (index(quat_q), index(quat_v)),
        vector_space=not (angle_q or quat_q), root_joint=root, curved=curved,
    )


def rotation_vector(quaternion: np.ndarray) -> np.ndarray:
    """Return the rotation vector(s) (..., 3) rad of unit quaternion(s) (..., 4) (x, y, z, w).

    The angle is in [0, pi] (a quaternion and its opposite give the same vector).
    """
    quaternion = np.asarray(quaternion, dtype=float)
    xyz, w = quaternion[..., :3], quaternion[..., 3:]
    sign = np.where(w < 0.0, -1.0, 1.0)  # q and -q are one rotation: take w >= 0
    xyz, w = xyz * sign, w * sign
    s = np.linalg.norm(xyz, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, w)
    # angle / s -> 2 / w as s -> 0 (w -> 1): no division by zero at the identity.
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0 / w)
    return np.asarray(xyz * scale)


def _rotation_vector_of(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """Return the rotation vector (rad) of one unit quaternion (x, y, z, w), as
    :func:`rotation_vector` computes it, in scalar arithmetic."""
    if w < 0.0:  # q and -q are one rotation: take w >= 0
        x, y, z, w = -x, -y, -z, -w
    s = math.sqrt(x * x + y * y + z * z)
    scale = 2.0 * math.atan2(s, w) / s if s > 1e-12 else 2.0 / w
    return x * scale, y * scale, z * scale


def _as_slice(index: np.ndarray) -> slice | np.ndarray:
    """Return a slice equal to the integer index array if it is contiguous, else the array."""
    if index.size and np.array_equal(index, np.arange(index[0], index[0] + index.size)):
        return slice(int(index[0]), int(index[0]) + index.size)
    return index


def quaternion_of_rotation_vector(vector: np.ndarray) -> np.ndarray:
    """Return the unit quaternion (4,) (x, y, z, w) of a rotation vector (3,) rad."""
    vector = np.asarray(vector, dtype=float)
    angle = float(np.linalg.norm(vector))
    # sin(angle / 2) / angle -> 1/2 as angle -> 0.
    scale = math.sin(0.5 * angle) / angle if angle > 1e-12 else 0.5
    return np.array([*(scale * vector), math.cos(0.5 * angle)])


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


#: The former name of :class:`PinocchioRobot` (it reads any Pinocchio model, not only arms).
PinocchioArm = PinocchioRobot
