"""Binding a spec to a model: which dofs are passive, which balance, the analysis frame.

The result, a :class:`Problem`, is everything the evaluator needs: the mapping (θ → q, G), the
frame, the balancing directions (actuated joints, then virtual joints, Eq. 21) and the metric.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from . import model as mdl
from .dynamics import BatchDynamics, PointDynamics, robot_root, subtree_joints
from .errors import InputError, ModelError, SpecError, UnknownName
from .gains import Frame
from .mappings import Mapping, PointContact
from .spec import Spec, load_spec
from .values import parse_number

PARALLEL_TOL = 1e-9


@dataclass
class Problem:
    """A model and spec bound together (see module docstring)."""

    loaded: mdl.LoadedModel
    spec: Spec
    mapping: Mapping
    frame: Frame
    root: int
    mass: float
    actuated_names: tuple[str, ...]
    direction_names: tuple[str, ...]
    S: np.ndarray
    weights: np.ndarray
    contact_joints: tuple[str, ...]
    _point: PointDynamics | None = field(default=None, repr=False)
    _batch: BatchDynamics | None = field(default=None, repr=False)

    @property
    def model(self) -> mujoco.MjModel:
        return self.loaded.model

    @property
    def g(self) -> float:
        return self.spec.g

    @property
    def point_dynamics(self) -> PointDynamics:
        if self._point is None:
            self._point = PointDynamics(self.model, self.root)
        return self._point

    @property
    def batch_dynamics(self) -> BatchDynamics:
        if self._batch is None:
            self._batch = BatchDynamics(self.model, self.root)
        return self._batch

    def input_joints(self) -> list[str]:
        """Model joints a user may set (all but those the mapping computes)."""
        return [n for n in mdl.joint_names(self.model) if n and n not in self.mapping.dependent]

    def configuration(self, assignments: dict[str, str], where: str = "-q") -> np.ndarray:
        """qpos (nq,) from ``{joint: text}``; unset joints keep the model's reference value."""
        q = self.model.qpos0.copy()
        for name, text in assignments.items():
            if name in self.mapping.dependent:
                raise InputError(f"{where} {name}: this joint is computed from the contact, "
                                 "not given")
            jid = mdl.joint_id(self.model, name, where)
            q[mdl.joint_qpos(self.model, jid)] = joint_value(self.model, jid, text, f"{where} {name}")
        return q


def joint_value(model: mujoco.MjModel, jid: int, text: str, where: str) -> np.ndarray:
    """Parse one joint's qpos from text: a number (``deg`` allowed) for hinge/slide, ``w,x,y,z``
    or ``rpy:a,b,c`` for a ball, ``x,y,z,w,qx,qy,qz`` or ``x,y,z,rpy:a,b,c`` for a free joint."""
    kind = mdl.joint_kind(model, jid)
    text = str(text).strip()
    if kind in ("hinge", "slide"):
        v = parse_number(text, where)
        if kind == "slide" and text.lower().endswith("deg"):
            raise InputError(f"{where}: a slide joint takes metres, not degrees")
        return np.array([v])
    if kind == "ball":
        return _quat(text, where)
    if "rpy:" in text:
        xyz, _, rpy = text.partition("rpy:")
        parts = [p for p in xyz.split(",") if p.strip()]
        if len(parts) != 3:
            raise InputError(f"{where}: free joint takes x,y,z,rpy:a,b,c or x,y,z,w,qx,qy,qz")
        pos = [parse_number(p, where) for p in parts]
        return np.concatenate([pos, _quat("rpy:" + rpy, where)])
    parts = text.split(",")
    if len(parts) != 7:
        raise InputError(f"{where}: free joint takes 7 values x,y,z,w,qx,qy,qz "
                         f"(got {len(parts)}) or x,y,z,rpy:a,b,c")
    v = np.array([parse_number(p, where) for p in parts])
    v[3:] = _quat(",".join(parts[3:]), where)
    return v


