"""Many balancing directions at once (issue 27): the passive rows of the projected inertia
(dynamics/rows.py) against the full H_θ = GᵀHG, every joint balancing against two, and G_min
from sorted running sums against the pairwise sums."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from builders import QUAD_XML, quad_leg_xml

from velgain_cli import gainmath as gm
from velgain_cli.bind import bind, build_problem
from velgain_cli.dynamics import rows
from velgain_cli.evaluate import evaluate, evaluate_fields, fields
from velgain_cli.model import load_model
from velgain_cli.spec import parse_spec

SOLO = ("schema: 1\nfloating_base: true\ncontact: {type: point, body: FL_FOOT, "
        "point: [0, 0, 0]}\n")


def _solo(tmp_path, extra=""):
    p = tmp_path / "solo.yaml"
    p.write_text(SOLO + extra)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return build_problem("solo12", p)


def _grid(problem, n=300, seed=0):
    rng = np.random.default_rng(seed)
    q = np.tile(problem.configuration({}), (n, 1))
    m = problem.model
    for j in range(1, m.njnt):  # every hinge of the legs
        q[:, m.jnt_qposadr[j]] += rng.uniform(-0.8, 0.8, n)
    return q


def _close(a, b, tol=1e-12):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert np.array_equal(np.isnan(a), np.isnan(b))
    ok = ~np.isnan(a)
    scale = max(1.0, float(np.abs(b[ok]).max()) if ok.any() else 1.0)
    assert np.abs(a[ok] - b[ok]).max() <= tol * scale


def test_passive_rows_equal_the_full_projected_inertia(tmp_path, monkeypatch):
    p = _solo(tmp_path)
    q = _grid(p)
    assert len(p.direction_names) == 12
    fast = evaluate(p, q, method="augmented")
    mr = p.mapping.apply(q)
    assert rows.usable(p.batch_dynamics, mr, p.mapping.passive, p.S)
    monkeypatch.setattr(rows, "usable", lambda *a: False)  # the full GᵀHG path
    full = evaluate(p, q, method="augmented")
    for f in ("G_v", "G_omega", "G_m", "G_o", "inertia", "dtheta", "dc"):
        _close(getattr(fast.result, f), getattr(full.result, f))
    _close(fast.H_pp, full.H_pp)
    for grp in ("G_min", "G_min_omega"):
        for n in ("inf", "2"):
            _close(getattr(fast, grp)[n], getattr(full, grp)[n])
    assert np.array_equal(fast.status, full.status)
    # and the per-point path (mj_fullM, mj_jacSubtreeCom): an independent H and J
    point = evaluate(p, q[:40], method="jacobian")
    for f in ("G_v", "G_omega", "G_m", "inertia"):
        _close(getattr(fast.result, f)[:40], getattr(point.result, f), 1e-9)


def test_every_joint_balancing_gives_the_two_joints_gains(tmp_path):
    allj = _solo(tmp_path)
    two = _solo(tmp_path, "actuated: [FL_KFE, FL_HFE]\n")
    q = _grid(allj, seed=1)
    a = evaluate(allj, q, method="augmented")
    b = evaluate(two, q, method="augmented")
    for k, name in enumerate(b.names):
        i = a.names.index(name)
        for f in ("G_v", "G_omega", "G_m", "G_o", "inertia"):
            _close(getattr(a.result, f)[:, i], getattr(b.result, f)[:, k])


@pytest.mark.parametrize("need", [("G_omega",), ("G_v", "G_omega", "G_m", "G_o")])
def test_every_joint_maps_the_two_joints_gains(tmp_path, need):
    """A map's arrays (streamed, as `velgain map` computes them: G_ω alone by H_pp's
    three-column solve, every gain by the passive rows' steps) with every joint balancing equal
    those of the map whose spec balances the two joints only, to 1e-12."""
    allj = _solo(tmp_path)
    two = _solo(tmp_path, "actuated: [FL_KFE, FL_HFE]\n")
    q = _grid(allj, n=400, seed=6)
    a = evaluate_fields(allj, lambda s, e: q[s:e], len(q), need, method="augmented", workers=1)
    b = evaluate_fields(two, lambda s, e: q[s:e], len(q), need, method="augmented", workers=1)
    keys = [k for k in b if k[0] in ("FL_KFE", "FL_HFE")]
    assert len(keys) == 2 * len(need)
    for key in keys:
        assert np.isfinite(b[key]).all()
        _close(a[key], b[key])
    assert np.array_equal(a[("status", "")], b[("status", "")])


@pytest.mark.parametrize("k", [5, 12, 32])
def test_g_min_columns_equal_the_pairwise_sums(k):
    rng = np.random.default_rng(k)
    N = 400
    x, y = rng.normal(size=(N, k)), rng.normal(size=(N, k))
    t = rng.normal(size=(100, k))  # nearly parallel columns: G_min nearly zero
    x[:100], y[:100] = t, 2 * t + 1e-7 * rng.normal(size=(100, k))
    x[100, :] = 0.0  # every column zero: 0
    x[101, 3] = np.nan  # an undefined column: NaN
    y[100, :] = 0.0
    x[102, :2] = 0.0  # zero columns among others
    y[102, :2] = 0.0
    x[103, 1], y[103, 1] = -x[103, 0], -y[103, 0]  # opposite columns
    i, j = np.triu_indices(k, 1)
    ref = gm.g_min_parts(x * x + y * y, x[:, i] * y[:, j] - y[:, i] * x[:, j])
    new = gm.g_min_columns(x, y)
    scale = np.sqrt(np.nansum(x * x + y * y, axis=1))
    for n in ("inf", "2"):
        assert np.array_equal(np.isnan(new[n]), np.isnan(ref[n]))
        ok = ~np.isnan(ref[n])
        assert np.all(np.abs(new[n][ok] - ref[n][ok]) <= 1e-12 * scale[ok])
    assert new["inf"][100] == 0.0 and new["2"][100] == 0.0
    # the ∞-norm G_min by its definition: the zonotope's support in the sides' normals
    m = np.stack([x[200:210], y[200:210]], axis=-1)  # (10, k, 2)
    nrm = np.stack([-m[..., 1], m[..., 0]], -1) / np.linalg.norm(m, axis=-1, keepdims=True)
    h = np.abs(np.einsum("nid,njd->nij", nrm, m)).sum(axis=2).min(axis=1)
    assert np.allclose(new["inf"][200:210], h, rtol=1e-12)


@pytest.mark.parametrize("need", [("G_v", "G_omega", "G_m", "G_o"), ("G_omega",)])
def test_streamed_fields_without_the_steps_equal_the_evaluation(tmp_path, need, monkeypatch):
    """A map's arrays (the passive rows' Δċ = J_a S + J_p Δθ̇_p, no Δθ̇ formed) equal the
    full H_θ = GᵀHG route, which forms Δθ̇ and multiplies J_θ by it, key for key."""
    p = _solo(tmp_path)
    q = _grid(p, n=500, seed=2)
    streamed = evaluate_fields(p, lambda s, e: q[s:e], len(q), need, method="augmented",
                               workers=1)
    monkeypatch.setattr(rows, "usable", lambda *a: False)  # the full GᵀHG path
    whole_ev = evaluate(p, q, method="augmented")
    assert whole_ev.result.dtheta.shape == (500, 18 - 3, 12)  # Δθ̇ formed in full there
    whole = fields(p, whole_ev, need)
    assert set(streamed) == set(whole)
    for key, v in streamed.items():
        _close(v, whole[key])
    assert ("FL_KFE", "G_omega") in streamed


@pytest.mark.parametrize("need, present, absent", [
    (("G_omega",), {"G_min_omega"}, {"G_min"}),
    (("G_v",), {"G_min"}, {"G_min_omega"}),
    (("G_omega", "G_v"), {"G_min", "G_min_omega"}, set()),
    (("G_m", "G_min"), {"G_min", "G_min_omega"}, set()),
])
def test_g_min_follows_the_gains_asked_for(tmp_path, need, present, absent):
    """G_min is computed with G_v (or on its own name), G_min_omega with G_ω: a map of G_ω
    alone does not pay for the sorted columns of G_v (issue 27)."""
    p = _solo(tmp_path)
    q = _grid(p, n=64, seed=3)
    out = evaluate_fields(p, lambda s, e: q[s:e], len(q), need, method="augmented", workers=1)
    groups = {k[0] for k in out}
    assert present <= groups and not (absent & groups)
    ref = evaluate(p, q, method="augmented")  # every gain: both G_min
    for grp in present:
        for n in ("inf", "2"):
            _close(out[(grp, n)], getattr(ref, grp)[n])


def _armed_quad(tmp_path, contact: str):
    """A quadruped with armature on its free joint and on every leg joint (MJCF), every joint
    balancing: the passive rows must carry the dofs' armature as the dense GᵀHG does."""
    legs = "".join(quad_leg_xml(nm, x, y) for nm, x, y in (
        ("fl", 0.2, 0.1), ("fr", 0.2, -0.1), ("hl", -0.2, 0.1), ("hr", -0.2, -0.1)))
    legs = legs.replace('axis="0 1 0"/>', 'axis="0 1 0" armature="0.02"/>') \
        .replace('axis="1 0 0"/>', 'axis="1 0 0" armature="0.035"/>')
    xml = QUAD_XML.format(legs=legs).replace('<freejoint name="root"/>',
                                             '<joint name="root" type="free" armature="0.1"/>')
    (tmp_path / "quad.xml").write_text(xml)
    return bind(load_model(tmp_path / "quad.xml"), parse_spec(f"contact: {contact}\n"))


