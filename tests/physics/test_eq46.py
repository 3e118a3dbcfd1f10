"""Eq. 46 off balance: T_c, Y1, Y2 against the frozen robot's own dynamics.

With every joint but the passive one moving at a prescribed constant rate u (the balancing
direction, others frozen), L — the angular momentum about the contact point — obeys, to first
order in the velocities, ``L̈ = A L + B u``: ``T_c = 1/sqrt(A)``, ``Y1 = −A/B``, ``Y2 = 1/B``
(so that ``u = Y1 L + Y2 L̈``). Two independent routes to A and B:

* a Lagrangian written here with sympy from the model's body parameters: ``L = ∂T/∂φ̇``,
  ``L̇ = ∂T/∂φ − ∂V/∂φ``, differentiated once more along the motion (a rolling foot makes T
  depend on φ, which adds ``φ̈ ∂H/∂φ`` terms off balance);
* a MuJoCo simulation (H and the bias forces from MuJoCo, integrated here by RK4 with the rolling
  constraint written out), L measured from MuJoCo's subtree momenta about the current contact
  point, L̈ by finite differences of runs started at ±ε (the O(1) gravity part cancels).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
import sympy as sp
from builders import MODELS, gains_at, problem_from

from velgain_cli.bind import build_problem

UP = np.array([0.0, 0.0, 1.0])
N_AXIS = np.array([0.0, -1.0, 0.0])  # the shipped planar models' hinge axis


def _chain(m: mujoco.MjModel, circle=None):
    """Kinetic and potential energy of a planar chain in MuJoCo's x-z plane (hinges about -y at
    each body's origin, identity frames), from the body parameters alone.

    ``circle = (rho, (bx, bz))``: the root body rolls without slipping on flat ground on a circle
    of radius rho centred at (bx, bz) in its frame; else the root hinge is fixed.
    Returns (q symbols, q̇ symbols, T, V, com (x, z)).
    """
    bodies = list(range(1, m.nbody))
    for b in bodies:
        assert m.body_parentid[b] == b - 1 and np.allclose(m.body_quat[b], [1, 0, 0, 0])
    n = len(bodies)
    q = sp.symbols(f"q0:{n}")
    qd = sp.symbols(f"qd0:{n}")
    g = 9.81

    def R(a):
        return sp.Matrix([[sp.cos(a), -sp.sin(a)], [sp.sin(a), sp.cos(a)]])

    def xz(v):
        return sp.Matrix([float(v[0]), float(v[2])])

    T, V, a = 0, 0, 0
    mc, mass = sp.Matrix([0, 0]), 0.0
    for i, b in enumerate(bodies):
        hinges = [j for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b])
                  if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
        assert len(hinges) == 1 and np.allclose(m.jnt_axis[hinges[0]], [0, -1, 0])
        assert np.allclose(m.jnt_pos[hinges[0]], 0)
        a = a + q[i]
        if i == 0:
            if circle is None:
                o = xz(m.body_pos[b])
            else:  # the circle's centre at height rho, moving back as the foot rolls forward
                rho, cb = circle
                o = sp.Matrix([-rho * q[0], rho]) - R(q[0]) * sp.Matrix(cb)
        else:
            o = o + R(a - q[i]) * xz(m.body_pos[b])
        c = o + R(a) * xz(m.body_ipos[b])
        Rq = np.zeros(9)
        mujoco.mju_quat2Mat(Rq, m.body_iquat[b])
        Rq = Rq.reshape(3, 3)
        I_n = float(N_AXIS @ Rq @ np.diag(m.body_inertia[b]) @ Rq.T @ N_AXIS)
        v = c.jacobian(q) * sp.Matrix(qd)
        ad = sum(qd[: i + 1])
        mb = float(m.body_mass[b])
        T += sp.Rational(1, 2) * mb * (v.T * v)[0] + sp.Rational(1, 2) * I_n * ad ** 2
        V += g * mb * c[1]
        mc += mb * c
        mass += mb
    return q, qd, T, V, mc / mass


def _lagrangian_model(q, qd, T, V, qv, S):
    """A, B per balancing direction (columns of S over q[1:]) at the configuration qv."""
    n = len(q)
    subs = dict(zip(q, qv))
    subs.update({x: 0.0 for x in qd})
    H = sp.hessian(T, qd)
    Hn = np.array(H.subs(subs).evalf(), dtype=float)
    Vphi = float(sp.diff(V, q[0]).subs(subs))
    Vq = np.array([float(sp.diff(V, q[0], x).subs(subs)) for x in q])
    dH = np.array([float(sp.diff(H[0, j], q[0]).subs(subs)) for j in range(n)])  # ∂H_φj/∂φ
    phidd = -Vphi / Hn[0, 0]  # at rest, the joints held
    coef = -Vq + phidd * dH  # ∂L̈/∂q̇ at q̇ = 0
    A = coef[0] / Hn[0, 0]
    B = coef[1:] @ S - A * (Hn[0, 1:] @ S)
    return A, B


def _check(ev, A, B, rel=1e-9):
    if A > 0:
        assert ev.T_c[0] == pytest.approx(1 / math.sqrt(A), rel=rel)
    else:  # the frozen robot does not topple
        assert np.isnan(ev.T_c[0])
    np.testing.assert_allclose(ev.Y1[0], -A / B, rtol=rel)
    np.testing.assert_allclose(ev.Y2[0], 1 / B, rtol=rel)


# ---- sharp point: the shipped double and triple pendulums ------------------------------------

SHARP = [("double_pendulum", [(0.3, 0.8), (-0.45, -1.2), (0.1, 2.5)]),
         ("triple_pendulum_initial", [(0.25, 0.5, -0.4), (-0.9, 1.1, 0.7)]),
         ("triple_pendulum_improved", [(0.35, 2.0, 1.0), (-0.25, -0.8, 1.9)])]


@pytest.mark.parametrize("name,configs", SHARP, ids=[s[0] for s in SHARP])
def test_sharp_point_equals_lagrangian(name, configs):
    p = build_problem(name, None)
    q, qd, T, V, com = _chain(p.model)
    for qv in configs:
        ev = gains_at(p, np.array(qv))
        A, B = _lagrangian_model(q, qd, T, V, qv, p.S)
        cz = float(com[1].subs(dict(zip(q, qv))))
        assert abs(ev.result.c[0, 0]) > 0.02  # off balance
        assert ev.T_c[0] == pytest.approx(math.sqrt(ev.H_pp[0, 0, 0] / (p.mass * 9.81 * cz)),
                                          rel=1e-12)
        _check(ev, A, B)


def test_com_below_the_contact_has_no_t_c_but_y1():
    """c_z < 0: the frozen robot hangs, T_c is undefined (status LOW_COM); Y1 = c_z/(H_pp G_v)
    is still the coefficient of L in u = Y1 L + Y2 L̈."""
    from velgain_cli import status

    p = build_problem("double_pendulum", None)
    q, qd, T, V, com = _chain(p.model)
    qv = (2.6, 0.4)
    ev = gains_at(p, np.array(qv))
    assert float(com[1].subs(dict(zip(q, qv)))) < 0
    assert np.isnan(ev.T_c[0]) and ev.status[0] & status.LOW_COM
    A, B = _lagrangian_model(q, qd, T, V, qv, p.S)
    np.testing.assert_allclose(ev.Y1[0], -A / B, rtol=1e-9)
    np.testing.assert_allclose(ev.Y2[0], 1 / B, rtol=1e-9)


# ---- rolling: the wheel pendulum and the compliant flat foot ---------------------------------


def _rolling_cases(tmp_path):
    wheel = build_problem("wheel_pendulum", None)
    # the shipped flat foot (stiffness 2000) has an equivalent radius of 2.3 m, above the CoM:
    # it does not topple; a softer ground (200) makes it 0.23 m, below the CoM
    soft = (MODELS / "flat_foot.yaml").read_text().replace("stiffness: 2000.0", "stiffness: 200.0")
    assert "200.0" in soft
    (tmp_path / "soft.yaml").write_text(soft)
    hard = build_problem(str(MODELS / "ellipse_foot.xml"), MODELS / "flat_foot.yaml")
    area = build_problem(str(MODELS / "ellipse_foot.xml"), tmp_path / "soft.yaml")
    cases = [(wheel, (0.2, (0.0, 0.0)), {"roll": 0.5, "tilt": 0.3}),
             (wheel, (0.2, (0.0, 0.0)), {"roll": -0.2, "tilt": -0.45})]
    for p in (area, hard):
        c = p.spec.contact
        rho = c.stiffness * c.foot.size[0] ** 2 / (p.mass * 9.81)  # Sec. 3, written out here
        cx, cz = c.foot.center[0], c.foot.center[2]
        cases.append((p, (rho, (cx, cz + rho)), {"roll": 0.15, "hip": 0.4}))
    return cases


def _qpos(p, values):
    return p.configuration({k: str(v) for k, v in values.items()})


def test_wheel_balanced_is_the_height_above_the_centre():
    """At balance T_c² = H_pp/(m g (c_z − ρ)): 0.342 s for the shipped wheel, not the 0.274 s
    of H_pp/(m g |c|)."""
    p = build_problem("wheel_pendulum", None)
    ev = gains_at(p, p.model.qpos0)
    m_w, m_p = 2.0, 5.0
    M = m_w + m_p
    cz = (m_w * 0.2 + m_p * 0.7) / M
    Hpp = 0.04 + 0.3 + m_w * 0.2 ** 2 + m_p * 0.7 ** 2
    assert ev.T_c[0] == pytest.approx(math.sqrt(Hpp / (M * 9.81 * (cz - 0.2))), rel=1e-12)
    assert ev.T_c[0] == pytest.approx(0.3421, abs=1e-4)


@pytest.mark.parametrize("case", range(4), ids=["wheel-a", "wheel-b", "area-soft", "area-shipped"])
def test_rolling_off_balance_equals_lagrangian(case, tmp_path):
    p, circle, values = _rolling_cases(tmp_path)[case]
    q, qd, T, V, _ = _chain(p.model, circle)
    hinge = [n for n in values]
    qv = [values[hinge[0]], values[hinge[1]]]
    ev = gains_at(p, _qpos(p, values))
    assert abs(ev.result.c[0, 0]) > 0.02
    A, B = _lagrangian_model(q, qd, T, V, qv, p.S)
    _check(ev, A, B)



#: a two-link robot on a rolling foot (radius 5 cm), written rooted at the foot and rooted at
#: the body (a planar floating base), the same bodies and inertias
FOOT_ROOTED = """<mujoco model="foot_rooted"><worldbody>
  <body name="foot">
    <joint name="x" type="slide" axis="1 0 0"/><joint name="z" type="slide" axis="0 0 1"/>
    <joint name="roll" type="hinge" axis="0 -1 0"/>
    <inertial pos="0 0 0.5" mass="1" diaginertia="0.1 0.1 0.01"/>
    <body name="body" pos="0 0 1"><joint name="hip" type="hinge" axis="0 -1 0"/>
      <inertial pos="0 0 0.5" mass="2" diaginertia="0.2 0.2 0.01"/></body>
  </body></worldbody></mujoco>"""
FOOT_ROOTED_SPEC = """schema: 1
contact: {type: rolling, joints: [x, z, roll], foot: {body: foot, shape: circle, radius: 0.05,
          center: [0, 0, 0.05]}}
