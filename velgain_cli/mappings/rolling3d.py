"""Rolling in 3-D (IJRR Sec. 6, Eqs. 41–45, ``roll3``): a sphere or ellipsoid foot.

Spec: ``contact: {type: rolling, joints: [x, y, z, ball] | [free joint], foot: {body, shape:
sphere | ellipsoid, ...}}``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from velgain_cli import model as mdl
from velgain_cli.dynamics import kinematics, robot_root
from velgain_cli.errors import SpecError
from velgain_cli.gainmath import Frame
from velgain_cli.mapping import (
    ContactGeometry,
    Mapping,
    MapResult,
    PrincipalRadius,
    SimConstraints,
)
from velgain_cli.mappings.outline import ellipsoid_outlines
from velgain_cli.mappings.registry import register
from velgain_cli.mappings.shapes import ellipsoid_radii, principal_radii
from velgain_cli.mappings.vectors import cross_many, skew_many
from velgain_cli.problem import (
    Problem,
    actuated_joints,
    axis_tolerance,
    foot_body,
    key_path,
    make_problem,
    robot,
)

if TYPE_CHECKING:
    from velgain_cli.model import LoadedModel
    from velgain_cli.spec import Contact, Spec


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
                 robot_dofs, actuated_dofs, names, dependent: tuple[str, ...] = (),
                 lin_sign=(1.0, 1.0, 1.0)) -> None:
        super().__init__(names, np.arange(3), np.arange(3, 3 + len(actuated_dofs)),
                         dependent=dependent)
        self.model = model
        self.data = mujoco.MjData(model)
        self.lin_qadr = list(lin_qadr)  # qpos addresses of x, y, z
        self.lin_sign = [float(v) for v in lin_sign]  # +1 a slide along +e, −1 along −e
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
        self.root = robot_root(model, foot_body)
        self.ball_body = int(model.jnt_bodyid[ball])
        #: a round foot (equal semi-axes): the closed forms of :meth:`apply`
        self.round = bool(np.all(self.A2 == self.A2[0]))
        # the foot is the ball joint's body or welded to it: Rᵀ R_b is constant
        d = mujoco.MjData(model)
        mujoco.mj_kinematics(model, d)
        self._foot_ball = None if foot_body == self.ball_body else \
            d.xmat[foot_body].reshape(3, 3).T @ d.xmat[self.ball_body].reshape(3, 3)

    def contact_geometry(self, d: mujoco.MjData) -> ContactGeometry:
        return ContactGeometry(outlines=tuple(ellipsoid_outlines(self.A2, self.center, self.foot, d)))

    def passive_dofs(self, model: mujoco.MjModel) -> list[int]:
        return list(self.rot_dofs)

    def contact_radii(self, q: np.ndarray) -> tuple[PrincipalRadius, ...]:
        """The foot's principal radii of curvature at the contact at ``q`` (the point whose
        outward normal is down), each along its principal direction."""
        d = mujoco.MjData(self.model)
        d.qpos[:] = q
        mujoco.mj_kinematics(self.model, d)
        R = d.xmat[self.foot].reshape(3, 3)
        return principal_radii(self.model.body(self.foot).name, R,
                               ellipsoid_radii(self.A2, R.T @ (-self.up)))

    def contact_radius(self, q: np.ndarray) -> float:
        """The smaller of the two principal radii at the contact (:meth:`contact_radii`)."""
        return min(r.radius for r in self.contact_radii(q))

    def sim_constraints(self, model: mujoco.MjModel, q: np.ndarray) -> SimConstraints:
        """No joint equality ties slides to a ball: the foot rolls through a real plane contact,
        preloaded by gravity, with a small impulse and the unforced step subtracted."""
        return SimConstraints(rolling_ellipsoid=(model.body(self.foot).name, np.sqrt(self.A2),
                                                 self.center.copy()),
                              impulse=1e-4, subtract_unforced=True)

    def apply(self, qpos: np.ndarray) -> MapResult:
        """Batched: the frames from one kinematics pass, the support point and its motion in
        closed form, vectorised over the points.

        Column j of θ is the world angular velocity w_j per unit body-frame component j
        (R_b's column j). It moves the base by −w_j × (contact − anchor), and the support
        point by R J_s (−(Rᵀ w_j) × d) (Eq. 44): R J_s [d]× Rᵀ R_b for the three columns at
        once, Rᵀ R_b constant (the foot is welded to the ball joint's body). With
        a = A d and s = √(dᵀ A d) (A the squared semi-axes), J_s = A/s − a aᵀ/s³ and
        aᵀ[d]× = (a × d)ᵀ, so J_s [d]× = (A/s)[d]× − a (a × d)ᵀ/s³. A sphere of radius r
        (J_s = r (I − d dᵀ), dᵀ[d]× = 0) gives R J_s [d]× Rᵀ = r [R d]× = −r [up]×, and its
        support point is the centre moved by −r up."""
        m, up = self.model, self.up
        N = qpos.shape[0]
        k = 3 + len(self.rows_a)
        out = qpos.copy()
        out[:, self.lin_qadr] = 0.0
        same = self._foot_ball is None
        kin = kinematics(m, self.root, out, bodies=(self.foot,) if same else
                         (self.foot, self.ball_body), joints=(self.ball,))
        R = kin.xmat[:, 0]
        Rb = R if same else kin.xmat[:, 1]
        P = np.zeros((N, 3, k))
        if self.round:
            r = math.sqrt(float(self.A2[0]))
            cw = kin.xpos[:, 0] - r * up
            if self.center.any():
                cw += (R.reshape(-1, 3) @ self.center).reshape(N, 3)
            # −r up × w_j for the three columns w_j of R_b (up's zero components skipped)
            u = -r * up
            for i, (i1, i2) in enumerate(((1, 2), (2, 0), (0, 1))):
                for j in range(3):
                    if u[i1] != 0.0 and u[i2] != 0.0:
                        P[:, i, j] = u[i1] * Rb[:, i2, j] - u[i2] * Rb[:, i1, j]
                    elif u[i1] != 0.0:
                        P[:, i, j] = u[i1] * Rb[:, i2, j]
                    elif u[i2] != 0.0:
                        P[:, i, j] = -u[i2] * Rb[:, i1, j]
        else:
            d_b = -np.matmul(up, R)  # Rᵀ(−up), the body-frame down direction
            A2 = self.A2
            a = A2 * d_b
            s = np.sqrt(np.einsum("ni,ni->n", d_b, a))
            inv = 1.0 / s
            cw = kin.xpos[:, 0] + np.einsum("nij,nj->ni", R, self.center + a * inv[:, None])
            M = skew_many(d_b)
            M *= (A2 * inv[:, None])[:, :, None]
            M -= a[:, :, None] * (cross_many(a, d_b) * (inv * inv * inv)[:, None])[:, None, :]
            if not same:
                M = (M.reshape(-1, 3) @ self._foot_ball).reshape(N, 3, 3)
            np.matmul(R, M, out=P[:, :, :3])
        arm = cw - kin.xanchor[:, 0]  # contact − anchor (the height shift below cancels)
        h = cw @ up
        out[:, self.lin_qadr[2]] = -h * self.lin_sign[2]
        cw -= h[:, None] * up
        G = np.zeros((N, self.nr, k))
        # −w_j × (contact − anchor) = arm × w_j, column by column (no 3-long inner loops)
        a0, a1, a2 = arm[:, 0], arm[:, 1], arm[:, 2]
        lx, ly, lz = self.rows_lin
        for j in range(3):
            b0, b1, b2 = Rb[:, 0, j], Rb[:, 1, j], Rb[:, 2, j]
            G[:, lx, j] = a1 * b2 - a2 * b1
            G[:, ly, j] = a2 * b0 - a0 * b2
            G[:, lz, j] = a0 * b1 - a1 * b0
        for row, sign in zip(self.rows_lin, self.lin_sign):
            if sign < 0:  # a slide written along −e: its rate is minus the velocity along e
                G[:, row, :3] *= -1.0
        G[:, self.rows_rot, np.arange(3)] = 1.0
        G[:, self.rows_a, np.arange(3, k)] = 1.0
        return MapResult(out, G, cw, P)


@register("rolling", form="a spatial rolling foot (joints: [x, y, z, ball] or [free joint], foot: "
          "{body, shape: sphere | ellipsoid})",
          applies=lambda contact, model: len(contact.joints) in (1, 4))
def bind(loaded: LoadedModel, spec: Spec, contact: Contact, d: mujoco.MjData) -> Problem:
    """Spatial rolling (roll3): [x, y, z, ball] or [root] (a free joint), sphere/ellipsoid."""
    m = loaded.model
    key = "contact.joints"
    jids = [mdl.joint_id(m, j, key_path(spec, key)) for j in contact.joints]
    kinds = [mdl.joint_kind(m, j) for j in jids]
    if kinds not in (["slide", "slide", "slide", "ball"], ["free"]):
        raise SpecError(f"{key_path(spec, key)}: spatial rolling needs [x, y, z, ball] (three "
                        "slides and a ball joint) or one free joint; got " + ", ".join(
                            f"'{m.joint(j).name}' ({k})" for j, k in zip(jids, kinds)))
    foot = contact.foot
    if foot is None or foot.shape not in ("sphere", "ellipsoid"):
        raise SpecError(f"{key_path(spec, 'contact.foot.shape')}: spatial rolling needs a sphere or "
                        "ellipsoid foot")
    semi = (foot.radius,) * 3 if foot.shape == "sphere" else foot.semi_axes
    if semi is None or len(semi) != 3:
        raise SpecError(f"{key_path(spec, 'contact.foot.semi_axes')}: an ellipsoid has three "
                        "semi-axes [a, b, c]")
    body = int(m.jnt_bodyid[jids[0]])
    if m.body_parentid[body] != 0 or any(int(m.jnt_bodyid[j]) != body for j in jids):
        raise SpecError(f"{key_path(spec, key)}: the contact joints must be the root body's")
    up = np.asarray(spec.up)
    if kinds == ["free"]:  # the free joint's translations and rotations
        free = jids[0]
        qa, da = int(m.jnt_qposadr[free]), int(m.jnt_dofadr[free])
        lin_q, lin_d, ball = [qa, qa + 1, qa + 2], [da, da + 1, da + 2], free
    else:
        lin_q = [int(m.jnt_qposadr[j]) for j in jids[:3]]
        lin_d = [int(m.jnt_dofadr[j]) for j in jids[:3]]
        ball = jids[3]
    lin_sign = [1.0, 1.0, 1.0]
    for k, (j, e) in enumerate(zip(jids[:3] if kinds != ["free"] else [], np.eye(3))):
        lin_sign[k] = 1.0 if float(d.xaxis[j] @ e) >= 0 else -1.0  # along e or along −e
        axis_tolerance(float(np.linalg.norm(np.cross(d.xaxis[j], e))), 1e-9,
                          key_path(spec, key), f"slide '{m.joint(j).name}' is off world "
                          f"{e.tolist()}", f": it must move along world {e.tolist()} (either "
                          "way)")
    if np.linalg.norm(np.cross(up, [0, 0, 1])) > 1e-9 or up[2] <= 0:
        raise SpecError(f"{key_path(spec, 'up')}: spatial rolling takes up = [0, 0, 1]; got "
                        f"{list(spec.up)}")
    fb = foot_body(m, spec, foot.body, body)
    robot_jids, _, robot_dofs = robot(m, body)
    contact_names = tuple(m.joint(j).name for j in jids)
    act = actuated_joints(m, spec, robot_jids, contact_names)
    act_dofs = [int(mdl.joint_dofs(m, mdl.joint_id(m, j))[0]) for j in act]
    names = [f"{m.joint(ball).name}[{k}]" for k in range(3)] + act
    dependent = tuple(m.joint(j).name for j in jids[:3]) if kinds != ["free"] else ()
    mapping = Rolling3D(m, lin_q, lin_d, ball, fb, semi, foot.center, up, robot_dofs, act_dofs,
                        names, dependent, lin_sign)
    return make_problem(loaded, spec, mapping, Frame.spatial(up), body, act, contact_names,
                        contact_bodies=(fb,))
