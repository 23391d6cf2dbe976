"""Is a drawn curve reachable from the start? A cheap damped least-squares IK along it."""

from __future__ import annotations

import numpy as np

from clikqp.configuration import Configuration
from clikqp.models.base import RobotModel

IK_ITERATIONS = 50  # per sample; a reachable curve sampled 64 times needs 2 to 6
IK_DAMPING = 1e-3  # m: bounded steps near a singularity
IK_MAX_STEP = 0.2  # rad per iteration


def follows_curve(
    model: RobotModel,
    q0: np.ndarray,
    frame: str,
    rows: np.ndarray,
    targets: np.ndarray,
    tolerance: float,
) -> bool:
    """Return True if a damped least-squares IK, started at q0 and warm-started from sample
    to sample, puts the frame's position rows (m,) on every target (K, m) to `tolerance` (m)
    with the joints clipped to their limits at every iteration."""
    config = Configuration(model, q0)
    eye = IK_DAMPING**2 * np.eye(rows.size)
    for target in targets:
        for _ in range(IK_ITERATIONS):
            error = target - config.frame_position(frame)[rows]
            if np.linalg.norm(error) < tolerance:
                break
            jacobian = config.frame_jacobian(frame)[rows]
            step = jacobian.T @ np.linalg.solve(jacobian @ jacobian.T + eye, error)
            norm = np.linalg.norm(step)
            if norm > IK_MAX_STEP:
                step *= IK_MAX_STEP / norm
            moved = model.joint_positions(model.integrate(config.q, step, 1.0))
            config.update(model.from_joint_positions(np.clip(moved, model.lower, model.upper)))
        else:
            return False
    return True
