"""A legged robot balancing on two feet (IJRR 2016 Sec. 7.2, generalised from HyQ): the virtual
double pendulum mapped onto any floating-base robot.

θ1 (passive) turns the whole robot about the line through the two supporting feet; θ2 (the
balancing motion) turns the torso about the hip line — through the origins of the first joint
of each supporting leg (the joint nearest the torso on the torso → foot path), or points the
spec gives — with the supporting feet fixed: the supporting legs follow by inverse kinematics,
everything else moves with the torso. A foot is held at its point, or — flat, the default for
legs of six or more joints (``stance.feet``) — in all six freedoms, its sole level.
θ1, θ2 and the analysis angle are right-handed about the
foot-line direction (from the first supporting foot to the second). The configuration at
(θ1, θ2) for a torso height, by inverse kinematics, is :mod:`.stance_pose`'s; the velocity map
and the binder are here.

Spec: ``floating_base: true``, ``contact: {type: stance, support: [FOOT_A, FOOT_B], torso: BODY,
hips: [[BODY, [x, y, z]], [BODY, [x, y, z]]]}`` (torso and hips optional), and a ``stance:``
section with named configurations and IK seeds (see the spec reference).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from velgain_cli import model as mdl
from velgain_cli.dynamics import kinematics, robot_root
from velgain_cli.errors import SpecError, UnknownName
from velgain_cli.gainmath import Frame
from velgain_cli.mapping import MapResult, SimConstraints
from velgain_cli.mappings.registry import register
from velgain_cli.mappings.stance_feet import joints_between, lower_than_foot
from velgain_cli.mappings.stance_pose import FLAT_JOINTS, StancePose
from velgain_cli.problem import Problem, key_path, welded_to

if TYPE_CHECKING:
    from velgain_cli.model import LoadedModel
    from velgain_cli.spec import Contact, Spec, SupportFoot


def _lstsq(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.lstsq(A[i], b[i], rcond=None)`` for every i: A (N, r, n), b (N, r) →
    (N, n). Well-conditioned square systems (|det| above 1e-3 times the product of the row
    norms) by a batched solve — 3 × 3 ones (a point foot on a three-joint leg) in closed form,
    A⁻¹ = [a₁ × a₂, a₂ × a₀, a₀ × a₁] / det for rows aᵢ, 2.3 times faster than LAPACK's
    batched LU; the rest by the pseudo-inverse (lstsq's cut-off of small singular values)."""
    N, r, n = A.shape
    x = np.empty((N, n))
    rest = np.ones(N, bool)
    if r == n == 3:
        a0, a1, a2 = A[:, 0], A[:, 1], A[:, 2]
        c0, c1, c2 = np.cross(a1, a2), np.cross(a2, a0), np.cross(a0, a1)
        det = np.einsum("ni,ni->n", a0, c0)
        rest = ~(np.abs(det) > 1e-3 * np.sqrt(np.einsum("nij,nij->ni", A, A)).prod(axis=1))
        with np.errstate(divide="ignore", invalid="ignore"):  # the singular: below
            np.divide(b[:, 0, None] * c0 + b[:, 1, None] * c1 + b[:, 2, None] * c2,
                      det[:, None], out=x)
    elif r == n:
        det = np.linalg.det(A)
        rest = ~(np.abs(det) > 1e-3 * np.prod(np.linalg.norm(A, axis=2), axis=1))
        ok = ~rest
        x[ok] = np.linalg.solve(A[ok], b[ok, :, None])[..., 0]
    if rest.any():
        cut = max(r, n) * np.finfo(float).eps  # lstsq's rcond=None
        x[rest] = (np.linalg.pinv(A[rest], rtol=cut) @ b[rest, :, None])[..., 0]
    return x


def null_basis(A: np.ndarray, k: int) -> np.ndarray:
    """(N, n, k) orthonormal bases of the k-dimensional null spaces of A (N, r, n), r + k = n
    (the right singular vectors of the k smallest singular values)."""
    _, _, Vt = np.linalg.svd(A, full_matrices=True)
    return np.swapaxes(Vt[:, A.shape[2] - k:, :], 1, 2)


