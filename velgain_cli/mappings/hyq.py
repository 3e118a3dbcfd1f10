"""HyQ balancing on two diagonal feet (IJRR 2016 Sec. 7.2): a virtual double pendulum mapped
onto the quadruped's 18 dofs.

θ1 (passive) turns the whole robot about the line through the two supporting feet; θ2 (the
balancing motion) turns the torso, with the raised legs held at fixed joint angles, about the
line through the supporting legs' hip centres (HAA joint origins), the supporting feet staying
put and the supporting legs following by inverse kinematics. At θ = 0 the torso is level and the
supporting feet are directly below their hip centres; the torso height is the height of the
trunk frame's origin above the foot points. θ1, θ2 and the analysis angle φ are right-handed
about the foot-line direction (from the first supporting foot to the second).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from velgain_cli.errors import InputError

from .base import Mapping, MapResult

LEGS = ("lf", "rf", "lh", "rh")
JOINTS = ("haa", "hfe", "kfe")
#: IJRR Table 1: raised-leg joint angles [deg] (HAA, HFE, KFE) of the left-front and right-hind
#: legs, applied directly to the URDF's joints.
TABLE1 = {
    "A": {"lf": (-90.0, 10.0, -20.0), "rh": (-90.0, -10.0, 20.0)},
    "B": {"lf": (-90.0, 70.0, -140.0), "rh": (-90.0, -70.0, 140.0)},
    "C": {"lf": (0.0, 60.0, -120.0), "rh": (0.0, -60.0, 120.0)},
}
DESCRIBE = {"A": "legs extended, pointing sideways", "B": "legs retracted, pointing sideways",
            "C": "legs partly retracted, pointing down"}
IK_TOL = 1e-13


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


class HyQ(Mapping):
    """The virtual double pendulum on HyQ.

    Args:
        model: the HyQ model with a free base.
        support: the two supporting legs (a diagonal pair), e.g. ("rf", "lh").
        raised: leg → (HAA, HFE, KFE) [rad] of the two raised legs.
    """

    def __init__(self, model: mujoco.MjModel, support=("rf", "lh"), raised=None) -> None:
        super().__init__(("theta1", "theta2"), [0], [1])
        self.model = model
        self.data = mujoco.MjData(model)
        self.support = tuple(support)
        self.raised = dict(raised or {})
        if set(self.support) | set(self.raised) != set(LEGS) or len(self.support) != 2:
            raise InputError(f"--support {','.join(support)} and --raised {','.join(self.raised)}"
                             " must name the four legs lf, rf, lh, rh between them")
        jid = {f"{leg}_{j}": mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT,
                                              f"{leg}_{j}_joint")
               for leg in LEGS for j in JOINTS}
        self.qadr = {k: int(model.jnt_qposadr[v]) for k, v in jid.items()}
        self.dadr = {k: int(model.jnt_dofadr[v]) for k, v in jid.items()}
        self.haa = {leg: jid[f"{leg}_haa"] for leg in LEGS}
        self.foot = {leg: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{leg}_foot")
                     for leg in LEGS}
        self.base = int(model.jnt_bodyid[0])

    # ---- configuration (inverse kinematics) ---------------------------------------------------

    def _leg_q(self, leg):
        return [self.qadr[f"{leg}_{j}"] for j in JOINTS]

    def _leg_v(self, leg):
        return [self.dadr[f"{leg}_{j}"] for j in JOINTS]

    def reference(self, height: float) -> tuple[np.ndarray, dict, dict]:
        """qpos at θ = 0 (torso level at ``height``), foot points and hip centres [m]."""
        m, d = self.model, self.data
        q = m.qpos0.copy()
        q[0:3] = [0.0, 0.0, height]
        q[3:7] = [1.0, 0.0, 0.0, 0.0]
        for leg, angles in self.raised.items():
            q[self._leg_q(leg)] = angles
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        hips = {leg: d.xanchor[self.haa[leg]].copy() for leg in self.support}
        feet = {leg: np.array([hips[leg][0], hips[leg][1], 0.0]) for leg in self.support}
        return q, feet, hips

    def configuration(self, height: float, theta1: float = 0.0, theta2: float = 0.0) -> np.ndarray:
        """qpos (nq,) of the robot at (θ1, θ2) for a torso height [m] (see module docstring).

        Raises:
            InputError: the supporting legs cannot reach their feet.
        """
        q, feet, hips = self.reference(height)
        a, b = self.support
        axis = feet[b] - feet[a]
        axis /= np.linalg.norm(axis)
        R2 = _rot(axis, theta2)
        R1 = _rot(axis, theta1)
        p0 = q[0:3].copy()
        p = R1 @ (R2 @ (p0 - hips[a]) + hips[a] - feet[a]) + feet[a]
        R = R1 @ R2
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, R.ravel())
        q[0:3], q[3:7] = p, quat
        return self._ik(q, feet, height)

    def _ik(self, q: np.ndarray, feet: dict, height: float) -> np.ndarray:
        m, d = self.model, self.data
        for leg in self.support:
            front = leg[1] == "f"
            q[self._leg_q(leg)] = [0.0, 0.5 if front else -0.5, -1.0 if front else 1.0]
        jac = np.zeros((3, m.nv))
        for _ in range(60):
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)  # mj_jacBody needs the com-based dof frames
            err = 0.0
            for leg in self.support:
                r = d.xpos[self.foot[leg]] - feet[leg]
                err = max(err, float(np.abs(r).max()))
                mujoco.mj_jacBody(m, d, jac, None, self.foot[leg])
                Jl = jac[:, self._leg_v(leg)]
                q[self._leg_q(leg)] -= np.linalg.lstsq(Jl, r, rcond=None)[0]
            if err < IK_TOL:
                break
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        worst = max(float(np.abs(d.xpos[self.foot[leg]] - feet[leg]).max())
                    for leg in self.support)
        if worst > 1e-9:
            raise InputError(f"--height {height:g}: the supporting legs cannot reach their feet "
                             f"(inverse kinematics misses by {worst:.3g} m)")
        return q

    def raised_feet_below_ground(self, q: np.ndarray) -> list[str]:
        d = self.data
        d.qpos[:] = q
        mujoco.mj_kinematics(self.model, d)
        return [leg for leg in self.raised if d.xpos[self.foot[leg]][2] < 0.0]

    # ---- velocity map --------------------------------------------------------------------------

    def apply(self, qpos: np.ndarray) -> MapResult:
        m, d = self.model, self.data
        N = qpos.shape[0]
        G = np.zeros((N, m.nv, 2))
        contact = np.zeros((N, 3))
        jac = np.zeros((3, m.nv))
        a, b = self.support
        for i in range(N):
            d.qpos[:] = qpos[i]
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            fa, fb = d.xpos[self.foot[a]].copy(), d.xpos[self.foot[b]].copy()
            ha = d.xanchor[self.haa[a]].copy()
            axis = (fb - fa) / np.linalg.norm(fb - fa)
            xb = d.xpos[self.base]
            Rb = d.xmat[self.base].reshape(3, 3)
            contact[i] = fa
            for col, point in ((0, fa), (1, ha)):
                G[i, 0:3, col] = np.cross(axis, xb - point)  # base origin velocity (world)
                G[i, 3:6, col] = Rb.T @ axis  # base angular velocity (body frame)
            # θ2: the supporting feet stay put, so the supporting legs follow
            for leg in self.support:
                mujoco.mj_jacBody(m, d, jac, None, self.foot[leg])
                v = self._leg_v(leg)
                G[i, v, 1] = -np.linalg.solve(jac[:, v], jac[:, 0:6] @ G[i, 0:6, 1])
        return MapResult(qpos, G, contact, None)

    def foot_axis(self) -> np.ndarray:
        _, feet, _ = self.reference(0.6)
        a, b = self.support
        v = feet[b] - feet[a]
        return v / np.linalg.norm(v)
