"""Planar floating bases (two slides and a hinge), contacts welded to the world, gains that do not
depend on how an axis is written, and G_v's direction (issue 10, items 2, 3, 7, 8).

The expected values come from derivations written here with MuJoCo's raw Jacobians and mass
matrix (not through velgain's mappings, frames or binders), from a constrained-impulse (KKT)
solution, from MuJoCo simulations (``verify``) and from stated invariances.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
from builders import HOP_Q, erd_urdf, gains_at, hopper_xml

from velgain_cli import api_grid
from velgain_cli.bind import bind
from velgain_cli.check import run_rule
from velgain_cli.errors import ModelError, SpecError
from velgain_cli.model import load_model
from velgain_cli.outputs.records import record
from velgain_cli.plots import BANDS
from velgain_cli.spec import parse_spec
from velgain_cli.verify import verify

Y = np.array([0.0, 1.0, 0.0])
UP = np.array([0.0, 0.0, 1.0])


def _load(xml: str, spec: str, tmp_path: Path, name: str = "m"):
    p = tmp_path / f"{name}.xml"
    p.write_text(xml)
    sp = parse_spec(spec)
    return bind(load_model(p, floating_base=sp.floating_base), sp)


# ---- models in the style of dm_control / gymnasium ------------------------------------------


def _leg(side: str, knee_axis: str, dx: float) -> str:
    return f"""
      <body name="{side}_thigh" pos="{dx} 0 -0.2">
        <joint name="{side}_hip" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.45" size=".05"/>
        <body name="{side}_leg" pos="0 0 -0.45">
          <joint name="{side}_knee" type="hinge" axis="{knee_axis}"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.5" size=".04"/>
          <body name="{side}_foot" pos="0 0 -0.5">
            <joint name="{side}_ankle" type="hinge" axis="0 1 0"/>
            <geom type="capsule" fromto="0 0 0 0.2 0 0" size=".05"/>
            <site name="{side}_toe" pos="0.2 0 0"/>
          </body>
        </body>
      </body>"""


def walker_xml(left_knee_axis: str = "0 1 0") -> str:
    """A walker-like robot: root slides z, x then the hinge (dm_control's order), two legs."""
    return f"""
<mujoco model="walkerlike">
  <worldbody>
    <body name="torso" pos="0 0 1.3">
      <joint name="rootz" type="slide" axis="0 0 1"/>
      <joint name="rootx" type="slide" axis="1 0 0"/>
      <joint name="rooty" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0.3 0 0 -0.2" size=".07"/>
      {_leg("right", "0 1 0", 0.02)}
      {_leg("left", left_knee_axis, -0.03)}
    </body>
  </worldbody>
</mujoco>"""


WALK_Q = {"rooty": -0.1, "right_hip": 0.3, "right_knee": -0.5, "right_ankle": 0.4,
          "left_hip": -0.6, "left_knee": -0.9, "left_ankle": 0.2}


def independent_planar(m: mujoco.MjModel, q: np.ndarray, site: str, hinge: str,
                       act: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """G_v, G_omega per unit of each actuated joint's own q: the two slides solved from the toe's
    zero velocity in the x-z plane, then Eq. 19 and Eq. 7 about +y (x̂ = up × y = −x)."""
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    sid = m.site(site).id
    p = d.site_xpos[sid].copy()
    jp = np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jp, None, sid)
    slides = [m.joint(j).dofadr[0] for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE]
    cols = [m.joint(hinge).dofadr[0]] + [m.joint(j).dofadr[0] for j in act]
    Jxz = jp[[0, 2]]
    G = np.zeros((m.nv, len(cols)))
    G[slides] = -np.linalg.solve(Jxz[:, slides], Jxz[:, cols])
    G[cols, np.arange(len(cols))] = 1.0
    H = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, H)
    Hth = G.T @ H @ G
    root = 1
    Jc = np.zeros((3, m.nv))
    mujoco.mj_jacSubtreeCom(m, d, Jc, root)
    c = d.subtree_com[root] - p
    c[1] = 0.0
    gv, gw = [], []
    for k in range(1, len(cols)):
        dth = np.zeros(len(cols))
        dth[k] = 1.0
        dth[0] = -Hth[0, k] / Hth[0, 0]  # Eq. 19
        dc = Jc @ G @ dth
        gv.append(-dc[0])  # x̂ = up × y = −x
        gw.append(np.cross(c, dc)[1] / (c @ c))  # Eq. 7 about +y
    return np.array(gv), np.array(gw)