@pytest.mark.parametrize("contact", [
    "{type: point, body: fl_foot, point: [0.01, 0, 0]}",  # three passive freedoms
    "{type: line, points: [[fl_foot, [0, 0, 0]], [hr_foot, [0.01, 0, 0]]]}\nlevel: true",  # one
    # a compliant sole: the contact point moves over the foot as it turns (the contact rate)
    "{type: area, foot: {body: fl_foot, size: [0.04, 0.03], center: [0, 0, -0.02]}, "
    "stiffness: [2000, 3000]}\nlevel: true",
])
@pytest.mark.parametrize("need", [("G_omega",), ("G_v", "G_omega", "G_m", "G_o")])
def test_passive_rows_with_armature_and_chains(tmp_path, monkeypatch, contact, need):
    """The mapping's parts of G (a free base's six rows, filled only in the passive columns and
    those of the joints between the contact and the base) and the Δċ of H_pp's three-column
    solve (G_ω alone) equal the dense GᵀHG route and MuJoCo's own per-point H and J (mj_fullM
    with the armature, mj_jacSubtreeCom)."""
    p = _armed_quad(tmp_path, contact)
    assert p.batch_dynamics.armature._arm_any
    rng = np.random.default_rng(4)
    q = np.tile(p.configuration({}), (300, 1))
    m = p.model
    for j in range(1, m.njnt):
        q[:, m.jnt_qposadr[j]] += rng.uniform(-0.6, 0.6, len(q))
    mr = p.mapping.apply(q)
    assert mr.dense is not None and rows.usable(p.batch_dynamics, mr, p.mapping.passive, p.S)
    assert len(mr.dense.cols) < mr.G.shape[2]  # the parts are fewer columns than G
    streamed = evaluate_fields(p, lambda s, e: q[s:e], len(q), need, method="augmented",
                               workers=1)
    point = fields(p, evaluate(p, q[:30], method="jacobian"), need)
    monkeypatch.setattr(rows, "usable", lambda *a: False)  # the full GᵀHG path
    whole = fields(p, evaluate(p, q, method="augmented"), need)
    assert set(streamed) <= set(whole) and set(streamed) <= set(point)  # (+ T_c of a line)
    assert np.isfinite(streamed[("fr_kfe", "G_omega")]).all()
    for key, v in streamed.items():
        _close(v, whole[key])
        if key[0] != "base_pose":
            _close(v[:30], point[key], 1e-9)