class Stance(StancePose):
    """The virtual double pendulum on a floating-base robot standing on two feet.

    Args:
        model: the MuJoCo model; its root body has the free joint.
        support: the two supporting foot body ids.
        torso: the torso body (the free joint's body or one welded to it).
        hips: optional [(body, point in its frame)] × 2 overriding the hip points.
        seed: IK seeds {joint name: value} for the supporting legs.
        points: each foot's point in its body's frame [m] (default: the body origins).
        flat: per leg, the foot held in all six freedoms (default: legs of six or more joints).
    """

    def apply(self, qpos: np.ndarray) -> MapResult:
        """Batched: one multi-copy kinematics pass; θ1 and θ2 turn the robot (the torso) about
        the foot line (the parallel hip line) — base velocities in closed form — and the
        supporting legs' rates hold each foot in the freedoms it is held in (its point; a flat
        foot its orientation too): the foot's Jacobian rows J_leg q̇_leg = −(the foot's motion
        with the legs frozen), a batched solve for square legs away from singular poses, else
        the least-squares solution (as ``lstsq``). A leg with more joints than held freedoms
        adds passive columns spanning what is left (an orthonormal basis of its Jacobian's null
        space): Eq. 19 then gives their step with θ1's — the motion of least kinetic energy
        with the same θ2 step, which is what the robot's free joints do under an impulse."""
        m = self.model
        N = qpos.shape[0]
        fv = int(m.jnt_dofadr[int(m.body_jntadr[self.base])])
        hip_bodies = [b for b, _ in self.hip_spec[:1]] if self.hip_spec is not None else []
        bodies = [*self.support, self.base, *hip_bodies]
        legs = [j for leg in self.leg_joints for j in leg]
        kin = kinematics(m, self.base, qpos, bodies=bodies, joints=legs)
        fa, fb = (kin.xpos[:, k] + np.einsum("nij,j->ni", kin.xmat[:, k], self.points[k])
                  for k in range(2))
        xb, Rb = kin.xpos[:, 2], kin.xmat[:, 2]
        if self.hip_spec is not None:
            ha = kin.xpos[:, 3] + np.einsum("nij,j->ni", kin.xmat[:, 3], self.hip_spec[0][1])
        else:
            ha = kin.xanchor[:, 0]
        axis = fb - fa
        axis /= np.linalg.norm(axis, axis=1, keepdims=True)
        G = np.zeros((N, m.nv, len(self.names)))
        w = np.einsum("nji,nj->ni", Rb, axis)  # the base's angular velocity, body frame
        for col, point in ((0, fa), (1, ha)):
            G[:, fv:fv + 3, col] = np.cross(axis, xb - point)  # base origin velocity (world)
            G[:, fv + 3:fv + 6, col] = w
        # θ2: the supporting feet stay put, so the supporting legs follow
        start, col = 0, 2
        for k, (leg, foot) in enumerate(zip(self.leg_joints, (fa, fb))):
            js = slice(start, start + len(leg))
            start += len(leg)
            slide = np.array([m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE for j in leg])
            ax = kin.xaxis[:, js]
            A = np.where(slide[:, None], ax, np.cross(ax, foot[:, None, :] - kin.xanchor[:, js]))
            # the foot's velocity with the legs frozen: base translation plus its turn about
            # the base origin (mj_jac's base columns times G's); its angular velocity: the axis
            rhs = -(G[:, fv:fv + 3, 1] + np.cross(axis, foot - xb))
            A = np.swapaxes(A, 1, 2)
            if self.flat[k]:
                A = np.concatenate([A, np.swapaxes(np.where(slide[:, None], 0.0, ax), 1, 2)], 1)
                rhs = np.concatenate([rhs, -axis], 1)
            G[:, self.leg_v[k], 1] = _lstsq(A, rhs)
            if self.free[k]:
                n = self.free[k]
                G[:, self.leg_v[k][:, None], np.arange(col, col + n)] = null_basis(A, n)
                col += n
        return MapResult(qpos, G, fa.copy(), None)

    #: the configuration (name, {joint: value}) the robot stands in where none is named
    #: (:func:`default_config`)
    config: tuple[str, dict[str, float]] = ("default", {})
    #: the spec's named configurations (``stance.configs``), which reports recognise
    configs: dict[str, dict[str, float]] = {}

    def defaults(self) -> dict[str, float]:
        return dict(self.config[1])

    def pose_report(self, q: np.ndarray) -> dict:
        """``stance_pose``: the configuration the raised legs are in at ``q`` (the name of the
        default configuration or of another of ``stance.configs`` whose values, on the model's
        reference, the joints off the supporting legs have; None where they have none's: given
        by ``-q``), the torso height [m] and what it measures."""
        m, d = self.model, self.data
        legs = {j for leg in self.leg_joints for j in leg}
        other = [int(m.jnt_qposadr[j]) for j in range(m.njnt) if j not in legs and
                 int(m.jnt_type[j]) in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)]
        found = None
        for name, values in (self.config, *self.configs.items()):
            expect = m.qpos0.copy()
            for j, v in values.items():
                expect[int(m.jnt_qposadr[mdl.joint_id(m, j)])] = v
            if np.allclose(q[other], expect[other], rtol=0.0, atol=1e-12):
                found = name
                break
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        return {"stance_pose": {
            "config": found,
            "height": float(d.xpos[self.torso][2] - self.foot_points(d)[0][2]),
            "height_definition": f"{m.body(self.torso).name} origin above the supporting foot "
                                 "points"}}

    def sim_constraints(self, model: mujoco.MjModel, q: np.ndarray) -> SimConstraints:
        """The feet held where they are (a flat foot's body welded, a point foot's point
        connected); the torso moved by a virtual double pendulum (a hinge about the foot line
        carrying a hinge about the hip line)."""
        d = self.data
        d.qpos[:] = q
        mujoco.mj_kinematics(model, d)
        fa, fb = self.foot_points(d)
        axis = (fb - fa) / np.linalg.norm(fb - fa)
        names = [model.body(f).name for f in self.support]
        return SimConstraints(
            points=tuple((n, p) for n, p, fl in zip(names, self.points, self.flat) if not fl),
            welds=tuple(n for n, fl in zip(names, self.flat) if fl),
            pendulum=(axis, fa, self.hip_points(d)[0], model.body(self.torso).name))