def _quat(text: str, where: str) -> np.ndarray:
    if text.startswith("rpy:"):
        parts = text[4:].split(",")
        if len(parts) != 3:
            raise InputError(f"{where}: rpy: takes three angles a,b,c (R = Rz(c) Ry(b) Rx(a))")
        a, b, c = (parse_number(p, where) for p in parts)
        return _quat_rpy(a, b, c)
    parts = text.split(",")
    if len(parts) != 4:
        raise InputError(f"{where}: a ball joint takes a quaternion w,x,y,z or rpy:a,b,c")
    q = np.array([parse_number(p, where) for p in parts])
    n = np.linalg.norm(q)
    if n < 1e-12:
        raise InputError(f"{where}: the quaternion {text} has zero length")
    return q / n


def _quat_rpy(a: float, b: float, c: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of R = Rz(c)·Ry(b)·Rx(a)."""
    def axis(i, t):
        q = np.zeros(4)
        q[0] = math.cos(t / 2)
        q[1 + i] = math.sin(t / 2)
        return q
    out = np.zeros(4)
    tmp = np.zeros(4)
    mujoco.mju_mulQuat(tmp, axis(2, c), axis(1, b))
    mujoco.mju_mulQuat(out, tmp, axis(0, a))
    return out


# ---- building -------------------------------------------------------------------------------


def find_spec_for(model_path: Path) -> Path | None:
    """The spec shipped beside a model: same stem, ``.yaml``."""
    p = model_path.with_suffix(".yaml")
    return p if p.is_file() else None


def build_problem(model_arg: str | Path | None, spec_arg: str | Path | None) -> Problem:
    """Load the model and spec and bind them.

    The model comes from ``MODEL`` (a path or a shipped model's name), else from the spec's
    ``model:``. Without ``-s``, a spec beside the model (same name, ``.yaml``) is used, else the
    default: the root body's first joint is the contact and every other joint balances.
    """
    spec = load_spec(spec_arg) if spec_arg is not None else None
    if model_arg is None:
        if spec is None or spec.model_path() is None:
            raise InputError("MODEL: no model given, and the spec names none (model: ...)")
        path = spec.model_path()
        if not path.is_file():
            raise ModelError(f"{spec.path}: model: {spec.model}: no such file ({path})")
    else:
        path = mdl.resolve_model(model_arg)
    if spec is None:
        found = find_spec_for(path)
        spec = load_spec(found) if found else Spec()
    loaded = mdl.load_model(path, floating_base=spec.floating_base)
    return bind(loaded, spec)


def _where(spec: Spec, key: str) -> str:
    return f"{spec.path}: {key}" if spec.path else key


def bind(loaded: mdl.LoadedModel, spec: Spec) -> Problem:
    """Bind a parsed spec to a loaded model (names, joint types, frame)."""
    m = loaded.model
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    contact = spec.contact
    if contact is None:
        contact = _default_contact(m)
    if contact.type in ("rolling", "area") and contact.joints:
        return _bind_rolling(loaded, spec, contact, d)
    if not contact.joints:
        return _bind_floating(loaded, spec, contact, d)
    key = "contact.joint"
    jids = [mdl.joint_id(m, j, _where(spec, key)) for j in contact.joints]
    kinds = [mdl.joint_kind(m, j) for j in jids]
    first = int(m.body_jntadr[int(m.jnt_bodyid[jids[0]])])
    bodies = {int(m.jnt_bodyid[j]) for j in jids}
    if len(bodies) != 1 or m.body_parentid[bodies.pop()] != 0 or \
            [int(j) for j in jids] != list(range(first, first + len(jids))):
        raise SpecError(f"{_where(spec, key)}: the contact joint(s) must be the first joint(s) "
                        "of a body attached to the world (the foot at a fixed point)")
    root = robot_root(m, int(m.jnt_bodyid[jids[0]]))
    up = np.asarray(spec.up)
    anchor = d.xanchor[jids[0]].copy()
    if contact.type == "point" and kinds == ["hinge"]:
        frame = Frame.planar(up, d.xaxis[jids[0]])
    elif contact.type == "line" and kinds == ["hinge"]:
        frame = Frame.planar(up, d.xaxis[jids[0]], kind="line")
    elif contact.type == "point" and (kinds == ["ball"] or kinds == ["hinge"] * 3):
        frame = Frame.spatial(up)
        if len(jids) == 3:
            ax = np.array([d.xaxis[j] for j in jids])
            if abs(np.linalg.det(ax)) < 1e-6 or any(
                    np.linalg.norm(np.cross(d.xanchor[j] - anchor, d.xaxis[j])) > 1e-9
                    for j in jids):
                raise SpecError(f"{_where(spec, key)}: three hinges make a point contact only "
                                "if their axes are independent and meet in one point")
    else:
        valid = {"point": "one hinge (planar) or one ball joint / three hinges (spatial)",
                 "line": "one hinge (the knife edge)"}[contact.type]
        raise SpecError(f"{_where(spec, key)}: {contact.type} contact needs {valid}; got "
                        + ", ".join(f"'{m.joint(j).name}' ({k})" for j, k in zip(jids, kinds)))
    if frame.scalar and abs(float(frame.n @ up)) > 1e-9:
        raise SpecError(f"{_where(spec, key)}: the contact hinge axis "
                        f"{np.round(frame.n, 6).tolist()} is not horizontal (up = {list(spec.up)})")

    robot_jids, _, robot_dofs = _robot(m, root)
    dof_pos = {int(v): i for i, v in enumerate(robot_dofs)}
    contact_names = tuple(m.joint(j).name for j in jids)
    act = _actuated(m, spec, robot_jids, contact_names)
    if frame.kind == "planar":
        _planar_check(m, d, spec, act, frame.n)
    passive_dofs = [int(v) for j in jids for v in mdl.joint_dofs(m, j)]
    act_dofs = [int(mdl.joint_dofs(m, mdl.joint_id(m, j))[0]) for j in act]
    theta_dofs = passive_dofs + act_dofs
    names = [_dof_name(m, v) for v in passive_dofs] + act
    npass = len(passive_dofs)
    mapping = PointContact(names, np.arange(npass), np.arange(npass, len(theta_dofs)),
                           [dof_pos[v] for v in theta_dofs], anchor)
    return _problem(loaded, spec, mapping, frame, root, act, contact_names)


def _problem(loaded, spec: Spec, mapping, frame, root: int, act: list[str],
             contact_names) -> Problem:
    """The balancing directions (actuated joints, then virtual joints, Eq. 21) and metric."""
    m = loaded.model
    cols = [np.eye(len(act))[:, i] for i in range(len(act))]
    dnames = list(act)
    for vname, coeffs in spec.virtual_joints.items():
        if vname in dnames:
            raise SpecError(f"{_where(spec, 'virtual_joints.' + vname)}: the name is already a "
                            "joint's; choose another")
        s = np.zeros(len(act))
        for j, cf in coeffs.items():
            if j not in act:
                raise UnknownName("actuated joint", j, act, _where(spec, f"virtual_joints.{vname}"))
            s[act.index(j)] = cf
        cols.append(s)
        dnames.append(vname)
    w = np.ones(len(act))
    for j, x in spec.metric.weights.items():
        if j not in act:
            raise UnknownName("actuated joint", j, act, _where(spec, "metric.weights"))
        w[act.index(j)] = x
    mass = float(m.body_subtreemass[root])
    if mass <= 0:
        raise ModelError(f"{loaded.path}: the robot has no mass")
    return Problem(loaded, spec, mapping, frame, root, mass, tuple(act), tuple(dnames),
                   np.array(cols).T, w, tuple(contact_names))


def _actuated(m, spec: Spec, robot_jids, contact_names) -> list[str]:
    """The balancing joints: the spec's actuated:, else every robot joint but the contact's and
    the spinning ones; each a hinge or slide of the robot."""
    for j in spec.spinning:
        mdl.joint_id(m, j, _where(spec, "spinning"))
    if spec.actuated is not None:
        act = list(spec.actuated)
        for j in act:
            jid = mdl.joint_id(m, j, _where(spec, "actuated"))
            if j in contact_names:
                raise SpecError(f"{_where(spec, 'actuated')}: '{j}' is the passive contact joint")
            if jid not in robot_jids:
                raise SpecError(f"{_where(spec, 'actuated')}: '{j}' is not part of the robot "
                                f"standing on '{contact_names[0]}'")
    else:
        act = [m.joint(j).name for j in robot_jids
               if m.joint(j).name not in contact_names and m.joint(j).name not in spec.spinning]
    if not act:
        raise SpecError(f"{_where(spec, 'actuated')}: the robot has no actuated joint to balance with")
    for j in act:
        kind = mdl.joint_kind(m, mdl.joint_id(m, j))
        if kind not in ("hinge", "slide"):
            raise SpecError(f"{_where(spec, 'actuated')}: '{j}' is a {kind} joint; balancing joints "
                            "must be hinges or slides (split a ball joint into hinges)")
    return act


def _planar_check(m, d, spec: Spec, act, n) -> None:
    for j in act:
        jid = mdl.joint_id(m, j)
        ax = d.xaxis[jid]
        kind = mdl.joint_kind(m, jid)
        off = np.linalg.norm(np.cross(ax, n)) if kind == "hinge" else abs(ax @ n)
        if off > 1e-6:
            raise SpecError(
                f"{_where(spec, 'contact.type')}: joint '{j}' moves out of the plane of the "
                f"contact hinge: the robot is not planar; use type: line for a 3D knife edge")


def _on_body(m, body: int, point, where: str, what: str) -> None:
    """A contact point must lie on its body: within a geom's bounding sphere (+1 mm). Bodies
    without geometry (URDF links, whose geometry velgain strips) are not checked."""
    n = int(m.body_geomnum[body])
    if n == 0:
        return
    p = np.asarray(point, float)
    a = int(m.body_geomadr[body])
    for g in range(a, a + n):
        if np.linalg.norm(p - m.geom_pos[g]) <= m.geom_rbound[g] + 1e-3:
            return
    raise SpecError(f"{where}: {what} {p.tolist()} is off the body '{m.body(body).name}' (no "
                    "geom of the body reaches it); give a point on the foot")


def _bind_floating(loaded: mdl.LoadedModel, spec: Spec, contact, d) -> Problem:
    """A floating-base robot standing on a body point (point) or two points of a body (line)."""
    from .mappings.floating import FloatingContact

    m = loaded.model
    if contact.type not in ("point", "line"):
        raise SpecError(f"{_where(spec, 'contact.type')}: a floating base stands on a point "
                        "(body:, point:) or a line (points:)")
    if contact.points is not None:
        bodies = {b for b, _ in contact.points}
        if len(bodies) != 1 or len(contact.points) != 2:
            raise SpecError(f"{_where(spec, 'contact.points')}: a line contact takes two points "
                            "of one body: [[body, [x, y, z]], [body, [x, y, z]]]")
        bname = contact.points[0][0]
        p1, p2 = (np.asarray(x, float) for _, x in contact.points)
        if np.linalg.norm(p2 - p1) < 1e-9:
            raise SpecError(f"{_where(spec, 'contact.points')}: the two points coincide")
    else:
        if contact.body is None or contact.point is None:
            raise SpecError(f"{_where(spec, 'contact')}: a floating base needs body: and point: "
                            "(or points: for a line contact)")
        bname, p1, p2 = contact.body, np.asarray(contact.point, float), None
    body = mdl.body_id(m, bname, _where(spec, "contact.body"))
    for pt in (p1, p2):
        if pt is not None:
            _on_body(m, body, pt, _where(spec, "contact.point"), "the contact point")
    root = robot_root(m, body)
    first = int(m.body_jntadr[root])
    if m.body_jntnum[root] < 1 or mdl.joint_kind(m, first) != "free":
        raise SpecError(f"{_where(spec, 'floating_base')}: the robot's root '{m.body(root).name}' "
                        "has no free joint; set floating_base: true (or give contact.joint)")
    if contact.type == "line" and p2 is None:
        raise SpecError(f"{_where(spec, 'contact.points')}: a line contact needs points: "
                        "[[body, p1], [body, p2]]")
    if contact.type == "point" and p2 is not None:
        raise SpecError(f"{_where(spec, 'contact.type')}: two points make a line contact "
                        "(type: line)")
    robot_jids, _, robot_dofs = _robot(m, root)
    free = m.joint(first).name
    act = _actuated(m, spec, robot_jids, (free,))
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
            raise SpecError(f"{_where(spec, 'contact.points')}: the contact line "
                            f"{np.round(n, 6).tolist()} is not horizontal at the reference pose")
        frame = Frame.planar(up, n, kind="line")
    mapping.dependent = ()
    return _problem(loaded, spec, mapping, frame, root, act, (bname,))


def _foot_body(m, spec: Spec, name: str, body: int) -> int:
    """The foot body: the rolling joint's body or a body welded to it."""
    where = _where(spec, "contact.foot.body")
    fb = mdl.body_id(m, name, where)
    b = fb
    while b != body:
        if m.body_jntnum[b] > 0 or b == 0:
            raise SpecError(f"{where}: '{name}' must be the rolling joint's body "
                            f"'{m.body(body).name}' or welded to it")
        b = int(m.body_parentid[b])
    return fb


def _bind_rolling3d(loaded, spec: Spec, contact, d, jids, kinds) -> Problem:
    """Spatial rolling (roll3): [x, y, z, ball] or [root] (a free joint), sphere/ellipsoid."""
    from .mappings.rolling import Rolling3D

    m = loaded.model
    key = "contact.joints"
    foot = contact.foot
    if contact.type != "rolling" or foot.shape not in ("sphere", "ellipsoid"):
        raise SpecError(f"{_where(spec, 'contact.foot.shape')}: spatial rolling needs a sphere or "
                        "ellipsoid foot")
    semi = (foot.radius,) * 3 if foot.shape == "sphere" else foot.semi_axes
    if len(semi) != 3:
        raise SpecError(f"{_where(spec, 'contact.foot.semi_axes')}: an ellipsoid has three "
                        "semi-axes [a, b, c]")
    body = int(m.jnt_bodyid[jids[0]])
    if m.body_parentid[body] != 0 or any(int(m.jnt_bodyid[j]) != body for j in jids):
        raise SpecError(f"{_where(spec, key)}: the contact joints must be the root body's")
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
            raise SpecError(f"{_where(spec, key)}: slide '{m.joint(j).name}' must move along "
                            f"world {e.tolist()}")
    if np.linalg.norm(np.cross(up, [0, 0, 1])) > 1e-9:
        raise SpecError(f"{_where(spec, 'up')}: spatial rolling takes up = [0, 0, 1]")
    fb = _foot_body(m, spec, foot.body, body)
    robot_jids, _, robot_dofs = _robot(m, body)
    contact_names = tuple(m.joint(j).name for j in jids)
    act = _actuated(m, spec, robot_jids, contact_names)
    act_dofs = [int(mdl.joint_dofs(m, mdl.joint_id(m, j))[0]) for j in act]
    names = [f"{m.joint(ball).name}[{k}]" for k in range(3)] + act
    mapping = Rolling3D(m, lin_q, lin_d, ball, fb, semi, foot.center, up, robot_dofs, act_dofs,
                        names)
    mapping.dependent = tuple(m.joint(j).name for j in jids[:3]) if kinds != ["free"] else ()
    return _problem(loaded, spec, mapping, Frame.spatial(up), body, act, contact_names)


def _bind_rolling(loaded: mdl.LoadedModel, spec: Spec, contact, d) -> Problem:
    """Rolling (Sec. 6) and compliant area contact (Sec. 3, an equivalent rolling foot)."""
    from .mappings.rolling import Rolling2D
    from .mappings.shapes import Circle, make_shape

    m = loaded.model
    key = "contact.joints"
    jids = [mdl.joint_id(m, j, _where(spec, key)) for j in contact.joints]
    kinds = [mdl.joint_kind(m, j) for j in jids]
    if kinds in (["slide", "slide", "slide", "ball"], ["free"]):
        return _bind_rolling3d(loaded, spec, contact, d, jids, kinds)
    if kinds != ["slide", "slide", "hinge"]:
        raise SpecError(f"{_where(spec, key)}: a planar {contact.type} contact needs [x, z, roll]: "
                        "two slides and a hinge; got " + ", ".join(
                            f"'{m.joint(j).name}' ({k})" for j, k in zip(jids, kinds)))
    body = int(m.jnt_bodyid[jids[0]])
    first = int(m.body_jntadr[body])
    if m.body_parentid[body] != 0 or any(int(m.jnt_bodyid[j]) != body for j in jids) or \
            [int(j) for j in jids] != list(range(first, first + 3)):
        raise SpecError(f"{_where(spec, key)}: the slides and the roll hinge must be the first "
                        "joints of the robot's root body, in that order")
    up = np.asarray(spec.up)
    n = d.xaxis[jids[2]].copy()
    if abs(float(n @ up)) > 1e-9:
        raise SpecError(f"{_where(spec, key)}: the roll hinge axis {np.round(n, 6).tolist()} is "
                        "not horizontal")
    xhat = np.cross(up, n)
    for j, ax, label in ((jids[0], xhat, "up x n"), (jids[1], up, "up")):
        if np.linalg.norm(np.cross(d.xaxis[j], ax)) > 1e-9:
            raise SpecError(f"{_where(spec, key)}: slide '{m.joint(j).name}' must move along "
                            f"{label} = {np.round(ax, 6).tolist()}")
    foot = contact.foot
    fb = _foot_body(m, spec, foot.body, body)
    root = body
    robot_jids, _, robot_dofs = _robot(m, root)
    contact_names = tuple(m.joint(j).name for j in jids)
    act = _actuated(m, spec, robot_jids, contact_names)
    _planar_check(m, d, spec, act, n)
    if contact.type == "area":
        _on_body(m, fb, foot.center, _where(spec, "contact.foot.center"), "the sole centre")
        mass = float(m.body_subtreemass[root])
        lx = foot.size[0]
        g = contact.g if contact.g is not None else spec.g
        rho = contact.stiffness * lx * lx / (mass * g)  # Sec. 3: K l_x^2 / (m g)
        cx, cz = foot.center[0], foot.center[2]
        shape = Circle(rho, (cx, cz + rho))  # lowest point at the sole centre
    else:
        shape = make_shape(foot, _where(spec, "contact.foot"))
    act_ids = [mdl.joint_id(m, j) for j in act]
    mapping = Rolling2D(m, (jids[0], jids[1]), jids[2], act_ids, fb, shape, n, up, robot_dofs,
                        [m.joint(jids[2]).name] + act, contact.ground_radius)
    return _problem(loaded, spec, mapping, Frame.planar(up, n), root, act, contact_names)


def _robot(m, root):
    return subtree_joints(m, root)


def _dof_name(m: mujoco.MjModel, dof: int) -> str:
    jid = int(m.dof_jntid[dof])
    name = m.joint(jid).name or f"joint{jid}"
    k = dof - int(m.jnt_dofadr[jid])
    return name if mdl.joint_kind(m, jid) in ("hinge", "slide") else f"{name}[{k}]"


def _default_contact(m: mujoco.MjModel):
    from .spec import Contact

    for b in range(1, m.nbody):
        if m.body_parentid[b] == 0 and m.body_jntnum[b] > 0:
            j = int(m.body_jntadr[b])
            kind = mdl.joint_kind(m, j)
            if kind in ("hinge", "ball"):
                return Contact("point", (m.joint(j).name,))
            break
    raise SpecError("no spec given and the model's root has no hinge or ball joint to stand on; "
                    "give a spec with contact: (-s SPEC)")
