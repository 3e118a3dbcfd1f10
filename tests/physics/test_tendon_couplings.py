"""Fixed-tendon equalities (dm_control's quadruped couples each leg's joints this way) are
linear couplings: the dependent joint follows the others, in the configuration and in the
velocity map. Checked against an independent calculation that eliminates the coupled joints by
hand (G = ∂q̇/∂θ̇ written out from raw mj_jac, H_θ = GᵀHG from raw mj_fullM, the impulse
response solved), against MuJoCo's own equality residual, and against a simulated impulse."""

from __future__ import annotations

import warnings

import mujoco
import numpy as np
import pytest
from builders import problem_from

from velgain_cli.errors import ModelError, SpecError
from velgain_cli.evaluate import evaluate
from velgain_cli.model import load_model
from velgain_cli.verify import verify

LEG = """
    <body name="hip_{s}" pos="{x} {y} 0">
      <joint name="hip_{s}" axis="0 1 0" range="-1 1"/>
      <geom type="capsule" fromto="0 0 0 {dx} 0 -0.2" size="0.03" mass="{mh}"/>
      <body name="shin_{s}" pos="{dx} 0 -0.2">
        <joint name="knee_{s}" axis="0 1 0" range="-2 2"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.025" mass="{mk}"/>
        <body name="toe_{s}" pos="0 0 -0.2">
          <joint name="ankle_{s}" axis="0.2 1 0" range="-2 2"/>
          <geom type="capsule" fromto="0 0 0 0.06 0 -0.08" size="0.02" mass="0.12"/>
          <body name="foot_{s}" pos="0.06 0 -0.08"><geom type="sphere" size="0.025" mass="0.05"/></body>
        </body>
      </body>
    </body>"""

#: dm_control's quadruped in miniature: a torso on a free joint, four 3-joint legs, and each
#: leg's joints tied by a fixed-tendon equality — one tendon held at its reference length
#: (front left, hind legs), or one tendon a linear function of another (front right).
QUAD = f"""<mujoco model="quad">
  <worldbody>
    <body name="torso" pos="0 0 0.5">
      <freejoint name="root"/>
      <geom type="box" size="0.3 0.12 0.05" mass="6"/>
      {LEG.format(s="fl", x=0.25, y=0.12, dx=0.05, mh=0.6, mk=0.3)}
      {LEG.format(s="fr", x=0.25, y=-0.12, dx=0.04, mh=0.7, mk=0.35)}
      {LEG.format(s="hl", x=-0.25, y=0.12, dx=-0.05, mh=0.65, mk=0.3)}
      {LEG.format(s="hr", x=-0.25, y=-0.12, dx=-0.03, mh=0.6, mk=0.32)}
    </body>
  </worldbody>
  <tendon>
    <fixed name="coupling_fl"><joint joint="knee_fl" coef="1"/><joint joint="ankle_fl" coef="1"/></fixed>
    <fixed name="ank_fr"><joint joint="ankle_fr" coef="2"/><joint joint="hip_fr" coef="0.5"/></fixed>
    <fixed name="knee_fr"><joint joint="knee_fr" coef="1"/></fixed>
    <fixed name="coupling_hl"><joint joint="hip_hl" coef="0.3"/><joint joint="knee_hl" coef="1"/>
      <joint joint="ankle_hl" coef="-0.5"/></fixed>
    <fixed name="coupling_hr"><joint joint="hip_hr" coef="0.3"/><joint joint="knee_hr" coef="1"/>
      <joint joint="ankle_hr" coef="-0.5"/></fixed>
  </tendon>
  <equality>
    <tendon name="coupling_front_left" tendon1="coupling_fl"/>
    <tendon name="coupling_front_right" tendon1="ank_fr" tendon2="knee_fr" polycoef="0.05 -0.7 0 0 0"/>
    <tendon name="coupling_hind_left" tendon1="coupling_hl" polycoef="0.1 0 0 0 0"/>
    <tendon name="coupling_hind_right" tendon1="coupling_hr"/>
  </equality>
</mujoco>"""

SPEC = "floating_base: true\ncontact: {type: point, body: foot_fl, point: [0, 0, 0]}\n"

#: ∂q_ankle/∂(hip, knee) of each leg, solved by hand from the tendon coefficients above.
ANKLE = {"fl": (0.0, -1.0), "fr": (-0.5 / 2, -0.7 / 2), "hl": (0.3 / 0.5, 1 / 0.5),
         "hr": (0.3 / 0.5, 1 / 0.5)}

