"""``velgain verify``: the computed gains against a simulated impulse in MuJoCo.

For each actuated joint: a copy of the model with gravity, contacts and passive forces off, the
other actuated and spinning joints held by joint equality constraints, and — for a rolling foot
— the slides tied to the roll angle by the rolling constraint linearised at the configuration
(q̇_x = X q̇_roll, q̇_z = Y q̇_roll: exact for the velocity step; a planar floating base's
slides, which follow several joints, by fixed tendons held constant). One Euler step of length dt
with a torque P/dt on the joint is an impulse P (the joint's own inertia times 1 rad/s, so a
1e-12 kg robot steps as a 1e12 kg one does: :func:`impulse_scale`); the velocity step of the
joint and of the CoM (relative to the contact point) give measured G_v and G_omega.
A rolling ball or ellipsoid, which no joint equality can tie to its slides, rolls on a plane
through a real MuJoCo contact (elliptic cone, friction 1e4, no-slip solver) preloaded by
gravity; a small impulse keeps it loaded, and a step without torque is subtracted. A floating
base is held at its contact point(s) by connect equalities.
MuJoCo's constraints are soft; with the regularisation shrunk (see :func:`_sim_model`) the
held joints and the rolling constraint yield by ~1e-12 of the step.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from velgain_cli.dynamics import PointDynamics
from velgain_cli.errors import ModelError
from velgain_cli.evaluate import checked_qpos, evaluate
from velgain_cli.gainmath import velocity_gains
from velgain_cli.grid.limits import warn_limits
from velgain_cli.mapping import add_connect, add_joint_tie, add_linear_tie, sim_options
from velgain_cli.model import joint_dofs, joint_id, joint_qpos
from velgain_cli.problem import Problem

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
    B = mujoco.mjtDisableBit
    sim_options(spec, dt, B.mjDSBL_GRAVITY)
    m0 = problem.model
    solref = [2 * dt, 1.0]
    solimp = [0.99999, 0.99999, 0.001, 0.5, 2.0]

    for name in hold:
        add_joint_tie(spec, (name, None, float(q[joint_qpos(m0, joint_id(m0, name))[0]]), 0.0),
                      solref, solimp)
    sc = problem.mapping.sim_constraints(m0, q)
    for tie in sc.joint_ties:  # e.g. a rolling foot's slides following the roll
        add_joint_tie(spec, tie, solref, solimp)
    for k, terms in enumerate(sc.linear_ties):  # Σ c_j q_j held: a fixed tendon kept constant
        held = sum(float(c) * float(q[joint_qpos(m0, joint_id(m0, j))[0]]) for j, c in terms)
        add_linear_tie(spec, f"velgain_tie{k}", terms, solref, solimp, data0=held)
    for body, pt in sc.points:  # e.g. a floating base's contact point(s) held to the world
        add_connect(spec, body, pt, solref, solimp)
    if sc.rolling_ellipsoid is not None:  # a real plane contact under a rolling ball
        foot_name, size, center = sc.rolling_ellipsoid
        spec.option.gravity = [0.0, 0.0, -9.81]  # preload; subtracted by a run without torque
        spec.option.disableflags &= ~int(B.mjDSBL_CONTACT) & ~int(B.mjDSBL_GRAVITY)
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.noslip_iterations = 100
        spec.option.iterations, spec.option.tolerance = 1000, 1e-15  # a converged contact impulse
        spec.option.noslip_tolerance = 1e-15
        for g in spec.geoms:
            g.contype, g.conaffinity = 0, 0
        g = spec.body(foot_name).add_geom()
        g.type = mujoco.mjtGeom.mjGEOM_ELLIPSOID
        g.size = size
        g.pos = center
        g.mass, g.density = 0.0, 0.0
        plane = spec.worldbody.add_geom()
        plane.type = mujoco.mjtGeom.mjGEOM_PLANE
        plane.size = [10.0, 10.0, 0.1]
        for gg in (g, plane):
            gg.contype, gg.conaffinity, gg.condim = 1, 1, 3
            gg.friction = [1e4, 0.0, 0.0]
            gg.margin = 1e-3
            gg.solref, gg.solimp = solref, solimp
    if sc.pendulum is not None:  # a stance: the torso on a virtual double pendulum
        _add_pendulum(spec, sc.pendulum, problem.mass, solref, solimp)
    for body in sc.welds:  # a flat foot held in six freedoms: to the pendulum's first body,
        e = spec.add_equality()  # which rocks about the foot line with θ1 (else the world)
        e.type = mujoco.mjtEq.mjEQ_WELD
        e.objtype = mujoco.mjtObj.mjOBJ_BODY
        e.name1 = body
        if sc.pendulum is not None:
            e.name2 = "velgain_theta1"
        e.data[10] = 1.0  # torquescale
        e.solref = solref
        e.solimp = solimp
    m = spec.compile()
    if sc.points or sc.welds or sc.pendulum is not None:
        d = mujoco.MjData(m)
        d.qpos[:] = pad_qpos(m, q)
        mujoco.mj_kinematics(m, d)
        connects = [i for i in range(m.neq) if m.eq_type[i] == mujoco.mjtEq.mjEQ_CONNECT]
        for i, (body, pt) in zip(connects, sc.points):  # each point's anchor where it is now
            b = m.body(body).id
            m.eq_data[i, 3:6] = d.xpos[b] + d.xmat[b].reshape(3, 3) @ np.asarray(pt, float)
        for i in range(m.neq):  # a weld: body2 held at its present pose relative to body1
            if m.eq_type[i] == mujoco.mjtEq.mjEQ_WELD:
                b1, b2 = int(m.eq_obj1id[i]), int(m.eq_obj2id[i])
                R1 = d.xmat[b1].reshape(3, 3)
                m.eq_data[i, :3] = 0.0  # anchor: body2's origin (in body2's frame) ...
                m.eq_data[i, 3:6] = R1.T @ (d.xpos[b2] - d.xpos[b1])  # ... in body1's frame
                quat = np.zeros(4)
                mujoco.mju_mat2Quat(quat, (R1.T @ d.xmat[b2].reshape(3, 3)).ravel())
                m.eq_data[i, 6:10] = quat  # body2's orientation in body1's frame
    # MuJoCo regularises each constraint by R = (1-d)/d times an approximation of its inverse
    # inertia built from these weights, with d capped at 0.9999; shrinking the weights makes the
    # held joints and the rolling constraint rigid to ~1e-12 of the step instead of ~1e-3, and
    # the solver is run to convergence (its default tolerance 1e-8 stops ~1e-4 short on a
    # floating base with a dozen held joints).
    # A real rolling contact is solved best a little softer (1e-6: its impulse converges to
    # ~1e-8 of the step; 1e-12 leaves the contact problem ill-conditioned, errors ~1e-3).
    rolling = sc.rolling_ellipsoid is not None
    m.dof_invweight0[:] *= 1e-6 if rolling else 1e-12
    m.body_invweight0[:] *= 1e-6 if rolling else 1e-12
    # the linear ties' tendons (see SimConstraints): 1e-9, not 1e-12 — at 1e-12 the solver's line
    # search stalls on a planar floating base's ties (1e-2 off); 1e-9 leaves them rigid to ~1e-12
    m.tendon_invweight0[:] *= 1e-9
    m.opt.tolerance = 1e-15 if rolling else 1e-12
    return m


#: Mass of each virtual pendulum body, relative to the robot's (small enough not to matter,
#: large enough for a well-conditioned solve).
PENDULUM_MASS = 1e-8


def _add_pendulum(spec: mujoco.MjSpec, pendulum: tuple[np.ndarray, np.ndarray, np.ndarray, str],
                  mass: float, solref: list[float], solimp: list[float]) -> None:
    """A stance's virtual double pendulum under the world: hinge ``theta1`` about the foot line
    through the foot point, carrying hinge ``theta2`` about the parallel hip line through the
    hip point, the torso welded to the second body (its relative pose is set after compiling).
    Both bodies have a tiny mass and inertia."""
    axis, foot, hip, torso = pendulum
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    mv = PENDULUM_MASS * mass
    b1 = spec.worldbody.add_body()
    b1.name, b1.pos = "velgain_theta1", np.asarray(foot, float)
    b2 = b1.add_body()
    b2.name, b2.pos = "velgain_theta2", np.asarray(hip, float) - np.asarray(foot, float)
    for b, jn in ((b1, "theta1"), (b2, "theta2")):
        b.mass = mv
        b.inertia = [mv * 1e-2] * 3
        b.explicitinertial = True
        j = b.add_joint()
        j.name, j.type, j.axis = jn, mujoco.mjtJoint.mjJNT_HINGE, axis
    e = spec.add_equality()
    e.type = mujoco.mjtEq.mjEQ_WELD
    e.objtype = mujoco.mjtObj.mjOBJ_BODY
    e.name1, e.name2 = "velgain_theta2", torso
    e.data[10] = 1.0  # torquescale
    e.solref, e.solimp = solref, solimp


def pad_qpos(m: mujoco.MjModel, q: np.ndarray) -> np.ndarray:
    """The robot's qpos padded to a simulation model with joints added after the robot's (the
    virtual pendulum's hinges, at 0)."""
    if len(q) == m.nq:
        return q
    out = np.zeros(m.nq)
    out[:len(q)] = q
    return out


def _step(m, q, dof, torque) -> np.ndarray:
    """The velocities after one step with ``torque`` on ``dof``, solved to convergence.

    MuJoCo's Newton solver, on the near-rigid constraints of :func:`_sim_model`, can stall on a
    light robot (a 0.7 kg double pendulum on a floating base: its Hessian mixes inertias of
    1e-5 kg m² with constraint stiffnesses ~1e20) and stop at its iteration limit far from the
    solution, the held joints and contact points satisfied but the free motion wrong by up to
    ~50×. A step whose solver used every iteration is taken again with the conjugate-gradient
    solver, which converges on those in a few iterations; if that does not converge either, the
    simulation is refused rather than compared."""
    first = int(m.opt.solver)
    name = m.joint(int(m.dof_jntid[dof])).name
    for solver in dict.fromkeys((first, int(mujoco.mjtSolver.mjSOL_CG))):
        m.opt.solver = solver
        said: list[str] = []  # MuJoCo's warnings (a NaN step), said in the error instead
        previous = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(said.append)
        try:
            d = mujoco.MjData(m)
            d.qpos[:] = pad_qpos(m, q)
            mujoco.mj_forward(m, d)
            d.qfrc_applied[dof] = torque
            mujoco.mj_step(m, d)
        finally:
            m.opt.solver = first
            mujoco.set_mju_user_warning(previous)
        if said or not np.all(np.isfinite(d.qvel)):
            why = " ".join(said[0].split())[:160] if said else "a velocity is not finite"
            raise ModelError(
                f"verify: joint '{name}': the simulated step is not finite (MuJoCo: {why}): no "
                "simulated impulse to compare the gains with (a model whose masses or inertias "
                "span too many orders of magnitude for MuJoCo's solver)")
        islands = max(int(d.nisland), 1)
        if int(np.max(d.solver_niter[:islands])) < int(m.opt.iterations) or not d.nefc:
            return d.qvel.copy()
    raise ModelError(
        f"verify: joint '{name}': MuJoCo's constraint solver "
        f"did not converge in {int(m.opt.iterations)} iterations (Newton, then CG): no "
        "simulated impulse to compare the gains with")


def impulse_scale(problem: Problem, q: np.ndarray, name: str, preloaded: bool,
                  c: np.ndarray) -> float:
    """The factor of a mapping's impulse [N m s] for this robot, so the velocity step is about
    1 rad/s (1 m/s) on a 1e-12 kg robot as on a 1e12 kg one, not 1e12 rad/s: the joint's own
    inertia H_jj [kg m² or kg] in the robot's model at ``q``; for a joint the simulation adds
    (a stance's virtual hinge, which carries the welded robot) the robot's mass times |c|²; for
    a contact preloaded by gravity the robot's mass [kg] (the impulse stays the same fraction of
    the preload m g dt). The gains are per unit velocity step, so the factor changes no gain."""
    if preloaded:
        return float(problem.mass)
    m0 = problem.model
    jid = mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_JOINT, name)
    if jid < 0:
        h = float(problem.mass) * float(np.dot(c, c))
    else:
        d = mujoco.MjData(m0)
        d.qpos[:] = q
        mujoco.mj_forward(m0, d)
        M = np.zeros((m0.nv, m0.nv))
        mujoco.mj_fullM(m0, d, M)
        dof = int(m0.jnt_dofadr[jid])
        h = float(M[dof, dof])
    return h if np.isfinite(h) and h > 0 else 1.0


