"""A planar floating base standing on a point of a foot (the dm_control / gymnasium hopper,
walker, cheetah style: a root body whose joints are two slides and a hinge, in any order).

θ = [q̇_h; q̇_a]: q̇_h is the root hinge's rate (the passive freedom; n = its world axis), q̇_a the
joint rates. The two slides are dependent: their rates follow from the contact point's zero
velocity in the plane, J_s q̇_s = −J_r [q̇_h; q̇_a] with J_s, J_r the x̂ and up rows of the contact
point's Jacobian (MuJoCo's mj_jac) at the slide dofs and at the others. Turning the passive
coordinate into the foot's own angle (θ_p' = θ_p + c·θ_a) changes neither the passive force
condition nor the actuated steps, so the gains are those of the foot pivoting about the point.
The slides' values put the contact point at the world origin in the plane (they are not inputs).
Spec: ``floating_base: true`` and ``contact: {type: point, body: B, point: [x, y, z]}`` or
``{type: point, site: S}`` — the same form as for a free-joint base; the binder sees which base
the model has.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np

from velgain_cli import model as mdl
from velgain_cli.dynamics import dof_chain, kinematics, robot_root
from velgain_cli.errors import SpecError
from velgain_cli.gainmath import Frame
from velgain_cli.mapping import Mapping, MapResult, SimConstraints
from velgain_cli.mappings.planar_chain import PlanePlan, plane_plan, plane_walk
from velgain_cli.mappings.registry import register
from velgain_cli.problem import (
    Problem,
    actuated_joints,
    axis_tolerance,
    contact_point,
    key_path,
    make_problem,
    on_body,
    planar_check,
    robot,
)

if TYPE_CHECKING:
    from velgain_cli.model import LoadedModel
    from velgain_cli.spec import Contact, Spec


def planar_root(m: mujoco.MjModel, root: int) -> tuple[int, int, int] | None:
    """(slide, slide, hinge) joint ids when the joints of body ``root`` are exactly two slides
    and a hinge (in the model's order for the slides), else None."""
    n = int(m.body_jntnum[root])
    if n != 3:
        return None
    jids = list(range(int(m.body_jntadr[root]), int(m.body_jntadr[root]) + n))
    kinds = [mdl.joint_kind(m, j) for j in jids]
    if sorted(kinds) != ["hinge", "slide", "slide"]:
        return None
    s1, s2 = (j for j, k in zip(jids, kinds) if k == "slide")
    return s1, s2, jids[kinds.index("hinge")]


def _contact_body(contact: Contact, m: mujoco.MjModel) -> int:
    """The contact's body id, or -1 when the spec's names do not resolve (the binder that
    takes it reports that)."""
    if contact.site is not None:
        sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, contact.site)
        return -1 if sid < 0 else int(m.site_bodyid[sid])
    if contact.body is None:
        return -1
    return int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, contact.body))


def applies(contact: Contact, m: mujoco.MjModel) -> bool:
    """A point given by body/site (no contact joint) under a planar floating root."""
    if contact.joints or contact.points is not None or contact.type != "point":
        return False
    b = _contact_body(contact, m)
    return b > 0 and planar_root(m, robot_root(m, b)) is not None


