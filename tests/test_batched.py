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
from conftest import MODELS

from velgain_cli.evaluate import evaluate
from velgain_cli.model import load_model
from velgain_cli.problem import bind, build_problem
from velgain_cli.spec import parse_spec

TOL = 1e-12


def _random_q(p, n: int, seed: int = 0, spread: float = 0.6) -> np.ndarray:
    """n configurations: hinges and slides perturbed, balls and free joints randomly turned."""
    m, rng = p.model, np.random.default_rng(seed)
    q = np.tile(m.qpos0, (n, 1))
    for j in range(m.njnt):
        a, t = int(m.jnt_qposadr[j]), int(m.jnt_type[j])
        if t in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
            q[:, a] += rng.uniform(-spread, spread, n)
        else:
            a4 = a + (3 if t == int(mujoco.mjtJoint.mjJNT_FREE) else 0)
            w = np.column_stack([np.ones(n), rng.uniform(-spread / 2, spread / 2, (n, 3))])
            q[:, a4:a4 + 4] = w / np.linalg.norm(w, axis=1, keepdims=True)
    return q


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
    of a line contact), then mj_jac at that configuration."""
    m, d = mp.model, mujoco.MjData(mp.model)
    npass = len(mp.passive)
    G = np.zeros((len(q), mp.nr, npass + len(mp.rows_a)))
    out = q.copy()
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    for i in range(len(q)):
        out[i] = mp.pose(q[i])
        d.qpos[:] = out[i]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        R = d.xmat[mp.body].reshape(3, 3)
        mujoco.mj_jac(m, d, jp, jr, d.xpos[mp.body] + R @ mp.point, mp.body)
        JC = np.vstack([jr, jp])
        Jb = JC[:, mp.base_dofs]
        B = mp.axis(out[i])[:, None] if mp.line else np.eye(3)
        for c in range(npass):
            G[i, mp.base_rows, c] = np.linalg.solve(Jb, np.concatenate([B[:, c], np.zeros(3)]))
        for c, (row, dof) in enumerate(zip(mp.rows_a, mp.act_dofs), start=npass):
            G[i, mp.base_rows, c] = -np.linalg.solve(Jb, JC[:, dof])
            G[i, row, c] = 1.0
    return out, G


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
    q = _random_q(p, 40)
    mr = p.mapping.apply(q)
    out, G = _floating_reference(p.mapping, q)
    _close(mr.qpos, out)
    _close(mr.G, G)
    _gains_match(p, q[:6])


def test_floating_line_batched_equals_mj_jac(tmp_path):
    lm = _free(tmp_path, "double_pendulum", '<joint name="q1" type="hinge" axis="0 -1 0"/>',
               '<freejoint name="root"/>')
    p = bind(lm, parse_spec("contact: {type: line, points: [[link1, [0, 0.01, 0]], "
                            "[link1, [0, -0.01, 0]]]}\nactuated: [q2]\n"))
    q = _random_q(p, 40, seed=1)
    mr = p.mapping.apply(q)
    out, G = _floating_reference(p.mapping, q)
    _close(mr.qpos, out)
    _close(mr.G, G)
    _gains_match(p, q[:6])


def test_floating_hyq_batched_equals_mj_jac(tmp_path):
    """18 dofs, a slide-free leg chain: the foot's Jacobian columns and the 6×6 base solve."""
    import warnings

    from velgain_cli.model import ModelWarning, hyq_urdf

    spec = parse_spec("floating_base: true\ncontact: {type: point, body: rf_foot, point: [0, 0, 0]}\n"
                      "actuated: [rf_haa_joint, rf_kfe_joint, lf_hfe_joint]\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ModelWarning)
        p = bind(load_model(hyq_urdf(), floating_base=True), spec)
    q = _random_q(p, 30, seed=2)
    mr = p.mapping.apply(q)
    out, G = _floating_reference(p.mapping, q)
    _close(mr.qpos, out)
    _close(mr.G, G)
    _gains_match(p, q[:4])


@pytest.mark.parametrize("name,spec", [
    ("wheel_pendulum", None), ("ellipse_foot", None),
    ("ellipse_foot", MODELS / "flat_foot.yaml"),
])
def test_planar_rolling_batched_equals_scalar_path(name, spec):
    p = build_problem(name, spec)
    q = _random_q(p, 50, seed=3, spread=1.2)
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
    q = _random_q(p, 40, seed=4, spread=1.5)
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
    q = _random_q(p, 40, seed=5)
    mr = p.mapping.apply(q)
    out, G, contact, P = _rolling3d_reference(p.mapping, q)
    for a, b in ((mr.qpos, out), (mr.G, G), (mr.contact, contact), (mr.contact_rate, P)):
        _close(a, b)
    _gains_match(p, q[:6])


@pytest.mark.parametrize("name", ["wheel_pendulum", "sphere_balancer", "free_point"])
def test_few_points_on_the_users_model_equal_the_batch(name, monkeypatch, tmp_path):
    """Up to FEW_POINTS configurations the mappings' kinematics run on the user's model (no
    multi-copy model compiled); the results equal the batched ones."""
    from velgain_cli import dynamics

    if name == "free_point":
        lm = _free(tmp_path, "spatial_double_pendulum", '<joint name="contact" type="ball"/>',
                   '<freejoint name="root"/>')
        p = bind(lm, parse_spec("contact: {type: point, body: link1, point: [0, 0, 0.02]}\n"
                                "actuated: [hx, hy]\n"))
    else:
        p = build_problem(name, None)
    monkeypatch.setattr(dynamics, "_SHARED", {})
    q = _random_q(p, 30, seed=7)
    few = p.mapping.apply(q[:5])
    assert not dynamics._SHARED  # nothing compiled for five points
    many = p.mapping.apply(q)
    assert dynamics._SHARED
    for f in ("qpos", "G", "contact", "contact_rate"):
        if getattr(few, f) is not None:
            _close(getattr(few, f), getattr(many, f)[:5])


@pytest.mark.parametrize("extra", ["level: true\n", "balanced: true\n"])
def test_floating_turned_bases_batched_equal_mj_jac(tmp_path, extra):
    """Bases turned per point (level, balanced) keep the batched Jacobians exact."""
    lm = _free(tmp_path, "spatial_double_pendulum", '<joint name="contact" type="ball"/>',
               '<freejoint name="root"/>')
    p = bind(lm, parse_spec("contact: {type: point, body: link1, point: [0.01, -0.02, 0.03]}\n"
                            "actuated: [hx, hy]\n" + extra))
    q = _random_q(p, 20, seed=8)
    mr = p.mapping.apply(q)
    out, G = _floating_reference(p.mapping, q)
    _close(mr.qpos, out)
    _close(mr.G, G)
    _gains_match(p, q[:4])
