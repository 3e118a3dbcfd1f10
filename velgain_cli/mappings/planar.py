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

from .. import binding as bd
from .. import model as mdl
from ..dynamics import robot_root
from ..errors import SpecError
from ..gainmath import Frame
from .base import Mapping, MapResult, SimConstraints
from .registry import register

if TYPE_CHECKING:
    from ..model import LoadedModel
    from ..spec import Contact, Spec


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
        self.slide_dofs = [int(model.jnt_dofadr[j]) for j in slides]
        self.slide_q = [int(model.jnt_qposadr[j]) for j in slides]
        self.slide_rows = [pos[v] for v in self.slide_dofs]
        self.col_dofs = [int(model.jnt_dofadr[j]) for j in [hinge, *actuated]]
        self.col_rows = [pos[v] for v in self.col_dofs]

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

    def apply(self, qpos: np.ndarray) -> MapResult:
        m, d = self.model, self.data
        N = qpos.shape[0]
        k = len(self.col_dofs)
        G = np.zeros((N, self.nr, k))
        out = np.empty_like(qpos)
        contact = np.empty((N, 3))
        jp = np.zeros((3, m.nv))
        for i in range(N):
            q = self._place(qpos[i])
            out[i] = q
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            pw = self._point_world()
            contact[i] = pw
            mujoco.mj_jac(m, d, jp, None, pw, self.body)
            Jpl = self.plane @ jp  # (2, nv): the point's in-plane velocity
            sol = np.linalg.solve(Jpl[:, self.slide_dofs], Jpl[:, self.col_dofs])  # (2, k)
            G[i, np.array(self.slide_rows)[:, None], np.arange(k)[None, :]] = -sol
            G[i, self.col_rows, np.arange(k)] = 1.0
        return MapResult(out, G, contact, None)

    def sim_constraints(self, model: mujoco.MjModel, q: np.ndarray) -> SimConstraints:
        """The contact point connected to the world (its out-of-plane row has no Jacobian)."""
        return SimConstraints(points=((model.body(self.body).name, self.point),))


@register("point", form="a body point or site of a planar floating base (two slides and a hinge: "
          "body: B, point: [x, y, z] or site: S)", applies=applies)
def bind(loaded: LoadedModel, spec: Spec, contact: Contact, d: mujoco.MjData) -> bd.Problem:
    """A planar floating-base robot (root: two slides and a hinge) standing on a body point."""
    m = loaded.model
    body, point, bname = bd.contact_point(m, spec, contact)
    where = bd.key_path(spec, "contact.site" if contact.site is not None else "contact.point")
    bd.on_body(m, body, point, where, "the contact point")
    root = robot_root(m, body)
    found = planar_root(m, root)
    assert found is not None  # applies() checked it
    s1, s2, hinge = found
    up = np.asarray(spec.up, float)
    n = d.xaxis[hinge].copy()
    key = bd.key_path(spec, "contact")
    if abs(float(n @ up)) > 1e-9:
        raise SpecError(f"{key}: the planar root's hinge '{m.joint(hinge).name}' axis "
                        f"{np.round(n, 6).tolist()} is not horizontal (up = {list(spec.up)})")
    for s in (s1, s2):
        if abs(float(d.xaxis[s] @ n)) > 1e-9:
            raise SpecError(f"{key}: slide '{m.joint(s).name}' of the planar root moves out of the "
                            f"plane of the hinge '{m.joint(hinge).name}'")
    xhat = np.cross(up, n)
    A = np.array([[d.xaxis[s] @ xhat, d.xaxis[s] @ up] for s in (s1, s2)])
    if abs(np.linalg.det(A)) < 1e-6:
        raise SpecError(f"{key}: the planar root's slides '{m.joint(s1).name}' and "
                        f"'{m.joint(s2).name}' are parallel: they do not span the plane")
    robot_jids, _, robot_dofs = bd.robot(m, root)
    root_names = tuple(m.joint(j).name for j in (s1, s2, hinge))
    act = bd.actuated_joints(m, spec, robot_jids, root_names)
    bd.planar_check(m, d, spec, act, n)
    act_ids = [mdl.joint_id(m, j) for j in act]
    mapping = PlanarFloating(m, body, point, (s1, s2), hinge, act_ids, robot_dofs, n, up,
                             [m.joint(hinge).name, *act])
    return bd.make_problem(loaded, spec, mapping, Frame.planar(up, n), root, act,
                           (m.joint(hinge).name,))