class PlanarFloating(Mapping):
    """A planar floating base (two slides and a hinge) standing on a body point.

    Args:
        model: the MuJoCo model.
        body: the contact body; point: the contact point in its frame [m].
        slides: the two slide joint ids; hinge: the root hinge id.
        actuated: actuated joint ids; robot_dofs: the robot's dofs (rows of G).
        n, up: plane normal (the hinge's world axis) and world up.
        names: θ names (the hinge, then the actuated joints).
    """

    def __init__(self, model: mujoco.MjModel, body: int, point: np.ndarray,
                 slides: tuple[int, int], hinge: int, actuated: list[int],
                 robot_dofs: np.ndarray, n: np.ndarray, up: np.ndarray, names: list[str]) -> None:
        super().__init__(names, [0], np.arange(1, 1 + len(actuated)),
                         dependent=tuple(model.joint(j).name for j in slides))
        self.model = model
        self.data = mujoco.MjData(model)
        self.body = body
        self.point = np.asarray(point, float)
        self.slides = slides
        self.hinge = hinge
        self.plane = np.array([np.cross(up, n), up], float)  # (2, 3): x̂ and up rows
        self.plane[0] /= np.linalg.norm(self.plane[0])
        pos = {int(v): i for i, v in enumerate(robot_dofs)}
        self.nr = len(robot_dofs)
        self.robot_dof_list = np.asarray(robot_dofs, int)
        self.slide_dofs = [int(model.jnt_dofadr[j]) for j in slides]
        self.slide_q = [int(model.jnt_qposadr[j]) for j in slides]
        self.slide_rows = [pos[v] for v in self.slide_dofs]
        self.col_dofs = [int(model.jnt_dofadr[j]) for j in [hinge, *actuated]]
        self.col_rows = [pos[v] for v in self.col_dofs]
        self.n_axis = np.asarray(n, float)

    def _point_world(self) -> np.ndarray:
        d = self.data
        return d.xpos[self.body] + d.xmat[self.body].reshape(3, 3) @ self.point

    def _place(self, q: np.ndarray) -> np.ndarray:
        """qpos with the slides set so that the contact point is at the origin of the plane
        (translations: exact in one step)."""
        m, d = self.model, self.data
        q = q.copy()
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        A = self.plane @ np.array([d.xaxis[j] for j in self.slides]).T  # (2, 2)
        q[self.slide_q] += np.linalg.solve(A, -(self.plane @ self._point_world()))
        return q

    def _velocity_map(self, pw: np.ndarray, G: np.ndarray, jr: np.ndarray | None = None) -> None:
        """Fill G (nr, k) at the current kinematics: the material point at ``pw`` (world) of the
        contact body at rest in the plane; ``jr`` (3, nv) receives the body's rotational
        Jacobian when given."""
        m, d = self.model, self.data
        k = len(self.col_dofs)
        jp = np.zeros((3, m.nv))
        mujoco.mj_jac(m, d, jp, jr, pw, self.body)
        Jpl = self.plane @ jp  # (2, nv): the point's in-plane velocity
        sol = np.linalg.solve(Jpl[:, self.slide_dofs], Jpl[:, self.col_dofs])  # (2, k)
        G[np.array(self.slide_rows)[:, None], np.arange(k)[None, :]] = -sol
        G[self.col_rows, np.arange(k)] = 1.0

    def _batched(self, qpos: np.ndarray, point: np.ndarray | None = None):
        """The placement and velocity map batched over configurations qpos (N, nq), the
        contact point ``point`` (N, 3) in the body frame (default: :attr:`point`); returns
        (placed qpos, G, contact point in the world, the body's angular velocity about n per
        unit θ̇ (N, k)). In the plane's own coordinates (:meth:`_batched_plane`) where the
        contact body's chain moves in the plane, else :meth:`_batched_general`."""
        plan = self._plane_plan()
        if plan is None:
            return self._batched_general(qpos, point)
        return self._batched_plane(plan, qpos, point)

    def _plane_plan(self) -> PlanePlan | None:
        """The contact body's chain in the plane's coordinates (built once), or None where
        it does not move in the plane: every hinge on the chain turns about ±n and every
        slide moves perpendicular to n (at the reference configuration, hence everywhere: the
        frames only turn about n), and n ⊥ up. To 1e-12 — beyond that the general path."""
        if "_plan" in self.__dict__:
            return self.__dict__["_plan"]
        self._plan = plane_plan(self.model, self.plane, self.n_axis, self.body, self.col_dofs,
                                self.slides)
        return self._plan

    def _batched_plane(self, plan: PlanePlan, qpos: np.ndarray, point: np.ndarray | None):
        """:meth:`_batched` in closed form: each body's position (x̂ and up components) and
        angle φ about n from the world down (a body offset turned by its parent's φ, a hinge
        adding σ (q − q₀) about its anchor, a slide moving along its turned axis), every
        quantity an (N,) array or a constant; the slides' 2×2 solve written out; a hinge's
        in-plane velocity σ n × arm = σ (−arm_up, arm_x̂)."""
        N, k = qpos.shape[0], len(self.col_dofs)
        P0, P1, c, s, anchors, axes = plane_walk(plan, qpos)
        if point is None:  # (read each time: a rolling foot's per-point path moves it)
            r0, r1 = (float(v) for v in plan.local @ self.point)
            normal = plan.normal_body + float(self.point @ plan.local_n)
        else:
            r0, r1 = point @ plan.local[0], point @ plan.local[1]
            normal = plan.normal_body + point @ plan.local_n
        p0 = P0 + (c * r0 - s * r1)  # the contact point before placing (in-plane)
        p1 = P1 + (s * r0 + c * r1)
        (a0, a1), (b0, b1) = axes[self.slides[0]], axes[self.slides[1]]
        det = np.asarray(a0 * b1 - b0 * a1, float)  # (numpy division: no exception at 0)
        dqa = (b0 * p1 - b1 * p0) / det  # the slides' values: p + dqa a + dqb b = 0
        dqb = (a1 * p0 - a0 * p1) / det
        out = qpos.copy()
        out[:, self.slide_q[0]] += dqa
        out[:, self.slide_q[1]] += dqb
        da0, da1 = dqa * a0, dqa * a1  # each slide's translation
        db0, db1 = dqb * b0, dqb * b1
        contact = np.empty((N, 3))
        x0, x1 = p0 + (da0 + db0), p1 + (da1 + db1)  # placed: the origin, to round-off
        for e in range(3):
            contact[:, e] = x0 * plan.xhat[e] + x1 * plan.up[e] + normal * plan.n[e]
        G = np.zeros((N, self.nr, k))
        spin = np.zeros((N, k))
        sa, sb = self.slide_rows
        for i, (jid, sig, moves, before) in enumerate(plan.columns):
            if moves:
                if sig:  # a hinge: σ n × arm, the arm from its placed anchor to the placed point
                    A0, A1 = anchors[jid]
                    v0, v1 = p0 - A0, p1 - A1
                    if not before[0]:
                        v0, v1 = v0 + da0, v1 + da1
                    if not before[1]:
                        v0, v1 = v0 + db0, v1 + db1
                    v0, v1 = -sig * v1, sig * v0
                    spin[:, i] = sig
                else:  # a slide: its axis
                    v0, v1 = axes[jid]
                G[:, sa, i] = -(b1 * v0 - b0 * v1) / det
                G[:, sb, i] = -(a0 * v1 - a1 * v0) / det
            G[:, self.col_rows[i], i] = 1.0
        return out, G, contact, spin

    def _batched_general(self, qpos: np.ndarray, point: np.ndarray | None = None):
        """:meth:`_batched` for any chain: one multi-copy kinematics pass.

        The slides translate the whole robot, so placing it moves every point by the same
        vector and leaves the Jacobians (differences of positions) unchanged; the in-plane
        rows of the point's Jacobian (as ``mj_jac``: a slide's axis, a hinge's axis × (p −
        anchor)) give the slides' rates by a 2×2 solve in closed form."""
        m = self.model
        N, k = qpos.shape[0], len(self.col_dofs)
        chain, hinge, jids, before = self._columns()
        kin = kinematics(m, robot_root(m, self.body), qpos, bodies=(self.body,),
                         joints=(*self.slides, *jids))
        R = kin.xmat[:, 0]
        pw = kin.xpos[:, 0] + (R @ self.point if point is None
                               else np.einsum("nij,nj->ni", R, point))
        S = kin.xaxis[:, :2] @ self.plane.T  # (N, slide, plane row): Sᵀ
        # S x = y for the 2×2 S = [[s00, s01], [s10, s11]] (columns: slides)
        s00, s10, s01, s11 = S[:, 0, 0], S[:, 0, 1], S[:, 1, 0], S[:, 1, 1]
        det = s00 * s11 - s01 * s10
        y = -(pw @ self.plane.T)
        dq = np.stack([s11 * y[:, 0] - s01 * y[:, 1], s00 * y[:, 1] - s10 * y[:, 0]], 1) \
            / det[:, None]
        out = qpos.copy()
        out[:, self.slide_q] += dq
        shift = dq[:, :, None] * kin.xaxis[:, :2]  # (N, slide, 3): each slide's translation
        contact = pw + shift.sum(axis=1)
        # a joint's anchor moves with the slides before it (a root hinge listed before the
        # slides stays): the arm from it to the placed contact point
        ax, anc = kin.xaxis[:, 2:], kin.xanchor[:, 2:]
        arm = pw[:, None, :] - anc + (1.0 - before) @ shift
        vel = np.where(hinge[:, None], np.cross(ax, arm), ax) * chain[:, None]
        Jc = vel @ self.plane.T  # (N, k, 2): in-plane velocity per unit θ̇ (transposed)
        G = np.zeros((N, self.nr, k))
        j0, j1 = Jc[:, :, 0], Jc[:, :, 1]
        G[:, self.slide_rows[0], :] = -(s11[:, None] * j0 - s01[:, None] * j1) / det[:, None]
        G[:, self.slide_rows[1], :] = -(s00[:, None] * j1 - s10[:, None] * j0) / det[:, None]
        G[:, self.col_rows, np.arange(k)] = 1.0
        spin = (ax @ self.n_axis) * (chain * hinge)  # (N, k)
        return out, G, contact, spin

    def _columns(self) -> tuple[np.ndarray, np.ndarray, list[int], np.ndarray]:
        """(1.0 where θ's dof moves the contact body, True where it is a hinge, θ's joint
        ids, (k, 2) 1.0 where a slide comes before θ's joint in the kinematic chain), built
        once."""
        cached = getattr(self, "_col_cache", None)
        if cached is None:
            m = self.model
            jids = [int(m.dof_jntid[v]) for v in self.col_dofs]
            hinge = np.array([m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE for j in jids], bool)
            root = int(m.jnt_bodyid[self.slides[0]])
            before = np.array([[1.0 if int(m.jnt_bodyid[j]) != root or s < j else 0.0
                                for s in self.slides] for j in jids])
            cached = (dof_chain(m, self.body, self.col_dofs), hinge, jids, before)
            self._col_cache = cached
        return cached

    def apply(self, qpos: np.ndarray) -> MapResult:
        out, G, contact, _ = self._batched(qpos)
        return MapResult(out, G, contact, None)

    def _plane_ties(self, model: mujoco.MjModel, q: np.ndarray) -> SimConstraints:
        """The contact material point held in the plane, linearised at ``q`` (exact for a velocity
        step): its two in-plane rows of MuJoCo's point Jacobian, Σ_j J_rj q̇_j = 0, each a fixed
        tendon held constant. (A connect equality would add a third, out-of-plane row with no
        Jacobian, which the stiffened solver does not resolve to better than ~1e-3.)"""
        m, d = self.model, self.data
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        jp = np.zeros((3, m.nv))
        mujoco.mj_jac(m, d, jp, None, self._point_world(), self.body)
        Jpl = self.plane @ jp
        # every dof that moves the contact body, its coefficient zero where it is now (at a
        # straight leg a row's hip term): the same terms at every configuration, so that a
        # balance run re-linearising the ties updates them in place
        chain = np.flatnonzero(dof_chain(m, self.body, range(m.nv)))
        ties = []
        for row in Jpl:
            terms = []
            for v in chain:
                jid = int(m.dof_jntid[v])
                assert mdl.joint_kind(m, jid) in ("hinge", "slide")  # planar robots: 1-dof joints
                terms.append((model.joint(jid).name, float(row[v])))
            ties.append(tuple(terms))
        return SimConstraints(linear_ties=tuple(ties))

    def sim_constraints(self, model: mujoco.MjModel, q: np.ndarray) -> SimConstraints:
        return self._plane_ties(model, q)


