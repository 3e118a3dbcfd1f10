"""Which bodies are feet in a stance does not depend on how a file splits one rigid foot into
links: a body welded to a supporting foot is part of that foot (not a raised foot), and a robot
whose supporting feet are separate welded links stands exactly as the same robot with those
links merged into the shanks by hand. A foot named by its ankle link stands on the ankle's
origin (the documented foot point), with a warning naming the lower welded sole."""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest
from builders import QUAD_XML, erd_urdf, quad_leg_xml

from velgain_cli import stance as S
from velgain_cli.bind import bind
from velgain_cli.model import load_model
from velgain_cli.spec import parse_spec

LEGS = (("fl", 0.2, 0.1), ("fr", 0.2, -0.1), ("hl", -0.2, 0.1), ("hr", -0.2, -0.1))
SHANK = '<inertial pos="0.005 0 -0.1" mass="0.3" diaginertia="0.003 0.003 0.0005"/>'
FOOT = ('<body name="{}_foot" pos="0 0 -0.2"><inertial pos="0 0 0" mass="0.05" '
        'diaginertia="1e-5 1e-5 1e-5"/>\n    </body>')
#: the raised legs (front right, hind left) with the knees folded: their feet above the ground
RAISED = {"fr_kfe": -2.4, "hl_kfe": -2.4}


def _merged(*parts) -> str:
    """One inertial for rigidly joined parts (mass [kg], centre of mass [m], diagonal inertia
    [kg m^2] in one frame), merged by hand: the total mass, the combined centre of mass and the
    inertia about it (parallel axes)."""
    parts = [(m, np.asarray(c, float), np.diag(d)) for m, c, d in parts]
    mass = sum(m for m, _, _ in parts)
    com = sum(m * c for m, c, _ in parts) / mass
    inertia = sum(I + m * ((c - com) @ (c - com) * np.eye(3) - np.outer(c - com, c - com))
                  for m, c, I in parts)
    full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2],
            inertia[1, 2]]
    return (f'<inertial pos="{" ".join(repr(float(x)) for x in com)}" mass="{mass!r}" '
            f'fullinertia="{" ".join(repr(float(x)) for x in full)}"/>')


#: the foot merged into the shank; a sole (0.02 kg, 2 cm below the foot) merged into the foot
SHANK_WITH_FOOT = _merged((0.3, [0.005, 0, -0.1], [0.003, 0.003, 0.0005]),
                          (0.05, [0, 0, -0.2], [1e-5, 1e-5, 1e-5]))
SOLE = ('<body name="{}_sole" pos="0.01 0 -0.02"><inertial pos="0 0 0" mass="0.02" '
        'diaginertia="2e-6 2e-6 2e-6"/></body>')
FOOT_WITH_SOLE = _merged((0.05, [0, 0, 0], [1e-5, 1e-5, 1e-5]),
                         (0.02, [0.01, 0, -0.02], [2e-6, 2e-6, 2e-6]))
FOOT_INERTIAL = '<inertial pos="0 0 0" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>'


def _quad(tmp_path, name: str, how: str = "", extra: dict | None = None) -> str:
    """The test quadruped (feet welded below the shanks); on the supporting legs (fl, hr)
    ``how``: "merged" (the foot merged into the shank), "sole" (a sole welded below the foot),
    "sole merged" (that sole merged into the foot); ``extra`` bodies inside a leg's shank."""
    legs = []
    for nm, x, y in LEGS:
        leg = quad_leg_xml(nm, x, y, (extra or {}).get(nm, ""))
        foot = FOOT.format(nm)
        assert leg.count(SHANK) == 1 and leg.count(foot) == 1
        if nm in ("fl", "hr") and how == "merged":
            leg = leg.replace(SHANK, SHANK_WITH_FOOT).replace(foot, "")
        elif nm in ("fl", "hr") and how == "sole":
            leg = leg.replace(foot, foot.replace(FOOT_INERTIAL, FOOT_INERTIAL + SOLE.format(nm)))
        elif nm in ("fl", "hr") and how == "sole merged":
            leg = leg.replace(foot, foot.replace(FOOT_INERTIAL, FOOT_WITH_SOLE))
        legs.append(leg)
    path = tmp_path / f"{name}.xml"
    path.write_text(QUAD_XML.format(legs="".join(legs)))
    return str(path)


def _stance(path: str, support: str, warned: list | None = None):
    """The stance problem; the binder's warnings into ``warned``."""
    spec = f"floating_base: true\ncontact: {{type: stance, support: {support}}}\n"
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        p = bind(load_model(path), parse_spec(spec))
    if warned is not None:
        warned += [str(w.message) for w in got]
    return p