@pytest.mark.parametrize("need", [("G_omega",), ("G_v", "G_omega", "G_m", "G_o")])
def test_working_memory_estimate_of_the_passive_rows(tmp_path, need):
    """A map's chunk size comes from its working memory per point (evaluate.work_bytes):
    for H_θ's passive rows it bounds what a chunk really allocates (numpy's allocations as
    tracemalloc counts them) without overstating it several times over (which would cut a
    humanoid's map into chunks of a few hundred points, each paying the batch's overhead)."""
    import tracemalloc

    from velgain_cli.evaluate.chunks import work_bytes
    from velgain_cli.evaluate.core import _dynamics, _math

    p = _solo(tmp_path)
    n = 4096
    q = _grid(p, n=n, seed=5)
    p.batch_for(n)
    fields(p, _math(p, "augmented", *_dynamics(p, q[:64], "augmented"), need=need, steps=False),
           need)  # warm: the index maps built
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        out = fields(p, _math(p, "augmented", *_dynamics(p, q, "augmented"), need=need,
                              steps=False), need)
        peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    work = peak - sum(v.nbytes for v in out.values())
    assert work > 0
    assert work_bytes(p) * n >= peak
    assert work_bytes(p) * n <= 6 * work


def test_passive_rows_of_one_contact_geometry(tmp_path, monkeypatch):
    """A map over the raised legs' joints (the stance leg and the base the same at every
    point): the mapping's parts of G are one map broadcast over the points, read once; the
    gains equal the dense route and MuJoCo's per-point H and J."""
    p = _armed_quad(tmp_path, "{type: point, body: fl_foot, point: [0.01, 0, 0]}")
    m = p.model
    q = np.tile(p.configuration({}), (200, 1))
    rng = np.random.default_rng(7)
    for name in ("fr_kfe", "hl_hfe"):
        q[:, m.jnt_qposadr[m.joint(name).id]] += rng.uniform(-0.6, 0.6, len(q))
    mr = p.mapping.apply(q)
    assert mr.dense is not None and mr.dense.values.strides[0] == 0
    need = ("G_v", "G_omega", "G_m", "G_o")
    streamed = evaluate_fields(p, lambda s, e: q[s:e], len(q), need, method="augmented",
                               workers=1)
    point = fields(p, evaluate(p, q[:20], method="jacobian"), need)
    monkeypatch.setattr(rows, "usable", lambda *a: False)
    whole = fields(p, evaluate(p, q, method="augmented"), need)
    assert np.ptp(streamed[("fr_kfe", "G_omega")], axis=0).max() > 1e-3  # the gains vary
    for key, v in streamed.items():
        _close(v, whole[key])
        if key[0] != "base_pose":
            _close(v[:20], point[key], 1e-9)
