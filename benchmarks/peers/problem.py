"""The Panda problem every contender solves, as plain numbers, and its tracking error.

The problem is the step benchmark's Panda case (`tasks/panda_pose.toml`, row `WQP OM A +
bounds`): the hand's TCP follows a 0.1 m circle in the y-z plane with a 20 deg swing about its
z axis (period 2 s) from Franka's ready posture, dt = 1 ms, position and velocity limits from
the URDF. Targets are sampled once before any timing, so no contender pays for the trajectory.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from benchmarks.step.problem import Case, load_case
from clikqp.models.pinocchio_arm import PinocchioArm
from clikqp.models.robot_data import example_robot_urdf
from clikqp.trajectories import Sample

Array = np.ndarray
ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
POSTURE_COST = 1e-3  # the peers' posture task (target: the middle of the joint ranges)


@dataclass
class PeerProblem:
    """The Panda problem for `steps` steps: the case (clikqp's model and scenario), the
    target of each step k = 0 .. steps (position (3,) m, rotation (3, 3), twist (6,))."""

    case: Case
    steps: int

    @property
    def arm(self) -> PinocchioArm:
        """Return clikqp's Panda (fingers locked at 0)."""
        model = self.case.model
        assert isinstance(model, PinocchioArm)
        return model

    @property
    def dt(self) -> float:
        """Return the control period (s)."""
        return self.case.dt

    @property
    def q0(self) -> Array:
        """Return the start configuration of the 7 arm joints (rad, a copy)."""
        return self.case.q0

    def transforms(self) -> Array:
        """Return the target placements (steps + 1, 4, 4)."""
        targets = self.case.targets
        out = np.zeros((self.steps + 1, 4, 4))
        out[:, :3, :3], out[:, :3, 3], out[:, 3, 3] = targets.rotation, targets.position, 1.0
        return out

    def samples(self) -> list[Sample]:
        """Return the targets as clikqp trajectory samples (one per step k)."""
        t = self.case.targets
        return [Sample(t.position[k], t.velocity[k], t.rotation[k], t.angular_velocity[k],
                       np.r_[t.velocity[k], t.angular_velocity[k]])
                for k in range(self.steps + 1)]

    def tracking_errors(self, q_history: Array) -> dict[str, float]:
        """Return the TCP's error against the target after each step: q_history (steps, 7)
        holds q_{k+1}, compared with the target of step k + 1. Position max and RMS (mm),
        orientation max (deg, the geodesic angle)."""
        arm, targets = self.arm, self.case.targets
        model = arm.model
        data = model.createData()
        position = np.empty(len(q_history))
        angle = np.empty(len(q_history))
        for k, q in enumerate(q_history):
            pin.framesForwardKinematics(model, data, q)
            placement = data.oMf[arm.frame_id]
            position[k] = np.linalg.norm(placement.translation - targets.position[k + 1])
            relative = targets.rotation[k + 1].T @ placement.rotation
            angle[k] = np.linalg.norm(pin.log3(relative))
        return {"position_max_mm": 1e3 * float(position.max()),
                "position_rms_mm": 1e3 * float(np.sqrt(np.mean(position**2))),
                "orientation_max_deg": float(np.degrees(angle.max()))}


def load_problem(steps: int) -> PeerProblem:
    """Return the Panda problem with targets for steps + 1 steps."""
    return PeerProblem(load_case("panda", steps + 1), steps)


def geometry_free_urdf(folder: Path) -> Path:
    """Write the Panda's URDF without visual and collision elements (no meshes to resolve,
    the same kinematics and limits) into `folder`; MuJoCo is told to keep every fixed link
    as a body (so panda_hand_tcp stays a frame). Return its path."""
    text = Path(example_robot_urdf("panda")).read_text()
    text = re.sub(r"<visual>.*?</visual>|<collision>.*?</collision>", "", text, flags=re.S)
    text = text.replace(
        "</robot>",
        '  <mujoco><compiler fusestatic="false" discardvisual="true"/></mujoco>\n</robot>',
    )
    path = folder / "panda.urdf"
    path.write_text(text)
    return path
