"""Inputs a new user gets wrong, each named in one line (what, where, what would be valid):
standard input closed, a cycle of joint couplings, a spec that is not a mapping, ``best`` on a
robot with one balancing joint, and a spec part a command does not use refused by every
command as ``velgain spec`` refuses it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from builders import child_env
from builders import run_cli as run

from velgain_cli.cli.core import _Closed
from velgain_cli.spec.reference import markdown

#: A foot hinge on the ground and one balancing hinge (a robot with one balancing joint).
ONE = """<mujoco><worldbody><body name="a" pos="0 0 0.1"><joint name="foot" axis="0 1 0"/>
<inertial pos="0 0 0.3" mass="1" diaginertia="0.01 0.01 0.01"/>
<body name="b" pos="0 0 0.5"><joint name="hip" axis="0 1 0"/>
<inertial pos="0 0 0.3" mass="1" diaginertia="0.01 0.01 0.01"/></body></body></worldbody></mujoco>"""
POINT = "contact: {type: point, joint: foot}\n"


def write(tmp_path: Path, name: str, text: str) -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("velgain: warning")]
    assert len(lines) == 1 and lines[0].startswith("velgain: error: "), err
    return lines[0]


# ---- standard input closed ---------------------------------------------------------------------


@pytest.mark.parametrize("flag", ["-q", "-s", "--path"])
def test_closed_stdin_names_standard_input_and_the_option(flag, tmp_path, capsys, monkeypatch):
    model = write(tmp_path, "one.xml", ONE)
    write(tmp_path, "one.yaml", POINT)
    monkeypatch.setattr(sys, "stdin", _Closed("input"))  # what velgain puts in place of fd 0
    argv = {"-q": ["gains", model, "-q", "-"], "-s": ["gains", model, "-s", "-"],
            "--path": ["sweep", model, "--path", "-"]}[flag]
    code, _, err = run(argv, capsys)
    line = error_line(err)
    assert code == 2
    assert "standard input is closed" in line and "standard output" not in line
    assert line.startswith(f"velgain: error: {'spec' if flag == '-s' else flag} -: "), line
    assert "pipe" in line  # what to do instead


def test_closed_stdin_in_a_real_process(tmp_path):
    model = write(tmp_path, "one.xml", ONE)
    write(tmp_path, "one.yaml", POINT)
    r = subprocess.run([sys.executable, "-m", "velgain_cli", "gains", model, "-q", "-"],
                       cwd=tmp_path, env=child_env(), capture_output=True, timeout=120,
                       preexec_fn=lambda: os.close(0))
    assert r.returncode == 2
    line = error_line(r.stderr.decode())
    assert line.startswith("velgain: error: -q -: standard input is closed;"), line


# ---- couplings that go round ------------------------------------------------------------------


_LINK = """<link name="{n}"><inertial><origin xyz="0 0 0.2"/><mass value="1"/>
<inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>"""
_JOINT = """<joint name="{n}" type="revolute"><parent link="{p}"/><child link="{c}"/>
<origin xyz="0 0 0.4"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
{mimic}</joint>"""


def test_mimic_cycle_names_the_joints(tmp_path, capsys):
    urdf = ("<robot name='r'>" + "".join(_LINK.format(n=n) for n in ("base", "thigh", "shank", "foot"))
            + _JOINT.format(n="hip", p="base", c="thigh", mimic='<mimic joint="knee"/>')
            + _JOINT.format(n="knee", p="thigh", c="shank", mimic='<mimic joint="hip"/>')
            + _JOINT.format(n="ankle", p="shank", c="foot", mimic="") + "</robot>")
    model = write(tmp_path, "cyc.urdf", urdf)
    spec = write(tmp_path, "cyc.yaml", "floating_base: true\ncontact: {type: point, body: foot, "
                 "point: [0, 0, 0.2]}\n")
    code, _, err = run(["gains", model, "-s", spec], capsys)
    line = error_line(err)
    assert code == 2 and "cycle of joint couplings" in line
    assert "'hip' follows 'knee'" in line and "'knee' follows 'hip'" in line
    assert "no actuated joint" not in line and "remove one" in line


def test_longer_cycle_of_joint_equalities(tmp_path, capsys):
    """Three MJCF joint equalities a <- b <- c <- a; d, outside the loop, follows a."""
    xml = """<mujoco><worldbody><body name="r" pos="0 0 0.1"><joint name="root" axis="0 1 0"/>
