"""The bound problem and the helpers every contact kind's binder uses.

This module sits *below* :mod:`velgain_cli.mappings`: each mapping's binder (spec → mapping)
builds a :class:`Problem` with :func:`make_problem`, while the registry dispatch
(:func:`velgain_cli.bind.bind`) sits above the mappings.
"""

from __future__ import annotations

import math
from collections.abc import Mapping as AbcMapping
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from velgain_cli import model as mdl
from velgain_cli.arguments import arg
from velgain_cli.dynamics import BatchDynamics, PointDynamics, shared_batch, subtree_joints
from velgain_cli.errors import ArgumentError, InputError, ModelError, SpecError, UnknownName, clip
from velgain_cli.gainmath import Frame
from velgain_cli.model.keyframes import KEY, keyframe_qpos
from velgain_cli.signs import AXIS_ROUNDED, JointSign, joint_signs
from velgain_cli.spec import Spec
from velgain_cli.values import parse_number

if TYPE_CHECKING:
    from velgain_cli.mapping import Mapping

#: Joint values as users give them: text (``"30deg"``, ``"rpy:0,0,1"``), a number, or a
#: sequence of numbers (ball and free joints, MuJoCo's qpos order).
JointValue = str | float | int | Sequence[float] | np.ndarray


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
    #: (na,) ±1 per actuated joint: the sign of its motion measured about n (planar and line
    #: analyses; a hinge whose world axis is −n, or a slide along −x̂, has −1), all +1 for
    #: spatial ones and for hinges perpendicular to n. The axis part of :attr:`sign`.
    axis_sign: np.ndarray = field(default_factory=lambda: np.ones(0))
    #: joints between the contact and the world, held rigid as part of the ground
    ground_joints: tuple[str, ...] = ()
    #: (na,) ±1 per actuated joint: −1 where the file writes it from the root towards the
    #: contact (its child nearer the contact), +1 otherwise. The tree part of :attr:`sign`.
    tree_sign: np.ndarray = field(default_factory=lambda: np.ones(0))
    #: per actuated joint: both parts with their reasons (:class:`~velgain_cli.signs.JointSign`)
    signs: tuple[JointSign, ...] = ()
    _point: PointDynamics | None = field(default=None, repr=False)
    _batch: BatchDynamics | None = field(default=None, repr=False)

    @property
    def model(self) -> mujoco.MjModel:
        return self.loaded.model

    @property
    def sign(self) -> np.ndarray:
        """(na,) ±1 per actuated joint: the sign applied, axis_sign × tree_sign — a balancing
        direction is ``sign`` of the joint's own q per unit step (from the contact outward)."""
        if not len(self.axis_sign):
            return np.ones(len(self.actuated_names))
        tree = self.tree_sign if len(self.tree_sign) else np.ones(len(self.axis_sign))
        return self.axis_sign * tree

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
            self._batch = shared_batch(self.model, self.root)
        return self._batch

    def batch_for(self, points: int) -> BatchDynamics:
        """:attr:`batch_dynamics` sized for a run of ``points`` configurations (its copy count;
        see :func:`~velgain_cli.dynamics.shared_batch`)."""
        self._batch = shared_batch(self.model, self.root, points)
        return self._batch

    def input_joints(self) -> list[str]:
        """Model joints a user may set (all but those the mapping or a coupling computes)."""
        tied = {c.dependent for c in self.loaded.couplings}
        return [n for n in mdl.joint_names(self.model)
                if n and n not in self.mapping.dependent and n not in tied]

    def configuration(self, assignments: AbcMapping[str, JointValue] | None = None,
                      where: str | None = None) -> np.ndarray:
        """qpos (nq,) from ``{joint: value}`` (text, a number [rad, m] or a sequence for ball and
        free joints); unset joints keep the mapping's defaults (:meth:`Mapping.defaults`: a
        stance's default configuration), else the model's reference value, or an MJCF keyframe's
        (``{"key": NAME}``: the joint values given apply on top of it; a joint named ``key``
        is set as a joint instead); the mapping completes it (:meth:`Mapping.complete`: a
        stance solves its supporting legs). ``where`` names the argument in errors (default
        ``q``, or ``-q`` in the CLI: :mod:`velgain_cli.arguments`)."""
        if assignments is not None and not isinstance(assignments, AbcMapping):
            raise ArgumentError(f"{where or arg('q')}: expected a mapping {{joint name: value}}, "
                                f"got {type(assignments).__name__}")
        assignments = dict(assignments or {})
        q = self.model.qpos0.copy()
        if KEY in assignments and mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, KEY) < 0:
            q = keyframe_qpos(self.model, str(assignments.pop(KEY)).strip(),
                              arg("q", KEY) if where is None else f"{where} {KEY}", self.loaded.kind)
        else:
            for name, v in self.mapping.defaults().items():
                q[mdl.joint_qpos(self.model, mdl.joint_id(self.model, name))] = v
        tied = {c.dependent: c for c in self.loaded.couplings}
        for name, text in assignments.items():
            at = arg("q", name) if where is None else f"{where} {name}"
            if name in tied:
                raise InputError(f"{at}: this joint is computed from its coupling "
                                 f"({tied[name].describe()}), not given")
            if name in self.mapping.dependent:
                raise InputError(f"{at}: this joint is computed from the contact, not given")
            jid = mdl.joint_id(self.model, name, arg("q") if where is None else where)
            q[mdl.joint_qpos(self.model, jid)] = joint_value(self.model, jid, text, at)
        return self.mapping.complete(mdl.apply_couplings(self.model, self.loaded.couplings, q))


