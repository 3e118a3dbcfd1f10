"""``velgain verify``: the computed gains against a simulated impulse in MuJoCo.

For each actuated joint: a copy of the model with gravity, contacts and passive forces off, the
other actuated and spinning joints held by joint equality constraints, and — for a rolling foot
— the slides tied to the roll angle by the rolling constraint linearised at the configuration
(q̇_x = X q̇_roll, q̇_z = Y q̇_roll: exact for the velocity step). One Euler step of length dt
with a torque 1/dt on the joint is an impulse of 1 N m s; the velocity step of the joint and of
the CoM (relative to the contact point) give measured G_v and G_omega.
MuJoCo's constraints are soft; with the regularisation shrunk (see :func:`_sim_model`) the
held joints and the rolling constraint yield by ~1e-9 of the step.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from .evaluate import evaluate
from .model import joint_dofs, joint_id, joint_qpos
from .problem import Problem

DT = 1e-5


@dataclass(frozen=True)
class Check:
    joint: str
    gain: str
    computed: np.ndarray
    simulated: np.ndarray
    rel: float


def _sim_model(problem: Problem, q: np.ndarray, hold: list[str], dt: float):
    spec = problem.loaded.spec.copy()
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    spec.option.timestep = dt
    B = mujoco.mjtDisableBit
    for flag in (B.mjDSBL_CONTACT, B.mjDSBL_SPRING, B.mjDSBL_DAMPER, B.mjDSBL_LIMIT,
                 B.mjDSBL_FRICTIONLOSS, B.mjDSBL_ACTUATION, B.mjDSBL_GRAVITY):
        spec.option.disableflags |= int(flag)
    m0 = problem.model
    solref = [2 * dt, 1.0]
    solimp = [0.99999, 0.99999, 0.001, 0.5, 2.0]

    def tie(j1: str, j2: str | None, a0: float, a1: float) -> None:
        e = spec.add_equality()
        e.type = mujoco.mjtEq.mjEQ_JOINT
        e.name1 = j1
        if j2:
            e.name2 = j2
        e.data[:5] = [a0, a1, 0.0, 0.0, 0.0]
        e.solref = solref
        e.solimp = solimp

    for name in hold:
        tie(name, None, float(q[joint_qpos(m0, joint_id(m0, name))[0]]), 0.0)
    mp = problem.mapping
    if hasattr(mp, "contact_kinematics"):  # rolling foot: the slides follow the roll angle
        qq, _, X, Y, _, _ = mp.contact_kinematics(q)
        roll = m0.joint(mp.roll).name
        r0 = float(qq[m0.jnt_qposadr[mp.roll]])
        for jid, rate in ((mp.jx, X), (mp.jz, Y)):
            q0 = float(qq[m0.jnt_qposadr[jid]])
            tie(m0.joint(jid).name, roll, q0 - rate * r0, rate)
    m = spec.compile()
    # MuJoCo regularises each constraint by R = (1-d)/d times an approximation of its inverse
    # inertia built from these weights, with d capped at 0.9999; shrinking the weights makes the
    # held joints and the rolling constraint rigid to ~1e-9 instead of ~1e-3.
    m.dof_invweight0[:] *= 1e-6
    m.body_invweight0[:] *= 1e-6
    return m


def verify(problem: Problem, qpos: np.ndarray, dt: float = DT) -> list[Check]:
    """Compare simulated and computed G_v, G_omega for every actuated joint at ``qpos``."""
    from .errors import InputError
    from .mappings import PointContact
    from .mappings.rolling import Rolling2D

    if not isinstance(problem.mapping, (PointContact, Rolling2D)):
        raise InputError(
            f"verify: {type(problem.mapping).__name__} contacts cannot be simulated exactly: "
            "MuJoCo has no joint equality tying slides to a ball joint's rotation (3-D rolling) "
            "and enforces a floating-base contact only through soft contacts; verify supports "
            "sharp point, knife-edge and planar rolling contacts")
    ev = evaluate(problem, qpos[None, :], method="jacobian")
    q = ev.qpos[0]
    m0 = problem.model
    mr = problem.mapping.apply(q[None, :])
    out = []
    for k, name in enumerate(problem.actuated_names):
        hold = [j for j in problem.actuated_names if j != name] + list(problem.spec.spinning)
        m = _sim_model(problem, q, hold, dt)
        d = mujoco.MjData(m)
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        dof = int(joint_dofs(m, joint_id(m, name))[0])
        d.qfrc_applied[dof] = 1.0 / dt
        mujoco.mj_step(m, d)
        v = d.qvel.copy()
        s = mujoco.MjData(m)
        s.qpos[:] = q
        s.qvel[:] = v
        mujoco.mj_kinematics(m, s)
        mujoco.mj_comPos(m, s)
        mujoco.mj_comVel(m, s)
        mujoco.mj_subtreeVel(m, s)
        dc = s.subtree_linvel[problem.root].copy()
        if mr.contact_rate is not None:  # the contact point's own motion (Eq. 40)
            roll_dof = int(m0.jnt_dofadr[problem.mapping.roll])
            dc -= mr.contact_rate[0, :, 0] * v[roll_dof]
        dc /= v[dof]
        from .gains import velocity_gains

        c = ev.result.c[0]
        gv, gw, _ = velocity_gains(problem.frame.relative(c)[None], dc[None, :, None],
                                   problem.frame)
        for gain, sim, comp in (("G_v", gv[0, 0], ev.result.G_v[0, k]),
                                ("G_omega", gw[0, 0], ev.result.G_omega[0, k])):
            comp, sim = np.atleast_1d(comp), np.atleast_1d(sim)
            scale = max(float(np.linalg.norm(comp)), 1e-6)
            out.append(Check(name, gain, comp, sim, float(np.linalg.norm(sim - comp)) / scale))
    return out