<inertial pos="0 0 0.2" mass="1" diaginertia="0.01 0.01 0.01"/>""" + "".join(
        f'<body name="l{j}" pos="0 0 0.3"><joint name="{j}" axis="0 1 0"/>'
        '<inertial pos="0 0 0.2" mass="1" diaginertia="0.01 0.01 0.01"/>' for j in "abcd") + \
        "</body>" * 5 + """</worldbody><equality><joint joint1="d" joint2="a"/>
<joint joint1="a" joint2="b"/><joint joint1="b" joint2="c"/><joint joint1="c" joint2="a"/>
</equality></mujoco>"""
    code, _, err = run(["gains", write(tmp_path, "loop.xml", xml)], capsys)
    line = error_line(err)
    assert code == 2 and "cycle of joint couplings" in line
    for step in ("'a' follows 'b'", "'b' follows 'c'", "'c' follows 'a'"):
        assert step in line, line
    assert "'d' follows" not in line


# ---- the spec's shape -------------------------------------------------------------------------


@pytest.mark.parametrize(("text", "what"), [("- a\n- b\n", "not a list"),
                                            ("hello\n", "not a single value ('hello')")])
def test_spec_that_is_not_a_mapping(text, what, tmp_path, capsys):
    model = write(tmp_path, "one.xml", ONE)
    for argv in (["gains", model, "-s", write(tmp_path, "list.yaml", text)],
                 ["spec", str(tmp_path / "list.yaml")]):
        code, _, err = run(argv, capsys)
        line = error_line(err)
        assert code == 2
        assert line.startswith("velgain: error: ") and ": : " not in line
        assert "list.yaml: the spec must be a mapping of keys (schema, model, " in line
        assert "contact" in line and line.endswith(what)


def test_best_needs_two_balancing_joints(tmp_path, capsys):
    model = write(tmp_path, "one.xml", ONE)
    spec = write(tmp_path, "best.yaml", POINT + "check:\n  - {joint: best, gain: G_omega, over: "
                 "{hip: '0:1:3'}, max: 0}\n")
    for argv in (["check", model, "-s", spec], ["spec", spec, "-m", model]):
        code, _, err = run(argv, capsys)
        line = error_line(err)
        assert code == 2 and "check[0].joint: 'best'" in line
        assert "needs two or more balancing joints" in line and "(valid: hip)" in line
    assert "best combination, on a robot with two or more balancing joints" in markdown()
    assert "two or more balancing joints" in (Path(__file__).parents[2] / "docs" / "spec.md"
                                              ).read_text()


# ---- every command checks the whole spec ------------------------------------------------------


BAD = {
    "range": POINT + "check:\n  - {joint: hip, gain: G_omega, over: {hip: '0:1'}, max: 0}\n",
    "index": POINT + "parameters:\n  p: {body: b, field: pos, index: 5}\n",
}
COMMANDS = {
    "gains": ["gains"],
    "gains -q -": ["gains", "-q", "-"],
    "sweep": ["sweep", "--param", "hip=0:1:3"],
    "map": ["map", "--x", "hip=0:1:3", "--y", "foot=0:1:3"],
    "verify": ["verify"],
    "check": ["check"],
    "balance": ["balance", "-j", "hip"],
    "controller": ["controller", "-j", "hip"],
}


@pytest.mark.parametrize("bad", list(BAD))
@pytest.mark.parametrize("command", list(COMMANDS))
def test_every_command_refuses_what_velgain_spec_refuses(bad, command, tmp_path, capsys):
    model = write(tmp_path, "one.xml", ONE)
    spec = write(tmp_path, "s.yaml", BAD[bad])
    code, _, err = run(["spec", spec, "-m", model], capsys)
    expected = error_line(err)
    assert code == 2
    assert ("'0:1' is not START:STOP:N" if bad == "range" else "give index: 0..2 (not 5)") \
        in expected
    argv = COMMANDS[command]
    code, _, err = run([argv[0], model, "-s", spec, *argv[1:]], capsys)
    assert code == 2, err
    assert error_line(err) == expected
