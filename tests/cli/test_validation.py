"""Bad values named by their real cause: one line, exit 2 (issue 13, item 6), in-process."""

from __future__ import annotations

import xml.dom.minidom
from pathlib import Path

import pytest
from builders import MODELS
from builders import run_cli as run

TRIPLE = str(MODELS / "triple_pendulum_initial.xml")
DESIGN = (MODELS / "triple_pendulum_design.yaml").read_text().replace(
    "model: triple_pendulum_initial.xml", f"model: {TRIPLE}")


def spec(tmp_path: Path, text: str, name: str = "s.yaml") -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def sums(*lines: str) -> str:
    head, _, tail = DESIGN.partition("  sums:\n")
    rest = tail[tail.index("  method:"):]
    return head + "  sums:\n" + "".join(f"    - {s}\n" for s in lines) + rest


PT = "contact: {type: point, joint: q1}\n"
CASES = {
    "range overflow": (["map", TRIPLE, "--x", "q2=-1e308:1e308:3", "--y", "q3=0:1:3"], None,
                       "STOP - START overflows"),
    "huge axis": (["map", TRIPLE, "--x", "q2=0:1e300:3", "--y", "q3=0:1:3"], None, "overflow"),
    "huge grid": (["map", TRIPLE, "--x", "q2=0:1:100000", "--y", "q3=0:1:100000"], None,
                  "more than the memory budget"),
    "denormal weight": (["gains", TRIPLE], PT + "actuated: [q2, q3]\nmetric: {weights: {q2: 1e-320}}\n",
                        "outside [1e-12, 1e+12]"),
    "duplicate actuated": (["gains", TRIPLE], PT + "actuated: [q2, q2, q3]\n", "listed twice"),
    "duplicate key": (["gains", TRIPLE], PT + "actuated: [q2]\nactuated: [q3]\n", "duplicate key"),
    "imu noise": (["hyq", "--imu-noise", "lots"], None, "'lots' is not an angle"),
    "huge -v": (["gains", "gyro_balancer", "-v", "gimbal=1e16"], None, "lost in round-off"),
    "check best G_m": (["check", TRIPLE], PT + "actuated: [q2, q3]\ncheck:\n  - {joint: best, "
                       "gain: G_m, over: {q2: '0:1:3'}, max: 0}\n", "G_omega and G_v only"),
    "check region": (["check", TRIPLE], PT + "actuated: [q2, q3]\ncheck:\n  - {joint: q2, gain: "
                     "G_omega, over: {q2: '0:1:20000000', q3: '0:1:20000000'}, max: 0}\n",
                     "4e+14 points"),
    "optimize all fixed": (["optimize"], sums("{of: [L1, L2, L3], equals: 0.9}",
                                              "{of: [L1, L2], equals: 0.6}", "{of: [L1], equals: 0.3}",
                                              "{of: [m1, m2, m3], equals: 1.5}",
                                              "{of: [m1, m2], equals: 1.0}", "{of: [m1], equals: 0.5}"),
                           "nothing is left to optimise"),
    "optimize contradiction": (["optimize"], sums("{of: [L1, L3], equals: 0.6}",
                                                  "{of: [L1, L3], equals: 0.7}"),
                               "sums[1]: the sum of L1, L3 repeats or contradicts"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_one_line_errors(case, tmp_path, capsys):
    argv, text, expect = CASES[case]
    argv = list(argv)
    if text is not None:
        argv += ["-s", spec(tmp_path, text)]
    code, out, err = run(argv, capsys)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("velgain: error:"), err
    assert expect in lines[0]


def test_stiffness_overflow_is_named(tmp_path, capsys):
    text = (MODELS / "flat_foot.yaml").read_text().replace(
        "model: ellipse_foot.xml", f"model: {MODELS / 'ellipse_foot.xml'}").replace(
        "stiffness: 2000.0", "stiffness: 1e308")
    code, _, err = run(["gains", "-s", spec(tmp_path, text)], capsys)
    assert code == 2 and "overflows" in err and "singular" not in err


def test_nan_inertia_is_named(tmp_path, capsys):
    xml = (MODELS / "double_pendulum.xml").read_text().replace('mass="1.2"', 'mass="nan"')
    (tmp_path / "nan.xml").write_text(xml)
    code, _, err = run(["gains", str(tmp_path / "nan.xml"), "-s",
                        str(MODELS / "double_pendulum.yaml")], capsys)
    assert code == 2 and "body 'link1': its mass is NaN" in err


def test_chained_and_shared_sums_are_solved(tmp_path):
    """Sums solved as linear equalities: every sum holds at the optimum, whatever the order."""
    from velgain_cli import api
    from velgain_cli.design.scoring import Design

    for lines in (("{of: [L2, L3], equals: 0.6}", "{of: [L1, L2], equals: 0.6}"),
                  ("{of: [L1, L3], equals: 0.6}", "{of: [L2, L3], equals: 0.5}")):
        p = api.load(None, spec(tmp_path, sums(*lines, "{of: [m1, m2, m3], equals: 1.5}")))
        d = Design(p)
        assert len(d.free) == 3
        vals = d.full(d.start() + 0.01)
        for of, total in p.spec.optimize.sums:
            assert sum(vals[n] for n in of) == pytest.approx(total, abs=1e-12)


def test_junit_control_characters(tmp_path, capsys):
    text = PT + ("actuated: [q2, q3]\ncheck:\n  - {joint: q2, gain: G_omega, over: {q2: '0:1:3'}, "
                 'max: 10, name: "bad\\x01name\\x1b"}\n')
    code, _, err = run(["check", TRIPLE, "-s", spec(tmp_path, text), "--junit",
                        str(tmp_path / "j.xml")], capsys)
    assert code == 0, err
    doc = xml.dom.minidom.parse(str(tmp_path / "j.xml"))
    assert doc.getElementsByTagName("testcase")[0].getAttribute("name") == "bad\\x01name\\x1b"


def test_spatial_map_csv_keeps_vector_gains(capsys):
    code, out, _ = run(["map", "spatial_double_pendulum", "--x", "hx=0:0.5:3", "--y",
                        "hy=0:0.5:3", "-f", "csv"], capsys)
    assert code == 0
    header = out.splitlines()[0].split(",")
    for c in ("hx.G_v[0]", "hx.G_v[1]", "hx.G_omega[2]", "hy.G_v[0]"):
        assert c in header
    assert len(out.splitlines()) == 10


def test_output_clashes_in_process(tmp_path, capsys, monkeypatch):
    """The common clashes (the subprocess suite in test_faults runs them all)."""
    monkeypatch.chdir(tmp_path)
    model = tmp_path / "m.xml"
    model.write_text(Path(TRIPLE).read_text())
    sp = tmp_path / "m.yaml"  # found beside the model
    sp.write_text(PT + "actuated: [q2, q3]\n")
    grid = ["--x", "q2=0:1:3", "--y", "q3=0:1:3"]
    for argv, expect in ((["map", str(model), *grid, "-o", str(model)], "is the MODEL input"),
                         (["map", str(model), *grid, "-o", str(sp)], "is the spec input"),
                         (["map", str(model), *grid, "-o", "a.png", "--plot", "./a.png"],
                          "name the same file")):
        before = model.read_bytes(), sp.read_bytes()
        code, _, err = run(argv, capsys)
        assert code == 2 and expect in err and len(err.strip().splitlines()) == 1
        assert (model.read_bytes(), sp.read_bytes()) == before
    assert not list(tmp_path.glob(".*part*"))


BASE_CMDS = [["gains", "triple_pendulum_improved", "-q", "q2=0.6"],
             ["map", "triple_pendulum_improved", "--x", "q2=0:1:3", "--y", "q3=0:1:3"],
             ["sweep", "triple_pendulum_improved", "--param", "q2=0:1:3"],
             ["verify", "triple_pendulum_improved"]]


@pytest.mark.parametrize("argv", BASE_CMDS)
@pytest.mark.parametrize("flag,does", [("--balanced", "until the CoM is above it"),
                                       ("--level", "so that its contact is level")])
def test_level_and_balanced_refused_on_a_fixed_base(argv, flag, does, capsys):
    """--level / --balanced turn a free-floating base; on a chain whose contact is a hinge
    welded to the world there is none, and every command refuses them alike (exit 2, one line
    naming the option and what it needs) instead of ignoring them."""
    from velgain_cli.cli import main

    code = main([*argv, flag])
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2 and out == "" and len(lines) == 1, err
    assert lines[0].startswith(f"velgain: error: {flag}: turns a free-floating base") and does in lines[0]
    assert "contact joints: q1" in lines[0] and "floating_base: true" in lines[0]


def test_level_refused_from_python_and_the_spec_key(tmp_path):
    """The library names its keyword, a spec its key; a floating base keeps both working."""
    import velgain_cli as vg
    from velgain_cli.errors import InputError

    with pytest.raises(InputError, match=r"^balanced: turns a free-floating base"):
        vg.load("triple_pendulum_improved", balanced=True)
    spec = tmp_path / "s.yaml"
    spec.write_text(f"model: {MODELS / 'triple_pendulum_improved.xml'}\nlevel: true\n"
                    "contact: {type: point, joint: q1}\n")
    with pytest.raises(InputError, match=r"s\.yaml: level: true: turns a free-floating base "
                                         r"so that its contact is level"):
        vg.load(None, spec)
    leg = tmp_path / "leg.xml"
    from builders import TALOS_HEEL, TALOS_LEG, TALOS_TOE

    leg.write_text(TALOS_LEG)
    (tmp_path / "line.yaml").write_text(f"model: leg.xml\ncontact: {{type: line, points: "
                                        f"[[foot, {TALOS_HEEL}], [foot, {TALOS_TOE}]]}}\n")
    p = vg.load(None, tmp_path / "line.yaml", balanced=True)
    assert vg.gains(p).record["base_pose"] is not None
