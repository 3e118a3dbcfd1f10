"""Rolling contact in the plane (IJRR Sec. 6, Eqs. 35–40, ``roll2``).

The leg is modelled as two slides (along x̂ = up × n and along up) and a hinge (the roll angle,
about n), the first joints of the robot's root body; the foot is a convex shape in the foot
body's x-z plane. For a roll angle q1 the contact point is the shape's support point in the
direction of the ground (down); the height slide q_y puts it on the ground (height 0) and the
rolling constraint (the contact material point does not move) gives X = dq_x/dq1 and
Y = dq_y/dq1. The contact point moves along the ground at (X + Ξ) per radian (Eq. 40), which
is the shape's local radius of curvature. q_x is cyclic (the gains do not depend on it) and is
held at 0.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from .base import Mapping, MapResult

STEP = 4  # gains.CURVATURE_STEP


class Rolling2D(Mapping):
    """Planar rolling on flat ground.

    Args:
        model: the MuJoCo model.
        slides: (x, z) slide joint ids; roll: the roll hinge id.
        actuated: actuated joint ids (hinges/slides).
        foot_body: the body the shape is fixed in; shape: a 2-D shape (:mod:`.shapes`).
        n, up: plane normal and world up.
        dofs: the robot's dof list (rows of G).
    """

    def __init__(self, model, slides, roll, actuated, foot_body, shape, n, up, robot_dofs,
                 names, ground_radius: float | None = None) -> None:
        self.model = model
        self.ground_radius = ground_radius
        self.data = mujoco.MjData(model)
        self.jx, self.jz = slides
        self.roll = roll
        self.foot = foot_body
        self.shape = shape
        self.n, self.up = np.asarray(n, float), np.asarray(up, float)
        self.xhat = np.cross(self.up, self.n)
        pos = {int(v): i for i, v in enumerate(robot_dofs)}
        self.row_x = pos[int(model.jnt_dofadr[self.jx])]
        self.row_z = pos[int(model.jnt_dofadr[self.jz])]
        self.row_r = pos[int(model.jnt_dofadr[roll])]
        self.rows_a = [pos[int(model.jnt_dofadr[j])] for j in actuated]
        self.qx = int(model.jnt_qposadr[self.jx])
        self.qz = int(model.jnt_qposadr[self.jz])
        self.nr = len(robot_dofs)
        self.names = tuple(names)
        self.passive = np.array([0])
        self.actuated = np.arange(1, 1 + len(actuated))
        self.dofs = None
        self.dependent = (model.joint(self.jx).name, model.joint(self.jz).name)
        self.side = "left"

    def contact_kinematics(self, q: np.ndarray):
        """(qpos with the slides set, contact point, X, Y, X + Ξ, step) at one configuration."""
        m, d = self.model, self.data
        q = q.copy()
        q[self.qx] = 0.0
        q[self.qz] = 0.0
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        R = d.xmat[self.foot].reshape(3, 3)
        bx, bz = R[:, 0], R[:, 2]
        down = -self.up
        psi = math.atan2(float(down @ bz), float(down @ bx))
        sup = self.shape.support(psi)
        # body plane orientation relative to n: the down direction turns the other way in it
        dpsi = -float(np.cross(bx, bz) @ self.n)
        p = sup.p
        if sup.step:  # left: the limit as the roll angle decreases to here; right: increases
            sgn = -1.0 if self.side == "left" else 1.0
            near = self.shape.support(psi + sgn * dpsi * 1e-7).p
            ends = (sup.p, sup.p_right)
            p = min(ends, key=lambda e: float(np.linalg.norm(e - near)))
        cw = d.xpos[self.foot] + p[0] * bx + p[1] * bz
        height = float(cw @ self.up)
        q[self.qz] = -height
        cw = cw - height * self.up
        a = d.xanchor[self.roll] - height * self.up
        w = np.cross(self.n, cw - a)  # material velocity of the contact point per roll rate
        X, Y = -float(w @ self.xhat), -float(w @ self.up)
        rate = float((sup.dp[0] * bx + sup.dp[1] * bz) @ self.xhat) * dpsi
        if self.ground_radius is not None:
            # a convex ground of radius R_g under the contact: the contact travels by the
            # effective radius 1/(1/rho + 1/R_g) per radian (the curvatures add, Sec. 3)
            rate *= self.ground_radius / (self.ground_radius + sup.radius)
        return q, cw, X, Y, rate, sup.step

    def contact_radius(self, q: np.ndarray) -> float:
        """The foot's radius of curvature at the contact [m] (inf on a flat side)."""
        d = self.data
        d.qpos[:] = q
        mujoco.mj_kinematics(self.model, d)
        R = d.xmat[self.foot].reshape(3, 3)
        down = -self.up
        sup = self.shape.support(math.atan2(float(down @ R[:, 2]), float(down @ R[:, 0])))
        return math.inf if sup.step else float(sup.radius)

    def apply(self, qpos: np.ndarray) -> MapResult:
        N = qpos.shape[0]
        k = 1 + len(self.rows_a)
        G = np.zeros((N, self.nr, k))
        P = np.zeros((N, 3, k))
        contact = np.zeros((N, 3))
        status = np.zeros(N, np.uint8)
        out = qpos.copy()
        for i in range(N):
            q, cw, X, Y, rate, step = self.contact_kinematics(qpos[i])
            out[i] = q
            contact[i] = cw
            G[i, self.row_x, 0] = X
            G[i, self.row_z, 0] = Y
            G[i, self.row_r, 0] = 1.0
            for c, r in enumerate(self.rows_a, start=1):
                G[i, r, c] = 1.0
            P[i, :, 0] = rate * self.xhat
            if step:
                status[i] = STEP
        return MapResult(out, G, contact, P, status)


