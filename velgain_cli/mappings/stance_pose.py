"""Where the robot of :mod:`.stance` stands: its configuration at (θ1, θ2) for a torso height
(θ1 turns the whole robot about the foot line, θ2 the torso about the hip line). At θ = 0 the
torso is level, the supporting feet are at the ground (height 0) directly below their hip
points; the torso height is the torso origin's height above the feet. The supporting legs
reach their feet by inverse kinematics from seeds; the legs' geometry (hip points, leg length;
which bodies are feet is :mod:`.stance_feet`'s) and the checks on the IK branch found are here too.
"""

from __future__ import annotations

import math
from collections.abc import Mapping as AbcMapping
from collections.abc import Sequence

import mujoco
import numpy as np

from velgain_cli import model as mdl
from velgain_cli.arguments import arg
from velgain_cli.dynamics import robot_root
from velgain_cli.errors import Unreachable
from velgain_cli.mapping import ContactGeometry, Mapping
from velgain_cli.mappings.stance_feet import joints_between, raised_feet
from velgain_cli.mappings.stance_ik import Leg, closest, foot_point, newton

#: Legs of at least this many joints hold their feet flat by default (stance.feet).
FLAT_JOINTS = 6
#: IK that misses its foot target by more than this [m] is a failure.
IK_MISS = 1e-9
#: A supporting-leg joint further than this from its seed [rad] is on another IK branch (a leg
#: flipped over an unlimited joint).
BRANCH_SPAN = math.pi / 2
#: A knee folded further than this [rad] from the straight leg has its shank on its thigh (for
#: legs whose URDF does not limit it).
KNEE_FOLD = math.radians(160.0)


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


