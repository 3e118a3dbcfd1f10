"""Batched mappings and evaluation equal point-by-point results on every mapping.

Each batched ``Mapping.apply`` is checked against a per-point reference written here from
MuJoCo's own calls (``mj_jac``, ``mj_jacBody``, one ``mj_kinematics`` per point), and the
batched (augmented) gains against the per-point (Jacobian) gains of single configurations.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from builders import (
    MODELS,
    TALOS_HEEL,
    TALOS_LEG,
    TALOS_TOE,
    hopper_xml,
    quad_problem,
    random_configurations,
    sole_leg_xml,
)

from velgain_cli.bind import bind, build_problem
from velgain_cli.evaluate import evaluate
from velgain_cli.model import load_model
from velgain_cli.spec import parse_spec
from velgain_cli.status import CONTACT_TILTED

TOL = 1e-12


def _close(a, b, tol=TOL):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape
    assert np.array_equal(np.isnan(a), np.isnan(b))
    ok = ~np.isnan(a)
    scale = max(1.0, float(np.abs(b[ok]).max())) if ok.any() else 1.0
    assert np.abs(a[ok] - b[ok]).max(initial=0.0) <= tol * scale


def _gains_match(p, q):
    """Batched augmented gains = per-point Jacobian gains, one configuration at a time."""
    batched = evaluate(p, q, method="augmented")
    for i in range(len(q)):
        one = evaluate(p, q[i:i + 1], method="jacobian")
        for f in ("G_v", "G_omega", "G_m", "G_o", "c"):
            _close(getattr(batched.result, f)[i], getattr(one.result, f)[0], 1e-11)
        assert batched.status[i] == one.status[0]


# ---- per-point references ---------------------------------------------------------------------


def _floating_reference(mp, q):
    """The floating contact point by point: the mapping's own pose (placement, and the turns
    of a line contact or of level/balanced, :meth:`FloatingContact.pose`), then mj_jac at that
    configuration and the 6×6 base solve; a contact point that moves over the foot (a sole)
    from the mapping's per-point ``_local`` with its rate (Eq. 44). Returns (qpos, G, contact
    rate or None, status)."""
    m, d = mp.model, mujoco.MjData(mp.model)
    npass = len(mp.passive)
    N, k = len(q), npass + len(mp.rows_a)
    G = np.zeros((N, mp.nr, k))
    P = None
    status = np.zeros(N, np.uint8)
    out = q.copy()
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    for i in range(N):
        out[i] = mp.pose(q[i])
        status[i] = CONTACT_TILTED if mp.tilted(out[i]) else 0
        d.qpos[:] = out[i]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        R = d.xmat[mp.body].reshape(3, 3)
        p_b, Js = mp._local(R)
        mujoco.mj_jac(m, d, jp, jr, d.xpos[mp.body] + R @ p_b, mp.body)
        JC = np.vstack([jr, jp])
        Jb = JC[:, mp.base_dofs]
        B = mp.axis(out[i])[:, None] if mp.line else np.eye(3)
        for c in range(npass):
            G[i, mp.base_rows, c] = np.linalg.solve(Jb, np.concatenate([B[:, c], np.zeros(3)]))
        for c, (row, dof) in enumerate(zip(mp.rows_a, mp.act_dofs), start=npass):
            G[i, mp.base_rows, c] = -np.linalg.solve(Jb, JC[:, dof])
            G[i, row, c] = 1.0
        if Js is not None:
            P = np.zeros((N, 3, k)) if P is None else P
            d_b = R.T @ (-mp.up)
            for c in range(npass):
                P[i, :, c] = R @ (Js @ (-np.cross(R.T @ B[:, c], d_b)))
    return out, G, P, status


def _floating_match(p, q, gains: int = 4):
    """Batched apply = the per-point reference (and the gains, batched = per point)."""
    mr = p.mapping.apply(q)
    out, G, P, status = _floating_reference(p.mapping, q)
    _close(mr.qpos, out)
    _close(mr.G, G)
    assert (mr.contact_rate is None) == (P is None)
    if P is not None:
        _close(mr.contact_rate, P)
    np.testing.assert_array_equal(np.zeros(len(q), np.uint8) if mr.status is None
                                  else mr.status, status)
    _gains_match(p, q[:gains])
    return mr


def _rolling3d_reference(mp, q):
    m, d = mp.model, mujoco.MjData(mp.model)
    N, k = len(q), 3 + len(mp.rows_a)
    G, P, contact, out = np.zeros((N, mp.nr, k)), np.zeros((N, 3, k)), np.zeros((N, 3)), q.copy()
    for i in range(N):
        out[i, mp.lin_qadr] = 0.0
        d.qpos[:] = out[i]
        mujoco.mj_kinematics(m, d)
        R = d.xmat[mp.foot].reshape(3, 3)
        d_b = R.T @ (-mp.up)
        s = math.sqrt(float(d_b @ (mp.A2 * d_b)))
        Js = np.diag(mp.A2) / s - np.outer(mp.A2 * d_b, mp.A2 * d_b) / s**3
        cw = d.xpos[mp.foot] + R @ (mp.center + mp.A2 * d_b / s)
        h = float(cw @ mp.up)
        out[i, mp.lin_qadr[2]] = -h
        cw = cw - h * mp.up
        a = d.xanchor[mp.ball] - h * mp.up
        Rb = d.xmat[int(m.jnt_bodyid[mp.ball])].reshape(3, 3)
        contact[i] = cw
        for j in range(3):
            w = Rb[:, j]
            G[i, mp.rows_lin, j] = -np.cross(w, cw - a)
            G[i, mp.rows_rot[j], j] = 1.0
            P[i, :, j] = R @ (Js @ (-np.cross(R.T @ w, d_b)))
        for c, r in enumerate(mp.rows_a, start=3):
            G[i, r, c] = 1.0
    return out, G, contact, P


# ---- the mappings -----------------------------------------------------------------------------


def _free(tmp_path, name, old, new):
    xml = (MODELS / f"{name}.xml").read_text()
    assert old in xml
    (tmp_path / "free.xml").write_text(xml.replace(old, new))
    return load_model(tmp_path / "free.xml")


def test_floating_point_batched_equals_mj_jac(tmp_path):
    lm = _free(tmp_path, "spatial_double_pendulum", '<joint name="contact" type="ball"/>',
               '<freejoint name="root"/>')
    p = bind(lm, parse_spec("contact: {type: point, body: link1, point: [0.01, -0.02, 0.03]}\n"
                            "actuated: [hx, hy]\n"))
    _floating_match(p, random_configurations(p, 40), 6)


def test_floating_line_batched_equals_mj_jac(tmp_path):
    lm = _free(tmp_path, "double_pendulum", '<joint name="q1" type="hinge" axis="0 -1 0"/>',
               '<freejoint name="root"/>')
    p = bind(lm, parse_spec("contact: {type: line, points: [[link1, [0, 0.01, 0]], "
                            "[link1, [0, -0.01, 0]]]}\nactuated: [q2]\n"))
    _floating_match(p, random_configurations(p, 40, seed=1), 6)


def test_floating_hyq_batched_equals_mj_jac(tmp_path):
    """18 dofs, a slide-free leg chain: the foot's Jacobian columns and the 6×6 base solve."""
    import warnings

    from velgain_cli.model import ModelWarning, hyq_urdf

    spec = parse_spec("floating_base: true\ncontact: {type: point, body: rf_foot, point: [0, 0, 0]}\n"
                      "actuated: [rf_haa_joint, rf_kfe_joint, lf_hfe_joint]\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ModelWarning)
        p = bind(load_model(hyq_urdf(), floating_base=True), spec)
    _floating_match(p, random_configurations(p, 30, seed=2))


@pytest.mark.parametrize("name,spec", [
    ("wheel_pendulum", None), ("ellipse_foot", None),
    ("ellipse_foot", MODELS / "flat_foot.yaml"),
])
def test_planar_rolling_batched_equals_scalar_path(name, spec):
    p = build_problem(name, spec)
    q = random_configurations(p, 50, seed=3, spread=1.2)
    mr = p.mapping.apply(q)
    for i in range(len(q)):
        qq, cw, X, Y, rate, _ = p.mapping.contact_kinematics(q[i])
        _close(mr.qpos[i], qq)
        _close(mr.contact[i], cw)
        _close(mr.G[i, p.mapping.row_x, 0], X)
        _close(mr.G[i, p.mapping.row_z, 0], Y)
        _close(mr.contact_rate[i, :, 0], rate * p.mapping.xhat)
    _gains_match(p, q[:6])


SQUARE = """contact:
  type: rolling
  joints: [x, z, roll]
  foot: {body: leg, shape: profile, points: [[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]],
         rounding: 0.02, center: [0.01, 0, 0.0]}
actuated: [hip]
"""


def test_rounded_polygon_batched_with_steps(tmp_path):
    """Corners vectorised; the points where a flat side faces the ground (curvature steps) go
    the scalar way and keep their status bit."""
    (tmp_path / "sq.yaml").write_text(SQUARE)
    p = build_problem(str(MODELS / "ellipse_foot.xml"), tmp_path / "sq.yaml")
    q = random_configurations(p, 40, seed=4, spread=1.5)
    q[:5, p.model.jnt_qposadr[p.mapping.roll]] = 0.0  # flat bottom down: steps
    mr = p.mapping.apply(q)
    assert mr.status[:5].all() and not mr.status[5:].all()
    for i in range(len(q)):
        qq, cw, X, Y, rate, step = p.mapping.contact_kinematics(q[i])
        _close(mr.qpos[i], qq)
        _close(mr.contact[i], cw)
        _close(mr.G[i, p.mapping.row_x, 0], X)
        _close(mr.contact_rate[i, :, 0], rate * p.mapping.xhat)
        assert bool(mr.status[i]) == step
    _gains_match(p, q[:8])


@pytest.mark.parametrize("shape", ["shape: sphere, radius: 0.15",
                                   "shape: ellipsoid, semi_axes: [0.2, 0.12, 0.15]"])
def test_spatial_rolling_batched_equals_per_point(shape):
    text = (MODELS / "sphere_balancer.yaml").read_text().replace("shape: sphere, radius: 0.15",
                                                                  shape)
    p = bind(load_model(MODELS / "sphere_balancer.xml"), parse_spec(text))
    q = random_configurations(p, 40, seed=5)
    mr = p.mapping.apply(q)
    out, G, contact, P = _rolling3d_reference(p.mapping, q)
    for a, b in ((mr.qpos, out), (mr.G, G), (mr.contact, contact), (mr.contact_rate, P)):
        _close(a, b)
    _gains_match(p, q[:6])


def _tilted_ball_xml() -> str:
    """A ballbot whose root frame is turned (slide axes given so that they move along the world
    axes), whose ball joint's anchor is off the body origin, and whose foot is a body welded to
    the root with its own offset and turn."""
    q0 = np.array([0.9, 0.2, -0.3, 0.1])
    q0 /= np.linalg.norm(q0)
    R0 = np.empty(9)
    mujoco.mju_quat2Mat(R0, q0)
    axes = R0.reshape(3, 3)  # row i = R0ᵀ e_i: world axis i in the root frame
    v = lambda a: " ".join(repr(float(x)) for x in a)  # noqa: E731
    slides = "".join(f'<joint name="{n}" type="slide" axis="{v(axes[i])}"/>'
                     for i, n in enumerate("xyz"))
    return f"""<mujoco><compiler angle="radian"/><worldbody>
<body name="ball" pos="0 0 0.2" quat="{v(q0)}">{slides}
  <joint name="roll" type="ball" pos="0.01 -0.02 0.03"/>
  <inertial pos="0 0 0" mass="3" diaginertia="0.03 0.027 0.025"/>
  <body name="foot" pos="0.02 0.01 -0.03" quat="0.8 -0.3 0.4 0.2">
    <inertial pos="0 0 0" mass="0.5" diaginertia="0.01 0.01 0.01"/></body>
  <body name="body"><joint name="bx" axis="1 0 0"/><joint name="by" axis="0 1 0"/>
    <inertial pos="0.01 0 0.6" mass="8" diaginertia="0.5 0.45 0.05"/></body>
</body></worldbody></mujoco>"""


@pytest.mark.parametrize("shape", ["shape: sphere, radius: 0.15",
                                   "shape: ellipsoid, semi_axes: [0.15, 0.15, 0.15]",
                                   "shape: ellipsoid, semi_axes: [0.2, 0.12, 0.15]"])
def test_spatial_rolling_tilted_foot_equals_per_point(tmp_path, shape):
    """A round foot's closed forms (support point: the centre moved down by r, rate −r [up]×
    R_b) equal the general ellipsoid path (the same foot, semi-axes equal) and the per-point
    reference (J_s from the ellipsoid formula, mj_kinematics), with the foot's centre off its
    body origin, the foot's frame turned against the ball joint's body and the root's frame
    turned; a non-round ellipsoid on the same model equals the reference too."""
    (tmp_path / "ball.xml").write_text(_tilted_ball_xml())
    spec = parse_spec(f"contact: {{type: rolling, joints: [x, y, z, roll], foot: {{body: foot, "
                      f"{shape}, center: [0.03, -0.02, 0.05]}}}}\nactuated: [bx, by]\n")
    p = bind(load_model(tmp_path / "ball.xml"), spec)
    mp = p.mapping
    assert mp.round == ("0.2" not in shape) and mp._foot_ball is not None
    q = random_configurations(p, 40, seed=21)
    mr = mp.apply(q)
    ref = _rolling3d_reference(mp, q)
    for a, b in zip((mr.qpos, mr.G, mr.contact, mr.contact_rate), ref):
        _close(a, b)
    if mp.round:  # the general ellipsoid path on the same foot
        mp.round = False
        try:
            general = mp.apply(q)
        finally:
            mp.round = True
        for f in ("qpos", "G", "contact", "contact_rate"):
            _close(getattr(mr, f), getattr(general, f))
    _gains_match(p, q[:6])


@pytest.mark.parametrize("name", ["wheel_pendulum", "sphere_balancer", "free_point"])
def test_few_points_on_the_users_model_equal_the_batch(name, monkeypatch, tmp_path):
    """Up to FEW_POINTS configurations the mappings' kinematics run on the user's model (no
    multi-copy model compiled); the results equal the batched ones."""
    from velgain_cli.dynamics import batch, chains

    if name == "free_point":
        lm = _free(tmp_path, "spatial_double_pendulum", '<joint name="contact" type="ball"/>',
                   '<freejoint name="root"/>')
        p = bind(lm, parse_spec("contact: {type: point, body: link1, point: [0, 0, 0.02]}\n"
                                "actuated: [hx, hy]\n"))
    else:
        p = build_problem(name, None)
    monkeypatch.setattr(batch, "_SHARED", {})
    q = random_configurations(p, 30, seed=7)
    few = p.mapping.apply(q[:5])
    assert not batch._SHARED  # nothing compiled for five points
    many = p.mapping.apply(q)  # the chains in numpy
    monkeypatch.setattr(chains, "CHAIN_BODIES", 0)
    copies = p.mapping.apply(q)  # the multi-copy model's mj_kinematics
    assert batch._SHARED
    for f in ("qpos", "G", "contact", "contact_rate"):
        if getattr(few, f) is not None:
            _close(getattr(few, f), getattr(many, f)[:5])
            _close(getattr(copies, f), getattr(many, f))


_FK_XML = """<mujoco><worldbody>
<body name="cart" pos="0.1 0.2 0.3" quat="0.9 0.1 0.2 0.3">
  <joint name="s" type="slide" axis="1 0.5 0" ref="0.2"/><geom size="0.1" mass="1"/>
  <body name="a" pos="0 0 1" quat="0.7 0.7 0 0">
    <joint name="h" type="hinge" axis="0 1 1" pos="0.1 0 0" ref="0.4"/>
    <joint name="h2" type="hinge" axis="1 0 0" pos="0 0.2 0"/><geom size="0.1" mass="1"/>
    <body name="b" pos="0.3 0 0"><joint name="ball" type="ball" pos="0 0 0.1"/><geom size="0.1" mass="1"/>
      <body name="c" pos="0 0.4 0.1" euler="0.3 0.2 0.1"><joint name="s2" type="slide" axis="0 0 1"/>
        <geom size="0.1" mass="1"/></body></body></body></body>
<body name="free" pos="1 0 0"><freejoint/><geom size="0.1" mass="1"/>
  <body name="f1" pos="0 0 -0.5" quat="0 1 0 0"><joint name="fh" axis="0 1 0" pos="0 0 0.1"/>
    <geom size="0.1" mass="1"/>
    <body name="f2"><joint name="zn" axis="0 0 -1"/><geom size="0.1" mass="1"/>
      <body name="f3" pos="0.2 0 0"><joint name="xn" axis="-1 0 0"/><geom size="0.1" mass="1"/>
        <body name="f4"><joint name="yn" axis="0 -1 0" ref="0.3"/><joint name="y2" axis="0 0 1"/>
          <geom size="0.1" mass="1"/></body></body></body></body></body>
<body name="r1" pos="0 1 0" quat="0.8 0.3 -0.4 0.2"><joint name="rb" type="ball" pos="0.1 0 0.05"/>
  <geom size="0.1" mass="1"/><body name="r1c" pos="0.1 0.2 0"><geom size="0.1" mass="1"/></body></body>
<body name="r2" pos="0 -1 0.2"><joint name="rb2" type="ball"/><geom size="0.1" mass="1"/></body>
<body name="r3" pos="0.3 0 0" quat="0.6 0 0.8 0"><joint name="rh" axis="0 0 1" pos="0 0.1 0"/>
  <joint name="rh2" axis="0.3 0.4 0.5"/><geom size="0.1" mass="1"/></body>
<body name="r4" pos="0 0 -1" quat="0.5 0.5 -0.5 0.5"><joint name="rs" type="slide" axis="0 1 0"/>
  <joint name="rh3" axis="1 0 0" ref="0.2"/><geom size="0.1" mass="1"/></body>
<body name="w" pos="1 2 3" quat="0.7 0 0.7 0.1"><geom size="0.1" mass="1"/></body>
</worldbody></mujoco>"""


@pytest.mark.parametrize("held", ["none", "some", "all"])
def test_chain_kinematics_equal_mujocos(held):
    """The numpy forward kinematics along chains equal mj_kinematics on the user's model at
    random configurations: slides and hinges with ref, a ball, off-centre joint anchors, body
    rotations, a free body with unnormalised quaternions, several joints on one body, URDF-like
    links (no offset, no rotation, negative coordinate axes); balls, hinges and slides straight on
    root bodies (turned or not: their frames constant until the joint), a root welded to the
    world; bodies alone as well. ``held``: joints whose value is the same at every point (a
    map's fixed joints: their frames stay constants), the free joint's zero quaternion too."""
    from velgain_cli.dynamics import chain_kinematics

    m = mujoco.MjModel.from_xml_string(_FK_XML)
    rng = np.random.default_rng(4)
    N = 200
    q = np.tile(m.qpos0, (N, 1))
    for j in range(m.njnt):
        a, t = m.jnt_qposadr[j], m.jnt_type[j]
        if t == mujoco.mjtJoint.mjJNT_FREE:
            q[:, a:a + 3] = rng.normal(size=(N, 3))
            q[:, a + 3:a + 7] = rng.normal(size=(N, 4))
        elif t == mujoco.mjtJoint.mjJNT_BALL:
            q[:, a:a + 4] = rng.normal(size=(N, 4))
        else:
            q[:, a] = rng.uniform(-3, 3, N)
    for j in range(m.njnt):  # zero quaternions: the identity, as MuJoCo normalises them
        a, t = m.jnt_qposadr[j], m.jnt_type[j]
        if t == mujoco.mjtJoint.mjJNT_FREE:
            q[:3, a + 3:a + 7] = 0.0
        elif t == mujoco.mjtJoint.mjJNT_BALL:
            q[3:6, a:a + 4] = 0.0
    if held != "none":  # every joint, or the free one, a ball, the hinge after it and a slide
        names = None if held == "all" else {"rb", "h", "h2", "s2", "fh", "zn", "rs"}
        for j in range(m.njnt):
            if names is None or m.joint(j).name in names or m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
                a, nq = m.jnt_qposadr[j], {0: 7, 1: 4}.get(int(m.jnt_type[j]), 1)
                q[:, a:a + nq] = q[0, a:a + nq]
    bodies, joints = list(range(m.nbody - 1, 0, -1)), list(range(m.njnt))
    k = chain_kinematics(m, q, bodies, joints)
    k0 = chain_kinematics(m, q, bodies[:3])
    d = mujoco.MjData(m)
    for i in range(N):
        d.qpos[:] = q[i]
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(k0.xpos[i], d.xpos[bodies[:3]], rtol=0, atol=1e-13)
        np.testing.assert_allclose(k0.xmat[i].reshape(-1, 9), d.xmat[bodies[:3]], rtol=0,
                                   atol=1e-13)
        np.testing.assert_allclose(k.xpos[i], d.xpos[bodies], rtol=0, atol=1e-13)
        np.testing.assert_allclose(k.xmat[i].reshape(-1, 9), d.xmat[bodies], rtol=0, atol=1e-13)
        np.testing.assert_allclose(k.xanchor[i], d.xanchor[joints], rtol=0, atol=1e-13)
        np.testing.assert_allclose(k.xaxis[i], d.xaxis[joints], rtol=0, atol=1e-13)


@pytest.mark.parametrize("extra", ["level: true\n", "balanced: true\n"])
def test_floating_turned_bases_batched_equal_mj_jac(tmp_path, extra):
    """Bases turned per point (level, balanced) keep the batched Jacobians exact."""
    lm = _free(tmp_path, "spatial_double_pendulum", '<joint name="contact" type="ball"/>',
               '<freejoint name="root"/>')
    p = bind(lm, parse_spec("contact: {type: point, body: link1, point: [0.01, -0.02, 0.03]}\n"
                            "actuated: [hx, hy]\n" + extra))
    _floating_match(p, random_configurations(p, 20, seed=8))


# ---- batched base turns, soles, lines, stances, planar floating bases -------------------------


def test_batched_rotations_equal_the_scalar_ones():
    """The batched rotation helpers of the base turns equal their per-point versions (and
    MuJoCo's quaternion calls), including the parallel / opposite / zero special cases."""
    import velgain_cli.mappings.pose as P

    rng = np.random.default_rng(11)
    quats = rng.normal(size=(200, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    R = np.empty((200, 9))
    for i in range(200):
        mujoco.mju_quat2Mat(R[i], quats[i])
    R = np.concatenate([R.reshape(-1, 3, 3), [np.eye(3), np.diag([1.0, -1, -1]),
                                              np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])]])
    got = P.mat2quat_many(R)
    for i in range(len(R)):
        ref = np.empty(4)
        mujoco.mju_mat2Quat(ref, R[i].ravel())
        _close(got[i], ref)
    prod = P.mul_quat_many(quats[:100], quats[100:])
    for i in range(100):
        ref = np.empty(4)
        mujoco.mju_mulQuat(ref, quats[i], quats[100 + i])
        _close(prod[i], ref)
    a = rng.normal(size=(60, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    up, n = np.array([0.0, 0, 1]), np.array([0.6, 0.8, 0])
    a[:3] = [up, -up, [-0.6, -0.8, 0]]  # parallel to up, opposite to up, opposite to n
    ang = rng.uniform(-4, 4, 60)
    _close(P.axis_angle_many(a, ang), [P.axis_angle(a[i], ang[i]) for i in range(60)])
    for b in (up, n):
        _close(P.rotation_between_many(a, b), [P.rotation_between(x, b) for x in a])
    c = rng.normal(size=(60, 3))
    c[:3] = [0.0, 0, 0], 2 * n, 0.5 * up  # no offset, along the line, above the contact
    for line in (None, n):
        _close(P.balance_rotation_many(c, up, line), [P.balance_rotation(x, up, line) for x in c])
    Q = np.tile(rng.normal(size=9), (60, 1))
    Q[:, 2:6] = quats[:60]
    rows = rng.uniform(size=60) > 0.5
    turned = Q.copy()
    P.turn_base_many(turned, 2, R[:60], rows)
    for i in range(60):
        _close(turned[i], P.turn_base(Q[i], 2, R[i]) if rows[i] else Q[i])
    # every turn below 120° (trace > 0: MuJoCo's first branch for all, taken without selection)
    small = P.axis_angle_many(a, rng.uniform(-2, 2, 60))
    assert (np.trace(small, axis1=1, axis2=2) > 0).all()
    got = P.mat2quat_many(small)
    turned = Q.copy()
    P.turn_base_many(turned, 2, small)
    for i in range(60):
        ref = np.empty(4)
        mujoco.mju_mat2Quat(ref, small[i].ravel())
        _close(got[i], ref)
        _close(turned[i], P.turn_base(Q[i], 2, small[i]))


@pytest.mark.parametrize("extra", ["", "level: true\n", "balanced: true\n"])
def test_floating_two_feet_line_batched_equals_mj_jac(tmp_path, extra):
    """A line through two feet (the stance legs held): the turn about the vertical that puts
    the line along n, or level / balanced, batched, equal the per-point pose and mj_jac."""
    p = quad_problem(tmp_path, "floating_base: true\n" + extra + "contact: {type: line, points: "
              "[[fl_foot, [0, 0, 0]], [hr_foot, [0.01, 0, 0]]]}\n")
    q = random_configurations(p, 40, seed=12)
    mr = _floating_match(p, q)
    assert mr.status is None or not extra  # level turns the line along n: never tilted


@pytest.mark.parametrize("extra", ["", "level: true\n", "balanced: true\n"])
def test_floating_heel_toe_line_batched_equals_mj_jac(tmp_path, extra):
    """A heel-toe line on one foot: tilted lines flagged, level / balanced turns, batched."""

    (tmp_path / "leg.xml").write_text(TALOS_LEG)
    p = bind(load_model(tmp_path / "leg.xml"), parse_spec(
        f"floating_base: true\n{extra}contact: {{type: line, points: [[foot, {TALOS_HEEL}], "
        f"[foot, {TALOS_TOE}]]}}\n"))
    q = random_configurations(p, 40, seed=13)
    mr = _floating_match(p, q)
    if not extra:
        assert mr.status is not None and mr.status.any()  # random ankles tilt the line


@pytest.mark.parametrize("extra", ["", "level: true\n"])
def test_floating_sole_batched_equals_per_point(tmp_path, extra):
    """A compliant sole on a free base: the support point moving over the rocker and its rate
    (Eq. 44), batched, equal the per-point ellipsoid support and mj_jac."""

    (tmp_path / "leg.xml").write_text(sole_leg_xml("1 0 0 0"))
    p = bind(load_model(tmp_path / "leg.xml"), parse_spec(
        f"floating_base: true\n{extra}contact: {{type: area, foot: {{body: foot, size: "
        "[0.24, 0.12], center: [0.05, 0, -0.1]}, stiffness: [4.0e4, 9.0e4]}\n"))
    mr = _floating_match(p, random_configurations(p, 40, seed=14))
    assert mr.contact_rate is not None


@pytest.mark.parametrize("contact, extra", [
    ("{type: line, points: [[fl_foot, [0, 0, 0]], [hr_foot, [0.01, 0, 0]]]}", ""),
    ("{type: line, points: [[fl_foot, [0, 0, 0]], [hr_foot, [0.01, 0, 0]]]}", "level: true\n"),
    ("{type: line, points: [[fl_foot, [0, 0, 0]], [hr_foot, [0.01, 0, 0]]]}", "balanced: true\n"),
    ("{type: point, body: fl_foot, point: [0.01, 0.02, -0.01]}", "level: true\n"),
    ("sole", "level: true\n")])
def test_floating_one_geometry_spread_equals_per_point(tmp_path, contact, extra):
    """Where the joints that place the contact and the base hold one value at every point (a
    map over the raised legs), the mapping is evaluated once and spread: equal to the
    per-point pose and mj_jac and to the batched path point by point. ``balanced`` depends on
    every joint: spread only when the points are all the same."""
    from velgain_cli.dynamics import _same

    if contact == "sole":

        (tmp_path / "leg.xml").write_text(sole_leg_xml("1 0 0 0"))
        p = bind(load_model(tmp_path / "leg.xml"), parse_spec(
            f"floating_base: true\n{extra}contact: {{type: area, foot: {{body: foot, size: "
            "[0.24, 0.12], center: [0.05, 0, -0.1]}, stiffness: [4.0e4, 9.0e4]}\n"))
    else:
        p = quad_problem(tmp_path, f"floating_base: true\n{extra}contact: {contact}\n")
    mp, m = p.mapping, p.model
    q = random_configurations(p, 12, seed=21)
    geo = mp._geometry_q()
    q[:, geo] = q[0, geo]  # the base and the legs under the contact held
    if "balanced" in extra:
        assert len(geo) == m.nq
        q[:] = q[0]
    assert _same(q[:, geo]) and (len(geo) == m.nq or not _same(q))
    mr = _floating_match(p, q, gains=2)
    ref = mp._apply(q)  # the batched path at every point
    for a, b in ((mr.qpos, ref.qpos), (mr.G, ref.G), (mr.contact_rate, ref.contact_rate)):
        if b is None:
            assert a is None
        else:
            _close(a, b)
    assert (mr.status is None) == (ref.status is None)


def _stance_reference(mp, q):
    """The stance velocity map point by point: mj_jacBody of each supporting foot, lstsq.
    Also returns each point's largest leg-Jacobian condition number."""
    m, d = mp.model, mujoco.MjData(mp.model)
    N = len(q)
    G, contact, jac = np.zeros((N, m.nv, 2)), np.zeros((N, 3)), np.zeros((3, m.nv))
    cond = np.zeros(N)
    fv = int(m.jnt_dofadr[int(m.body_jntadr[mp.base])])
    base = slice(fv, fv + 6)
    for i in range(N):
        d.qpos[:] = q[i]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        fa, fb = d.xpos[mp.support[0]].copy(), d.xpos[mp.support[1]].copy()
        ha = mp.hip_points(d)[0]
        axis = (fb - fa) / np.linalg.norm(fb - fa)
        xb, Rb = d.xpos[mp.base], d.xmat[mp.base].reshape(3, 3)
        contact[i] = fa
        for col, point in ((0, fa), (1, ha)):
            G[i, fv:fv + 3, col] = np.cross(axis, xb - point)
            G[i, fv + 3:fv + 6, col] = Rb.T @ axis
        for k, foot in enumerate(mp.support):
            mujoco.mj_jacBody(m, d, jac, None, foot)
            v = mp.leg_v[k]
            G[i, v, 1] = np.linalg.lstsq(jac[:, v], -jac[:, base] @ G[i, base, 1], rcond=None)[0]
            cond[i] = max(cond[i], np.linalg.cond(jac[:, v]))
    return G, contact, cond


@pytest.mark.parametrize("hips,fourth", [(False, False), (True, False), (False, True)])
def test_stance_batched_equals_mj_jac_lstsq(tmp_path, hips, fourth):
    """The stance's batched velocity map equals mj_jacBody + lstsq per point: three-joint legs
    (batched solve), a four-joint leg (pseudo-inverse), hip points from the spec."""
    hip = ", hips: [[base, [0.2, 0.1, 0]], [base, [-0.2, -0.1, 0.01]]]" if hips else ""
    p = quad_problem(tmp_path, "floating_base: true\ncontact: {type: stance, support: [fl_foot, hr_foot]"
              f"{hip}}}\n", fourth)
    q = random_configurations(p, 40, seed=15)
    q[:5, [int(p.model.jnt_qposadr[p.model.joint(j).id]) for j in ("hr_kfe", "hr_haa")]] = 0.0
    mr = p.mapping.apply(q)  # the first five: the hind leg straight (singular)
    G, contact, cond = _stance_reference(p.mapping, q)
    assert (cond[:5] > 1e15).all()
    for i in range(len(q)):  # two least-squares solvers agree to ~ε times the condition
        _close(mr.G[i][:, :2], G[i], TOL if cond[i] > 1e15 else max(TOL, 1e-15 * cond[i]))
    _close(mr.contact, contact)
    # a four-joint leg on a point foot keeps one freedom: a passive column of unit length that
    # moves the leg only and leaves its foot still (the null space of its foot's Jacobian)
    assert mr.G.shape[2] == (3 if fourth else 2)
    if fourth:
        m, d = p.model, mujoco.MjData(p.model)
        k = next(k for k, n in enumerate(p.mapping.free) if n)
        v = p.mapping.leg_v[k]
        jac = np.zeros((3, m.nv))
        for i in range(5, len(q)):  # away from the straight (singular) hind leg
            d.qpos[:] = q[i]
            mujoco.mj_forward(m, d)
            mujoco.mj_jacBody(m, d, jac, None, p.mapping.support[k])
            col = mr.G[i][:, 2]
            assert np.linalg.norm(col[v]) == pytest.approx(1.0, abs=1e-12)
            assert np.abs(np.delete(col, v)).max() == 0.0
            assert np.abs(jac[:, v] @ col[v]).max() < 1e-12


def test_batched_lstsq_equals_numpy():
    """The stance legs' batched least squares equals np.linalg.lstsq (rcond=None): square,
    singular, over- and under-determined systems."""
    from velgain_cli.mappings.stance import _lstsq

    rng = np.random.default_rng(16)
    for n in (2, 3, 4):
        A = rng.normal(size=(30, 3, n))
        A[:4, :, -1] = A[:4, :, 0]  # rank deficient
        if n == 3:
            A[4, :, 2] = A[4, :, 0] + 1e-9 * rng.normal(size=3)  # nearly singular
        b = rng.normal(size=(30, 3))
        x = _lstsq(A, b)
        for i in range(30):
            _close(x[i], np.linalg.lstsq(A[i], b[i], rcond=None)[0], 1e-9 if i == 4 else TOL)


def _exact_solve(A, b):
    """The solution of a 3 × 3 system in exact rational arithmetic (Gauss-Jordan), rounded."""
    from fractions import Fraction

    M = [[Fraction(float(v)) for v in row] + [Fraction(float(r))] for row, r in zip(A, b)]
    for c in range(3):
        p = max(range(c, 3), key=lambda i: abs(M[i][c]))
        M[c], M[p] = M[p], M[c]
        for i in range(3):
            if i != c:
                f = M[i][c] / M[c][c]
                M[i] = [x - f * y for x, y in zip(M[i], M[c])]
    return np.array([float(M[i][3] / M[i][i]) for i in range(3)])


def test_batched_3x3_solve_is_exact_to_rounding():
    """The closed-form 3 × 3 solve (a point foot on a three-joint leg) against the exact
    rational solution, rows scaled over six decades (each row is a joint's velocity at the
    foot: lengths differ): within 1e-12 of the solution's size. np.linalg.lstsq misses these by
    up to ~1e-10, so the reference is exact arithmetic, not LAPACK."""
    from velgain_cli.mappings.stance import _lstsq

    rng = np.random.default_rng(5)
    A = rng.normal(size=(300, 3, 3)) * 10.0 ** rng.uniform(-3, 3, size=(300, 3, 1))
    b = rng.normal(size=(300, 3))
    x = _lstsq(A, b)
    det = np.linalg.det(A)
    solved = np.abs(det) > 1e-3 * np.prod(np.linalg.norm(A, axis=2), axis=1)
    assert solved.sum() > 250  # the closed form, not the pseudo-inverse, for most
    for i in np.flatnonzero(solved):
        _close(x[i], _exact_solve(A[i], b[i]))


def _planar_reference(mp, q):
    """A planar floating base point by point: its own placement (mj_kinematics, the slides'
    2×2 solve) and mj_jac velocity map."""
    m, d = mp.model, mujoco.MjData(mp.model)
    mp.data = d
    N, k = len(q), len(mp.col_dofs)
    out, G, contact = q.copy(), np.zeros((N, mp.nr, k)), np.zeros((N, 3))
    for i in range(N):
        out[i] = mp._place(q[i])
        d.qpos[:] = out[i]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        contact[i] = mp._point_world()
        mp._velocity_map(contact[i], G[i])
    return out, G, contact


@pytest.mark.parametrize("order", [("rootx", "rootz", "rooty"), ("rooty", "rootz", "rootx"),
                                   ("rootz", "rooty", "rootx")])
def test_planar_floating_batched_equals_mj_jac(tmp_path, order):
    """Slides before and after the root hinge (a hinge listed first keeps its anchor as the
    slides place the robot)."""

    (tmp_path / "h.xml").write_text(hopper_xml("0 -1 0", "0 1 0", order))
    p = bind(load_model(tmp_path / "h.xml"), parse_spec(
        "floating_base: true\ncontact: {type: point, site: touch_toe}\n"))
    q = random_configurations(p, 40, seed=17)
    mr = p.mapping.apply(q)
    out, G, contact = _planar_reference(p.mapping, q)
    for a, b in ((mr.qpos, out), (mr.G, G), (mr.contact, contact)):
        _close(a, b)
    _gains_match(p, q[:4])


def _odd_planar_xml(order: str, foot_axis: str = "0 1 0") -> str:
    """A planar floating robot in a plane turned about the vertical (n along the torso's turned
    y), the slides not orthogonal, hinges about −y and turned bodies (about y, a half turn
    flipping the axis), offset anchors (one along n), reference angles and a slide's ref, an
    actuated slide on the chain and an arm off it; ``foot_axis`` a held foot hinge."""
    root = {"x": '<joint name="rootx" type="slide" axis="1 0 0" ref="0.1"/>',
            "z": '<joint name="rootz" type="slide" axis="0.6 0 0.8"/>',
            "h": '<joint name="rooty" type="hinge" axis="0 -1 0" pos="0.03 0.02 -0.05" ref="0.2"/>'}
    return f"""
<mujoco><worldbody>
  <body name="torso" pos="0.3 -0.2 1.25" quat="0.96592582628906829 0 0 0.25881904510252076">
    {''.join(root[c] for c in order)}
    <geom type="capsule" fromto="0 0 0.2 0 0 -0.2" size=".05"/>
    <body name="arm" pos="0.1 0 0.15"><joint name="arm" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size=".03"/></body>
    <body name="thigh" pos="0.02 0.04 -0.2" quat="0.9950042 0 0.0998334 0">
      <joint name="thigh_joint" axis="0 1 0" pos="0 0.05 0.03" ref="-0.3"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.45" size=".05"/>
      <body name="leg" pos="0.01 0 -0.45" quat="0 0 1 0">
        <joint name="leg_joint" axis="0 -1 0" pos="0.02 0 0.01"/>
        <joint name="leg_slide" type="slide" axis="0.2 0 1" ref="0.05"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.5" size=".04"/>
        <body name="foot" pos="0 0 0.55" quat="0.8775826 0 -0.4794255 0">
          <joint name="foot_joint" axis="{foot_axis}"/>
          <geom type="capsule" fromto="-0.13 0 0 0.26 0 0" size=".06"/>
          <site name="toe" pos="0.26 0.02 -0.01"/>
        </body>
      </body>
    </body>
  </body>
</worldbody></mujoco>"""


@pytest.mark.parametrize("order, up", [("xzh", ""), ("hxz", ""), ("zhx", ""),
                                       ("xzh", "up: [0.6928203230275509, 0.4, 0.6]\n")])
def test_planar_floating_plane_coordinates_equal_the_general_path(tmp_path, order, up):
    """The closed form in the plane's coordinates (:meth:`PlanarFloating._batched_plane`) =
    the general batched path and MuJoCo's mj_jac point by point, on a turned plane with
    turned bodies, offset anchors, reference angles, non-orthogonal slides, an actuated slide
    and a joint off the chain, with up along z or tilted in the plane; a held joint out of the
    plane on the chain takes the general path (and still matches mj_jac)."""
    for foot_axis, planar in (("0 1 0", True), ("0.3 1 0", False)):
        (tmp_path / "h.xml").write_text(_odd_planar_xml(order, foot_axis))
        p = bind(load_model(tmp_path / "h.xml"), parse_spec(
            f"floating_base: true\n{up}contact: {{type: point, site: toe}}\n"
            "actuated: [thigh_joint, leg_joint, leg_slide, arm]\n"))
        mp = p.mapping
        assert (mp._plane_plan() is not None) == planar
        q = random_configurations(p, 40, seed=23, spread=1.0)
        mr = mp.apply(q)
        for a, b in zip(mp._batched(q), mp._batched_general(q)):
            _close(a, b)
        out, G, contact = _planar_reference(mp, q)
        for a, b in ((mr.qpos, out), (mr.G, G), (mr.contact, contact)):
            _close(a, b)
        # (milder poses: with a slide after the hinge, the slides turn parallel at ~53°)
        _gains_match(p, random_configurations(p, 3, seed=5, spread=0.3))


@pytest.mark.parametrize("foot", ["shape: circle, radius: 0.1, center: [0.05, 0, -0.05]",
                                  "shape: profile, points: [[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], "
                                  "[-0.1, 0.1]], rounding: 0.02"])
def test_planar_rolling_floating_batched_equals_per_point(tmp_path, foot):
    """A planar floating base on a rolling foot: vectorised supports equal the per-point path
    (mj_jac, the shape's own support); flat sides (curvature steps) go the per-point way."""

    (tmp_path / "h.xml").write_text(hopper_xml("0 -1 0", "0 1 0", ("rooty", "rootx", "rootz")))
    p = bind(load_model(tmp_path / "h.xml"), parse_spec(
        f"floating_base: true\ncontact: {{type: rolling, foot: {{body: foot, {foot}}}}}\n"))
    mp = p.mapping
    q = random_configurations(p, 40, seed=18, spread=1.2)
    if "profile" in foot:  # the foot's flat bottom down at the first five
        q[:5, [int(p.model.jnt_qposadr[p.model.joint(j).id]) for j in
               ("rooty", "thigh_joint", "leg_joint", "foot_joint")]] = 0.0
    mr = mp.apply(q)
    k, jr = len(mp.col_dofs), np.zeros((3, p.model.nv))
    for i in range(len(q)):
        qq, G, contact, P, step = mp._apply_one(q[i], k, jr)
        for a, b in ((mr.qpos[i], qq), (mr.G[i], G), (mr.contact[i], contact),
                     (mr.contact_rate[i], P)):
            _close(a, b)
        assert bool(mr.status[i]) == step
    assert ("profile" in foot) == bool(mr.status[:5].all())
    _gains_match(p, q[5:9])


def test_a_moving_contact_point_needs_its_batched_form():
    """A floating contact whose point moves over the foot (its own ``_local``) must give the
    batched ``_local_many`` too: the batched path would otherwise keep the point fixed."""
    from velgain_cli.mappings.floating import FloatingContact

    with pytest.raises(TypeError, match="_local_many"):
        class Moving(FloatingContact):  # noqa: F841
            def _local(self, R):
                return self.point + 1.0, None
