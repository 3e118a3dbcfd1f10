"""The supporting legs' inverse kinematics of a stance (:mod:`.stance_pose`): each leg brings
its foot point to a target and — a flat foot — its foot's orientation to a target orientation.

Newton's method from a seed (least-squares steps, as ``lstsq``) finds a stance; where it does
not reach, a damped least-squares descent (Levenberg–Marquardt) finds the leg's closest
approach, so that a miss is reported as the distance actually missed (and the sole's tilt
from level), not as where a diverged iteration stopped. The legs are solved independently:
with the torso placed, each leg's joints move only its own foot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

#: Newton steps per seed, and their convergence tolerance [m, rad].
IK_ITERS = 80
IK_TOL = 1e-13
#: Damped least-squares steps of the closest-approach search.
LM_ITERS = 200
#: Weight of a flat foot's tilt against its distance in the closest approach (per leg length).
LEVEL = 1e3


@dataclass(frozen=True, eq=False)
class Leg:
    """One supporting leg: its foot body and point in that body's frame [m], its joints' qpos
    and dof addresses, and whether the foot is held flat (orientation too)."""

    body: int
    point: np.ndarray
    qadr: np.ndarray
    vadr: np.ndarray
    flat: bool


@dataclass(frozen=True)
class Miss:
    """How far a leg's best attempt is from its target: the foot point's distance [m] and, for
    a flat foot, the angle between the foot's orientation and its target [rad]."""

    distance: float
    angle: float

    def text(self) -> str:
        t = f"misses its foot point by {self.distance:.3g} m"
        if self.angle > 1e-4:  # a tilt past the closest approach's convergence
            t += f" (its sole {math.degrees(self.angle):.3g} deg off level)"
        return t


def rotation_vector(R: np.ndarray) -> np.ndarray:
    """The rotation vector (axis × angle [rad]) of a rotation matrix (3, 3)."""
    quat, out = np.zeros(4), np.zeros(3)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R).ravel())
    mujoco.mju_quat2Vel(out, quat, 1.0)
    return out


def foot_point(d: mujoco.MjData, leg: Leg) -> np.ndarray:
    return d.xpos[leg.body] + d.xmat[leg.body].reshape(3, 3) @ leg.point


def residual(m: mujoco.MjModel, d: mujoco.MjData, leg: Leg, target: np.ndarray,
             orient: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(r, J): the leg's error r — target − foot point [m], then for a flat foot the rotation
    vector from the foot's orientation to ``orient`` [rad] — and its Jacobian in the leg's
    joints (MuJoCo's ``mj_jac`` rows), at the kinematics in ``d`` (``mj_comPos`` done)."""
    p = foot_point(d, leg)
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jac(m, d, jp, jr if leg.flat else None, p, leg.body)
    if not leg.flat:
        return target - p, jp[:, leg.vadr]
    e = rotation_vector(orient @ d.xmat[leg.body].reshape(3, 3).T)
    return np.concatenate([target - p, e]), np.vstack([jp[:, leg.vadr], jr[:, leg.vadr]])


def _forward(m: mujoco.MjModel, d: mujoco.MjData, q: np.ndarray) -> None:
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)  # mj_jac needs the com-based dof frames


def newton(m: mujoco.MjModel, d: mujoco.MjData, q: np.ndarray, legs: list[Leg],
           targets: list[np.ndarray], orients: list[np.ndarray]) -> tuple[np.ndarray, float]:
    """Newton's method from ``q`` (nq,): the legs' joints moved until every foot meets its
    target; returns the configuration and the worst remaining |error| [m, rad]."""
    q = q.copy()
    for _ in range(IK_ITERS):
        _forward(m, d, q)
        err = 0.0
        for leg, t, o in zip(legs, targets, orients):
            r, J = residual(m, d, leg, t, o)
            err = max(err, float(np.abs(r).max()))
            q[leg.qadr] += np.linalg.lstsq(J, r, rcond=None)[0]
        if err < IK_TOL:
            break
    _forward(m, d, q)
    worst = max(float(np.abs(residual(m, d, leg, t, o)[0]).max())
                for leg, t, o in zip(legs, targets, orients))
    return q, worst


def closest(m: mujoco.MjModel, d: mujoco.MjData, q: np.ndarray, leg: Leg, target: np.ndarray,
            orient: np.ndarray, scale: float) -> tuple[np.ndarray, Miss]:
    """The leg's closest approach to its target from ``q``: damped least squares on
    |target − p|² + (W · scale · angle)² (``scale`` [m]: the leg's length; W = :data:`LEVEL`
    holds a flat foot's sole level first, so the distance is the one missed with the sole
    level); returns the configuration and its :class:`Miss`."""
    q = q.copy()
    w = np.ones(6 if leg.flat else 3)
    w[3:] = LEVEL * scale

    def cost(x: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        _forward(m, d, x)
        r, J = residual(m, d, leg, target, orient)
        return float(np.sum((w * r) ** 2)), r, J

    f, r, J = cost(q)
    lam = 1e-3
    for _ in range(LM_ITERS):
        A = (w[:, None] * J).T @ (w[:, None] * J)
        g = (w[:, None] * J).T @ (w * r)
        step = np.linalg.solve(A + lam * (np.trace(A) / len(A) + 1e-12) * np.eye(len(A)), g)
        trial = q.copy()
        trial[leg.qadr] += step
        ft, rt, Jt = cost(trial)
        if ft < f:
            q, f, r, J = trial, ft, rt, Jt
            lam = max(lam / 3.0, 1e-12)
            if float(np.abs(step).max()) < 1e-14:
                break
        else:
            lam *= 4.0
            if lam > 1e12:
                break
    return q, Miss(float(np.linalg.norm(r[:3])), float(np.linalg.norm(r[3:])) if leg.flat else 0.0)
