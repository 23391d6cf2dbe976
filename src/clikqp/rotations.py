"""SO(3) helpers: exponential, logarithm (Pinocchio's, in C++) and ZYX Euler angles, in radians."""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def skew(w: np.ndarray) -> np.ndarray:
    """Return the (3, 3) cross-product matrix of w (3,)."""
    return np.array(((0.0, -w[2], w[1]), (w[2], 0.0, -w[0]), (-w[1], w[0], 0.0)))


def exp3(w: np.ndarray) -> np.ndarray:
    """Return the rotation matrix (3, 3) of the rotation vector w (3,) rad."""
    return pin.exp3(np.asarray(w, dtype=float))


def log3(rotation: np.ndarray) -> np.ndarray:
    """Return the rotation vector (3,) rad of a rotation matrix, angle in [0, pi]."""
    return pin.log3(rotation)


def euler_zyx(rotation: np.ndarray) -> np.ndarray:
    """Return ZYX Euler angles (yaw about z, pitch about y, roll about x), shape (3,), rad."""
    pitch = np.arcsin(np.clip(-rotation[2, 0], -1.0, 1.0))
    yaw = np.arctan2(rotation[1, 0], rotation[0, 0])
    roll = np.arctan2(rotation[2, 1], rotation[2, 2])
    return np.array((yaw, pitch, roll))


def euler_zyx_rate_matrix(angles: np.ndarray) -> np.ndarray:
    """Return T (3, 3) with world angular velocity = T @ d/dt(yaw, pitch, roll)."""
    yaw, pitch = angles[0], angles[1]
    cz, sz, cy, sy = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    return np.array(((0.0, -sz, cz * cy), (0.0, cz, sz * cy), (1.0, 0.0, -sy)))


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Return angles wrapped into [-pi, pi), same shape."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi
