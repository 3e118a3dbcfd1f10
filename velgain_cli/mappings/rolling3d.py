"""Rolling in 3-D (IJRR Sec. 6, Eqs. 41–45, ``roll3``): a sphere or ellipsoid foot.

Spec: ``contact: {type: rolling, joints: [x, y, z, ball] | [free joint], foot: {body, shape:
sphere | ellipsoid, ...}}``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np

from .. import binding as bd
from .. import model as mdl
from ..errors import SpecError
from ..gainmath import Frame
from .base import Mapping, MapResult, SimConstraints
from .pose import cross_many, skew_many
from .registry import register
from .shapes import ellipsoid_support, ellipsoid_support_many

if TYPE_CHECKING:
    from ..model import LoadedModel
    from ..spec import Contact, Spec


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
                 robot_dofs, actuated_dofs, names, dependent: tuple[str, ...] = ()) -> None:
        super().__init__(names, np.arange(3), np.arange(3, 3 + len(actuated_dofs)),
                         dependent=dependent)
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

    def passive_dofs(self, model: mujoco.MjModel) -> list[int]:
        return list(self.rot_dofs)

    def sim_constraints(self, model: mujoco.MjModel, q: np.ndarray) -> SimConstraints:
        """No joint equality ties slides to a ball: the foot rolls through a real plane contact,
        preloaded by gravity, with a small impulse and the unforced step subtracted."""
        return SimConstraints(rolling_ellipsoid=(model.body(self.foot).name, np.sqrt(self.A2),
                                                 self.center.copy()),
                              impulse=1e-4, subtract_unforced=True)

    def _support(self, d_b: np.ndarray):
        return ellipsoid_support(self.A2, self.center, d_b)

    def apply(self, qpos: np.ndarray) -> MapResult:
        """Batched: one multi-copy kinematics pass, the support point and its derivative
        vectorised over the points."""
        from ..dynamics import kinematics, robot_root

        m = self.model
        N = qpos.shape[0]
        k = 3 + len(self.rows_a)
        out = qpos.copy()
        out[:, self.lin_qadr] = 0.0
        kin = kinematics(m, robot_root(m, self.foot), out,
                         bodies=(self.foot, int(m.jnt_bodyid[self.ball])), joints=(self.ball,))
        R, Rb = kin.xmat[:, 0], kin.xmat[:, 1]
        d_b = np.einsum("nji,j->ni", R, -self.up)  # Rᵀ(−up)
        p_b, Js = ellipsoid_support_many(self.A2, self.center, d_b)
        cw = kin.xpos[:, 0] + np.einsum("nij,nj->ni", R, p_b)
        h = cw @ self.up
        out[:, self.lin_qadr[2]] = -h
        cw = cw - h[:, None] * self.up
        a = kin.xanchor[:, 0] - h[:, None] * self.up
        G = np.zeros((N, self.nr, k))
        P = np.zeros((N, 3, k))
        # column j: the world angular velocity w_j per unit body-frame component j (R_b's
        # column j) moves the base by −w_j × (contact − anchor); the support point by
        # R J_s (−(Rᵀ w_j) × d) (Eq. 44): R J_s [d]× Rᵀ R_b for the three columns at once
        arm = cw - a
        G[:, self.rows_lin, :3] = np.swapaxes(cross_many(arm[:, None, :], np.swapaxes(Rb, 1, 2)), 1, 2)
        G[:, self.rows_rot, np.arange(3)] = 1.0
        P[:, :, :3] = R @ (Js @ (skew_many(d_b) @ (np.swapaxes(R, 1, 2) @ Rb)))
        G[:, self.rows_a, np.arange(3, k)] = 1.0
        return MapResult(out, G, cw, P)


@register("rolling", form="a spatial rolling foot (joints: [x, y, z, ball] or [free joint], foot: "
          "{body, shape: sphere | ellipsoid})",
          applies=lambda contact, model: len(contact.joints) in (1, 4))
def bind(loaded: LoadedModel, spec: Spec, contact: Contact, d: mujoco.MjData) -> bd.Problem:
    """Spatial rolling (roll3): [x, y, z, ball] or [root] (a free joint), sphere/ellipsoid."""
    m = loaded.model
    key = "contact.joints"
    jids = [mdl.joint_id(m, j, bd.key_path(spec, key)) for j in contact.joints]
    kinds = [mdl.joint_kind(m, j) for j in jids]
    if kinds not in (["slide", "slide", "slide", "ball"], ["free"]):
        raise SpecError(f"{bd.key_path(spec, key)}: spatial rolling needs [x, y, z, ball] (three "
                        "slides and a ball joint) or one free joint; got " + ", ".join(
                            f"'{m.joint(j).name}' ({k})" for j, k in zip(jids, kinds)))
    foot = contact.foot
    if foot is None or foot.shape not in ("sphere", "ellipsoid"):
        raise SpecError(f"{bd.key_path(spec, 'contact.foot.shape')}: spatial rolling needs a sphere or "
                        "ellipsoid foot")
    semi = (foot.radius,) * 3 if foot.shape == "sphere" else foot.semi_axes
    if semi is None or len(semi) != 3:
        raise SpecError(f"{bd.key_path(spec, 'contact.foot.semi_axes')}: an ellipsoid has three "
                        "semi-axes [a, b, c]")
    body = int(m.jnt_bodyid[jids[0]])
    if m.body_parentid[body] != 0 or any(int(m.jnt_bodyid[j]) != body for j in jids):
        raise SpecError(f"{bd.key_path(spec, key)}: the contact joints must be the root body's")
    up = np.asarray(spec.up)
    if kinds == ["free"]:  # the free joint's translations and rotations
        free = jids[0]
        qa, da = int(m.jnt_qposadr[free]), int(m.jnt_dofadr[free])
        lin_q, lin_d, ball = [qa, qa + 1, qa + 2], [da, da + 1, da + 2], free
    else:
        lin_q = [int(m.jnt_qposadr[j]) for j in jids[:3]]
        lin_d = [int(m.jnt_dofadr[j]) for j in jids[:3]]
        ball = jids[3]
    for j, e in zip(jids[:3] if kinds != ["free"] else [], np.eye(3)):
        if np.linalg.norm(np.cross(d.xaxis[j], e)) > 1e-9:
            raise SpecError(f"{bd.key_path(spec, key)}: slide '{m.joint(j).name}' must move along "
                            f"world {e.tolist()}")
    if np.linalg.norm(np.cross(up, [0, 0, 1])) > 1e-9:
        raise SpecError(f"{bd.key_path(spec, 'up')}: spatial rolling takes up = [0, 0, 1]")
    fb = bd.foot_body(m, spec, foot.body, body)
    robot_jids, _, robot_dofs = bd.robot(m, body)
    contact_names = tuple(m.joint(j).name for j in jids)
    act = bd.actuated_joints(m, spec, robot_jids, contact_names)
    act_dofs = [int(mdl.joint_dofs(m, mdl.joint_id(m, j))[0]) for j in act]
    names = [f"{m.joint(ball).name}[{k}]" for k in range(3)] + act
    dependent = tuple(m.joint(j).name for j in jids[:3]) if kinds != ["free"] else ()
    mapping = Rolling3D(m, lin_q, lin_d, ball, fb, semi, foot.center, up, robot_dofs, act_dofs,
                        names, dependent)
    return bd.make_problem(loaded, spec, mapping, Frame.spatial(up), body, act, contact_names)
