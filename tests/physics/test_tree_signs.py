"""Signs from the contact outward: one robot written three (four) ways reads alike.

The same planar leg — foot, shin, thigh, torso, and an arm on the torso — is written

* rooted at the foot: a contact hinge at the toe, then ankle, knee, hip up to the torso;
* rooted at the torso with a planar floating base (two slides and a hinge), the toe a site;
* rooted at the torso with a free joint, standing on a line contact along the toe edge;
* (spatially) rooted at the foot on a ball joint, and rooted at the torso with a free joint on
  the toe point.

Every body has the same mass, CoM and inertia in the world at the reference pose (all body
frames unrotated there; each inertial given explicitly), and every hinge turns about +y. In the
torso-rooted files ankle, knee and hip are written the other way round (the child is nearer
the toe), so the same physical pose has those joints' q negated; the arm's shoulder is off the
toe → torso path and keeps its q. The gains are checked against a calculation from raw MuJoCo
(mj_fullM, mj_jacSubtreeCom, Eq. 19, Eq. 7) on the foot-rooted chain.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from builders import gains_at, problem_from

from velgain_cli import api_grid
from velgain_cli.check import run_checks

# world points at the reference pose (x, z) [m]; the toe is the world origin
TOE, ANKLE, KNEE, HIP, SHOULDER = (0.0, 0.0), (0.08, 0.08), (0.12, 0.5), (0.08, 0.9), (0.05, 1.4)
# body: (mass, CoM (x, z), diagonal inertia)
BODIES = {
    "foot": (0.8, (0.05, 0.03), (0.002, 0.003, 0.0025)),
    "shin": (2.0, (0.1, 0.3), (0.03, 0.031, 0.004)),
    "thigh": (3.0, (0.13, 0.7), (0.05, 0.052, 0.006)),
    "torso": (10.0, (0.03, 1.2), (0.3, 0.25, 0.1)),
    "arm": (4.0, (0.35, 1.3), (0.02, 0.021, 0.003)),
}
PATH = ("ankle", "knee", "hip")  # the joints between the toe and the torso
OFF = ("shoulder",)
POSES = [  # foot-rooted (contact angle, ankle, knee, hip, shoulder) [rad]
    (0.05, 0.1, 0.3, -0.4, 0.2),
    (-0.2, 0.35, -0.5, 0.6, -0.7),
    (0.3, -0.25, 0.8, -0.9, 1.1),
]


def _p(x: tuple[float, float]) -> str:
    return f"{x[0]!r} 0 {x[1]!r}"


def _rel(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
    return (a[0] - b[0], a[1] - b[1])


def _inertial(body: str, frame: tuple[float, float]) -> str:
    m, com, I = BODIES[body]
    return (f'<inertial pos="{_p(_rel(com, frame))}" mass="{m!r}" '
            f'diaginertia="{I[0]!r} {I[1]!r} {I[2]!r}"/>')


def _arm(torso_frame: tuple[float, float]) -> str:
    return (f'<body name="arm" pos="{_p(_rel(SHOULDER, torso_frame))}">'
            f'<joint name="shoulder" axis="0 1 0"/>{_inertial("arm", SHOULDER)}</body>')


def foot_rooted(contact: str = '<joint name="contact" axis="0 1 0"/>') -> str:
    """The chain rooted at the foot: body frames at the toe, ankle, knee, hip."""
    return f"""<mujoco><compiler angle="radian" inertiafromgeom="false"/><worldbody>
<body name="foot" pos="{_p(TOE)}">{contact}{_inertial("foot", TOE)}
 <body name="shin" pos="{_p(_rel(ANKLE, TOE))}"><joint name="ankle" axis="0 1 0"/>
  {_inertial("shin", ANKLE)}
  <body name="thigh" pos="{_p(_rel(KNEE, ANKLE))}"><joint name="knee" axis="0 1 0"/>
   {_inertial("thigh", KNEE)}
   <body name="torso" pos="{_p(_rel(HIP, KNEE))}"><joint name="hip" axis="0 1 0"/>
    {_inertial("torso", HIP)}{_arm(HIP)}
   </body></body></body></body></worldbody></mujoco>"""


def torso_rooted(base: str) -> str:
    """The same robot rooted at the torso (frame at the hip): thigh, shin, foot hang from it,
    each joint at the same place and about the same axis, written the other way round."""
    return f"""<mujoco><compiler angle="radian" inertiafromgeom="false"/><worldbody>