def _signs(m: mujoco.MjModel, act, contact_body: str) -> np.ndarray:
    """The sign applied per joint: its axis along ±y (= n), times −1 for a joint on the path
    from the contact body up to the root (written root → contact: its child is nearer the
    contact), so that each gain is measured from the contact outward."""
    path, b = set(), m.body(contact_body).id
    while b > 0:
        path.add(b)
        b = int(m.body_parentid[b])
    return np.array([np.sign(m.joint(j).axis @ Y) * (-1 if int(m.joint(j).bodyid[0]) in path
                                                       else 1) for j in act])


@pytest.mark.parametrize("leg_axis,root_axis,order", [
    ("0 1 0", "0 1 0", ("rootx", "rootz", "rooty")),
    ("0 -1 0", "0 1 0", ("rootx", "rootz", "rooty")),
    ("0 -1 0", "0 -1 0", ("rooty", "rootz", "rootx")),
])
@pytest.mark.parametrize("method", ["jacobian", "augmented"])
def test_hopper_on_toe_matches_independent_derivation(tmp_path, leg_axis, root_axis, order, method):
    spec = "floating_base: true\ncontact: {type: point, site: touch_toe}\n"
    pr = _load(hopper_xml(leg_axis, root_axis, order), spec, tmp_path)
    assert pr.frame.kind == "planar" and pr.model.nq == 6  # no free joint added
    q = pr.configuration(HOP_Q)
    ev = gains_at(pr, q, method)
    act = list(pr.actuated_names)
    gv, gw = independent_planar(pr.model, ev.qpos[0], "touch_toe", "rooty", act)
    s = _signs(pr.model, act, "foot")
    np.testing.assert_allclose(ev.result.G_v[0], gv * s, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ev.result.G_omega[0], gw * s, rtol=0, atol=1e-9)
    assert abs(gw).min() > 1e-3  # not a trivially zero comparison
    assert pr.mass == pytest.approx(float(pr.model.body_subtreemass[1]), abs=0)


def test_axis_written_as_minus_y_gives_the_same_gains(tmp_path):
    spec = "floating_base: true\ncontact: {type: point, body: foot, point: [0.26, 0, 0]}\n"
    a = _load(hopper_xml("0 1 0"), spec, tmp_path, "a")
    b = _load(hopper_xml("0 -1 0"), spec, tmp_path, "b")
    qb = dict(HOP_Q, leg_joint=-HOP_Q["leg_joint"])  # the same physical pose
    ea, eb = gains_at(a, a.configuration(HOP_Q)), gains_at(b, b.configuration(qb))
    np.testing.assert_allclose(eb.result.G_omega, ea.result.G_omega, rtol=0, atol=1e-12)
    np.testing.assert_allclose(eb.result.G_v, ea.result.G_v, rtol=0, atol=1e-12)
    assert record(b, eb)["axis_sign"] == {"thigh_joint": 1, "leg_joint": -1, "foot_joint": 1}


@pytest.mark.parametrize("knee_axis", ["0 1 0", "0 -1 0"])
def test_walker_on_toe_matches_independent_derivation(tmp_path, knee_axis):
    spec = "floating_base: true\ncontact: {type: point, site: right_toe}\n"
    pr = _load(walker_xml(knee_axis), spec, tmp_path)
    q = pr.configuration(WALK_Q)
    for method in ("jacobian", "augmented"):
        ev = gains_at(pr, q, method)
        act = list(pr.actuated_names)
        assert len(act) == 6
        gv, gw = independent_planar(pr.model, ev.qpos[0], "right_toe", "rooty", act)
        s = _signs(pr.model, act, pr.model.body(pr.model.site("right_toe").bodyid[0]).name)
        np.testing.assert_allclose(ev.result.G_v[0], gv * s, rtol=0, atol=1e-9)
        np.testing.assert_allclose(ev.result.G_omega[0], gw * s, rtol=0, atol=1e-9)