class StancePose(Mapping):
    """The configuration half of :class:`~velgain_cli.mappings.stance.Stance` (its
    constructor's arguments are documented there)."""

    def __init__(self, model: mujoco.MjModel, support: tuple[int, int], torso: int,
                 hips: list[tuple[int, np.ndarray]] | None = None,
                 seed: AbcMapping[str, float] | None = None,
                 points: Sequence[np.ndarray] | None = None,
                 flat: Sequence[bool] | None = None) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.support = (int(support[0]), int(support[1]))
        #: each foot's point in its body's frame [m] (the body origin, a site, a sole point)
        self.points = [np.zeros(3) if points is None else np.asarray(points[k], float)
                       for k in range(2)]
        self.base = robot_root(model, torso)
        self.torso = int(torso)
        legs = [joints_between(model, self.base, f) for f in self.support]
        self.leg_joints = legs
        self.leg_q = [np.array([int(model.jnt_qposadr[j]) for j in leg]) for leg in legs]
        self.leg_v = [np.array([int(model.jnt_dofadr[j]) for j in leg]) for leg in legs]
        self.hip_spec = hips
        #: per leg: the foot held in all six freedoms (flat) or at its point only
        self.flat = [len(leg) >= FLAT_JOINTS for leg in legs] if flat is None else \
            [bool(f) for f in flat]
        #: per leg: the leg's freedoms left once its foot is held (passive coordinates)
        self.free = [max(len(leg) - (6 if f else 3), 0) for leg, f in zip(legs, self.flat)]
        names = ["theta1", "theta2"] + [f"theta2_leg{k + 1}_free{i + 1}"
                                        for k, n in enumerate(self.free) for i in range(n)]
        dependent = tuple(model.joint(j).name for leg in legs for j in leg)
        super().__init__(names, [0] + list(range(2, len(names))), [1], dependent=dependent)
        self.seed = dict(seed or {})
        #: the raised legs' feet (:func:`.stance_feet.raised_feet`)
        self.raised_feet = raised_feet(model, self.base, self.support, legs)
        self.soles = self._soles()

    # ---- geometry ------------------------------------------------------------------------------

    def _chain(self, body: int) -> list[int]:
        out = []
        while body not in (0, self.base):
            out.append(body)
            body = int(self.model.body_parentid[body])
        return out

    def hip_points(self, d: mujoco.MjData) -> list[np.ndarray]:
        """World hip points at the kinematics in ``d``."""
        if self.hip_spec is not None:
            return [d.xpos[b] + d.xmat[b].reshape(3, 3) @ p for b, p in self.hip_spec]
        return [d.xanchor[leg[0]].copy() for leg in self.leg_joints]

    def foot_points(self, d: mujoco.MjData) -> list[np.ndarray]:
        """World foot points at the kinematics in ``d``."""
        return [foot_point(d, leg) for leg in self.legs()]

    def contact_geometry(self, d: mujoco.MjData) -> ContactGeometry:
        return ContactGeometry(points=tuple(self.foot_points(d)))

    def legs(self) -> list[Leg]:
        return [Leg(f, p, qa, va, fl) for f, p, qa, va, fl in
                zip(self.support, self.points, self.leg_q, self.leg_v, self.flat)]

    def _soles(self) -> list[np.ndarray]:
        """Each foot body's world orientation (3, 3) with the torso level and the legs at the
        model's reference pose: the orientation a flat foot keeps (its sole level)."""
        q, _, _ = self.reference(0.0)
        self.data.qpos[:] = q
        mujoco.mj_kinematics(self.model, self.data)
        return [self.data.xmat[f].reshape(3, 3).copy() for f in self.support]

    def leg_length(self) -> float:
        """The first supporting leg's length [m]: from its first joint's origin to the foot
        point along its links, straight (whatever hip points the spec gives)."""
        m, d = self.model, self.data
        d.qpos[:] = m.qpos0
        mujoco.mj_kinematics(m, d)
        pts = [d.xanchor[self.leg_joints[0][0]].copy()]
        for b in reversed(self._chain(self.support[0])):
            if int(m.body_jntnum[b]) > 0 or b == self.support[0]:
                pts.append(d.xpos[b].copy())
        pts.append(self.foot_points(d)[0])
        return float(sum(np.linalg.norm(b - a) for a, b in zip(pts, pts[1:])))

    # ---- configuration (inverse kinematics) ---------------------------------------------------

    def reference(self, height: float, values: AbcMapping[str, float] | None = None
                  ) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]:
        """qpos at θ = 0 (torso level, its origin at ``height`` above the feet), the foot points
        and the hip points [m]. ``values``: joint → value of the other (non-supporting) joints."""
        m, d = self.model, self.data
        q = m.qpos0.copy()
        fq = int(m.jnt_qposadr[int(m.body_jntadr[self.base])])
        q[fq:fq + 3] = 0.0
        q[fq + 3:fq + 7] = [1.0, 0.0, 0.0, 0.0]
        for name, v in (values or {}).items():
            q[int(m.jnt_qposadr[mdl.joint_id(m, name)])] = v
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        R = d.xmat[self.torso].reshape(3, 3)
        if not np.allclose(R, np.eye(3), atol=1e-9):  # a welded torso at an angle: level it
            Rb = d.xmat[self.base].reshape(3, 3)
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, (Rb @ R.T).ravel())
            q[fq + 3:fq + 7] = quat
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
        q[fq + 2] += height - float(d.xpos[self.torso][2])
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        hips = self.hip_points(d)
        feet = [np.array([h[0], h[1], 0.0]) for h in hips]
        return q, feet, hips

    def configuration(self, height: float, values: AbcMapping[str, float] | None = None,
                      theta1: float = 0.0, theta2: float = 0.0,
                      start: np.ndarray | None = None) -> np.ndarray:
        """qpos (nq,) at (θ1, θ2) for a torso height [m] (see the module docstring).

        Args:
            start: a qpos whose supporting-leg joints seed the IK (e.g. the previous height's).

        Raises:
            Unreachable: the supporting legs cannot reach their feet (an InputError).
        """
        m = self.model
        q, feet, hips = self.reference(height, values)
        axis = feet[1] - feet[0]
        axis /= np.linalg.norm(axis)
        R2, R1 = _rot(axis, theta2), _rot(axis, theta1)
        fq = int(m.jnt_qposadr[int(m.body_jntadr[self.base])])
        p0 = q[fq:fq + 3].copy()
        R0 = np.zeros(9)
        mujoco.mju_quat2Mat(R0, q[fq + 3:fq + 7])
        p = R1 @ (R2 @ (p0 - hips[0]) + hips[0] - feet[0]) + feet[0]
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, (R1 @ R2 @ R0.reshape(3, 3)).ravel())
        q[fq:fq + 3], q[fq + 3:fq + 7] = p, quat
        # the feet turn with the whole robot about the foot line (θ1), not with the torso (θ2)
        targets = [R1 @ (f - feet[0]) + feet[0] for f in feet]
        return self._ik(q, targets, [R1 @ S for S in self.soles], height, start)

    def _seeds(self, q: np.ndarray, start: np.ndarray | None) -> list[np.ndarray]:
        m = self.model
        seeds = []
        if start is not None:
            s = q.copy()
            for qa in self.leg_q:
                s[qa] = start[qa]
            seeds.append(s)
        if not self.seed:  # legs of more than three joints: bent at their pitch hinges first
            seeds += self._pitch_seeds(q)
        s = q.copy()
        for leg in self.leg_joints:
            for j in leg:
                name = m.joint(j).name
                if name in self.seed:
                    s[int(m.jnt_qposadr[j])] = self.seed[name]
        seeds.append(s)
        for sign in (1.0, -1.0):  # a bent knee either way: the 2nd and 3rd joints (the 1st and
            s = q.copy()          # 2nd of a two-joint leg, whose straight pose is singular)
            for qa in self.leg_q:
                if len(qa) >= 2:
                    a, b = (qa[1], qa[2]) if len(qa) >= 3 else (qa[0], qa[1])
                    s[a], s[b] = 0.5 * sign, -1.0 * sign
            seeds.append(s)
        return seeds

    def _pitch_seeds(self, q: np.ndarray) -> list[np.ndarray]:
        """Seeds for legs of more than three joints (a humanoid's hip pitch, roll, yaw, knee,
        ankle pitch, roll): the leg's hinges about the torso's lateral axis (y, REP 103) bent
        as hip +a, knee −2a, ankle +a (a = 0.4 rad; two such hinges: +a, −2a) about that
        axis, each way, where those values lie within the joints' limits; none for shorter
        legs (their 2nd and 3rd joints are bent, :meth:`_seeds`)."""
        m, d = self.model, self.data
        if all(len(qa) <= 3 for qa in self.leg_q):
            return []
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        lateral = d.xmat[self.torso].reshape(3, 3)[:, 1]
        out = []
        for sign in (1.0, -1.0):
            s, fits = q.copy(), True
            for leg in self.leg_joints:
                pitch = [(j, float(np.sign(d.xaxis[j] @ lateral))) for j in leg
                         if int(m.jnt_type[j]) == mujoco.mjtJoint.mjJNT_HINGE
                         and abs(float(d.xaxis[j] @ lateral)) > 0.95][:3]
                if len(pitch) < 2:
                    continue
                for (j, ax), v in zip(pitch, (0.4, -0.8, 0.4) if len(pitch) == 3 else (0.4, -0.8)):
                    value = sign * v * ax
                    fits = fits and not (m.jnt_limited[j] and
                                         not m.jnt_range[j][0] <= value <= m.jnt_range[j][1])
                    s[int(m.jnt_qposadr[j])] = value
            if fits and not np.array_equal(s, q):
                out.append(s)
        return out

    def _ik(self, q: np.ndarray, feet: list[np.ndarray], soles: list[np.ndarray],
            height: float, start: np.ndarray | None) -> np.ndarray:
        m, d = self.model, self.data
        legs = self.legs()
        tries = []
        for s in self._seeds(q, start):
            sol, worst = newton(m, d, s, legs, feet, soles)
            if worst <= IK_MISS:
                return sol
            tries.append((worst, s))
        # no seed reached: each leg's closest approach (from the seed whose Newton came
        # closest), so the miss is the distance actually missed; legs that do reach from
        # there are a stance after all
        s = min(tries, key=lambda t: t[0])[1].copy()
        L = self.leg_length()
        misses = []
        for leg, t, o in zip(legs, feet, soles):
            x, miss = closest(m, d, s, leg, t, o, L)
            s[leg.qadr] = x[leg.qadr]
            misses.append(miss)
        if all(x.distance <= IK_MISS and x.angle <= IK_MISS for x in misses):
            sol, worst = newton(m, d, s, legs, feet, soles)
            if worst <= IK_MISS:
                return sol
        k = max(range(len(misses)), key=lambda i: misses[i].distance + L * misses[i].angle)
        far = misses[k]
        raise Unreachable(height, m.body(self.support[k]).name, far.text(), far.distance,
                          far.angle, arg("height", value=f"{height:g}"))

    def seed_height(self) -> float:
        """The torso height [m] of the supporting legs at their IK seeds (a robot's standing
        pose when the seeds are its knees as it stands)."""
        m, d = self.model, self.data
        q, _, _ = self.reference(0.0)
        for leg in self.leg_joints:
            for j in leg:
                q[int(m.jnt_qposadr[j])] = self.seed.get(m.joint(j).name, q[int(m.jnt_qposadr[j])])
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        return float(d.xpos[self.torso][2] - self.foot_points(d)[0][2])

    def complete(self, q: np.ndarray) -> np.ndarray:
        """The stance configuration (θ = 0) with the other joints' values of ``q``: the torso
        origin at the height of ``q``'s free joint, or at :meth:`seed_height` where that is not
        above the ground; the supporting legs solved."""
        m = self.model
        fj = int(m.body_jntadr[self.base])
        dependent = {j for leg in self.leg_joints for j in leg}
        values = {m.joint(j).name: float(q[int(m.jnt_qposadr[j])]) for j in range(m.njnt)
                  if j != fj and j not in dependent and int(m.jnt_type[j]) in
                  (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)}
        h = float(q[int(m.jnt_qposadr[fj]) + 2])
        return self.configuration(h if h > 0 else self.seed_height(), values)

    def off_branch(self, q: np.ndarray) -> list[str]:
        """Supporting-leg joints off the IK branch the seeds choose, by name: a joint more than
        :data:`BRANCH_SPAN` from its seed, or a knee (each leg's last joint) bent the other way
        than its seed bends it, or folded past :data:`KNEE_FOLD` (its shank on its thigh); a
        joint without a seed turned past :data:`KNEE_FOLD` from its reference (a knee folded
        onto its thigh, or a leg turned over an unlimited joint, as the IK finds them on legs
        whose URDF does not limit them)."""
        m = self.model
        out = []
        for leg in self.leg_joints:
            for j in leg:
                name = m.joint(j).name
                if name not in self.seed:  # no seed: a leg folded or turned over past any stance
                    if abs(float(q[int(m.jnt_qposadr[j])])) > KNEE_FOLD:
                        out.append(name)
                    continue
                s, v = self.seed[name], float(q[int(m.jnt_qposadr[j])])
                knee = j == leg[-1] and s != 0.0
                if abs(v - s) > BRANCH_SPAN or (knee and (v * s <= 0.0 or abs(v) > KNEE_FOLD)):
                    out.append(name)
        return out

    def raised_feet_below_ground(self, q: np.ndarray) -> list[str]:
        d = self.data
        d.qpos[:] = q
        mujoco.mj_kinematics(self.model, d)
        return [self.model.body(b).name for b in self.raised_feet if d.xpos[b][2] < -1e-9]

    def foot_axis(self) -> np.ndarray:
        _, feet, _ = self.reference(1.0)
        v = feet[1] - feet[0]
        return v / np.linalg.norm(v)
