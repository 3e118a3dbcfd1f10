"""Turning a floating base: the rotations ``level`` and ``balanced`` apply (design document §4).

Every rotation here is applied to the whole robot through its free joint (the joints stay as
they are), so the robot turns rigidly; the caller then moves the base so that the contact lies
at the world origin.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

#: A contact line counts as horizontal and along the analysis axis n when |line × n| is below this.
LINE_TOL = 1e-6


def turn_base(q: np.ndarray, qadr: int, R: np.ndarray) -> np.ndarray:
    """qpos with the free joint at qpos address ``qadr`` turned by the world rotation R (3, 3)."""
    q = q.copy()
    qr = np.empty(4)
    mujoco.mju_mat2Quat(qr, np.ascontiguousarray(R, float).reshape(9))
    out = np.empty(4)
    mujoco.mju_mulQuat(out, qr, q[qadr + 3:qadr + 7])
    q[qadr + 3:qadr + 7] = out / np.linalg.norm(out)
    return q


def axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """The rotation matrix (3, 3) of ``angle`` [rad] about the unit ``axis`` (Rodrigues)."""
    k = np.asarray(axis, float)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) taking the unit vector a to the unit vector b."""
    w = np.cross(a, b)
    s, c = float(np.linalg.norm(w)), float(a @ b)
    if s < 1e-15:
        if c > 0:
            return np.eye(3)
        ref = np.array([1.0, 0, 0]) if abs(a[0]) < 0.9 else np.array([0, 1.0, 0])
        w = np.cross(a, ref)
        return axis_angle(w / np.linalg.norm(w), math.pi)
    return axis_angle(w / s, math.atan2(s, c))


def balance_rotation(c: np.ndarray, up: np.ndarray, n: np.ndarray | None) -> np.ndarray:
    """The rotation that puts the CoM offset ``c`` (from a contact point) above the contact:
    about the line ``n`` (line contact; c's part across the line turned to ``up``) or, for a
    point (n None), about the horizontal axis c × up."""
    if n is not None:
        cp = c - n * float(c @ n)
        if np.linalg.norm(cp) < 1e-15:
            return np.eye(3)
        return axis_angle(n, math.atan2(float(n @ np.cross(cp, up)), float(cp @ up)))
    if np.linalg.norm(c) < 1e-15:
        return np.eye(3)
    return rotation_between(c / np.linalg.norm(c), up)
