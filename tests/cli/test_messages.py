"""Messages a new user meets: a vertical contact hinge, the default contact on a legged robot,
the undefined-value lines of the gains table and the map/sweep summary."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from builders import HOP_Q, MODELS, gains_at, hopper_xml, problem_from, two_r_xml

import velgain_cli as vg
from velgain_cli.bind import bind
from velgain_cli.cli import main
from velgain_cli.errors import SpecError
from velgain_cli.model import ModelWarning, load_model
from velgain_cli.names import ZERO_TOL
from velgain_cli.spec import Spec

#: An arm bolted to the world whose first joint turns about the vertical (a UR-style base).
ARM = """<mujoco><compiler angle="radian" inertiafromgeom="false"/><worldbody>
<body name="base"><joint name="pan" axis="0 0 1"/>
 <inertial pos="0 0 0.1" mass="2" diaginertia="0.01 0.01 0.01"/>
 <body name="upper" pos="0 0 0.2"><joint name="lift" axis="0 1 0"/>
  <inertial pos="0.2 0 0" mass="1" diaginertia="0.01 0.01 0.01"/></body>
</body></worldbody></mujoco>"""

#: A trunk welded to the world with a leg whose first joint (abduction, about x) is followed by
#: a hip flexion about y: not planar about the first joint.
LEG = """<mujoco><compiler angle="radian" inertiafromgeom="false"/><worldbody>
<body name="trunk" pos="0 0 0.5"><inertial pos="0 0 0" mass="5" diaginertia="0.1 0.1 0.1"/>
 <body name="hip" pos="0.2 0.1 0"><joint name="haa" axis="1 0 0"/>
  <inertial pos="0 0 0" mass="0.5" diaginertia="0.001 0.001 0.001"/>
  <body name="thigh"><joint name="hfe" axis="0 1 0"/>
   <inertial pos="0 0 -0.1" mass="0.5" diaginertia="0.001 0.001 0.001"/></body>
 </body></body></worldbody></mujoco>"""


def test_vertical_contact_hinge_is_refused_without_a_numpy_warning(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(SpecError, match="vertical"):
            problem_from(ARM, "contact: {type: point, joint: pan}\n", tmp_path)


def test_default_contact_error_says_which_joint_and_what_to_do(tmp_path):
    p = tmp_path / "leg.xml"
    p.write_text(LEG)
    with pytest.raises(SpecError) as e:
        bind(load_model(p), Spec())
    msg = str(e.value)
    assert "default contact is joint 'haa'" in msg and "body 'hip'" in msg
    assert "floating_base: true" in msg and "\n" not in msg


def test_sweep_summary_counts_undefined_values_by_reason(tmp_path, capsys):
    """T_c is undefined where the CoM is not above the contact: c_z = (m1 c1 + m2 (l + c2 cos q2))
    / (m1 + m2) ≤ 0 ⇔ cos q2 ≤ −0.5 for these masses, i.e. q2 ≥ 2π/3 (10 of the 31 points)."""
    from velgain_cli.status import LOW_COM

    (tmp_path / "p.xml").write_text(two_r_xml(1.0, 0.05, 0.1, 0.0, 2.0, 0.05, 0.5, 0.2))
    (tmp_path / "p.yaml").write_text("contact: {type: point, joint: q1}\nactuated: [q2]\n")
    assert main(["sweep", str(tmp_path / "p.xml"), "--param", "q2=0:3:31"]) == 0
    out = capsys.readouterr().out
    low = sum(1 for k in range(31) if math.cos(0.1 * k) <= -0.5)
    assert f"{low} point(s) with an undefined value" in out
    assert f"{low} point(s), status {LOW_COM}:" in out



def test_a_bit_that_leaves_every_asked_value_defined_is_a_note_not_an_undefined_value(tmp_path,
                                                                                     capsys):
    """The same sweep asking for G_omega alone: the 10 points where the CoM is not above the
    contact still carry bit 16 (the frozen robot does not topple), but no value asked for is
    NaN there, so the summary counts no undefined value and says the bit apart."""
    from velgain_cli.status import LOW_COM

    (tmp_path / "p.xml").write_text(two_r_xml(1.0, 0.05, 0.1, 0.0, 2.0, 0.05, 0.5, 0.2))
    (tmp_path / "p.yaml").write_text("contact: {type: point, joint: q1}\nactuated: [q2]\n")
    low = sum(1 for k in range(31) if math.cos(0.1 * k) <= -0.5)
    s = vg.sweep(vg.load(str(tmp_path / "p.xml")), param="q2=0:3:31", gains="G_omega,G_v")
    nan = np.zeros(31, bool)
    for (g, _), arr in s.grid.fields.items():
        if g != "status":
            nan |= np.isnan(np.asarray(arr, float).reshape(31, -1)).any(axis=1)
    assert not nan.any() and s.summary()[1] == 0
    st = s.grid.fields[("status", "")]
    assert int(np.count_nonzero(st & LOW_COM)) == low
    assert main(["sweep", str(tmp_path / "p.xml"), "--param", "q2=0:3:31", "--gains",
                 "G_omega,G_v"]) == 0
    out = capsys.readouterr().out
    assert "undefined value" not in out
    assert f"{low} point(s) with status {LOW_COM}, every value asked for defined" in out

def test_summary_share_columns_only_where_they_mean_something(tmp_path):
    """'share <= -0.1' is G_omega's band; 'reversed sign' a positive G_omega (or G_o, which has
    its sign); a positive G_v or G_m is not reversed."""
    (tmp_path / "p.xml").write_text(two_r_xml(1.0, 0.05, 0.1, 0.0, 2.0, 0.05, 0.5, 0.2))
    (tmp_path / "p.yaml").write_text("contact: {type: point, joint: q1}\nactuated: [q2]\n")
    s = vg.sweep(vg.load(str(tmp_path / "p.xml")), param="q2=0:1:11", gains="all")
    rows, _ = s.summary()  # numbers since issue 23 (the CLI formats them)
    by = {r.label: r for r in rows if r.direction == "q2"}
    g = s.gain("q2", "G_omega")
    assert by["G_omega"].share_le == np.mean(g <= -0.1)
    assert by["G_omega"].share_reversed == np.mean(g > ZERO_TOL)
    assert np.isfinite(by["G_o"].share_reversed) and np.isnan(by["G_o"].share_le)
    for gain in ("G_v", "G_m", "Y1", "Y2"):
        assert np.isnan(by[gain].share_le) and np.isnan(by[gain].share_reversed)


def test_gains_table_says_g_v_zero_once(capsys):
    """The impossible balancer (IJRR Sec. 3.2) has G_v = 0: one line says why Y1, Y2 are
    undefined, naming the joint, not a generic line and a specific one."""
    assert main(["gains", "impossible_balancer"]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if "G_v = 0" in ln]
    assert len(lines) == 1 and "'q2'" in lines[0]


def test_models_lists_every_shipped_spec_and_robot(capsys):
    """Every spec in the models directory is reachable from `velgain models` (a model's own spec
    beside it, or a spec of its own usable as -s NAME from any directory), and every robot name."""
    from velgain_cli.bind import resolve_spec
    from velgain_cli.model import MODELS_DIR, ROBOTS

    assert main(["models"]) == 0
    rows = [ln.split("\t") for ln in capsys.readouterr().out.splitlines()]
    listed = {r[1] for r in rows if r[1] != "-"}
    assert listed == {p.name for p in MODELS_DIR.glob("*.yaml")}
    for name, spec, _ in rows:
        if name.startswith("-s "):
            assert resolve_spec(name[3:]) == MODELS_DIR / spec
    assert set(ROBOTS) <= {r[0] for r in rows}


def test_foot_body_must_be_welded_to_the_rolling_body(tmp_path):
    """A foot body is the rolling joint's body or hangs from it through joint-free bodies."""
    from velgain_cli import problem as bd

    xml = """<mujoco><compiler angle="radian" inertiafromgeom="false"/><worldbody>
<body name="wheel"><joint name="roll" axis="0 1 0"/>
 <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
 <body name="rim"><inertial pos="0 0 0" mass="0.1" diaginertia="0.001 0.001 0.001"/>
  <body name="tyre"><inertial pos="0 0 0" mass="0.1" diaginertia="0.001 0.001 0.001"/></body></body>
 <body name="arm"><joint name="hinge" axis="0 1 0"/>
  <inertial pos="0 0 0.2" mass="1" diaginertia="0.01 0.01 0.01"/></body>
</body></worldbody></mujoco>"""
    p = tmp_path / "w.xml"
    p.write_text(xml)
    m = load_model(p).model
    wheel = m.body("wheel").id
    assert bd.welded_to(m, m.body("tyre").id, wheel) and bd.welded_to(m, wheel, wheel)
    assert not bd.welded_to(m, m.body("arm").id, wheel)
    assert bd.foot_body(m, Spec(), "tyre", wheel) == m.body("tyre").id
    with pytest.raises(SpecError, match="'arm' must be the rolling joint's body 'wheel'"):
        bd.foot_body(m, Spec(), "arm", wheel)


