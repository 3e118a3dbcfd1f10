"""velgain balance on floating bases, line contacts and rolling feet (issue 26, item 1).

Each run is checked by its own account (balanced) and independently from raw MuJoCo on the
ORIGINAL model at the final configuration: the CoM's horizontal offset from the contact point,
or its distance across the contact line, within 1e-3 m; the joint within 1e-2 rad of the target;
the contact point(s) still where they started (the foot only turned about them). Small moves
are also compared with the linear Eq. 46 plant in the mapping's coordinates (its own solution
of the closed loop), which tests the plant numbers (T_c, Y1, Y2, H_pa) on each contact kind.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from builders import HOPPER, MODELS, problem_from

from velgain_cli.balance import balance
from velgain_cli.bind import build_problem
from velgain_cli.errors import InputError

HOPPER_SPEC = """schema: 1
contact: {type: point, site: toe}
actuated: [waist, hip, knee]
"""
HUMANOID = """<mujoco model="humanoid_like">
  <compiler angle="radian"/>
  <worldbody>
    <body name="pelvis" pos="0 0 0.9">
      <freejoint name="root"/>
      <geom type="box" size="0.08 0.12 0.05" mass="8"/>
      <body name="torso" pos="0 0 0.05">
        <joint name="waist" type="hinge" axis="0 1 0"/>
        <geom type="box" pos="0 0 0.25" size="0.08 0.15 0.2" mass="15"/>
        <geom type="sphere" pos="0 0 0.58" size="0.1" mass="4"/>
      </body>
      <body name="l_thigh" pos="0 0.09 -0.05">
        <joint name="l_hip" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.05" mass="5"/>
        <body name="l_shin" pos="0 0 -0.4">
          <joint name="l_knee" type="hinge" axis="0 1 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.04" mass="3"/>
          <body name="l_foot" pos="0 0 -0.4">
            <joint name="l_ankle" type="hinge" axis="0 1 0"/>
            <geom type="box" pos="0.05 0 -0.03" size="0.1 0.05 0.03" mass="1"/>
          </body>
        </body>
      </body>
      <body name="r_thigh" pos="0 -0.09 -0.05">
        <joint name="r_hip" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.05" mass="5"/>
        <body name="r_shin" pos="0 0 -0.4">
          <joint name="r_knee" type="hinge" axis="0 1 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.04" mass="3"/>
          <body name="r_foot" pos="0 0 -0.4">
            <joint name="r_ankle" type="hinge" axis="0 1 0"/>
            <geom type="box" pos="0.05 0 -0.03" size="0.1 0.05 0.03" mass="1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