def support_foot(m: mujoco.MjModel, foot: SupportFoot, where: str) -> tuple[int, np.ndarray]:
    """(body id, point in its frame [m]) of a supporting foot: a body (its origin), a site (its
    position) or [body, [x, y, z]]."""
    if not isinstance(foot, str):
        return mdl.body_id(m, foot[0], where), np.asarray(foot[1], float)
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, foot)
    if sid >= 0 and mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, foot) < 0:
        return int(m.site_bodyid[sid]), m.site_pos[sid].copy()
    if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, foot) < 0:
        names = [m.body(i).name for i in range(1, m.nbody)] + \
            [m.site(i).name for i in range(m.nsite) if m.site(i).name]
        raise UnknownName("body or site", foot, names, where)
    return mdl.body_id(m, foot, where), np.zeros(3)


def check_support(m: mujoco.MjModel, support: Sequence[SupportFoot], where: str,
                  indexed: bool = True) -> list[tuple[int, np.ndarray]]:
    """The two supporting feet resolved (:func:`support_foot`) and checked: two points on two
    legs of one floating-base robot, each leg of hinges and slides. ``where`` names them in
    errors (the spec's ``contact.support``, or ``--support``), each foot ``where[k]`` if
    ``indexed``."""
    held = [support_foot(m, f, f"{where}[{k}]" if indexed else where)
            for k, f in enumerate(support)]
    feet = (held[0][0], held[1][0])
    if feet[0] == feet[1] and np.allclose(held[0][1], held[1][1]):
        raise SpecError(f"{where}: the two supporting feet are the same point")
    if feet[0] == feet[1]:
        raise SpecError(f"{where}: the two supporting feet are on the same body "
                        f"'{m.body(feet[0]).name}' (a stance stands on two legs)")
    root = robot_root(m, feet[0])
    for f in feet:
        if robot_root(m, f) != root:
            raise SpecError(f"{where}: the feet must belong to one robot")
        legs = joints_between(m, root, f)
        if not legs:
            raise SpecError(f"{where}: '{m.body(f).name}' has no joints between it and the torso")
        for j in legs:
            if mdl.joint_kind(m, j) not in ("hinge", "slide"):
                raise SpecError(f"{where}: leg joint '{m.joint(j).name}' is a "
                                f"{mdl.joint_kind(m, j)} joint (hinges and slides only)")
    return held


def default_config(m: mujoco.MjModel, spec: Spec, mapping: Stance) -> tuple[str, dict[str, float]]:
    """The configuration a stance stands in where none is named (``velgain gains`` and
    ``verify`` on a stance, a map's other joints): the first of ``stance.configs`` whose
    values lie within their joints' limits (HyQ's Table 1 A and B turn the hip abduction past
    the URDF's limit; C is within), else the first; ``default`` (the model's reference values)
    without any. The joints are checked here: they exist and are not on a supporting leg."""
    configs = spec.stance.configs if spec.stance is not None else {}
    within = []
    for name, values in configs.items():
        where = key_path(spec, f"stance.configs.{name}")
        ok = True
        for j, v in values.items():
            jid = mdl.joint_id(m, j, where)
            if j in mapping.dependent:
                raise SpecError(f"{where}.{j}: a supporting leg's joint is solved by inverse "
                                "kinematics, not given")
            lo, hi = m.jnt_range[jid]
            ok = ok and not (m.jnt_limited[jid] and not lo <= v <= hi)
        if ok:
            within.append(name)
    if not configs:
        return "default", {}
    name = within[0] if within else next(iter(configs))
    return name, dict(configs[name])