def test_hinge_value_past_a_full_turn_warns_once(tmp_path):
    """q2=30 is 30 rad (4.8 turns): almost surely meant as 30deg. One warning per joint; a value
    written in degrees or within a turn is silent."""
    from velgain_cli import problem as bd
    from velgain_cli.model import ModelWarning

    xml = two_r_xml(1.0, 0.05, 0.1, 0.0, 2.0, 0.05, 0.5, 0.2).replace('"q2"', '"turn_probe"')
    p = tmp_path / "t.xml"
    p.write_text(xml)
    m = load_model(p).model
    j = m.joint("turn_probe").id
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        assert bd.joint_value(m, j, "30deg", "-q")[0] == pytest.approx(math.radians(30))
        assert bd.joint_value(m, j, "6.2", "-q")[0] == 6.2
        assert not w
        assert bd.joint_value(m, j, "30", "-q")[0] == 30.0
        bd.joint_value(m, j, "31", "-q")
    assert len(w) == 1 and issubclass(w[0].category, ModelWarning) and "30deg" in str(w[0].message)


def test_gains_plot_says_what_it_wrote(tmp_path, capsys):
    """Like map, sweep and hyq, gains --plot names the figure it wrote (table output only: JSON
    stays parseable)."""
    import json

    png = tmp_path / "g.png"
    assert main(["gains", "triple_pendulum_initial", "--plot", str(png)]) == 0
    assert f"wrote figure: {png}" in capsys.readouterr().out and png.stat().st_size > 0
    assert main(["gains", "triple_pendulum_initial", "--plot", str(png), "-f", "json"]) == 0
    json.loads(capsys.readouterr().out)