#: Largest |value| of a hinge [rad] or slide [m] joint: products of positions stay finite.
MAX_COORDINATE = 1e9
#: Hinges already warned about a value of more than a full turn written without 'deg'.
_TURN_WARNED: set[str] = set()


def joint_value(model: mujoco.MjModel, jid: int, text: JointValue, where: str) -> np.ndarray:
    """One joint's qpos from text — a number (``deg`` allowed) for hinge/slide, ``w,x,y,z`` or
    ``rpy:a,b,c`` for a ball, ``x,y,z,w,qx,qy,qz`` or ``x,y,z,rpy:a,b,c`` for a free joint — or
    from a number / sequence of numbers in MuJoCo's qpos order."""
    kind = mdl.joint_kind(model, jid)
    if not isinstance(text, str):
        try:
            vals = np.atleast_1d(np.asarray(text, float))
        except (TypeError, ValueError):
            raise ArgumentError(f"{where}: {clip(repr(text))} is not a joint value (a number, "
                                "a sequence of numbers in qpos order, or text)") from None
        if vals.ndim != 1:
            raise ArgumentError(f"{where}: expected a number or a flat sequence of numbers, got "
                                f"shape {vals.shape}")
        text = ",".join(repr(float(v)) for v in vals)
    text = text.strip()
    if kind in ("hinge", "slide"):
        v = parse_number(text, where)
        if kind == "slide" and text.lower().endswith("deg"):
            raise InputError(f"{where}: a slide joint takes metres, not degrees")
        if abs(v) > MAX_COORDINATE:
            unit = "m" if kind == "slide" else "rad"
            raise InputError(f"{where}: {v:g} {unit} is beyond {MAX_COORDINATE:g} {unit}: "
                             "positions and inertias computed from it would overflow")
        if (kind == "hinge" and abs(v) > 2 * math.pi and not text.lower().endswith("deg")
                and model.joint(jid).name not in _TURN_WARNED):  # once per joint and process
            import warnings

            _TURN_WARNED.add(model.joint(jid).name)
            warnings.warn(f"{where}: {text} rad is more than a full turn ({math.degrees(v):.4g} "
                          f"deg); for degrees write {text}deg", mdl.ModelWarning, stacklevel=2)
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
    out = np.array([parse_number(p, where) for p in parts])
    out[3:] = _quat(",".join(parts[3:]), where)
    return out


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



# ---- helpers for binders -------------------------------------------------------------------


def key_path(spec: Spec, key: str) -> str:
    return f"{spec.path}: {key}" if spec.path else key