def test_site_and_body_point_forms_agree_and_toe_is_at_rest(tmp_path):
    a = _load(hopper_xml(), "floating_base: true\ncontact: {type: point, site: touch_toe}\n",
              tmp_path, "a")
    b = _load(hopper_xml(), "contact: {type: point, body: foot, point: [0.26, 0, 0]}\n", tmp_path, "b")
    ea, eb = gains_at(a, a.configuration(HOP_Q)), gains_at(b, b.configuration(HOP_Q))
    np.testing.assert_array_equal(ea.result.G_omega, eb.result.G_omega)
    # the mapping's G leaves the toe at rest: its in-plane velocity J G θ̇ = 0
    m, mr = a.model, a.mapping.apply(ea.qpos)
    d = mujoco.MjData(m)
    d.qpos[:] = mr.qpos[0]
    mujoco.mj_forward(m, d)
    jp = np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jp, None, m.site("touch_toe").id)
    assert np.abs(jp @ a.mapping.velocity_map(mr, 0, m.nv)).max() < 1e-12
    assert np.abs(d.site_xpos[m.site("touch_toe").id][[0, 2]]).max() < 1e-12  # at the origin


def test_verify_planar_floating(tmp_path):
    pr = _load(walker_xml("0 -1 0"), "floating_base: true\ncontact: {type: point, site: right_toe}\n",
               tmp_path)
    checks = verify(pr, pr.configuration(WALK_Q))
    assert len(checks) == 12 and max(c.rel for c in checks) < 1e-8
    hop = _load(hopper_xml(), "floating_base: true\ncontact: {type: point, site: touch_toe}\n",
                tmp_path, "hop")
    checks = verify(hop, hop.configuration({"rooty": 0.1, "thigh_joint": -0.3, "leg_joint": 0.5}))
    assert max(c.rel for c in checks) < 1e-8


def test_planar_floating_advice_does_not_loop(tmp_path):
    one_hinge = """<mujoco><worldbody><body name="b"><joint name="h" type="hinge" axis="0 1 0"/>
      <geom size=".1" fromto="0 0 0 0 0 1" type="capsule"/><body name="c" pos="0 0 1">
      <joint name="k" type="hinge" axis="0 1 0"/><geom size=".1"/></body></body></worldbody></mujoco>"""
    p = tmp_path / "h.xml"
    p.write_text(one_hinge)
    with pytest.raises(ModelError) as e:
        load_model(p, floating_base=True)
    assert "floating_base: false" in str(e.value) and "contact.joint" in str(e.value)
    with pytest.raises(SpecError) as e2:
        bind(load_model(p), parse_spec("contact: {type: point, body: c, point: [0, 0, 0]}\n"))
    assert "planar root" in str(e2.value) and "floating_base: true" not in str(e2.value)


# ---- contacts welded to the world -----------------------------------------------------------


def kkt_gains(m: mujoco.MjModel, q: np.ndarray, robot_body: str, contact: str, held: list[str],
              act: str) -> tuple[float, float]:
    """A constrained impulse on the whole model: H Δv = E λ, held joints' Δv = 0, the actuated
    joint's Δv = 1 (the other robot joints are free of force only if passive — here the
    contact); the CoM step of ``robot_body``'s subtree; Eq. 7 about the contact hinge axis."""
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    H = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, H)
    rows = [m.joint(j).dofadr[0] for j in held + [act]]
    E = np.zeros((m.nv, len(rows)))
    E[rows, np.arange(len(rows))] = 1.0
    K = np.block([[H, -E], [E.T, np.zeros((len(rows), len(rows)))]])
    rhs = np.concatenate([np.zeros(m.nv), np.zeros(len(held)), [1.0]])
    dv = np.linalg.solve(K, rhs)[: m.nv]
    b = m.body(robot_body).id
    Jc = np.zeros((3, m.nv))
    mujoco.mj_jacSubtreeCom(m, d, Jc, b)
    dc = Jc @ dv
    jid = m.joint(contact).id
    n = d.xaxis[jid]
    c = d.subtree_com[b] - d.xanchor[jid]
    c -= (c @ n) * n
    xhat = np.cross(UP, n)
    sign = np.sign(d.xaxis[m.joint(act).id] @ n)
    return float(xhat @ dc) * sign, float(np.cross(c, dc) @ n / (c @ c)) * sign