Q = {"hip_fl": "0.3", "knee_fl": "-0.6", "hip_fr": "-0.2", "knee_fr": "0.5", "hip_hl": "0.25",
     "knee_hl": "-0.4", "hip_hr": "-0.1", "knee_hr": "0.7", "root": "0.02,-0.01,0.55,rpy:0.1,-0.15,0.2"}


def quad(tmp_path, spec=SPEC):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return problem_from(QUAD, spec, tmp_path, "quad")


def _jnt(m, name):
    return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)


def test_configuration_meets_mujocos_own_equalities(tmp_path):
    """The dependent (ankle) joints solve each equality as MuJoCo states it: tendon lengths
    from mj_tendon, relative to the reference lengths, the polynomial of the second tendon."""
    p = quad(tmp_path)
    assert set(p.mapping.dependent) >= {f"ankle_{s}" for s in ANKLE}
    assert not {f"ankle_{s}" for s in ANKLE} & set(p.actuated_names)
    assert set(p.actuated_names) == {f"{j}_{s}" for s in ANKLE for j in ("hip", "knee")}
    q = p.configuration(Q)
    m = p.model
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    mujoco.mj_tendon(m, d)
    L, L0 = d.ten_length, m.tendon_length0
    t = {m.tendon(i).name: i for i in range(m.ntendon)}
    rel = {n: L[i] - L0[i] for n, i in t.items()}
    np.testing.assert_allclose([rel["coupling_fl"], rel["coupling_hl"] - 0.1, rel["coupling_hr"],
                                rel["ank_fr"] - (0.05 - 0.7 * rel["knee_fr"])], 0.0, atol=1e-12)
    assert abs(q[m.jnt_qposadr[_jnt(m, "ankle_hl")]]) > 0.1  # moved, not left at its reference


def _by_hand(m: mujoco.MjModel, q: np.ndarray, foot: str, act: list[str], ankle=ANKLE):
    """G_v (k, 2) and G_ω (k, 3) per actuated joint (the others held), eliminating the ankles
    by hand.

    θ = (ω: the body's world angular velocity, 3; the actuated joints' rates). The joints'
    rates q̇_j = C θ̇_a (an ankle: ∂q_ankle/∂hip, ∂q_ankle/∂knee from ANKLE); the free joint's
    angular dofs are body-frame, Rᵀω; its linear dofs keep the foot still: v = −J_p,rest q̇_rest.
    """
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    nv, na = m.nv, len(act)
    jp = np.zeros((3, nv))
    fb = m.body(foot).id
    mujoco.mj_jac(m, d, jp, None, d.xpos[fb], fb)
    R = d.xmat[1].reshape(3, 3)
    G = np.zeros((nv, 3 + na))
    G[3:6, :3] = R.T
    for k, j in enumerate(act):
        G[m.jnt_dofadr[_jnt(m, j)], 3 + k] = 1.0
    for s, (dh, dk) in ankle.items():
        row = m.jnt_dofadr[_jnt(m, f"ankle_{s}")]
        G[row, 3 + act.index(f"hip_{s}")] = dh
        G[row, 3 + act.index(f"knee_{s}")] = dk
    np.testing.assert_allclose(jp[:, :3], np.eye(3), atol=1e-15)  # the free joint's linear dofs
    G[:3] = -jp[:, 3:] @ G[3:]
    np.testing.assert_allclose(jp @ G, 0.0, atol=1e-12)
    H = np.zeros((nv, nv))
    mujoco.mj_fullM(m, d, H)
    Hth = G.T @ H @ G
    jc = np.zeros((3, nv))
    mujoco.mj_jacSubtreeCom(m, d, jc, 1)
    c = d.subtree_com[1] - d.xpos[fb]
    gv, gw = np.zeros((na, 2)), np.zeros((na, 3))
    for k in range(na):  # an impulse on joint k (Gᵀe_j), the other actuated joints held
        keep = [0, 1, 2, 3 + k]
        dth = np.linalg.solve(Hth[np.ix_(keep, keep)], [0.0, 0.0, 0.0, 1.0])
        dc = jc @ G[:, keep] @ dth / dth[3]
        gv[k] = dc[:2]
        gw[k] = np.cross(c, dc) / (c @ c)
    return gv, gw