<body name="torso" pos="{_p(HIP)}">{base}{_inertial("torso", HIP)}{_arm(HIP)}
 <body name="thigh" pos="0 0 0"><joint name="hip" axis="0 1 0"/>{_inertial("thigh", HIP)}
  <body name="shin" pos="{_p(_rel(KNEE, HIP))}"><joint name="knee" axis="0 1 0"/>
   {_inertial("shin", KNEE)}
   <body name="foot" pos="{_p(_rel(ANKLE, KNEE))}"><joint name="ankle" axis="0 1 0"/>
    {_inertial("foot", ANKLE)}<site name="toe" pos="{_p(_rel(TOE, ANKLE))}"/>
   </body></body></body></body></worldbody></mujoco>"""


PLANAR_BASE = ('<joint name="rootx" type="slide" axis="1 0 0"/>'
               '<joint name="rootz" type="slide" axis="0 0 1"/><joint name="rooty" axis="0 1 0"/>')
EDGE = [[-0.08, -0.05, -0.08], [-0.08, 0.05, -0.08]]  # the toe edge along y, in the foot frame
SPECS = {
    "foot": "contact: {type: point, joint: contact}\n",
    "planar": "contact: {type: point, site: toe}\n",
    "line": (f"floating_base: true\ncontact: {{type: line, points: [[foot, {EDGE[0]}], "
             f"[foot, {EDGE[1]}]]}}\n"),
}


def _problems(tmp_path, extra: str = "", level: bool = False):
    lv = "level: true\n" if level else ""
    return {
        "foot": problem_from(foot_rooted(), SPECS["foot"] + extra, tmp_path, "foot"),
        "planar": problem_from(torso_rooted(PLANAR_BASE), SPECS["planar"] + extra, tmp_path,
                               "planar"),
        "line": problem_from(torso_rooted('<freejoint name="root"/>'), SPECS["line"] + lv + extra,
                             tmp_path, "line"),
    }


def _torso_pose(pose) -> tuple[np.ndarray, np.ndarray]:
    """(position of the hip, quaternion) of the torso in the foot-rooted chain at ``pose``."""
    pr = foot_rooted()
    m = mujoco.MjModel.from_xml_string(pr)
    d = mujoco.MjData(m)
    d.qpos[:] = pose
    mujoco.mj_kinematics(m, d)
    b = m.body("torso").id
    return d.xpos[b].copy(), d.xquat[b].copy()


def _configurations(problems, pose):
    """The same physical pose in each file's own joint values."""
    c, a, k, h, s = pose
    out = {"foot": problems["foot"].configuration(
        {"contact": c, "ankle": a, "knee": k, "hip": h, "shoulder": s})}
    rel = {"ankle": -a, "knee": -k, "hip": -h, "shoulder": s}  # written the other way round
    out["planar"] = problems["planar"].configuration(dict(rel, rooty=c + a + k + h))
    pos, quat = _torso_pose(pose)
    out["line"] = problems["line"].configuration(dict(rel, root=[*pos, *quat]))
    return out


def raw_mujoco_gains(pose) -> tuple[dict, dict]:
    """G_omega and G_v per joint of the foot-rooted chain from raw MuJoCo: H = mj_fullM,
    J = mj_jacSubtreeCom; Eq. 19 (Δq̇_p = −H_pa/H_pp), Δċ = J Δq̇, c from the toe (the world
    origin), n = +y, x̂ = up × n = −x; G_v = x̂·Δċ, G_omega = n·(c × Δċ)/|c|² (Eq. 7)."""
    m = mujoco.MjModel.from_xml_string(foot_rooted())
    d = mujoco.MjData(m)
    d.qpos[:] = pose
    mujoco.mj_forward(m, d)
    H = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, H)
    J = np.zeros((3, m.nv))
    root = m.body("foot").id
    mujoco.mj_jacSubtreeCom(m, d, J, root)
    c = d.subtree_com[root] - np.zeros(3)
    n, xhat = np.array([0.0, 1.0, 0.0]), np.array([-1.0, 0.0, 0.0])
    gw, gv = {}, {}
    for name in (*PATH, *OFF):
        a = int(m.jnt_dofadr[m.joint(name).id])
        dq = np.zeros(m.nv)
        dq[a] = 1.0
        dq[0] = -H[0, a] / H[0, 0]
        dc = J @ dq
        gw[name] = float(n @ np.cross(c, dc)) / float(c @ c)
        gv[name] = float(xhat @ dc)
    return gw, gv


