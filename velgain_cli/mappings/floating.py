"""A floating-base robot standing on a body point, or on a line through two points of one body
(no contact joint in the model): the contact constraint defines the passive freedoms.

θ = [σ; q̇_a]: σ is the contact body's angular velocity (three components in the world for a
point contact; one, about the line, for a line contact), q̇_a the joint rates. The base twist
follows from the constraint that the contact point does not move and the contact body turns
only by σ: J_C [base; joints] = [B σ; 0] with J_C the contact body's rotational and
point-translational Jacobians (MuJoCo's mj_jac), solved for the 6 base velocities. The
configuration's base position is computed so that the contact point lies at the world origin.
Spec: ``floating_base: true`` and ``contact: {type: point, body: B, point: [x, y, z]}`` or
``{type: line, points: [[B, p1], [B, p2]]}``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np

from .. import binding as bd
from .. import model as mdl
from ..dynamics import robot_root
from ..errors import SpecError
from ..gainmath import Frame
from .base import Mapping, MapResult, SimConstraints
from .planar import applies as planar_applies
from .planar import planar_root
from .registry import register

if TYPE_CHECKING:
    from ..model import LoadedModel
    from ..spec import Contact, Spec


class FloatingContact(Mapping):
    """The floating base standing on a body point (``point2`` None) or a line through two points of
    one body.

    Args:
        model: the MuJoCo model (the robot's root has a free joint).
        body: the contact body; point, point2: contact points in its frame [m].
        actuated_dofs: model dofs of the actuated joints; robot_dofs: the robot's dofs (rows of G).
        names: θ names (the contact body's angular velocity components, then the joints).
    """

    def __init__(self, model, body: int, point, point2, actuated_dofs, robot_dofs,
                 names) -> None:
        npass = 1 if point2 is not None else 3
        super().__init__(names, np.arange(npass), np.arange(npass, npass + len(actuated_dofs)))
        self.model = model
        self.data = mujoco.MjData(model)
        self.body = body
        self.point = np.asarray(point, float)  # in the contact body's frame
        self.point2 = None if point2 is None else np.asarray(point2, float)
        self.line = point2 is not None
        self.nr = len(robot_dofs)
        pos = {int(v): i for i, v in enumerate(robot_dofs)}
        self.rows_a = [pos[int(v)] for v in actuated_dofs]
        self.act_dofs = [int(v) for v in actuated_dofs]
        #: the edge direction of the analysis frame (the reference pose's, see _place)
        self.n0 = self.axis(model.qpos0) if self.line else None

    def _place(self, q: np.ndarray) -> np.ndarray:
        """qpos with the base moved so that the contact point is at the world origin.

        For a line contact the base is also turned (by the smallest rotation) so that the edge
        lies along :attr:`n0`: the edge rests on the ground, and the analysis frame (x̂ = up × n)
        is the reference pose's. Joint angles that turn the foot relative to the base (a hip yaw,
        an ankle roll) thus turn the base instead of leaving the edge off the frame's axis.
        """
        m, d = self.model, self.data
        q = q.copy()
        if self.n0 is not None:  # a line contact
            e = self.axis(q)
            Rf = _rotation_onto(e, self.n0)
            if not np.allclose(Rf, np.eye(3), rtol=0.0, atol=1e-15):
                quat = np.empty(4)
                mujoco.mju_mat2Quat(quat, Rf.ravel())
                out = np.empty(4)
                mujoco.mju_mulQuat(out, quat, q[3:7])
                q[3:7] = out / np.linalg.norm(out)
                q[0:3] = Rf @ q[0:3]
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        p = d.xpos[self.body] + d.xmat[self.body].reshape(3, 3) @ self.point
        q[0:3] -= p
        return q

    def axis(self, q: np.ndarray) -> np.ndarray:
        """The contact line's world direction at q (line contact)."""
        d = self.data
        d.qpos[:] = q
        mujoco.mj_kinematics(self.model, d)
        R = d.xmat[self.body].reshape(3, 3)
        v = R @ (self.point2 - self.point)
        return v / np.linalg.norm(v)

    def apply(self, qpos: np.ndarray) -> MapResult:
        m, d = self.model, self.data
        N = qpos.shape[0]
        k = len(self.passive) + len(self.rows_a)
        G = np.zeros((N, self.nr, k))
        out = np.empty_like(qpos)
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        for i in range(N):
            q = self._place(qpos[i])
            out[i] = q
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            R = d.xmat[self.body].reshape(3, 3)
            pw = d.xpos[self.body] + R @ self.point
            mujoco.mj_jac(m, d, jp, jr, pw, self.body)
            JC = np.vstack([jr, jp])  # (6, nv): body angular velocity, point velocity
            Jb = JC[:, 0:6]
            B = (R @ (self.point2 - self.point))[:, None] if self.line else np.eye(3)
            B = B / np.linalg.norm(B, axis=0)
            for col in range(B.shape[1]):
                rhs = np.concatenate([B[:, col], np.zeros(3)])
                G[i, 0:6, col] = np.linalg.solve(Jb, rhs)
            for c, (row, dof) in enumerate(zip(self.rows_a, self.act_dofs)):
                col = len(self.passive) + c
                G[i, 0:6, col] = -np.linalg.solve(Jb, JC[:, dof])
                G[i, row, col] = 1.0
        contact = np.zeros((N, 3))
        return MapResult(out, G, contact, None)

    def sim_constraints(self, model: mujoco.MjModel, q: np.ndarray) -> SimConstraints:
        pts = [self.point] + ([self.point2] if self.point2 is not None else [])
        return SimConstraints(points=tuple((model.body(self.body).name, p) for p in pts))


@register("point", "line", form="a body point of a floating base (body: B, point: [x, y, z]; "
          "line: points: [[B, p1], [B, p2]])",
          applies=lambda contact, model: not contact.joints and not planar_applies(contact, model))
def bind(loaded: LoadedModel, spec: Spec, contact: Contact, d: mujoco.MjData) -> bd.Problem:
    """A floating-base robot standing on a body point (point) or two points of a body (line)."""
    m = loaded.model
    if contact.type not in ("point", "line"):
        raise SpecError(f"{bd.key_path(spec, 'contact.type')}: a floating base stands on a point "
                        "(body:, point:) or a line (points:)")
    if contact.points is not None:
        bodies = {b for b, _ in contact.points}
        if len(bodies) != 1 or len(contact.points) != 2:
            raise SpecError(f"{bd.key_path(spec, 'contact.points')}: a line contact takes two points "
                            "of one body: [[body, [x, y, z]], [body, [x, y, z]]]")
        bname = contact.points[0][0]
        p1, p2 = (np.asarray(x, float) for _, x in contact.points)
        if np.linalg.norm(p2 - p1) < 1e-9:
            raise SpecError(f"{bd.key_path(spec, 'contact.points')}: the two points coincide")
    else:
        _, p1, bname = bd.contact_point(m, spec, contact)
        p2 = None
    body = mdl.body_id(m, bname, bd.key_path(spec, "contact.body"))
    for pt in (p1, p2):
        if pt is not None:
            bd.on_body(m, body, pt, bd.key_path(spec, "contact.point"), "the contact point")
    root = robot_root(m, body)
    if planar_root(m, root) is not None:
        raise SpecError(f"{bd.key_path(spec, 'contact')}: the robot's root '{m.body(root).name}' is a "
                        "planar floating base (two slides and a hinge): it stands on one point "
                        "(type: point, body: + point: or site:)")
    first = int(m.body_jntadr[root])
    if m.body_jntnum[root] < 1 or mdl.joint_kind(m, first) != "free":
        rname = m.body(root).name
        if m.body_jntnum[root] < 1:
            raise SpecError(f"{bd.key_path(spec, 'floating_base')}: the robot's root '{rname}' has no "
                            "joint; set floating_base: true to give it a free joint (or give "
                            "contact.joint)")
        js = ", ".join(f"'{m.joint(j).name}'" for j in range(first, first + int(m.body_jntnum[root])))
        raise SpecError(f"{bd.key_path(spec, 'contact')}: the robot's root '{rname}' has joint(s) {js}, "
                        "neither a free joint nor a planar root (two slides and a hinge), so it "
                        "cannot float; stand it on a contact joint (contact.joint: NAME)")
    if contact.type == "line" and p2 is None:
        raise SpecError(f"{bd.key_path(spec, 'contact.points')}: a line contact needs points: "
                        "[[body, p1], [body, p2]]")
    if contact.type == "point" and p2 is not None:
        raise SpecError(f"{bd.key_path(spec, 'contact.type')}: two points make a line contact "
                        "(type: line)")
    robot_jids, _, robot_dofs = bd.robot(m, root)
    free = m.joint(first).name
    act = bd.actuated_joints(m, spec, robot_jids, (free,))
    act_dofs = [int(mdl.joint_dofs(m, mdl.joint_id(m, j))[0]) for j in act]
    up = np.asarray(spec.up)
    if p2 is None:
        names = ["omega_x", "omega_y", "omega_z"] + act
        mapping = FloatingContact(m, body, p1, None, act_dofs, robot_dofs, names)
        frame = Frame.spatial(up)
    else:
        names = ["omega_line"] + act
        mapping = FloatingContact(m, body, p1, p2, act_dofs, robot_dofs, names)
        n = mapping.axis(m.qpos0)
        if abs(float(n @ up)) > 1e-6:
            raise SpecError(f"{bd.key_path(spec, 'contact.points')}: the contact line "
                            f"{np.round(n, 6).tolist()} is not horizontal at the reference pose")
        frame = Frame.planar(up, n, kind="line")
    return bd.make_problem(loaded, spec, mapping, frame, root, act, (bname,))


def _rotation_onto(e: np.ndarray, n: np.ndarray) -> np.ndarray:
    """The smallest rotation taking the unit vector e onto the unit vector n (3, 3); for
    opposite vectors a half turn about the world z axis (or x, if e is vertical) made
    perpendicular to e."""
    v = np.cross(e, n)
    s, c = float(np.linalg.norm(v)), float(e @ n)
    if s < 1e-15:
        if c > 0:
            return np.eye(3)
        a = np.array([0.0, 0.0, 1.0]) if abs(e[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        a = a - (a @ e) * e
        a /= np.linalg.norm(a)
        return 2.0 * np.outer(a, a) - np.eye(3)
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) / s
    return np.eye(3) + s * K + (1 - c) * K @ K