def make_problem(loaded, spec: Spec, mapping, frame, root: int, act: list[str],
                 contact_names, ground_joints: Sequence[str] = (), *,
                 contact_bodies: Sequence[int]) -> Problem:
    """The balancing directions (actuated joints, then virtual joints, Eq. 21) and metric.

    Each direction is measured from the contact outward (:mod:`velgain_cli.signs`): a unit
    step turns the side of the robot farther from the contact (``contact_bodies``: the bodies
    touching the ground) positively relative to the side nearer it — about n in planar and line
    analyses (a slide: along x̂, or along up for a vertical slide). A joint whose axis is
    written the other way (``axis="0 -1 0"`` where n = +y) or whose child is nearer the contact
    (a leg joint of a torso-rooted file) gets the column −e_j, so every gain — and every map
    and check verdict — is the same however the file writes the robot. Virtual-joint
    coefficients combine these sign-normalised joint motions.
    """
    m = loaded.model
    signs = joint_signs(m, frame, act, contact_bodies)
    sign = np.array([s.applied for s in signs], float)
    cols = [sign[i] * np.eye(len(act))[:, i] for i in range(len(act))]
    dnames = list(act)
    for vname, coeffs in spec.virtual_joints.items():
        if vname in dnames:
            raise SpecError(f"{key_path(spec, 'virtual_joints.' + vname)}: the name is already a "
                            "joint's; choose another")
        s = np.zeros(len(act))
        for j, cf in coeffs.items():
            if j not in act:
                raise UnknownName("actuated joint", j, act, key_path(spec, f"virtual_joints.{vname}"))
            s[act.index(j)] = cf * sign[act.index(j)]
        cols.append(s)
        dnames.append(vname)
    w = np.ones(len(act))
    for j, x in spec.metric.weights.items():
        if j not in act:
            raise UnknownName("actuated joint", j, act, key_path(spec, "metric.weights"))
        w[act.index(j)] = x
    mass = float(m.body_subtreemass[root])
    if mass <= 0:
        raise ModelError(f"{loaded.path}: the robot has no mass")
    return Problem(loaded, spec, mapping, frame, root, mass, tuple(act), tuple(dnames),
                   np.array(cols).T, w, tuple(contact_names),
                   np.array([s.axis for s in signs], float), tuple(ground_joints),
                   tree_sign=np.array([s.tree for s in signs], float), signs=signs)


def g_v_direction(frame: Frame) -> list:
    """The world direction(s) G_v is measured along: x̂ = up × n (planar/line), or the two
    horizontal world axes e1, e2 (spatial)."""
    def vec(a: np.ndarray) -> list[float]:
        return [float(v) + 0.0 for v in a]  # + 0.0: no "-0" components

    if frame.scalar:
        return vec(frame.xhat)
    return [vec(frame.xhat), vec(frame.e2)]


def contact_point(m: mujoco.MjModel, spec: Spec, contact) -> tuple[int, np.ndarray, str]:
    """(body id, point in the body frame [m], body name) of a point contact given as
    ``body:`` + ``point:`` or as ``site:`` (the site's position in its body)."""
    if contact.site is not None:
        sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, contact.site)
        if sid < 0:
            raise UnknownName("site", contact.site, [m.site(i).name for i in range(m.nsite)
                                                     if m.site(i).name],
                              key_path(spec, "contact.site"))
        body = int(m.site_bodyid[sid])
        return body, m.site_pos[sid].copy(), m.body(body).name
    if contact.body is None or contact.point is None:
        raise SpecError(f"{key_path(spec, 'contact')}: a floating base needs body: and point: "
                        "(or site:, or points: for a line contact)")
    body = mdl.body_id(m, contact.body, key_path(spec, "contact.body"))
    return body, np.asarray(contact.point, float), contact.body


def actuated_joints(m, spec: Spec, robot_jids, contact_names) -> list[str]:
    """The balancing joints: the spec's actuated:, else every robot joint but the contact's and
    the spinning ones; each a hinge or slide of the robot.

    A coupled joint (URDF mimic, joint and fixed-tendon equalities) follows its coupling: the
    list includes the dependent joint of every coupling one of whose other joints balances (the
    binder's mapping has a coordinate for it, which :func:`velgain_cli.mappings.coupled.honour`
    eliminates: q̇_dep = Σ ∂q_dep/∂q_j q̇_j); a coupling none of whose joints balances is held
    whole. A dependent joint cannot be listed in actuated: (its coupling computes it)."""
    for j in spec.spinning:
        mdl.joint_id(m, j, key_path(spec, "spinning"))
    couplings = mdl.joint_couplings(m)
    coupled: dict[str, mdl.JointCoupling] = {}
    for c in couplings:
        for name in c.joints:
            coupled.setdefault(name, c)
    for j in contact_names:
        if j in coupled:
            raise SpecError(f"{key_path(spec, 'contact')}: the contact joint '{j}' is coupled "
                            f"({coupled[j].describe()}); velgain does not honour couplings of "
                            "contact joints")
    dependents = {c.dependent: c for c in couplings}
    if spec.actuated is not None:
        act = list(spec.actuated)
        for j in act:
            jid = mdl.joint_id(m, j, key_path(spec, "actuated"))
            if j in contact_names:
                raise SpecError(f"{key_path(spec, 'actuated')}: '{j}' is the passive contact joint")
            if jid not in robot_jids:
                raise SpecError(f"{key_path(spec, 'actuated')}: '{j}' is not part of the robot "
                                f"standing on '{contact_names[0]}'")
            if j in dependents:
                others = [n for n in dependents[j].joints[1:]]
                raise SpecError(f"{key_path(spec, 'actuated')}: '{j}' is computed from its "
                                f"coupling ({dependents[j].describe()}): it follows "
                                + (f"{', '.join(repr(n) for n in others)}; list those instead"
                                   if others else "nothing: it is fixed"))
    else:
        act = [m.joint(j).name for j in robot_jids
               if m.joint(j).name not in contact_names and m.joint(j).name not in spec.spinning
               and m.joint(j).name not in dependents]
    for c in couplings:  # the dependent follows whenever a joint it depends on balances
        if c.dependent not in act and any(j in act for j in c.joints[1:]):
            act.append(c.dependent)
    act = [j for j in act if j not in dependents or any(n in act for n in dependents[j].joints[1:])]
    if not act:
        raise SpecError(f"{key_path(spec, 'actuated')}: the robot has no actuated joint to balance with")
    for j in act:
        kind = mdl.joint_kind(m, mdl.joint_id(m, j))
        if kind not in ("hinge", "slide"):
            raise SpecError(f"{key_path(spec, 'actuated')}: '{j}' is a {kind} joint; balancing joints "
                            "must be hinges or slides (split a ball joint into hinges)")
    return act