def test_example_robot_data_double_pendulum_on_its_first_joint():
    path = erd_urdf("double_pendulum.urdf")
    pr = bind(load_model(path), parse_spec("contact: {type: point, joint: joint1}\n"))
    # the robot is what moves with joint1: link1 and link2, not the fixed base_link
    import xml.etree.ElementTree as ET

    links = {ln.get("name"): float(ln.find("inertial/mass").get("value"))
             for ln in ET.parse(path).getroot().iter("link") if ln.find("inertial") is not None}
    assert pr.mass == pytest.approx(links["link1"] + links["link2"], rel=1e-12)
    q = pr.configuration({"joint1": 0.3, "joint2": -0.7})
    for method in ("jacobian", "augmented"):
        ev = gains_at(pr, q, method)
        gv, gw = kkt_gains(pr.model, q, "link1", "joint1", [], "joint2")
        assert ev.result.G_v[0, 0] == pytest.approx(gv, abs=1e-12)
        assert ev.result.G_omega[0, 0] == pytest.approx(gw, abs=1e-12)
    assert max(c.rel for c in verify(pr, q)) < 1e-9


def cartpole2_xml(hinge2_axis: str = "0 1 0", with_cart: bool = True) -> str:
    """A gymnasium-style inverted double pendulum (a cart on a slide, two poles)."""
    poles = f"""
      <body name="pole" pos="0 0 0">
        <joint name="hinge" type="hinge" axis="0 1 0"/>
        <geom name="cpole" type="capsule" fromto="0 0 0 0.05 0 0.6" size="0.045"/>
        <body name="pole2" pos="0.05 0 0.6">
          <joint name="hinge2" type="hinge" axis="{hinge2_axis}"/>
          <geom name="cpole2" type="capsule" fromto="0 0 0 0 0 0.6" size="0.045"/>
        </body>
      </body>"""
    if with_cart:
        body = f"""<body name="cart" pos="0 0 0.1">
      <joint name="slider" type="slide" axis="1 0 0"/>
      <geom name="cart" type="capsule" fromto="-0.1 0 0 0.1 0 0" size="0.1"/>{poles}
    </body>"""
    else:
        body = f'<body name="mount" pos="0.25 0 0.1">{poles}</body>'
    return f"""<mujoco model="cartpole2"><worldbody>
    <geom name="rail" type="capsule" fromto="-1 0 0 1 0 0" size="0.02"/>
    {body}</worldbody></mujoco>"""


def test_inverted_double_pendulum_with_slider_held(tmp_path):
    spec = "contact: {type: point, joint: hinge}\n"
    pr = _load(cartpole2_xml(), spec, tmp_path, "cart")
    assert pr.ground_joints == ("slider",) and pr.actuated_names == ("hinge2",)
    m = pr.model
    assert pr.mass == pytest.approx(float(m.body_subtreemass[m.body("pole").id]), abs=0)
    assert pr.mass < float(m.body_subtreemass[m.body("cart").id])  # the cart is the ground
    q = pr.configuration({"slider": 0.25, "hinge": 0.2, "hinge2": -0.5})
    gv, gw = kkt_gains(m, q, "pole", "hinge", ["slider"], "hinge2")
    # the same poles on a world-fixed mount at the cart's place: the same robot
    fixed = _load(cartpole2_xml(with_cart=False), spec, tmp_path, "fixed")
    qf = fixed.configuration({"hinge": 0.2, "hinge2": -0.5})
    for method in ("jacobian", "augmented", "direct"):
        ev = gains_at(pr, q, method)
        assert ev.result.G_v[0, 0] == pytest.approx(gv, abs=1e-12)
        assert ev.result.G_omega[0, 0] == pytest.approx(gw, abs=1e-12)
        ef = gains_at(fixed, qf, method)
        assert ev.result.G_omega[0, 0] == pytest.approx(ef.result.G_omega[0, 0], abs=1e-12)
        assert ev.result.c[0] == pytest.approx(ef.result.c[0], abs=1e-12)
    assert max(c.rel for c in verify(pr, q)) < 1e-6
    rec = record(pr, gains_at(pr, q))
    assert rec["contact"]["ground_joints"] == ["slider"]