def test_fmt_prints_no_negative_zero():
    from velgain_cli.cli.common import fmt

    assert fmt([-0.0, 0.0, -1e-300 * 0.0, -2.5]) == "[0, 0, 0, -2.5]" and fmt(None) == "undefined"


def test_stance_summary_names_the_smallest_gain_over_every_row(capsys):
    """The summary line's |G_omega| is the smallest of any configuration and height (not the
    best configuration's): the minimum over the JSON rows."""
    import json

    argv = ["hyq", "--height", "0.5:0.6:3"]
    assert main([*argv, "-f", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    low = min(rows, key=lambda r: abs(r["G_omega"]))  # every row here is feasible
    assert main(argv) == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines()
                if ln.startswith("smallest |G_omega|"))
    assert line.startswith(f"smallest |G_omega| of any feasible row: {abs(low['G_omega']):.4f} "
                           f"({low['config']} at {low['height']:.4g} m)")


@pytest.mark.parametrize("mx, my", [(0.1, 0.1), (2.9, 2.9), (2.9, -2.9), (0.1, 2.9), (1.5, 0.0)])
def test_map_mark_drawing_never_hides_its_mark(mx, my):
    """The stick drawing of a --mark sits beside the mark, inside the axes, titled with its
    label — also for marks near an edge or corner."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from velgain_cli.plots import _inset_stick

    p = vg.load("triple_pendulum_improved")
    q = p.configuration({"q2": mx, "q3": my})
    xs, ys = np.linspace(0, 3, 31), np.linspace(-3, 3, 61)
    fig, ax = plt.subplots()
    _inset_stick(ax, p, q, mx, my, xs, ys, "A")
    ax.set_xlim(0, 3)
    ax.set_ylim(-3, 3)
    fig.canvas.draw()
    (ins,) = ax.child_axes
    a, b = ax.get_position(), ins.get_position()  # figure fractions, after layout
    x0, y0 = (b.x0 - a.x0) / a.width, (b.y0 - a.y0) / a.height
    w, h = b.width / a.width, b.height / a.height
    fx, fy = mx / 3, (my + 3) / 6
    assert 0 <= x0 and x0 + w <= 1 and 0 <= y0 and y0 + h <= 1
    assert not (x0 <= fx <= x0 + w and y0 <= fy <= y0 + h)
    assert ins.get_title().startswith("A:")
    plt.close(fig)


def _rounded(xml: str, joint: str, axis: str) -> str:
    return xml.replace(f'<joint name="{joint}" axis="0 -1 0"/>',
                       f'<joint name="{joint}" axis="{axis}"/>')


def _planar_values(p, q) -> np.ndarray:
    r = gains_at(p, q)
    return np.concatenate([np.ravel(getattr(r.result, k)) for k in
                           ("G_omega", "G_v", "G_m", "G_o")] + [np.ravel(r.T_c), np.ravel(r.Y1)])


@pytest.mark.parametrize("off", [4e-6, 2e-5, 8e-4])
def test_axes_off_by_rounded_angles_are_analysed_with_a_warning(off, tmp_path):
    """A contact hinge off horizontal, or a knee off the hip's axis, by what a model's rounded
    angles leave (URDF rpy 1.5708: 3.7e-6 rad; example-robot-data's Borinot arm 4e-6, iCub's
    knees 7e-6; rpy 1.57: 8e-4) is analysed with a warning giving the angle; the gains are
    those of the model with exact axes (independent: the untilted model) to within that
    fraction."""
    base = two_r_xml(1.0, 0.05, 0.1, 0.0, 2.0, 0.05, 0.5, 0.2)
    q = np.array([0.3, -0.7])
    exact = _planar_values(problem_from(base, "contact: {type: point, joint: q1}\n", tmp_path), q)
    s = repr(math.sin(off))
    for joint, axis, what in (("q1", f"0 -1 {s}", "the contact hinge axis"),
                              ("q2", f"{s} -1 0", "joint 'q2' turns about an axis off")):
        xml = _rounded(base, joint, axis)
        with pytest.warns(ModelWarning, match=rf"{what}.* by {off:.2g} rad \(a rounded angle"):
            p = problem_from(xml, "contact: {type: point, joint: q1}\n", tmp_path)
        dev = np.max(np.abs(_planar_values(p, q) - exact) / np.abs(exact))
        assert 0 < dev < 10 * off  # the tilted model itself ran, and agrees


def test_axes_off_by_more_than_rounding_are_refused_with_the_angle(tmp_path):
    """Beyond 1e-3 rad (more than a rounded angle explains) the planar analysis is refused,
    naming the joint, the angle, the limit and the ways out; the 3D line analysis the message
    names binds the robot with the tilted knee."""
    base = two_r_xml(1.0, 0.05, 0.1, 0.0, 2.0, 0.05, 0.5, 0.2)
    s = repr(math.sin(2e-3))
    knee = _rounded(base, "q2", f"{s} -1 0")
    with pytest.raises(SpecError) as e:
        problem_from(knee, "contact: {type: point, joint: q1}\n", tmp_path)
    msg = str(e.value)
    assert "joint 'q2'" in msg and "by 0.002 rad (up to 0.001 rad is taken for a rounded" in msg
    assert "use type: line" in msg and "actuated:" in msg and "\n" not in msg
    p = problem_from(knee, "contact: {type: line, joint: q1}\n", tmp_path)
    assert p.actuated_names == ("q2",)
    with pytest.raises(SpecError, match=r"contact.joint: the contact hinge axis \[0.0, -0.999998, "
                                        r"0.002\] is off horizontal \(up = \[0.0, 0.0, 1.0\]\) by "
                                        r"0.002 rad \(up to 0.001 rad is taken for a rounded "
                                        r"angle\): a planar or line analysis needs a horizontal"):
        problem_from(_rounded(base, "q1", f"0 -1 {s}"), "contact: {type: point, joint: q1}\n",
                     tmp_path)


@pytest.mark.parametrize("kind", ["planar floating root", "rolling wheel"])
def test_root_axes_off_by_rounded_angles_are_analysed_with_a_warning(kind, tmp_path):
    """The planar floating root (an RL-suite hopper on its toe) and planar rolling (the shipped
    wheel pendulum) with their root hinge and a slide off by 2e-5 rad: warned, and the gains
    those of the exact model to within that fraction."""

    s = repr(math.sin(2e-5))
    if kind == "planar floating root":
        base = hopper_xml()
        tilted = base.replace('name="rooty" type="hinge" axis="0 1 0"',
                              f'name="rooty" type="hinge" axis="0 1 {s}"').replace(
            'name="rootx" type="slide" axis="1 0 0"', f'name="rootx" type="slide" axis="1 {s} 0"')
        spec = "floating_base: true\ncontact: {type: point, site: touch_toe}\n"
        hinge, slide = "hinge 'rooty' axis", "slide 'rootx' of the planar root moves out"
    else:
        base = (MODELS / "wheel_pendulum.xml").read_text()
        tilted = base.replace('name="roll" type="hinge" axis="0 -1 0"',
                              f'name="roll" type="hinge" axis="0 -1 {s}"').replace(
            'name="z" type="slide" axis="0 0 1"', f'name="z" type="slide" axis="{s} 0 1"')
        spec = (MODELS / "wheel_pendulum.yaml").read_text().replace("model: wheel_pendulum.xml\n",
                                                                   "")
        hinge, slide = "roll hinge axis", "slide 'z' is off up"
    exact = problem_from(base, spec, tmp_path, "exact")
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        p = problem_from(tilted, spec, tmp_path, "tilted")
    said = " | ".join(str(x.message) for x in w if issubclass(x.category, ModelWarning))
    assert hinge in said and slide in said and "by 2e-05 rad (a rounded angle" in said
    q = exact.configuration(HOP_Q if kind == "planar floating root" else {"tilt": 0.4})
    a, b = _planar_values(exact, q), _planar_values(p, q)
    dev = np.max(np.abs(b - a) / np.abs(a))
    assert 0 < dev < 2e-4


def test_a_contact_hinge_vertical_but_for_rounding_is_called_vertical(tmp_path):
    """A contact hinge 6e-6 rad off the vertical (a so100 arm's first joint) is refused as
    vertical, not as 1.6 rad off horizontal."""
    xml = _rounded(two_r_xml(1.0, 0.05, 0.1, 0.0, 2.0, 0.05, 0.5, 0.2), "q1",
                   f"0 {math.sin(6e-6)!r} 1")
    with pytest.raises(SpecError, match=r"contact.joint: the contact hinge axis \[0.0, 6e-06, 1.0\] "
                                        r"is vertical \(up = \[0.0, 0.0, 1.0\]\): a hinge about "
                                        r"the vertical cannot topple"):
        problem_from(xml, "contact: {type: point, joint: q1}\n", tmp_path)