def axis_tolerance(sin_off: float, exact: float, where: str, what: str, refusal: str) -> None:
    """Accept an axis off where the analysis needs it by the angle whose sine is ``sin_off``:
    silently up to ``exact`` [rad], with a :class:`~velgain_cli.model.ModelWarning` up to
    :data:`AXIS_ROUNDED`; beyond it refuse: ``{where}: {what} by <angle> rad (...){refusal}``."""
    import warnings

    angle = math.asin(min(1.0, abs(float(sin_off))))
    if angle <= exact:
        return
    if angle <= AXIS_ROUNDED:
        warnings.warn(f"{where}: {what} by {angle:.2g} rad (a rounded angle in the model?); "
                      "analysed as if it were exact: the gains move by about that fraction of "
                      "their size or less", mdl.ModelWarning, stacklevel=3)
        return
    raise SpecError(f"{where}: {what} by {angle:.3g} rad (up to {AXIS_ROUNDED:g} rad is taken "
                    f"for a rounded angle){refusal}")


def planar_check(m, d, spec: Spec, act, n) -> None:
    for j in act:
        jid = mdl.joint_id(m, j)
        ax = d.xaxis[jid]
        hinge = mdl.joint_kind(m, jid) == "hinge"
        how = "turns about an axis off the contact hinge's" if hinge else \
            "slides out of the plane of the contact hinge"
        axis_tolerance(
            float(np.linalg.norm(np.cross(ax, n))) if hinge else float(ax @ n), 1e-6,
            key_path(spec, "contact.type"), f"joint '{j}' {how}",
            ": the robot is not planar; use type: line for a 3D knife edge (the same hinge, "
            "analysed about its axis in 3D), or list only joints parallel to the contact hinge "
            "in actuated:")


def on_body(m, body: int, point, where: str, what: str) -> None:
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


def welded_to(m, b: int, body: int) -> bool:
    """Body ``b`` is ``body`` or hangs from it through bodies without joints."""
    while b != body:
        if m.body_jntnum[b] > 0 or b == 0:
            return False
        b = int(m.body_parentid[b])
    return True


def foot_body(m, spec: Spec, name: str, body: int) -> int:
    """The foot body: the rolling joint's body or a body welded to it."""
    where = key_path(spec, "contact.foot.body")
    fb = mdl.body_id(m, name, where)
    if not welded_to(m, fb, body):
        raise SpecError(f"{where}: '{name}' must be the rolling joint's body "
                        f"'{m.body(body).name}' or welded to it")
    return fb


def dof_name(m: mujoco.MjModel, dof: int) -> str:
    jid = int(m.dof_jntid[dof])
    name = m.joint(jid).name or f"joint{jid}"
    k = dof - int(m.jnt_dofadr[jid])
    return name if mdl.joint_kind(m, jid) in ("hinge", "slide") else f"{name}[{k}]"




def robot(m: mujoco.MjModel, root: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(joint ids, qpos indices, dof indices) of the robot hanging from body ``root``."""
    return subtree_joints(m, root)