def _rows(problem):
    st = S.study(problem, {"folded": RAISED}, np.array([0.30, 0.33, 0.36]))
    return np.array([[r.G_omega, r.G_v, r.T_c] for r in st.rows]), st


def test_a_supporting_shank_s_welded_foot_is_not_a_raised_foot(tmp_path):
    p = _stance(_quad(tmp_path, "split"), "[fl_shank, hr_shank]")  # the knees
    names = sorted(p.model.body(b).name for b in p.mapping.raised_feet)
    assert names == ["fr_foot", "hl_foot"]  # the raised legs' feet only


def test_a_body_welded_beside_the_supporting_foot_is_part_of_it(tmp_path):
    # a pad welded to the supporting shank beside the foot link, 1 cm below the foot point
    pad = ('<body name="{}_pad" pos="0.03 0 -0.21"><inertial pos="0 0 0" mass="0.01" '
           'diaginertia="1e-6 1e-6 1e-6"/></body>')
    path = _quad(tmp_path, "pad", extra={"fl": pad.format("fl"), "hr": pad.format("hr")})
    warned: list[str] = []
    p = _stance(path, "[fl_foot, hr_foot]", warned)
    assert len(warned) == 2 and "'fl_pad', welded to it, lies 0.01 m lower" in warned[0]
    assert sorted(p.model.body(b).name for b in p.mapping.raised_feet) == ["fr_foot", "hl_foot"]
    _, st = _rows(p)
    assert not st.below_ground and all(st.feasible(r) for r in st.rows)


@pytest.mark.parametrize("split, merged, support, merged_support", [
    # a sole link welded below the supporting foot link, merged into it by hand
    ("sole", "sole merged", "[fl_foot, hr_foot]", "[fl_foot, hr_foot]"),
    # the foot link welded below the shank, merged into it (the foot point given in its frame)
    ("", "merged", "[fl_foot, hr_foot]", "[[fl_shank, [0, 0, -0.2]], [hr_shank, [0, 0, -0.2]]]"),
])
def test_split_feet_stand_as_the_hand_merged_robot(tmp_path, split, merged, support,
                                                    merged_support):
    split = _stance(_quad(tmp_path, "split", split), support)
    merged = _stance(_quad(tmp_path, "merged", merged), merged_support)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no raised foot below the ground, no other warning
        a, sa = _rows(split)
        b, sb = _rows(merged)
    assert np.all(np.isfinite(a))
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    assert not sa.warnings and not sb.warnings and not sa.below_ground


def _sole_offset(urdf, sole: str) -> float:
    """The z of ``sole``'s fixed joint origin in its parent (the ankle link), from the URDF."""
    for j in ET.parse(urdf).getroot().findall("joint"):
        if j.find("child").get("link") == sole:
            assert j.get("type") == "fixed"
            return float(j.find("origin").get("xyz").split()[2])
    raise AssertionError(sole)


def test_talos_on_its_ankle_links_has_no_raised_foot(tmp_path):
    urdf = erd_urdf("talos_reduced.urdf")
    spec = ("floating_base: true\nstance: {feet: point}\ncontact: {type: stance, "
            "support: [leg_left_6_link, leg_right_6_link]}\n")
    with pytest.warns(UserWarning) as got:
        p = bind(load_model(urdf, floating_base=True), parse_spec(spec))
    dz = -_sole_offset(urdf, "left_sole_link")
    assert dz > 0.05
    lines = [str(w.message) for w in got if "supporting foot" in str(w.message)]
    assert len(lines) == 2 and f"'left_sole_link', welded to it, lies {dz:.3g} m lower" in lines[0]
    raised = {p.model.body(b).name for b in p.mapping.raised_feet}  # the hands' links
    assert not any(n.startswith(("leg_", "left_sole", "right_sole")) for n in raised), raised
    st = S.study(p, {"default": {}}, np.array([0.7, 0.85]))
    assert not st.below_ground and all(st.feasible(r) for r in st.rows)
    # the foot point is the ankle's origin, as the docs promise: the same as naming it
    spec0 = spec.replace("[leg_left_6_link, leg_right_6_link]",
                         "[[leg_left_6_link, [0, 0, 0]], [leg_right_6_link, [0, 0, 0]]]")
    p0 = bind(load_model(urdf, floating_base=True), parse_spec(spec0))
    st0 = S.study(p0, {"default": {}}, np.array([0.7, 0.85]))
    np.testing.assert_array_equal([r.G_omega for r in st.rows], [r.G_omega for r in st0.rows])
    d = p.mapping.data  # and the sole is below that ground (part of the foot, not flagged)
    d.qpos[:] = st.rows[0].qpos
    mujoco.mj_kinematics(p.model, d)
    assert d.xpos[p.model.body("left_sole_link").id][2] < -0.5 * dz
