"""A floating-base robot standing on a body point, or on a line through two points of one body
(no contact joint in the model): the contact constraint defines the passive freedoms.

θ = [σ; q̇_a]: σ is the contact body's angular velocity (three components in the world for a
point contact; one, about the line, for a line contact), q̇_a the joint rates. The base twist
follows from the constraint that the contact point does not move and the contact body turns
only by σ: J_C [base; joints] = [B σ; 0] with J_C the contact body's rotational and
point-translational Jacobians (MuJoCo's mj_jac), solved for the 6 base velocities. The
configuration's base position is computed so that the contact point lies at the world origin.
Spec: ``floating_base: true`` and ``contact: {type: point, body: B, point: [x, y, z]}`` or
``{type: line, points: [[B, p1], [B2, p2]]}``. Two bodies (two feet) hold every joint on the path
between them (a robot on two diagonal feet: the stance legs held, the base and stance legs turn
as one body about the foot line); the joints elsewhere balance.

Where the robot stands — the base turned and placed at every configuration — is
:mod:`.floating_pose`'s (:class:`~.floating_pose.FloatingPose`, the base class); the velocity
map and the binder are here.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from velgain_cli import model as mdl
from velgain_cli.dynamics import _same, dof_chain, kinematics, robot_root
from velgain_cli.errors import SpecError
from velgain_cli.gainmath import Frame
from velgain_cli.mapping import DenseRows, MapResult, SimConstraints
from velgain_cli.mappings.floating_pose import FloatingPose
from velgain_cli.mappings.planar import applies as planar_applies
from velgain_cli.mappings.planar import planar_root
from velgain_cli.mappings.pose import LINE_TOL
from velgain_cli.mappings.registry import register
from velgain_cli.mappings.vectors import (
    add_parts,
    cross_parts,
    mtv_parts,
    mv,
    mv_parts,
    neg_parts,
    parts,
    sub_parts,
)
from velgain_cli.names import JOINT_NQ
from velgain_cli.problem import (
    Problem,
    actuated_joints,
    contact_point,
    key_path,
    make_problem,
    on_body,
    robot,
)
from velgain_cli.status import CONTACT_TILTED

if TYPE_CHECKING:
    from velgain_cli.model import LoadedModel
    from velgain_cli.spec import Contact, Spec


class FloatingContact(FloatingPose):
    """The floating base standing on a body point (``point2`` None) or a line through two
    points — of one body, or of two (``body2``: two feet, the joints between them held).

    Args:
        model: the MuJoCo model (the robot's root has a free joint).
        body: the contact body; point, point2: contact points in its frame (point2 in
            ``body2``'s frame when given) [m].
        actuated_dofs: model dofs of the actuated joints; robot_dofs: the robot's dofs (rows of G).
        names: θ names (the contact body's angular velocity components, then the joints).
        body2: the second point's body (default: ``body``).
        free: the free joint's id; up: world up; level, balanced: turn the base at every
            configuration (see :mod:`.pose`).
    """

    def apply(self, qpos: np.ndarray) -> MapResult:
        """:meth:`_apply` — once, spread over the points, where the joints that place the
        contact and the base (the free joint, every joint above the contact bodies; for
        ``balanced`` the whole robot) hold the same values at every point: a map over joints
        that do not touch the contact (a raised leg, with the stance legs held) has one
        contact geometry, the same base turn and the same velocity map everywhere (G is then
        that map broadcast over the points, read-only, which ``compute_theta`` reads once)."""
        N = qpos.shape[0]
        if N > 1:
            if _same(qpos[:, self._geometry_q()]):
                one = self._apply(qpos[:1])
                out = qpos.copy()
                a = self.qadr
                out[:, a:a + 7] = one.qpos[0, a:a + 7]  # the only joint the mapping sets
                dn = one.dense  # one velocity map: broadcast (read-only)
                assert dn is not None
                dense = dataclasses.replace(
                    dn, values=np.broadcast_to(dn.values[0], (N,) + dn.values.shape[1:]))
                P = None
                if one.contact_rate is not None:
                    P = np.empty((N,) + one.contact_rate.shape[1:])
                    P[:] = one.contact_rate[0]
                status = None if one.status is None else np.repeat(one.status, N)
                return MapResult(out, None, np.zeros((N, 3)), P, status, one.unit_rows, dense)
        return self._apply(qpos)

    def _geometry_q(self) -> np.ndarray:
        """qpos indices of the joints :meth:`_apply` depends on (built once): those of the
        bodies from the world to each body its kinematics asks for."""
        idx = self.__dict__.get("_geom_q")
        if idx is None:
            m = self.model
            bodies = {self.body, self.root, self.body2, *(self._mass_bodies if self.balanced
                                                          else ())}
            up: set[int] = set()
            for b in bodies:
                while b > 0 and b not in up:
                    up.add(b)
                    b = int(m.body_parentid[b])
            q: list[int] = []
            for b in sorted(up):
                for j in range(int(m.body_jntadr[b]), int(m.body_jntadr[b]) + int(m.body_jntnum[b])):
                    a = int(m.jnt_qposadr[j])
                    q += range(a, a + JOINT_NQ[mdl.joint_kind(m, j)])
            idx = np.array(q, np.intp)
            self._geom_q = idx
        return idx

    def _apply(self, qpos: np.ndarray) -> MapResult:
        """Batched over the points: one multi-copy kinematics pass; the base turns of a line
        contact or of ``level``/``balanced`` (:meth:`pose`) as batched rotations (the whole
        robot turns rigidly about the base origin); the contact Jacobian's columns from the
        joint axes (as ``mj_jac``: ω = axis, v = axis × (p − anchor); the free joint's
        rotations about the base's own axes); the base velocities in closed form.

        The base solve: rows (contact body's angular velocity, contact point's velocity),
        columns (free joint's world linear velocity v, body-frame angular velocity w):
        ``[[0, R_b], [I, −[r]× R_b]] [v; w] = [a; b]`` with r = p − x_base, so w = R_bᵀ a and
        v = b − a × r. With a turn T about the base origin the solve is made before it (every
        vector of the turned robot is T times its vector before: v = T (b' − a' × r'), w =
        R_b'ᵀ a' with a' = Tᵀ a), so that only the contact point and the base velocities are
        turned. Component by component on (N,) arrays. The configurations are translated at
        the end so that the contact point is at the origin; the Jacobians, being differences
        of positions, do not change."""
        cols, slide, jids = self._chain()
        N = qpos.shape[0]
        npass, na = len(self.passive), len(self.rows_a)
        k = npass + na
        out = qpos.copy()
        bodies = (self.body, self.root, self.body2) + (self._mass_bodies if self.balanced else ())
        kin = kinematics(self.model, self.root, out, bodies=bodies, joints=jids)
        R0 = kin.xmat[:, 0]
        xb = parts(kin.xpos[:, 1])
        # a contact point fixed on the body (no _local_many of a subclass): the same before
        # and after the turns
        fixed = type(self)._local_many is FloatingContact._local_many
        p0 = add_parts(parts(kin.xpos[:, 0]), parts(R0 @ self.point)) if fixed else None
        total = self._turn(out, kin, p0) if self.level or self.n_ref is not None else None
        Js = None
        if fixed:
            assert p0 is not None
            pu = p0
        else:  # the point on the body where it touches, from its turned orientation
            R = R0 if total is None else total @ R0
            p_b, Js = self._local_many(R)
            pu = add_parts(parts(kin.xpos[:, 0]), mv_parts(R0, parts(p_b)))
        ru = sub_parts(pu, xb)  # the contact point from the base origin, before the turns
        r = ru if total is None else mv_parts(total, ru)
        pw = add_parts(xb, r)
        for e in range(3):
            out[:, self.qadr + e] -= pw[e]
        status = np.zeros(N, np.uint8)
        # the θ that move the contact body (the passive ones, the joints above it): a its
        # angular velocity per unit θ̇, b its point's velocity, both before the turns; the
        # other joints leave the base still
        zero = (0.0, 0.0, 0.0)
        cols_ab: list[tuple] = []
        if self.line:
            assert self.point2 is not None
            R2 = kin.xmat[:, 2]
            v = sub_parts(add_parts(parts(kin.xpos[:, 2]), parts(R2 @ self.point2)), pu)
            inv = 1.0 / np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            a_line = (v[0] * inv, v[1] * inv, v[2] * inv)
            up = self.up if total is None else mtv_parts(total, tuple(self.up))
            tilt = a_line[0] * up[0] + a_line[1] * up[1] + a_line[2] * up[2]
            status[np.abs(tilt) > LINE_TOL] = CONTACT_TILTED
            cols_ab.append((a_line, zero))
        else:  # the world axes (before the turns: the rows of T)
            for e in range(3):
                ex = tuple(1.0 if i == e else 0.0 for i in range(3))
                cols_ab.append((ex if total is None else mtv_parts(total, ex), zero))
        xaxis, xanchor = kin.xaxis, kin.xanchor
        for i in range(len(cols)):
            ax = parts(xaxis[:, i])
            if slide[i]:
                cols_ab.append((zero, neg_parts(ax)))
            else:
                na_ = neg_parts(ax)
                cols_ab.append((na_, cross_parts(na_, sub_parts(pu, parts(xanchor[:, i])))))
        # G by its parts (MapResult.dense): the base rows, nonzero only in the columns of
        # cols_ab; every joint's own row a unit row
        Gb = np.empty((N, 6, len(cols_ab)))
        Rb = kin.xmat[:, 1]
        for c, (a, b) in enumerate(cols_ab):
            vb = sub_parts(b, cross_parts(a, ru))  # v = b − a × r
            if total is not None:
                vb = mv_parts(total, vb)
            w = mtv_parts(Rb, a)  # w = R_bᵀ a
            for e in range(3):
                Gb[:, e, c] = vb[e]
                Gb[:, 3 + e, c] = w[e]
        dense = DenseRows(np.asarray(self.base_rows, np.intp),
                          np.concatenate([np.arange(npass), npass + cols]).astype(np.intp), Gb,
                          (self.nr, k))
        P: np.ndarray | None = None
        if Js is not None:  # the contact point moves over the foot as it turns (Eq. 44)
            R = R0 if total is None else total @ R0
            d_b = mv(np.swapaxes(R, 1, 2), -self.up)
            a = np.empty((N, 3, npass))  # the passive columns' a, before the turns
            for c in range(npass):
                for e in range(3):
                    a[:, e, c] = cols_ab[c][0][e]
            wf = np.swapaxes(R0, 1, 2) @ a  # the body-frame angular velocity
            P = np.zeros((N, 3, k))
            P[:, :, :npass] = R @ (Js @ -np.cross(wf, d_b[:, :, None], axis=1))
        unit = (np.asarray(self.rows_a, np.intp), np.arange(npass, k))
        return MapResult(out, None, np.zeros((N, 3)), P, status if status.any() else None, unit,
                         dense)

    def _chain(self) -> tuple[np.ndarray, np.ndarray, list[int]]:
        """(indices into the actuated joints of those that move the contact body, which of
        them are slides, their joint ids), built once."""
        cached = getattr(self, "_chain_cache", None)
        if cached is None:
            m = self.model
            cols = np.flatnonzero(dof_chain(m, self.body, self.act_dofs))
            jids = [int(m.dof_jntid[self.act_dofs[c]]) for c in cols]
            slide = np.array([m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE for j in jids], bool)
            cached = (cols, slide, jids)
            self._chain_cache = cached
        return cached

    def sim_constraints(self, model: mujoco.MjModel, q: np.ndarray) -> SimConstraints:
        pts = [(model.body(self.body).name, self.point)]
        if self.point2 is not None:
            pts.append((model.body(self.body2).name, self.point2))
        return SimConstraints(points=tuple(pts))


def path_joints(m: mujoco.MjModel, a: int, b: int) -> list[int]:
    """Joint ids on the kinematic path between bodies a and b (through their nearest common
    ancestor, whose own joints are not on it)."""
    def chain(x: int) -> list[int]:
        out = [x]
        while x != 0:
            x = int(m.body_parentid[x])
            out.append(x)
        return out
    ca, cb = chain(a), chain(b)
    common = next(x for x in ca if x in cb)
    bodies = ca[:ca.index(common)] + cb[:cb.index(common)]
    return [int(m.body_jntadr[x]) + k for x in bodies for k in range(int(m.body_jntnum[x]))]


@register("point", "line", form="a body point of a floating base (body: B, point: [x, y, z]; "
          "line: points: [[B, p1], [B2, p2]])",
          applies=lambda contact, model: not contact.joints and not planar_applies(contact, model))
def bind(loaded: LoadedModel, spec: Spec, contact: Contact, d: mujoco.MjData) -> Problem:
    """A floating-base robot standing on a body point (point) or on a line through two points of
    one body or of two bodies (two feet: the joints between them are held)."""
    m = loaded.model
    bname2 = None
    if contact.points is not None:
        if len(contact.points) != 2:
            raise SpecError(f"{key_path(spec, 'contact.points')}: a line contact takes two points: "
                            "[[body, [x, y, z]], [body, [x, y, z]]]")
        (bname, p1), (bname2, p2) = ((b, np.asarray(x, float)) for b, x in contact.points)
    else:
        _, p1, bname = contact_point(m, spec, contact)
        p2 = None
    body = mdl.body_id(m, bname, key_path(spec, "contact.body" if p2 is None else
                                             "contact.points[0]"))
    body2 = body if bname2 is None else mdl.body_id(m, bname2, key_path(spec, "contact.points[1]"))
    for b, pt, w in ((body, p1, "contact.point"), (body2, p2, "contact.points[1]")):
        if pt is not None:
            on_body(m, b, pt, key_path(spec, w), "the contact point")
    if p2 is not None and body2 == body and np.linalg.norm(p2 - p1) < 1e-9:
        raise SpecError(f"{key_path(spec, 'contact.points')}: the two points coincide")
    root = robot_root(m, body)
    if planar_root(m, root) is not None:
        raise SpecError(f"{key_path(spec, 'contact')}: the robot's root '{m.body(root).name}' is a "
                        "planar floating base (two slides and a hinge): it stands on one point "
                        "(type: point, body: + point: or site:)")
    first = int(m.body_jntadr[root])
    if m.body_jntnum[root] < 1 or mdl.joint_kind(m, first) != "free":
        rname = m.body(root).name
        if m.body_jntnum[root] < 1:
            raise SpecError(f"{key_path(spec, 'floating_base')}: the robot's root '{rname}' has no "
                            "joint; set floating_base: true to give it a free joint (or give "
                            "contact.joint)")
        js = ", ".join(f"'{m.joint(j).name}'" for j in range(first, first + int(m.body_jntnum[root])))
        raise SpecError(f"{key_path(spec, 'contact')}: the robot's root '{rname}' has joint(s) {js}, "
                        "neither a free joint nor a planar root (two slides and a hinge), so it "
                        "cannot float; stand it on a contact joint (contact.joint: NAME)")
    if robot_root(m, body2) != root:
        raise SpecError(f"{key_path(spec, 'contact.points')}: '{bname}' and '{bname2}' are not "
                        "parts of one robot")
    if contact.type == "line" and p2 is None:
        raise SpecError(f"{key_path(spec, 'contact.points')}: a line contact needs points: "
                        "[[body, p1], [body, p2]]")
    if contact.type == "point" and p2 is not None:
        raise SpecError(f"{key_path(spec, 'contact.type')}: two points make a line contact "
                        "(type: line)")
    robot_jids, _, robot_dofs = robot(m, root)
    free = m.joint(first).name
    held = [m.joint(j).name for j in path_joints(m, body, body2)]
    for j in spec.actuated or ():
        if j in held:
            raise SpecError(f"{key_path(spec, 'actuated')}: '{j}' lies between the two contact "
                            f"bodies '{bname}' and '{bname2}': it is held (a closed chain through "
                            "both feet cannot balance); actuate the other legs' joints")
    act = actuated_joints(m, spec, robot_jids, (free, *held))
    act_dofs = [int(mdl.joint_dofs(m, mdl.joint_id(m, j))[0]) for j in act]
    up = np.asarray(spec.up)
    if p2 is None:
        names = ["omega_x", "omega_y", "omega_z"] + act
        mapping = FloatingContact(m, body, p1, None, act_dofs, robot_dofs, names, body2, first, up,
                                  spec.level, spec.balanced)
        frame = Frame.spatial(up)
    else:
        w1 = d.xpos[body] + d.xmat[body].reshape(3, 3) @ p1
        w2 = d.xpos[body2] + d.xmat[body2].reshape(3, 3) @ p2
        if np.linalg.norm(w2 - w1) < 1e-9:
            raise SpecError(f"{key_path(spec, 'contact.points')}: the two points coincide")
        names = ["omega_line"] + act
        try:
            mapping = FloatingContact(m, body, p1, p2, act_dofs, robot_dofs, names, body2, first, up,
                                      spec.level, spec.balanced)
        except ValueError:
            raise SpecError(f"{key_path(spec, 'contact.points')}: the contact line is vertical at "
                            "the reference pose") from None
        assert mapping.n_ref is not None
        frame = Frame.planar(up, mapping.n_ref, kind="line")
    names_c = (bname,) if bname2 is None or bname2 == bname else (bname, bname2)
    return make_problem(loaded, spec, mapping, frame, root, act, names_c,
                        contact_bodies=(body, body2))