@pytest.mark.parametrize("pose", POSES)
def test_three_writings_give_the_same_gains_as_raw_mujoco(tmp_path, pose):
    problems = _problems(tmp_path)
    qs = _configurations(problems, pose)
    gw, gv = raw_mujoco_gains(pose)
    assert min(abs(v) for v in gw.values()) > 1e-3  # not a trivially zero comparison
    for kind, pr in problems.items():
        assert pr.frame.kind == ("line" if kind == "line" else "planar")
        np.testing.assert_allclose(pr.frame.n, [0, 1, 0], atol=1e-12)
        ev = gains_at(pr, qs[kind])
        for name in (*PATH, *OFF):
            k = pr.direction_names.index(name)
            assert ev.result.G_omega[0, k] == pytest.approx(gw[name], abs=1e-9), (kind, name)
            assert ev.result.G_v[0, k] == pytest.approx(gv[name], abs=1e-9), (kind, name)


def test_tree_sign_reported_per_joint(tmp_path):
    from velgain_cli.outputs.records import record

    problems = _problems(tmp_path)
    qs = _configurations(problems, POSES[0])
    for kind, pr in problems.items():
        rec = record(pr, gains_at(pr, qs[kind]))
        rooted_at_top = kind != "foot"
        for name in PATH:
            want = -1 if rooted_at_top else 1
            assert rec["tree_sign"][name] == want
            assert rec["sign"][name]["applied"] == want
            assert rec["sign"][name]["why"] == ("tree" if rooted_at_top else "none")
        assert rec["tree_sign"]["shoulder"] == 1 and rec["sign"]["shoulder"]["why"] == "none"
        assert rec["axis_sign"] == dict.fromkeys((*PATH, *OFF), 1)  # every axis along +y = n


def test_axis_and_tree_flip_together_give_both(tmp_path):
    """A torso-rooted knee written about −y: its q is negated twice over, so it is measured
    along its own q again ('both'), and the gains do not move."""
    xml = torso_rooted(PLANAR_BASE).replace('<joint name="knee" axis="0 1 0"/>',
                                            '<joint name="knee" axis="0 -1 0"/>')
    pr = problem_from(xml, SPECS["planar"], tmp_path, "both")
    problems = _problems(tmp_path)
    ref = problems["planar"]
    q = _configurations(problems, POSES[1])["planar"]
    kq = ref.model.jnt_qposadr[ref.model.joint("knee").id]
    q2 = q.copy()
    q2[kq] = -q[kq]  # the same physical knee angle about −y
    a, b = gains_at(ref, q), gains_at(pr, pr.mapping.complete(q2))
    np.testing.assert_allclose(b.result.G_omega, a.result.G_omega, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.result.G_v, a.result.G_v, rtol=0, atol=1e-12)
    k = pr.actuated_names.index("knee")
    s = pr.signs[k]
    assert (s.axis, s.tree, s.applied, s.why) == (-1, -1, 1, "both")


def test_spatial_foot_and_torso_rooted_agree(tmp_path):
    """Spatial analyses: the foot-rooted chain on a ball joint and the torso-rooted robot with a
    free joint on the toe point give the same vector gains at the same pose."""
    foot = problem_from(foot_rooted('<joint name="contact" type="ball"/>'),
                        "contact: {type: point, joint: contact}\n", tmp_path, "sf")
    top = problem_from(torso_rooted('<freejoint name="root"/>'),
                       "floating_base: true\ncontact: {type: point, body: foot, point: "
                       f"[{-ANKLE[0]!r}, 0, {-ANKLE[1]!r}]}}\n", tmp_path, "st")
    assert foot.frame.kind == top.frame.kind == "spatial"
    c, a, k, h, s = POSES[2]
    tilt = 0.3  # the foot also turned about x: a spatial pose
    qf = np.array([math.cos(tilt / 2), math.sin(tilt / 2), 0, 0])
    rot = np.array([math.cos(c / 2), 0, math.sin(c / 2), 0])
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, qf, rot)
    q_foot = foot.configuration({"contact": quat, "ankle": a, "knee": k, "hip": h,
                                 "shoulder": s})
    m = foot.model
    d = mujoco.MjData(m)
    d.qpos[:] = q_foot
    mujoco.mj_kinematics(m, d)
    b = m.body("torso").id
    q_top = top.configuration({"root": [*d.xpos[b], *d.xquat[b]], "ankle": -a, "knee": -k,
                               "hip": -h, "shoulder": s})
    ef, et = gains_at(foot, q_foot), gains_at(top, q_top)
    for name in (*PATH, *OFF):
        i, j = foot.direction_names.index(name), top.direction_names.index(name)
        np.testing.assert_allclose(et.result.G_omega[0, j], ef.result.G_omega[0, i], rtol=0,
                                   atol=1e-9)
        np.testing.assert_allclose(et.result.G_v[0, j], ef.result.G_v[0, i], rtol=0, atol=1e-9)
        assert np.linalg.norm(ef.result.G_v[0, i]) > 1e-3
    assert dict(zip(top.actuated_names, top.tree_sign.tolist())) == {
        "shoulder": 1, "hip": -1, "knee": -1, "ankle": -1}