def test_held_ground_hinge_and_refusals(tmp_path):
    """A triple pendulum standing on its middle hinge, the first hinge held at 0.4 rad (the
    first link is ground); the ground hinge may not balance."""
    xml = """<mujoco><worldbody><body name="a"><joint name="q1" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.5" size=".04"/>
      <body name="b" pos="0 0 0.5"><joint name="q2" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0.1 0 0.5" size=".04"/>
      <body name="c" pos="0.1 0 0.5"><joint name="q3" type="hinge" axis="0 -1 0"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.5" size=".04"/></body></body></body>
      </worldbody></mujoco>"""
    pr = _load(xml, "contact: {type: point, joint: q2}\n", tmp_path)
    q = pr.configuration({"q1": 0.4, "q2": -0.3, "q3": 0.8})
    ej, ea = gains_at(pr, q, "jacobian"), gains_at(pr, q, "augmented")
    gv, gw = kkt_gains(pr.model, q, "b", "q2", ["q1"], "q3")
    for ev in (ej, ea):
        assert ev.result.G_v[0, 0] == pytest.approx(gv, abs=1e-12)
        assert ev.result.G_omega[0, 0] == pytest.approx(gw, abs=1e-12)
    assert max(c.rel for c in verify(pr, q)) < 1e-6
    with pytest.raises(SpecError, match="part of the ground"):
        _load(xml, "contact: {type: point, joint: q2}\nactuated: [q1, q3]\n", tmp_path)


# ---- signs that do not depend on how an axis is written (item 7) ----------------------------


def acrobot_xml(elbow_axis: str) -> str:
    """dm_control-acrobot-like: two capsule links, the shoulder hinge (contact) at the world; the
    lower arm heavier and bent (no mirror symmetry to hide a sign)."""
    return f"""<mujoco model="acrobot"><worldbody>
  <body name="upper_arm" pos="0 0 2">
    <joint name="shoulder" type="hinge" axis="0 1 0"/>
    <geom type="capsule" fromto="0 0 0 0 0 1" size="0.049" mass="1"/>
    <body name="lower_arm" pos="0 0 1">
      <joint name="elbow" type="hinge" axis="{elbow_axis}"/>
      <geom type="capsule" fromto="0 0 0 0.4 0 1" size="0.049" mass="2"/>
    </body>
  </body></worldbody></mujoco>"""


ACRO_SPEC = """contact: {type: point, joint: shoulder}
check:
  - {name: strong, joint: elbow, gain: G_omega, over: {shoulder: "-0.4:0.4:9", elbow: "-1:1:21"}, max: -0.02}
  - {name: one sign, joint: elbow, gain: G_omega, over: {shoulder: "-0.4:0.4:9", elbow: "-1:1:21"},
     no_sign_change: true}
  - {name: wide, joint: elbow, gain: G_omega, over: {shoulder: "-2:2:9", elbow: "-3:3:21"},
     no_sign_change: true}
  - {name: too strict, joint: elbow, gain: G_omega, over: {shoulder: "-0.4:0.4:9", elbow: "-1:1:21"},
     max: -0.06}
  - {name: G_v, joint: elbow, gain: G_v, over: {elbow: "-1:1:21"}, min: 0}
"""


def test_acrobot_elbow_axis_minus_y_same_picture_and_verdicts(tmp_path):
    pos = _load(acrobot_xml("0 1 0"), ACRO_SPEC, tmp_path, "pos")
    neg = _load(acrobot_xml("0 -1 0"), ACRO_SPEC, tmp_path, "neg")
    rp = api_grid.map(pos, "shoulder=-3:3:25", "elbow=-3:3:25", ("G_omega", "G_v"))
    rn = api_grid.map(neg, "shoulder=-3:3:25", "elbow=-3:3:25", ("G_omega", "G_v"))
    for g in ("G_omega", "G_v"):  # the same configuration is elbow = e in one, −e in the other
        np.testing.assert_allclose(rn.gain("elbow", g), rp.gain("elbow", g)[:, ::-1], rtol=0,
                                   atol=1e-12)
    gp = rp.gain("elbow", "G_omega")
    assert np.nanmax(gp) < 0  # the acrobot's elbow: the usual sign everywhere, in both models
    assert not np.allclose(gp, gp[:, ::-1], atol=1e-3)  # not symmetric in the elbow
    # at the upright pose the elbow's gain is negative for both: the usual, balancing sign
    up_p = gains_at(pos, pos.configuration({})).result.G_omega[0, 0]
    up_n = gains_at(neg, neg.configuration({})).result.G_omega[0, 0]
    assert up_p < 0 and up_n == pytest.approx(up_p, abs=1e-15)
    vp = [run_rule(pos, i, r, pos.model.qpos0) for i, r in enumerate(pos.spec.check)]
    vn = [run_rule(neg, i, r, neg.model.qpos0) for i, r in enumerate(neg.spec.check)]
    assert [v.passed for v in vn] == [v.passed for v in vp]
    assert [v.worst_value for v in vn] == pytest.approx([v.worst_value for v in vp], abs=1e-12)
    assert {v.passed for v in vp} == {True, False}  # both verdicts occur