def lower_notes(m: mujoco.MjModel, mapping: Stance, support: Sequence[SupportFoot]) -> list[str]:
    """A warning for each supporting foot named by a body whose welded bodies reach lower
    than its origin, the foot point (an ankle link named, its sole link below it): which body
    is lowest and by how much, at the reference stance (torso level, legs at the model's
    reference)."""
    mapping.reference(0.0)  # the kinematics of the reference stance, in mapping.data
    out = []
    for f, body, point in zip(support, mapping.support, mapping.points):
        if not isinstance(f, str) or m.body(body).name != f:
            continue  # a site or a body point: the point the user chose
        low = lower_than_foot(m, mapping.data, body, point, mapping.base)
        if low:
            name, dz = low[0]
            out.append(f"supporting foot '{f}': the foot point is its origin; '{name}', welded "
                       f"to it, lies {dz:.3g} m lower (support on '{name}', or on [{f}, "
                       "[x, y, z]], to stand on it)")
    return out


@register("stance", form="two supporting feet of a floating base (support: [FOOT_A, FOOT_B])",
          applies=lambda contact, model: True)
def bind(loaded: LoadedModel, spec: Spec, contact: Contact, d: mujoco.MjData) -> Problem:
    """A floating-base robot on two feet: the virtual double pendulum (θ1 passive, θ2)."""
    m = loaded.model
    if contact.support is None or len(contact.support) != 2:
        raise SpecError(f"{key_path(spec, 'contact.support')}: a stance needs two supporting "
                        "feet: support: [FOOT_A, FOOT_B]")
    held = check_support(m, contact.support, key_path(spec, "contact.support"))
    feet = (held[0][0], held[1][0])
    root = robot_root(m, feet[0])
    first = int(m.body_jntadr[root])
    if m.body_jntnum[root] < 1 or mdl.joint_kind(m, first) != "free":
        raise SpecError(f"{key_path(spec, 'floating_base')}: the robot's root "
                        f"'{m.body(root).name}' has no free joint; set floating_base: true")
    torso = mdl.body_id(m, contact.torso, key_path(spec, "contact.torso")) \
        if contact.torso else root
    if not welded_to(m, torso, root):
        raise SpecError(f"{key_path(spec, 'contact.torso')}: '{contact.torso}' must be the "
                        f"floating-base body '{m.body(root).name}' or welded to it")
    hips = None
    if contact.hips is not None:
        hips = [(mdl.body_id(m, bn, key_path(spec, "contact.hips")), np.asarray(p, float))
                for bn, p in contact.hips]
    seed = {}
    if spec.stance is not None:
        for name, v in spec.stance.seed.items():
            mdl.joint_id(m, name, key_path(spec, "stance.seed"))
            seed[name] = v
    mode = spec.stance.feet if spec.stance is not None else None
    flat = None
    if mode is not None:
        flat = [mode == "flat"] * 2
        for f in feet:
            n = len(joints_between(m, root, f))
            if mode == "flat" and n < FLAT_JOINTS:
                raise SpecError(f"{key_path(spec, 'stance.feet')}: flat: the leg of "
                                f"'{m.body(f).name}' has {n} joints; holding a foot flat takes "
                                f"six (give feet: point)")
    mapping = Stance(m, feet, torso, hips, seed, [p for _, p in held], flat)  # type: ignore[arg-type]
    mapping.config = default_config(m, spec, mapping)
    mapping.configs = dict(spec.stance.configs) if spec.stance is not None else {}
    mdl.warn_model(lower_notes(m, mapping, contact.support))
    frame = Frame.planar(np.asarray(spec.up), mapping.foot_axis(), kind="line")
    return Problem(loaded, spec, mapping, frame, root, float(m.body_subtreemass[root]),
                      ("theta2",), ("theta2",), np.array([[1.0]]), np.array([1.0]),
                      tuple(m.body(f).name for f in feet))