HUMANOID_SPEC = """schema: 1
floating_base: true
level: true
contact: {type: line, points: [[l_foot, [0.15, 0.05, -0.06]], [l_foot, [0.15, -0.05, -0.06]]]}
actuated: [waist]
"""
QUADRUPED = """<mujoco model="quadruped_like">
  <compiler angle="radian"/>
  <worldbody>
    <body name="trunk" pos="0 0 0.4">
      <freejoint name="root"/>
      <geom type="box" size="0.25 0.1 0.05" mass="6"/>
      <body name="FL_thigh" pos="0.2 0.12 0">
        <joint name="FL_hip" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.02" mass="0.6"/>
        <body name="FL_shin" pos="0 0 -0.2">
          <joint name="FL_knee" type="hinge" axis="0 1 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.015" mass="0.3"/>
          <body name="FL_foot" pos="0 0 -0.2"><geom type="sphere" size="0.02" mass="0.05"/></body>
        </body>
      </body>
      <body name="FR_thigh" pos="0.2 -0.12 0">
        <joint name="FR_hip" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.02" mass="0.6"/>
        <body name="FR_shin" pos="0 0 -0.2">
          <joint name="FR_knee" type="hinge" axis="0 1 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.015" mass="0.3"/>
          <body name="FR_foot" pos="0 0 -0.2"><geom type="sphere" size="0.02" mass="0.05"/></body>
        </body>
      </body>
      <body name="HL_thigh" pos="-0.2 0.12 0">
        <joint name="HL_hip" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.02" mass="0.6"/>
        <body name="HL_shin" pos="0 0 -0.2">
          <joint name="HL_knee" type="hinge" axis="0 1 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.015" mass="0.3"/>
          <body name="HL_foot" pos="0 0 -0.2"><geom type="sphere" size="0.02" mass="0.05"/></body>
        </body>
      </body>
      <body name="HR_thigh" pos="-0.2 -0.12 0">
        <joint name="HR_hip" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.02" mass="0.6"/>
        <body name="HR_shin" pos="0 0 -0.2">
          <joint name="HR_knee" type="hinge" axis="0 1 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.2" size="0.015" mass="0.3"/>
          <body name="HR_foot" pos="0 0 -0.2"><geom type="sphere" size="0.02" mass="0.05"/></body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
QUADRUPED_SPEC = """schema: 1
floating_base: true
level: true
contact: {type: line, points: [[FL_foot, [0, 0, 0]], [HR_foot, [0, 0, 0]]]}
actuated: [FR_hip, HL_hip]
"""


def _world(model, q):
    d = mujoco.MjData(model)
    d.qpos[:] = q
    mujoco.mj_kinematics(model, d)
    mujoco.mj_comPos(model, d)
    return d


def _point(d, body, p):
    b = d.model.body(body).id
    return d.xpos[b] + d.xmat[b].reshape(3, 3) @ np.asarray(p, float)


def _check_final(run, model, joint, target, points):
    """CoM over the contact point / line, the joint at the target, the contact points fixed."""
    assert run.balanced, run.reason
    d0, d1 = _world(model, run.q_start), _world(model, run.final_qpos)
    com = d1.subtree_com[1]
    P = [_point(d1, b, p) for b, p in points]
    for (b, p), x in zip(points, P):  # the foot only turned about the contact
        np.testing.assert_allclose(x, _point(d0, b, p), atol=1e-4)
    if len(P) == 1:
        off = np.hypot(*(com - P[0])[:2])
    else:  # horizontal distance of the CoM from the (horizontal) contact line
        e = (P[1] - P[0]) / np.linalg.norm(P[1] - P[0])
        assert abs(e[2]) < 1e-3  # still level
        r = (com - P[0])[:2]
        e2 = e[:2] / np.linalg.norm(e[:2])
        off = abs(r[0] * e2[1] - r[1] * e2[0])
    assert off < 1e-3
    qa = run.final_qpos[model.jnt_qposadr[model.joint(joint).id]]
    assert abs(qa - target) < 1e-2


def _linear_close(run, rel):
    lin = run.linear_prediction()
    for key, sim in (("q_a", run.q_a), ("L", run.L)):
        assert np.max(np.abs(sim - lin[key])) <= rel * np.ptp(sim), key


@pytest.mark.slow
def test_hopper_on_its_toe_moves_a_leg_joint(tmp_path):
    p = problem_from(HOPPER, HOPPER_SPEC, tmp_path, "hopper")
    r = balance(p, p.configuration(), "hip", 0.2)
    assert "tendon" in r.contact_model
    assert r.sign == -1.0  # the torso-rooted leg joint runs against its q (from the toe outward)
    _check_final(r, p.model, "hip", 0.2, [("foot", [0.17, 0, 0])])
    _linear_close(r, 0.03)


@pytest.mark.slow
def test_humanoid_on_a_toe_edge_levelled_moves_its_waist(tmp_path):
    p = problem_from(HUMANOID, HUMANOID_SPEC, tmp_path, "humanoid")
    r = balance(p, p.configuration({"r_hip": 0.3}), "waist", 0.15)
    assert "connect" in r.contact_model
    _check_final(r, p.model, "waist", 0.15,
                 [("l_foot", [0.15, 0.05, -0.06]), ("l_foot", [0.15, -0.05, -0.06])])
    _linear_close(r, 0.03)


@pytest.mark.slow
def test_quadruped_on_two_diagonal_feet_moves_a_raised_leg(tmp_path):
    p = problem_from(QUADRUPED, QUADRUPED_SPEC, tmp_path, "quadruped")
    q = p.configuration({"FR_hip": -0.3, "FR_knee": 0.6, "HL_knee": 0.3})
    r = balance(p, q, "FR_hip", -0.35)
    _check_final(r, p.model, "FR_hip", -0.35,
                 [("FL_foot", [0, 0, 0]), ("HR_foot", [0, 0, 0])])
    _linear_close(r, 0.05)


@pytest.mark.slow
def test_wheel_pendulum_tilts_on_its_rolling_foot():
    p = build_problem(MODELS / "wheel_pendulum.xml", MODELS / "wheel_pendulum.yaml")
    r = balance(p, p.configuration(), "tilt", 0.2)
    assert r.balanced, r.reason
    m = p.model
    d = _world(m, r.final_qpos)
    # a circle rolling on flat ground touches it straight below its centre, radius 0.2 below
    com, centre = d.subtree_com[1], d.xpos[m.body("wheel").id]
    assert abs(com[0] - centre[0]) < 1e-3
    assert abs(centre[2] - 0.2) < 1e-6
    # rolled without slipping: a turn φ about −y moves the centre by −R φ along x
    qx, qr = (m.jnt_qposadr[m.joint(n).id] for n in ("x", "roll"))
    dx = r.final_qpos[qx] - r.q_start[qx]
    droll = r.final_qpos[qr] - r.q_start[qr]
    assert abs(dx + 0.2 * droll) < 1e-6 and abs(droll) > 0.05
    assert abs(r.final_qpos[m.jnt_qposadr[m.joint("tilt").id]] - 0.2) < 1e-2
    _linear_close(r, 0.03)


def test_spatial_point_contact_refused_with_what_would_work():
    p = build_problem(MODELS / "spatial_double_pendulum.xml", MODELS / "spatial_double_pendulum.yaml")
    with pytest.raises(InputError, match="one passive rotation.*contact line"):
        balance(p, p.configuration(), p.actuated_names[0], 0.1)


TWO_LINK_HOPPER = """<mujoco model="two_link_hopper">
  <worldbody>
    <body name="body" pos="0 0 1">
      <joint name="rootx" type="slide" axis="1 0 0"/>
      <joint name="rootz" type="slide" axis="0 0 1"/>
      <joint name="rooty" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 0.5" mass="2" diaginertia="0.2 0.2 0.01"/>
      <body name="leg">
        <joint name="hip" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 -0.5" mass="1" diaginertia="0.1 0.1 0.01"/>
        <site name="foot" pos="0 0 -1"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def test_planar_ties_keep_their_terms_from_a_straight_leg(tmp_path):
    """The planar contact's ties name every joint that moves the foot, also where a coefficient
    is zero (the vertical row's hip term with the leg straight below the body): a balance run
    re-linearises them in place, so they must have the same terms at every configuration. Their
    coefficients are the foot point's Jacobian rows in the plane's two axes (a finite
    difference of its position)."""
    p = problem_from(TWO_LINK_HOPPER, "schema: 1\nfloating_base: true\ncontact: {type: point, "
                     "site: foot}\n", tmp_path, "hop")
    m = p.model
    d = mujoco.MjData(m)
    site = m.site("foot").id
    for q in (p.configuration(), p.configuration({"hip": -0.4, "rooty": 0.2})):
        ties = p.mapping.sim_constraints(m, q).linear_ties
        assert [[j for j, _ in t] for t in ties] == [["rootx", "rootz", "rooty", "hip"]] * 2
        plane = np.asarray(p.mapping.plane)  # (2, 3): the plane's axes in the world
        assert np.allclose(plane @ plane.T, np.eye(2)) and abs(plane[:, 1]).max() < 1e-12
        for axis, tie in zip(plane, ties):  # d(foot)/dq along each axis, central differences
            for name, coef in tie:
                a = m.jnt_qposadr[m.joint(name).id]
                pos = []
                for s in (-1e-6, 1e-6):
                    d.qpos[:] = q
                    d.qpos[a] += s
                    mujoco.mj_kinematics(m, d)
                    pos.append(axis @ d.site_xpos[site])
                assert coef == pytest.approx((pos[1] - pos[0]) / 2e-6, abs=1e-8), name


@pytest.mark.slow
def test_planar_floating_base_balances_from_a_straight_leg(tmp_path):
    """From the straight pose (the foot below the body: the ties' hip terms start at zero) the
    run re-linearises the ties as the leg turns, and balances at the target (checked on raw
    MuJoCo at the end)."""
    p = problem_from(TWO_LINK_HOPPER, "schema: 1\nfloating_base: true\ncontact: {type: point, "
                     "site: foot}\n", tmp_path, "hop")
    r = balance(p, p.configuration(), "hip", -0.5)
    assert "tendon" in r.contact_model
    _check_final(r, p.model, "hip", -0.5, [("leg", [0, 0, -1])])