def test_standing_on_a_foot_equals_the_coupled_joints_eliminated_by_hand(tmp_path):
    p = quad(tmp_path)
    q = p.configuration(Q)
    r = evaluate(p, q[None]).result
    act = list(p.actuated_names)
    gv, gw = _by_hand(p.model, q, "foot_fl", act)
    # each direction is measured from the contact outward: the standing leg's joints, written
    # from the torso towards the foot, are stepped as −q (velgain_cli.signs)
    sign = np.array([-1.0 if j.endswith("_fl") else 1.0 for j in act])
    np.testing.assert_array_equal(p.sign, sign)
    gv, gw = gv * sign[:, None], gw * sign[:, None]
    np.testing.assert_allclose(r.G_v[0, :len(act)], gv, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(r.G_omega[0, :len(act)], gw, rtol=1e-9, atol=1e-12)
    # the coupling matters: with the ankles held instead, the gains differ
    held = {s: (0.0, 0.0) for s in ANKLE}
    _, gw_held = _by_hand(p.model, q, "foot_fl", act, held)
    gw_held = gw_held * sign[:, None]
    assert np.abs(gw_held - gw).max() > 1e-2 * np.abs(gw).max()


@pytest.mark.slow
def test_verify_agrees_with_the_coupled_gains(tmp_path):
    """A simulated impulse in MuJoCo, with the model's own tendon equalities in force."""
    p = quad(tmp_path)
    q = p.configuration(Q)
    checks = verify(p, q)
    assert {c.joint for c in checks} == set(p.actuated_names)
    assert max(c.rel for c in checks) < 1e-6


def test_a_dependent_joint_is_not_a_balancing_joint(tmp_path):
    with pytest.raises(SpecError, match=r"'ankle_hl' is computed from its coupling \(equality "
                       r"'coupling_hind_left'.*follows 'hip_hl', 'knee_hl'"):
        quad(tmp_path, SPEC + "actuated: [knee_hl, ankle_hl]\n")
    p = quad(tmp_path, SPEC + "actuated: [knee_hl]\n")  # the ankle follows the knee alone
    assert p.actuated_names == ("knee_hl",)
    q = p.configuration(Q)
    with pytest.raises(Exception, match="computed from its coupling"):
        p.configuration({"ankle_fr": "0.1"})
    r = evaluate(p, q[None]).result
    assert np.all(np.isfinite(r.G_omega[0, 0]))


def test_spatial_tendon_equality_is_refused_with_the_reason(tmp_path):
    xml = QUAD.replace('<body name="foot_fl" pos="0.06 0 -0.08">',
                       '<body name="foot_fl" pos="0.06 0 -0.08"><site name="s2"/>').replace(
        '<geom type="box" size="0.3 0.12 0.05" mass="6"/>',
        '<geom type="box" size="0.3 0.12 0.05" mass="6"/><site name="s1" pos="0.25 0.12 0"/>').replace(
        "</tendon>", '<spatial name="cable"><site site="s1"/><site site="s2"/></spatial></tendon>'
    ).replace("</equality>", '<tendon name="cable_eq" tendon1="cable"/></equality>')
    p = tmp_path / "spatial.xml"
    p.write_text(xml)
    with pytest.raises(ModelError, match=r"equality 'cable_eq' \(tendon\) ties the spatial "
                       r"tendon 'cable'.*not linearly on the joints"):
        load_model(p)


def test_a_map_over_coupled_joints_moves_their_dependents(tmp_path):
    """A grid over two balancing joints of the coupled legs: every point equals the gains at
    the configuration built with those values (the ankles recomputed at each point)."""
    from velgain_cli import api_grid

    p = quad(tmp_path)
    rest = {k: v for k, v in Q.items() if k not in ("knee_fl", "hip_fr")}
    run = api_grid.map(p, "knee_fl=-0.9:-0.3:3", "hip_fr=-0.4:0.2:2", gains="G_omega", q=rest)
    k = list(p.direction_names).index("hip_hl")
    for i, kn in enumerate(np.linspace(-0.9, -0.3, 3)):
        for j, hf in enumerate(np.linspace(-0.4, 0.2, 2)):
            q = p.configuration({**rest, "knee_fl": kn, "hip_fr": hf})
            one = evaluate(p, q[None]).result.G_omega[0, k]
            np.testing.assert_allclose(run.gain("hip_hl", "G_omega")[i, j], one, rtol=1e-9,
                                       atol=1e-12)