def test_map_legend_words():
    assert "reversed sign" in BANDS[0][3] and "cannot" not in BANDS[0][3]
    from velgain_cli.plots._mpl import _legend_handles

    labels = [h.get_label() for h in _legend_handles()]
    assert any("balancing impossible" in t for t in labels)
    assert any("reversed sign" in t for t in labels)


# ---- G_v's direction (item 8) ---------------------------------------------------------------


def test_g_v_direction_reported(tmp_path):
    pr = _load(acrobot_xml("0 1 0"), "contact: {type: point, joint: shoulder}\n", tmp_path)
    q = pr.configuration({"shoulder": 0.3, "elbow": 0.5})
    rec = record(pr, gains_at(pr, q))
    assert rec["G_v_direction"] == [-1.0, 0.0, 0.0]  # up × (+y) = −x for dm_control-style models
    # G_v is the CoM velocity step along that vector: an impulse simulated in MuJoCo
    chk = [c for c in verify(pr, q) if c.gain == "G_v"][0]
    assert chk.simulated[0] == pytest.approx(rec["gains"]["elbow"]["G_v"], rel=1e-9)
    d = mujoco.MjData(pr.model)
    d.qpos[:] = q
    mujoco.mj_forward(pr.model, d)
    # independently: the acrobot's elbow step, by the KKT impulse, moves the CoM by −x·Δċ
    gv, _ = kkt_gains(pr.model, q, "upper_arm", "shoulder", [], "elbow")
    assert rec["gains"]["elbow"]["G_v"] == pytest.approx(gv, abs=1e-12)
    sp = _load("""<mujoco><worldbody><body name="a" pos="0 0 0"><joint name="b" type="ball"/>
      <geom type="capsule" fromto="0 0 0 0 0 1" size=".05"/><body name="c" pos="0 0 1">
      <joint name="e" type="hinge" axis="0 1 0"/><geom type="capsule" fromto="0 0 0 .3 0 .5"
      size=".05"/></body></body></worldbody></mujoco>""", "contact: {type: point, joint: b}\n",
               tmp_path, "sp")
    assert record(sp, gains_at(sp, sp.model.qpos0))["G_v_direction"] == [[1.0, 0.0, 0.0],
                                                                         [0.0, 1.0, 0.0]]


def test_cli_table_json_and_hdf5_report_direction_and_signs(tmp_path, capsys):
    import json

    import h5py

    from velgain_cli.cli import main

    (tmp_path / "a.xml").write_text(acrobot_xml("0 -1 0"))
    (tmp_path / "a.yaml").write_text("contact: {type: point, joint: shoulder}\n")
    base = [str(tmp_path / "a.xml"), "-s", str(tmp_path / "a.yaml"), "-q", "elbow=0.3"]
    assert main(["gains", *base]) == 0
    out = " ".join(capsys.readouterr()[0].split())
    assert "G_v along x̂ = up × n = [-1, 0, 0]" in out and "against n" in out and "elbow" in out
    assert main(["gains", *base, "-f", "json"]) == 0
    rec = json.loads(capsys.readouterr()[0])
    assert rec["axis_sign"] == {"elbow": -1} and rec["G_v_direction"] == [-1.0, 0.0, 0.0]
    h5 = tmp_path / "m.h5"
    assert main(["map", str(tmp_path / "a.xml"), "-s", str(tmp_path / "a.yaml"),
                 "--x", "shoulder=-0.2:0.2:3", "--y", "elbow=-0.2:0.2:3", "-o", str(h5)]) == 0
    capsys.readouterr()
    with h5py.File(h5) as f:
        assert list(f.attrs["G_v_direction"]) == [-1.0, 0.0, 0.0]
        assert json.loads(f.attrs["axis_sign"]) == {"elbow": -1}


