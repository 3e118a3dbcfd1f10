"""A planar floating base's contact-body chain in the plane's own coordinates (x̂, up; n the
normal): the plan of the chain from the world (built once per mapping) and the walk along it
that gives, in closed form for N configurations at once, the body's in-plane position and
angle and the anchors and axes of the joints the velocity map needs — MuJoCo's forward
kinematics restricted to the plane, for :meth:`.planar.PlanarFloating._batched_plane`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from velgain_cli import model as mdl

#: how far (in a unit axis or unit normal) the chain of a planar floating base may leave the
#: plane for :meth:`.planar.PlanarFloating._batched` to take the plane's coordinates
PLANE_TOL = 1e-12


@dataclass(frozen=True, eq=False)
class PlanePlan:
    """The contact body's chain from the world in the plane's coordinates (x̂, up; n the
    normal), for :func:`plane_walk`.

    Attributes:
        steps: in MuJoCo's order, ``("body", v0, v1)`` — a body's offset from its parent at
            φ = 0 — and ``(kind, joint, qpos index, q₀, a, b, w0, w1, record)``: a hinge (a =
            σ = ±1, its axis along σ n) or a slide (a, b: its in-plane axis at φ = 0), w its
            offset from the body's origin at φ = 0, record: its anchor or axis is wanted.
        xhat, up, n: the plane's (orthonormal) axes in the world.
        local: (2, 3) the body frame's x̂ and up rows at φ = 0 (a point's offset from the
            body origin in the plane, at φ = 0).
        normal_body, local_n: the body origin's n component (constant: the chain moves in
            the plane) and n in the body frame.
        columns: per θ: (joint, σ of a hinge or 0.0 for a slide, on the chain, for each
            slide whether it comes before the joint in the chain).
    """

    steps: tuple
    xhat: np.ndarray
    up: np.ndarray
    n: np.ndarray
    local: np.ndarray
    normal_body: float
    local_n: np.ndarray
    columns: tuple


def plane_plan(m: mujoco.MjModel, plane: np.ndarray, n: np.ndarray, body: int,
               col_dofs: Sequence[int], slides: tuple[int, int]) -> PlanePlan | None:
    """:class:`PlanePlan` of a planar floating mapping, or None where its contact body's
    chain does not stay in the plane (to :data:`PLANE_TOL`): a ball or free joint, a hinge
    not along ±n, a slide with a component along n, n not perpendicular to up.

    Args:
        m: the MuJoCo model; plane: (2, 3) the x̂ and up rows; n: the plane normal.
        body: the contact body; col_dofs: the model dofs of θ; slides: the two slide joint ids.
    """
    xhat, up = plane[0], plane[1]
    tol = PLANE_TOL
    if abs(float(n @ up)) > tol or abs(float(n @ n) - 1.0) > tol or abs(float(up @ up) - 1.0) > tol:
        return None
    d = mujoco.MjData(m)  # the reference configuration: every hinge at φ = 0
    mujoco.mj_kinematics(m, d)
    B = np.array([xhat, up])
    chain = []
    b = body
    while b > 0:
        chain.append(b)
        b = int(m.body_parentid[b])
    chain.reverse()
    cols = [int(m.dof_jntid[v]) for v in col_dofs]
    wanted = {*cols, *slides}
    steps: list[tuple] = []
    order: dict[int, int] = {}
    sigma: dict[int, float] = {}
    for b in chain:
        Rp = d.xmat[int(m.body_parentid[b])].reshape(3, 3)
        v = B @ (Rp @ m.body_pos[b])
        if v.any():
            steps.append(("body", float(v[0]), float(v[1])))
        Rb = d.xmat[b].reshape(3, 3)
        for j in range(int(m.body_jntadr[b]), int(m.body_jntadr[b]) + int(m.body_jntnum[b])):
            kind = mdl.joint_kind(m, j)
            a = Rb @ m.jnt_axis[j]
            w = B @ (Rb @ m.jnt_pos[j])
            if kind == "hinge":
                sig = float(a @ n)
                if np.linalg.norm(a - sig * n) > tol:
                    return None
                ab = (1.0 if sig > 0 else -1.0, 0.0)
            elif kind == "slide":
                if abs(float(a @ n)) > tol:
                    return None
                u = B @ a
                ab = (float(u[0]), float(u[1]))
            else:
                return None
            qa = int(m.jnt_qposadr[j])
            order[j] = len(order)
            sigma[j] = ab[0] if kind == "hinge" else 0.0
            steps.append((kind, j, qa, float(m.qpos0[qa]), *ab, float(w[0]), float(w[1]),
                          j in wanted))
    R = d.xmat[body].reshape(3, 3)
    columns = tuple((j, sigma.get(j, 0.0), j in order,
                     tuple(j in order and order[s] < order[j] for s in slides)) for j in cols)
    return PlanePlan(tuple(steps), xhat.copy(), up.copy(), n.copy(), B @ R,
                      float(n @ d.xpos[body]), R.T @ n, columns)


def plane_walk(plan: PlanePlan, qpos: np.ndarray):
    """The chain of ``plan`` at configurations qpos (N, nq): (the contact body's position in
    the plane (x̂, up), cos φ, sin φ of its angle, {joint: anchor} of the recorded joints,
    {joint: in-plane axis} of the recorded slides), each an (N,) array or a constant where
    nothing above it moves. MuJoCo's forward kinematics restricted to the plane: a hinge
    turns the frame by σ (q − q₀) about its anchor, a slide moves it by (q − q₀) along its
    axis."""
    P0: float | np.ndarray = 0.0
    P1: float | np.ndarray = 0.0
    phi: float | np.ndarray = 0.0
    c: float | np.ndarray = 1.0
    s: float | np.ndarray = 0.0
    stale = False
    anchors: dict[int, tuple] = {}
    axes: dict[int, tuple] = {}
    for st in plan.steps:
        if st[0] == "body":
            if stale:
                c, s, stale = np.cos(phi), np.sin(phi), False
            P0, P1 = P0 + (c * st[1] - s * st[2]), P1 + (s * st[1] + c * st[2])
            continue
        kind, j, qa, q0, a, b, w0, w1, record = st
        off = bool(w0 or w1)
        if stale and (off or kind == "slide"):
            c, s, stale = np.cos(phi), np.sin(phi), False
        A0, A1 = (P0 + (c * w0 - s * w1), P1 + (s * w0 + c * w1)) if off else (P0, P1)
        if kind == "hinge":
            if record:
                anchors[j] = (A0, A1)
            phi = phi + a * (qpos[:, qa] - q0)
            stale = True
            if off:
                c, s, stale = np.cos(phi), np.sin(phi), False
                P0, P1 = A0 - (c * w0 - s * w1), A1 - (s * w0 + c * w1)
        else:
            U0, U1 = c * a - s * b, s * a + c * b
            if record:
                anchors[j], axes[j] = (A0, A1), (U0, U1)
            dq = qpos[:, qa] - q0
            P0, P1 = P0 + U0 * dq, P1 + U1 * dq
    if stale:
        c, s = np.cos(phi), np.sin(phi)
    return P0, P1, c, s, anchors, axes