def verify(problem: Problem, qpos: np.ndarray, dt: float = DT) -> list[Check]:
    """Compare simulated and computed G_v, G_omega for every actuated joint at ``qpos``."""
    qpos = checked_qpos(problem, qpos, many=False)
    warn_limits(problem.model, qpos)
    ev = evaluate(problem, qpos[None, :], method="jacobian")
    q = ev.qpos[0]
    m0 = problem.model
    mr = problem.mapping.apply(q[None, :])
    out = []
    from velgain_cli.dynamics import subtree_joints
    from velgain_cli.model import joint_kind

    jids, _, _ = subtree_joints(m0, problem.root)
    free = set(problem.contact_joints) | set(problem.mapping.dependent) | \
        set(problem.actuated_names)
    locked = [m0.joint(j).name for j in jids if joint_kind(m0, j) in ("hinge", "slide")
              and m0.joint(j).name not in free]  # held rigid by the analysis too
    for k, name in enumerate(problem.actuated_names):
        hold = [j for j in problem.actuated_names if j != name] + locked
        m = _sim_model(problem, q, hold, dt)
        dof = int(joint_dofs(m, joint_id(m, name))[0])
        # a rolling ball's contact must stay loaded and within friction: a small impulse, and
        # the gravity-only step subtracted
        sc = problem.mapping.sim_constraints(m0, q)
        impulse = sc.impulse * impulse_scale(problem, q, name, sc.subtract_unforced,
                                             problem.frame.relative(ev.result.c[0]))
        v = _step(m, q, dof, impulse / dt)
        if sc.subtract_unforced:
            v = v - _step(m, q, dof, 0.0)
        dc = PointDynamics(m, problem.root).com_velocity(pad_qpos(m, q), v)
        if mr.contact_rate is not None:  # the contact point's own motion (Eqs. 40, 44)
            wp = problem.mapping.passive_velocity(m0, q, v)
            dc -= mr.contact_rate[0, :, :len(wp)] @ wp
        # per unit step of the direction (from the contact outward: a joint whose axis is
        # written against n, or whose child is nearer the contact, is −1 per unit of its q)
        sign = float(problem.sign[k])
        dc /= v[dof] * sign
        c = ev.result.c[0]
        gv, gw, _ = velocity_gains(problem.frame.relative(c)[None], dc[None, :, None],
                                   problem.frame)
        for gain, sim, comp in (("G_v", gv[0, 0], ev.result.G_v[0, k]),
                                ("G_omega", gw[0, 0], ev.result.G_omega[0, k])):
            comp, sim = np.atleast_1d(comp), np.atleast_1d(sim)
            scale = max(float(np.linalg.norm(comp)), 1e-6)
            out.append(Check(name, gain, comp, sim, float(np.linalg.norm(sim - comp)) / scale))
    return out