# ---- maps and check verdicts ------------------------------------------------------------------

KNEE_RANGE, HIP_RANGE, N = (-1.2, 1.0), (-1.0, 1.3), 9


def _map(pr, name, base):
    """G_omega and G_v maps over (knee, hip) in the file's own q: the torso-rooted files run
    both the other way, so their axes are the foot-rooted ones mirrored."""
    s = 1.0 if name == "foot" else -1.0
    kx = np.linspace(*KNEE_RANGE, N) * s
    hy = np.linspace(*HIP_RANGE, N) * s
    run = api_grid.map(pr, ("knee", kx), ("hip", hy), gains=("G_omega", "G_v"), q=base)
    return {(g, gain): run.grid.get(g, gain) for g in PATH + OFF for gain in ("G_omega", "G_v")}


def test_maps_are_the_same_drawn_over_each_files_q(tmp_path):
    """G_omega maps agree for every writing (G_omega does not depend on how the whole robot is
    turned about n); G_v maps agree where the foot is held as in the foot-rooted chain (the
    free-joint line contact with level: true puts the foot back to its reference pose)."""
    problems = _problems(tmp_path, level=True)
    base = {"foot": {"ankle": 0.2, "shoulder": 0.4}, "planar": {"ankle": -0.2, "shoulder": 0.4},
            "line": {"ankle": -0.2, "shoulder": 0.4}}
    maps = {k: _map(pr, k, base[k]) for k, pr in problems.items()}
    ref = maps["foot"]
    for kind in ("planar", "line"):
        for (g, gain), arr in ref.items():
            if gain == "G_v" and kind == "planar":
                continue  # the planar base holds the torso's angle, not the foot's
            np.testing.assert_allclose(maps[kind][(g, gain)], arr, rtol=0, atol=1e-9,
                                       err_msg=f"{kind} {g} {gain}")
    # not a flat comparison: the maps vary, and G_v takes both signs
    assert min(np.ptp(ref[(g, "G_omega")]) for g in PATH) > 5e-3
    assert any((ref[(g, "G_v")] > 1e-3).any() and (ref[(g, "G_v")] < -1e-3).any() for g in PATH)


def _check_spec(kind: str) -> str:
    s = 1 if kind == "foot" else -1
    lo, hi = sorted((s * KNEE_RANGE[0], s * KNEE_RANGE[1]))
    hlo, hhi = sorted((s * HIP_RANGE[0], s * HIP_RANGE[1]))
    over = f'{{knee: "{lo}:{hi}:7", hip: "{hlo}:{hhi}:7"}}'
    return ("check:\n"
            + "".join(f"  - {{joint: {j}, gain: G_omega, over: {over}, {rule}}}\n"
                      for j in PATH for rule in ("max: -0.05", "min: -0.5", "no_sign_change: true")))


def test_check_verdicts_agree(tmp_path):
    verdicts = {}
    for kind, xml, spec in (("foot", foot_rooted(), SPECS["foot"]),
                            ("planar", torso_rooted(PLANAR_BASE), SPECS["planar"]),
                            ("line", torso_rooted('<freejoint name="root"/>'), SPECS["line"])):
        pr = problem_from(xml, spec + _check_spec(kind), tmp_path, kind)
        s = 1.0 if kind == "foot" else -1.0
        base = pr.configuration({"ankle": 0.15 * s})
        res = run_checks(pr, base)
        verdicts[kind] = [(r.passed, round(float(r.worst_value), 9)) for r in res]
    assert verdicts["planar"] == verdicts["foot"] == verdicts["line"]
    passed = [v for v, _ in verdicts["foot"]]
    assert any(passed) and not all(passed)  # the rules separate joints: not all one verdict
