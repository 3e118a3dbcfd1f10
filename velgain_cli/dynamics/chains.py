"""Forward kinematics in numpy along the chains from the world to a few bodies and joints
(:func:`chain_kinematics`): MuJoCo's ``mj_kinematics`` step for step, vectorised over N
configurations, and :class:`Kinematics`, the frames every kinematics route returns.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from velgain_cli.model import joint_kind
from velgain_cli.names import JOINT_NQ


@dataclass(frozen=True, eq=False)
class Kinematics:
    """Forward kinematics of N configurations (:meth:`BatchDynamics.kinematics`).

    Attributes:
        xpos: (N, nb, 3) world positions of the requested bodies [m].
        xmat: (N, nb, 3, 3) their world orientations.
        xanchor: (N, nj, 3) world anchors of the requested joints [m].
        xaxis: (N, nj, 3) their world axes (hinge and slide joints).
        cdof: (N, nr, 6) MuJoCo's com-based motion axes of the robot's dofs (rotation, then
            translation at ``com_ref``), or None.
        com_ref: (N, 3) the point the translations of ``cdof`` refer to [m], or None.
    """

    xpos: np.ndarray
    xmat: np.ndarray
    xanchor: np.ndarray
    xaxis: np.ndarray
    cdof: np.ndarray | None
    com_ref: np.ndarray | None


#: longest chain (bodies from the world) :func:`kinematics` computes in numpy; past it the
#: multi-copy model's ``mj_kinematics`` is cheaper
CHAIN_BODIES = 24


def _chain_plan(model: mujoco.MjModel, bodies, joints) -> list[int] | None:
    """The bodies (ancestors first) whose frames give those of ``bodies`` and the anchors and
    axes of ``joints``; None where :func:`chain_kinematics` does not apply (a mocap body, a free
    joint sharing its body, a long chain)."""
    need: set[int] = set()
    if any(int(b) == 0 for b in bodies):
        return None
    for b in [int(x) for x in bodies] + [int(model.jnt_bodyid[j]) for j in joints]:
        while b > 0 and b not in need:
            need.add(b)
            b = int(model.body_parentid[b])
    if len(need) > CHAIN_BODIES:
        return None
    for b in need:
        if model.body_mocapid[b] >= 0:
            return None
        adr, num = int(model.body_jntadr[b]), int(model.body_jntnum[b])
        kinds = [joint_kind(model, j) for j in range(adr, adr + num)]
        if "free" in kinds and (num != 1):
            return None
    return sorted(need)


def _quat_mat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions (..., 4) (w, x, y, z), normalised (the
    factor 2/|q|²); a zero quaternion is the identity (as MuJoCo's ``mju_normalize4`` makes
    it). Component by component: no 3- or 4-long inner loops."""
    q = np.asarray(q, float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    n2 = w * w + x * x + y * y + z * z
    tiny = n2 < mujoco.mjMINVAL * mujoco.mjMINVAL
    with np.errstate(divide="ignore"):
        s = 2.0 / n2
    if np.any(tiny):
        s = np.where(tiny, 0.0, s)
    xs, ys, zs = x * s, y * s, z * s
    xx, yy, zz = x * xs, y * ys, z * zs
    xy, xz, yz = x * ys, x * zs, y * zs
    wx, wy, wz = w * xs, w * ys, w * zs
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - (yy + zz)
    R[..., 0, 1] = xy - wz
    R[..., 0, 2] = xz + wy
    R[..., 1, 0] = xy + wz
    R[..., 1, 1] = 1 - (xx + zz)
    R[..., 1, 2] = yz - wx
    R[..., 2, 0] = xz - wy
    R[..., 2, 1] = yz + wx
    R[..., 2, 2] = 1 - (xx + yy)
    return R


def _rot(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R v for (N, 3, 3) R and a constant (3,) v: one (3N × 3) product (a constant (3, 3) R:
    a constant (3,))."""
    if R.ndim == 2:
        return R @ np.asarray(v, float)
    return (R.reshape(-1, 3) @ np.asarray(v, float)).reshape(-1, 3)


def _rmat(R: np.ndarray, A: np.ndarray) -> np.ndarray:
    """R A for (N, 3, 3) R and a constant (3, 3) A: one (3N × 3)(3 × 3) product (a constant
    R: a constant)."""
    if R.ndim == 2:
        return R @ A
    return (R.reshape(-1, 3) @ A).reshape(-1, 3, 3)


def _hinge(R: np.ndarray, axis: np.ndarray, ang: np.ndarray) -> np.ndarray:
    """R · rot(axis, ang) for (N, 3, 3) R, a unit axis (3,) and angles (N,). About a coordinate
    axis (URDF joints mostly) only two columns change; otherwise R (I + sin K + (1 - cos) K²)
    with K = [axis]× (constant products)."""
    if R.ndim == 2:  # a constant frame (nothing above has moved yet)
        R = np.broadcast_to(R, (len(ang), 3, 3))
    nz = np.flatnonzero(axis)
    if len(nz) == 1 and abs(axis[nz[0]]) == 1.0:
        i = int(nz[0])
        a, b = (i + 1) % 3, (i + 2) % 3
        s = np.sin(ang)[:, None] * axis[i]
        c = np.cos(ang)[:, None]
        out = R.copy()
        Ra, Rb = R[:, :, a], R[:, :, b]
        out[:, :, a] = c * Ra + s * Rb
        out[:, :, b] = c * Rb - s * Ra
        return out
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]],
                  [-axis[1], axis[0], 0.0]])
    return R + np.sin(ang)[:, None, None] * _rmat(R, K) \
        + (1 - np.cos(ang))[:, None, None] * _rmat(R, K @ K)


def chain_kinematics(model: mujoco.MjModel, qpos: np.ndarray, bodies=(), joints=(),
                     chain: list[int] | None = None) -> Kinematics:
    """:class:`Kinematics` of N configurations (N, nq) from MuJoCo's forward kinematics along
    the chains to ``bodies`` and ``joints`` only: a body's frame is its parent's composed with
    its fixed pose, then each of its joints in order (slide: along the world axis; hinge and
    ball: about the world anchor); a free joint's body takes its pose from qpos. World
    positions, as ``mj_kinematics`` gives them on the user's model (to round-off). Identity
    body rotations, zero offsets and the axes of joints nobody asked for are skipped, and a
    frame stays one constant (3,), (3, 3) until a joint moves it — a joint whose value is the
    same at every point (a map's fixed joints: a stance leg, the base) moves it by a
    constant."""
    bodies, joints = [int(b) for b in bodies], [int(j) for j in joints]
    if chain is None:
        chain = _chain_plan(model, bodies, joints)
        if chain is None:
            raise ValueError("chain_kinematics: a mocap body or a free joint beside others")
    N = qpos.shape[0]
    wanted = set(joints)
    frames: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    anchor: dict[int, np.ndarray] = {}
    axis: dict[int, np.ndarray] = {}
    for b in chain:
        p = int(model.body_parentid[b])
        adr, num = int(model.body_jntadr[b]), int(model.body_jntnum[b])
        if num == 1 and joint_kind(model, adr) == "free":
            a = int(model.jnt_qposadr[adr])
            if _same(qpos[:, a:a + 7]):
                pos, R = qpos[0, a:a + 3].copy(), _quat_mat(qpos[0, a + 3:a + 7])
            else:
                pos = qpos[:, a:a + 3].copy()
                R = _quat_mat(qpos[:, a + 3:a + 7])
            anchor[adr] = pos
            axis[adr] = np.broadcast_to(np.asarray(model.jnt_axis[adr], float), (N, 3))
            frames[b] = (pos, R)
            continue
        bquat, bpos = np.asarray(model.body_quat[b], float), np.asarray(model.body_pos[b], float)
        turned = not np.array_equal(bquat, [1.0, 0.0, 0.0, 0.0])
        Rb = _quat_mat(bquat)
        if p == 0:  # constants (broadcast where stored)
            pos, R = bpos.copy(), Rb
        else:
            pp, Rp = frames[p]
            pos = pp + _rot(Rp, bpos) if bpos.any() else pp
            R = _rmat(Rp, Rb) if turned else Rp
        for j in range(adr, adr + num):
            kind = joint_kind(model, j)
            a = int(model.jnt_qposadr[j])
            jpos, jax = np.asarray(model.jnt_pos[j], float), np.asarray(model.jnt_axis[j], float)
            off = jpos.any()
            anc = pos + _rot(R, jpos) if off else pos
            if j in wanted or kind == "slide":
                ax = _rot(R, jax)
                anchor[j], axis[j] = anc, ax
            if kind == "slide":
                dq = qpos[:, a] - model.qpos0[a]
                if ax.ndim == 1 and np.ndim(pos) == 1 and _same(qpos[:, a:a + 1]):
                    pos = pos + ax * dq[0]  # a constant frame moved by a constant
                elif ax.ndim == 1:  # a constant axis: its nonzero components, column by column
                    pos = np.array(np.broadcast_to(pos, (N, 3)))
                    for e in np.flatnonzero(ax):
                        pos[:, e] += ax[e] * dq
                else:
                    pos = pos + ax * dq[:, None]
            else:
                fixed = R.ndim == 2 and _same(qpos[:, a:a + JOINT_NQ[kind]])
                if kind == "hinge":
                    ang = qpos[:1 if fixed else N, a] - model.qpos0[a]
                    R = _hinge(R, jax, ang)[0] if fixed else _hinge(R, jax, ang)
                else:  # ball
                    Q = _quat_mat(qpos[0 if fixed else slice(None), a:a + 4])
                    R = Q if R.ndim == 2 and np.array_equal(R, np.eye(3)) else R @ Q
                if off:
                    pos = anc - _rot(R, jpos)
        frames[b] = (pos, R)
    xpos = np.empty((N, len(bodies), 3))
    xmat = np.empty((N, len(bodies), 3, 3))
    for i, b in enumerate(bodies):
        xpos[:, i], xmat[:, i] = frames[b]
    xanchor = np.empty((N, len(joints), 3))
    xaxis = np.empty((N, len(joints), 3))
    for i, j in enumerate(joints):
        xanchor[:, i], xaxis[:, i] = anchor[j], axis[j]
    return Kinematics(xpos, xmat, xanchor, xaxis, None, None)


def _same(cols: np.ndarray) -> bool:
    """The columns (N, c) hold one value each at every point (NaN counts as varying; no
    points: no value)."""
    return len(cols) > 0 and bool((cols == cols[:1]).all())