class Rolling3D(Mapping):
    """Rolling in 3-D (IJRR Sec. 6, Eqs. 41–45, ``roll3``): a sphere or ellipsoid foot.

    The leg is three slides (world x, y, z) and a ball joint (the passive rotations, spin
    included); or a free joint. q_x, q_y need not be integrated (the gains do not depend on
    them) and stay 0; q_z puts the foot's lowest point on the ground. The contact material point
    does not move: the base velocity is -ω × (contact - anchor); the contact point itself moves
    by J_s (dd/dt) on the ground, J_s the derivative of the support point with respect to the
    body-frame down direction d, which turns as dd/dt = -ω_b × d.
    """

    def __init__(self, model, lin_qadr, lin_dofs, ball, foot_body, semi_axes, center, up,
                 robot_dofs, actuated_dofs, names) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.lin_qadr = list(lin_qadr)  # qpos addresses of x, y, z
        pos = {int(v): i for i, v in enumerate(robot_dofs)}
        self.rows_lin = [pos[int(v)] for v in lin_dofs]
        self.ball = ball  # a ball joint, or a free joint (rotation dofs 3..5)
        bd = int(model.jnt_dofadr[ball])
        if model.jnt_type[ball] == mujoco.mjtJoint.mjJNT_FREE:
            bd += 3
        self.rot_dofs = [bd + k for k in range(3)]
        self.rows_rot = [pos[bd + k] for k in range(3)]
        self.rows_a = [pos[int(v)] for v in actuated_dofs]
        self.foot = foot_body
        self.A2 = np.asarray(semi_axes, float) ** 2
        self.center = np.asarray(center, float)
        self.up = np.asarray(up, float)
        self.nr = len(robot_dofs)
        self.names = tuple(names)
        self.passive = np.arange(3)
        self.actuated = np.arange(3, 3 + len(actuated_dofs))
        self.dofs = None
        self.dependent = ()
        self.side = "left"

    def _support(self, d_b: np.ndarray):
        s = math.sqrt(float(d_b @ (self.A2 * d_b)))
        p = self.center + self.A2 * d_b / s
        Js = np.diag(self.A2) / s - np.outer(self.A2 * d_b, self.A2 * d_b) / s**3
        return p, Js

    def apply(self, qpos: np.ndarray) -> MapResult:
        m, d = self.model, self.data
        N = qpos.shape[0]
        k = 3 + len(self.rows_a)
        G = np.zeros((N, self.nr, k))
        P = np.zeros((N, 3, k))
        contact = np.zeros((N, 3))
        out = qpos.copy()
        for i in range(N):
            q = qpos[i].copy()
            q[self.lin_qadr] = 0.0
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            R = d.xmat[self.foot].reshape(3, 3)
            d_b = R.T @ (-self.up)
            p_b, Js = self._support(d_b)
            cw = d.xpos[self.foot] + R @ p_b
            h = float(cw @ self.up)
            q[self.lin_qadr[2]] = -h  # the z slide (or the free joint's z) moves along up
            out[i] = q
            cw = cw - h * self.up
            a = d.xanchor[self.ball] - h * self.up
            Rb = d.xmat[int(m.jnt_bodyid[self.ball])].reshape(3, 3)
            contact[i] = cw
            for j in range(3):
                w = Rb[:, j]  # world angular velocity per unit body-frame component j
                G[i, self.rows_lin, j] = -np.cross(w, cw - a)
                G[i, self.rows_rot[j], j] = 1.0
                wf = R.T @ w  # the same rotation in the foot body's frame
                P[i, :, j] = R @ (Js @ (-np.cross(wf, d_b)))
            for c, r in enumerate(self.rows_a, start=3):
                G[i, r, c] = 1.0
        return MapResult(out, G, contact, P)
