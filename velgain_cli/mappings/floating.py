"""A floating-base robot standing on a body point, or on a line through two points of one body
(no contact joint in the model): the contact constraint defines the passive freedoms.

θ = [σ; q̇_a]: σ is the contact body's angular velocity (three components in the world for a
point contact; one, about the line, for a line contact), q̇_a the joint rates. The base twist
follows from the constraint that the contact point does not move and the contact body turns
only by σ: J_C [base; joints] = [B σ; 0] with J_C the contact body's rotational and
point-translational Jacobians (MuJoCo's mj_jac), solved for the 6 base velocities. The
configuration's base position is computed so that the contact point lies at the world origin.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .base import Mapping, MapResult


class FloatingContact(Mapping):
    def __init__(self, model, body: int, point, point2, actuated_dofs, robot_dofs,
                 names) -> None:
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
        npass = 1 if self.line else 3
        self.names = tuple(names)
        self.passive = np.arange(npass)
        self.actuated = np.arange(npass, npass + len(actuated_dofs))
        self.dofs = None
        self.dependent = ()

    def _place(self, q: np.ndarray) -> np.ndarray:
        """qpos with the base moved so that the contact point is at the world origin."""
        m, d = self.model, self.data
        q = q.copy()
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