def test_default_contact_skips_fixed_base_links_and_site_on_a_free_base(tmp_path):
    pr = bind(load_model(erd_urdf("double_pendulum.urdf")), parse_spec(""))
    assert pr.contact_joints == ("joint1",) and pr.actuated_names == ("joint2",)
    # a free-joint base takes the same site: form as a planar one
    xml = """<mujoco><worldbody><body name="t" pos="0 0 1"><geom type="capsule" size=".05"
      fromto="0 0 0 0 0 .4"/><body name="s" pos="0 0 0"><joint name="k" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 .1 0 -1" size=".05"/><site name="toe" pos=".1 0 -1"/>
      </body></body></worldbody></mujoco>"""
    a = _load(xml, "floating_base: true\ncontact: {type: point, site: toe}\n", tmp_path, "a")
    b = _load(xml, "floating_base: true\ncontact: {type: point, body: s, point: [.1, 0, -1]}\n",
              tmp_path, "b")
    assert a.frame.kind == "spatial"
    ea, eb = gains_at(a, a.model.qpos0), gains_at(b, b.model.qpos0)
    np.testing.assert_array_equal(ea.result.G_omega, eb.result.G_omega)
    with pytest.raises(SpecError, match="planar floating base"):
        _load(hopper_xml(), "contact: {type: line, points: [[foot, [0, 0, 0]], [foot, [.2, 0, 0]]]}\n",
              tmp_path, "c")


# ---- a planar floating base on a rolling foot (optional part of item 3) ---------------------


ROLL_SPEC = ("floating_base: true\ncontact: {type: rolling, foot: {body: foot, shape: circle, "
             "radius: 0.1, center: [0.05, 0, -0.05]}}\n")


def test_hopper_on_a_rolling_foot_matches_independent_derivation(tmp_path):
    """The slides from the contact material point's zero velocity, Eq. 19, and Eq. 7 with the
    CoM step taken relative to the contact point, which a circle of radius r moves by r per
    radian of the foot's rotation about +y, along +x (v_centre = ω × (C − P))."""
    xml = hopper_xml("0 -1 0").replace(
        '<site name="touch_toe" pos="0.26 0 0"/>',
        '<site name="touch_toe" pos="0.26 0 0"/><geom type="sphere" size=".1" pos=".05 0 -.05"/>')
    pr = _load(xml, ROLL_SPEC, tmp_path)
    q = pr.configuration({"rooty": 0.1, "thigh_joint": -0.3, "leg_joint": -0.5, "foot_joint": 0.2})
    ev = gains_at(pr, q)
    m, d = pr.model, mujoco.MjData(pr.model)
    d.qpos[:] = ev.qpos[0]
    mujoco.mj_forward(m, d)
    foot = m.body("foot").id
    centre = d.xpos[foot] + d.xmat[foot].reshape(3, 3) @ np.array([0.05, 0, -0.05])
    P = centre - 0.1 * UP
    assert abs(P[0]) < 1e-12 and abs(P[2]) < 1e-12  # placed at the origin, on the ground
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jac(m, d, jp, jr, P, foot)
    act = list(pr.actuated_names)
    slides = [m.joint("rootx").dofadr[0], m.joint("rootz").dofadr[0]]
    cols = [m.joint("rooty").dofadr[0]] + [m.joint(j).dofadr[0] for j in act]
    G = np.zeros((m.nv, len(cols)))
    G[slides] = -np.linalg.solve(jp[[0, 2]][:, slides], jp[[0, 2]][:, cols])
    G[cols, np.arange(len(cols))] = 1.0
    H = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, H)
    Hth = G.T @ H @ G
    Jc = np.zeros((3, m.nv))
    mujoco.mj_jacSubtreeCom(m, d, Jc, 1)
    c = d.subtree_com[1] - P
    s = _signs(m, act, "foot")
    for k in range(len(act)):
        dth = np.zeros(len(cols))
        dth[k + 1] = 1.0
        dth[0] = -Hth[0, k + 1] / Hth[0, 0]
        dv = G @ dth
        dc = Jc @ dv - 0.1 * (jr[1] @ dv) * np.array([1.0, 0, 0])
        assert ev.result.G_v[0, k] == pytest.approx(-dc[0] * s[k], abs=1e-9)
        assert ev.result.G_omega[0, k] == pytest.approx(np.cross(c, dc)[1] / (c @ c) * s[k], abs=1e-9)
    ea = gains_at(pr, q, "augmented")
    np.testing.assert_allclose(ea.result.G_omega, ev.result.G_omega, rtol=0, atol=1e-12)
    assert pr.mapping.contact_radius(ev.qpos[0]) == pytest.approx(0.1)
    checks = verify(pr, q)  # the slides tied by the linearised rolling constraint
    assert max(c.rel for c in checks) < 1e-8