"""
BASE_ROOTED = """<mujoco model="base_rooted"><worldbody>
  <body name="body" pos="0 0 1">
    <joint name="rootx" type="slide" axis="1 0 0"/><joint name="rootz" type="slide" axis="0 0 1"/>
    <joint name="rooty" type="hinge" axis="0 -1 0"/>
    <inertial pos="0 0 0.5" mass="2" diaginertia="0.2 0.2 0.01"/>
    <body name="foot"><joint name="hip" type="hinge" axis="0 -1 0"/>
      <inertial pos="0 0 -0.5" mass="1" diaginertia="0.1 0.1 0.01"/></body>
  </body></worldbody></mujoco>"""
BASE_ROOTED_SPEC = """schema: 1
floating_base: true
contact: {type: rolling, foot: {body: foot, shape: circle, radius: 0.05, center: [0, 0, -0.95]}}
"""


@pytest.mark.parametrize("roll,hip", [(0.1, 0.3), (-0.2, 0.5), (0.25, -0.4)])
def test_rolling_foot_below_a_balancing_joint_equals_lagrangian(roll, hip, tmp_path):
    """Off balance on a rolling foot, rooted at the foot or at the body: the same Y1, Y2 —
    the Lagrangian's (of the foot-rooted chain). Rooted at the body, the balancing hip lies
    between the passive coordinate and the foot, so it turns the foot and moves the contact
    point too (Y1, Y2 were off by the contact's rolling for one radian of foot rotation)."""
    foot = problem_from(FOOT_ROOTED, FOOT_ROOTED_SPEC, tmp_path, "foot")
    base = problem_from(BASE_ROOTED, BASE_ROOTED_SPEC, tmp_path, "base")
    q, qd, T, V, _ = _chain(foot.model, (0.05, (0.0, 0.05)))
    A, B = _lagrangian_model(q, qd, T, V, [roll, hip], foot.S)
    ev_f = gains_at(foot, _qpos(foot, {"roll": roll, "hip": hip}))
    # the same pose: the body turned by roll + hip, the foot by roll (hip = foot − body)
    ev_b = gains_at(base, _qpos(base, {"rooty": roll + hip, "hip": -hip}))
    assert abs(ev_b.result.c[0, 0]) > 0.02
    np.testing.assert_allclose(ev_b.result.c, ev_f.result.c, atol=1e-12)
    np.testing.assert_allclose(ev_b.result.G_v, ev_f.result.G_v, rtol=1e-10)
    _check(ev_f, A, B)
    _check(ev_b, A, B)


# ---- MuJoCo simulation ---------------------------------------------------------------------


class _Frozen:
    """The model with its actuated joints moving at a prescribed rate and the passive hinge
    free, integrated by RK4; H and the bias forces are MuJoCo's. θ = (φ, q_a) maps to the model
    by ``q(θ)`` (a rolling circle of radius rho centred at cb in the root frame sets the root's
    slides: exact, not linearised)."""

    def __init__(self, p, q0, circle=None):
        self.m = p.model
        self.d = mujoco.MjData(self.m)
        self.q0 = q0.copy()
        self.root = p.root
        self.circle = circle
        m = self.m
        if circle is None:
            self.phi = int(m.jnt_qposadr[m.joint(p.contact_joints[0]).id])
            self.slides = None
        else:
            names = p.contact_joints
            self.phi = int(m.jnt_qposadr[m.joint(names[2]).id])
            self.slides = (int(m.jnt_qposadr[m.joint(names[0]).id]),
                           int(m.jnt_qposadr[m.joint(names[1]).id]))
        self.act = [int(m.jnt_qposadr[m.joint(j).id]) for j in p.actuated_names]
        assert m.nq == m.nv

    def _slides(self, phi):
        """Slide positions and their first and second derivatives in φ."""
        rho, (bx, bz) = self.circle
        c, s = math.cos(phi), math.sin(phi)
        x = -rho * phi - (c * bx - s * bz)
        z = rho - (s * bx + c * bz)
        dx, dz = -rho + (s * bx + c * bz), -(c * bx - s * bz)
        ddx, ddz = (c * bx - s * bz), (s * bx + c * bz)
        return (x, z), (dx, dz), (ddx, ddz)

    def state(self, phi, qa, phid, qad):
        q = self.q0.copy()
        v = np.zeros(self.m.nv)
        q[self.phi], v[self.phi] = phi, phid
        q[self.act], v[self.act] = qa, qad
        gam = np.zeros(self.m.nv)
        G = np.zeros(self.m.nv)
        G[self.phi] = 1.0
        if self.slides is not None:
            pos, dpos, ddpos = self._slides(phi)
            body_z = float(self.m.body_pos[self.root][2])
            for k, i in enumerate(self.slides):
                q[i] = pos[k] - (body_z if k == 1 else 0.0)
                v[i] = dpos[k] * phid
                G[i] = dpos[k]
                gam[i] = ddpos[k] * phid ** 2
        return q, v, G, gam

    def phidd(self, phi, qa, phid, qad):
        q, v, G, gam = self.state(phi, qa, phid, qad)
        m, d = self.m, self.d
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        # G^T (M (G φ̈ + γ) + bias) = 0: the passive row, actuated accelerations zero
        return -(G @ (M @ gam + d.qfrc_bias)) / (G @ M @ G)

    def momentum(self, phi, qa, phid, qad):
        """L about the contact point (n-component), from MuJoCo's subtree momenta."""
        q, v, _, _ = self.state(phi, qa, phid, qad)
        m, d = self.m, self.d
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        r = self.root
        if self.circle is None:
            P = d.xanchor[m.body_jntadr[r]]
        else:
            rho, (bx, bz) = self.circle
            centre = d.xpos[r] + d.xmat[r].reshape(3, 3) @ np.array([bx, 0.0, bz])
            P = centre - rho * UP
        mass = m.body_subtreemass[r]
        L = d.subtree_angmom[r] + mass * np.cross(d.subtree_com[r] - P, d.subtree_linvel[r])
        return float(N_AXIS @ L)

    def run(self, phid0, qad, t, dt=1e-3):
        """L(t) from φ(0) = φ0 with φ̇(0) = phid0, the joints at the prescribed rate qad."""
        phi0 = float(self.q0[self.phi])
        qa0 = self.q0[self.act].copy()
        y = np.array([phi0, phid0])
        steps = int(round(abs(t) / dt))
        h = math.copysign(dt, t) if steps else 0.0
        s = 0.0

        def f(s_, y_):
            return np.array([y_[1], self.phidd(y_[0], qa0 + qad * s_, y_[1], qad)])

        for _ in range(steps):
            k1 = f(s, y)
            k2 = f(s + h / 2, y + h / 2 * k1)
            k3 = f(s + h / 2, y + h / 2 * k2)
            k4 = f(s + h, y + h * k3)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            s += h
        return self.momentum(y[0], qa0 + qad * s, y[1], qad)

    def L_and_Ldd(self, phid0, qad, h=2e-3):
        """L(0) and L̈(0) of the part linear in the velocities: runs at ±(φ̇0, q̇_a)."""
        def D(t):
            return (self.run(phid0, qad, t) - self.run(-phid0, -qad, t)) / 2
        f = {k: D(k * h) for k in (-2, -1, 0, 1, 2)}
        Ldd = (-f[2] + 16 * f[1] - 30 * f[0] + 16 * f[-1] - f[-2]) / (12 * h * h)
        return f[0], Ldd


def _simulated(p, q0, circle, eps=1e-4):
    """A, B per balancing direction from the simulation."""
    sim = _Frozen(p, q0, circle)
    L, Ldd = sim.L_and_Ldd(eps, np.zeros(len(sim.act)))
    A = Ldd / L
    B = []
    for k in range(p.S.shape[1]):
        L, Ldd = sim.L_and_Ldd(0.0, eps * p.S[:, k])
        B.append((Ldd - A * L) / eps)
    return A, np.array(B)


SIM = [("double_pendulum", None, {"q1": 0.3, "q2": 0.8}),
       ("triple_pendulum_improved", None, {"q1": 0.35, "q2": 2.0, "q3": 1.0}),
       ("wheel_pendulum", (0.2, (0.0, 0.0)), {"roll": 0.5, "tilt": 0.3})]


@pytest.mark.parametrize("name,circle,values", SIM, ids=[s[0] for s in SIM])
def test_simulated_frozen_robot_obeys_eq46(name, circle, values):
    """u = Y1 L + Y2 L̈ measured off balance in MuJoCo (sharp point: exact; rolling: first
    order, the runs at ±ε cancel the even orders)."""
    p = build_problem(name, None)
    q0 = _qpos(p, values)
    ev = gains_at(p, q0)
    q0 = ev.qpos[0]  # the rolling foot's slides as the mapping places them
    A, B = _simulated(p, q0, circle)
    _check(ev, A, B, rel=1e-7)
    # the measured relation itself, for one direction
    sim = _Frozen(p, q0, circle)
    u = 1e-4
    L, Ldd = sim.L_and_Ldd(0.7e-4, u * p.S[:, 0])
    assert ev.Y1[0, 0] * L + ev.Y2[0, 0] * Ldd == pytest.approx(u, rel=1e-7)


@pytest.mark.parametrize("gains", ["G_omega", "G_omega,G_v,Y1,Y2"])
def test_a_stiff_sole_that_stands_is_flagged_whatever_gains_are_asked(gains):
    """A compliant sole whose equivalent radius ρ = K l²/(m g) (Sec. 3, written out here)
    passes the CoM's height above the sole stands: the frozen robot does not topple, and
    the point has status 16 — also for a sweep that asks for G_omega alone (it had status 0
    there, with gains growing with ρ and nothing said). At balance (c_x = 0, hip at 0 puts
    the CoM 1.6 cm off the sole centre: first order, so compared where it is not close) the
    bit is h = c_z − ρ ≤ 0."""
    import velgain_cli as vg

    p = vg.load("ellipse_foot", MODELS / "flat_foot.yaml")
    c = p.spec.contact
    stiff = np.array([100.0, 1000.0, 2000.0, 1e4, 1e5, 1e6])
    status = []
    for K in stiff:  # (a sweep from K to a hair above it: a range needs two points)
        r = vg.sweep(p, f"stiffness={K}:{K * (1 + 1e-9)}:2", gains=gains)
        status.append(int(r.grid.fields[("status", "")][0]))
    ev = gains_at(p, p.configuration({}))
    cz = float(ev.result.c[0, 2]) - c.foot.center[2]  # the CoM above the sole
    rho = stiff * c.foot.size[0] ** 2 / (p.mass * 9.81)
    for K, r, st in zip(stiff, rho, status):
        if abs(cz - r) > 0.05 * cz:  # away from the threshold (first-order terms aside)
            assert bool(st & 16) == (cz - r <= 0), (K, r, cz, st)
    assert (status[0] & 16) == 0 and status[-1] & 16