@register("point", form="a body point or site of a planar floating base (two slides and a hinge: "
          "body: B, point: [x, y, z] or site: S)", applies=applies)
def bind(loaded: LoadedModel, spec: Spec, contact: Contact, d: mujoco.MjData) -> Problem:
    """A planar floating-base robot (root: two slides and a hinge) standing on a body point."""
    m = loaded.model
    body, point, bname = contact_point(m, spec, contact)
    where = key_path(spec, "contact.site" if contact.site is not None else "contact.point")
    on_body(m, body, point, where, "the contact point")
    root, (s1, s2, hinge), n, up, act, act_ids, robot_dofs = planar_setup(m, spec, d, body)
    mapping = PlanarFloating(m, body, point, (s1, s2), hinge, act_ids, robot_dofs, n, up,
                             [m.joint(hinge).name, *act])
    return make_problem(loaded, spec, mapping, Frame.planar(up, n), root, act,
                        (m.joint(hinge).name,), contact_bodies=(body,))


def planar_setup(m: mujoco.MjModel, spec: Spec, d: mujoco.MjData, body: int):
    """(root, (slide, slide, hinge), n, up, actuated names, their ids, robot dofs) of the
    planar floating root that ``body`` hangs from, checked."""
    root = robot_root(m, body)
    found = planar_root(m, root)
    assert found is not None  # applies() checked it
    s1, s2, hinge = found
    up = np.asarray(spec.up, float)
    n = d.xaxis[hinge].copy()
    key = key_path(spec, "contact")
    axis_tolerance(float(n @ up) / float(np.linalg.norm(up)), 1e-9, key,
                      f"the planar root's hinge '{m.joint(hinge).name}' axis "
                      f"{(np.round(n, 6) + 0.0).tolist()} is off horizontal (up = {list(spec.up)})",
                      ": a planar analysis needs a horizontal hinge")
    for s in (s1, s2):
        axis_tolerance(float(d.xaxis[s] @ n), 1e-9, key,
                          f"slide '{m.joint(s).name}' of the planar root moves out of the "
                          f"plane of the hinge '{m.joint(hinge).name}'", "")
    xhat = np.cross(up, n)
    A = np.array([[d.xaxis[s] @ xhat, d.xaxis[s] @ up] for s in (s1, s2)])
    if abs(np.linalg.det(A)) < 1e-6:
        raise SpecError(f"{key}: the planar root's slides '{m.joint(s1).name}' and "
                        f"'{m.joint(s2).name}' are parallel: they do not span the plane")
    robot_jids, _, robot_dofs = robot(m, root)
    root_names = tuple(m.joint(j).name for j in (s1, s2, hinge))
    act = actuated_joints(m, spec, robot_jids, root_names)
    planar_check(m, d, spec, act, n)
    act_ids = [mdl.joint_id(m, j) for j in act]
    return root, (s1, s2, hinge), n, up, act, act_ids, robot_dofs
