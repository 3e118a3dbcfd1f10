"""The command line: output contract (design document §3) and the bad-input suite."""

from __future__ import annotations

import io
import json
import math
import subprocess
import sys

import pytest
from builders import MODELS, named_chain

from velgain_cli.cli import main


def run(argv, capsys, stdin: str | None = None, monkeypatch=None):
    if stdin is not None:
        monkeypatch.setattr(sys, "stdin", io.StringIO(stdin))
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_gains_json_keys(capsys):
    code, out, err = run(["gains", "triple_pendulum_initial", "-q", "q2=30deg", "-f", "json"], capsys)
    assert code == 0, err
    rec = json.loads(out)
    for key in ("model", "q", "total_mass", "com", "c", "analysis", "gains", "T_c"):
        assert key in rec
    assert rec["analysis"] == "planar"
    assert rec["q"]["q2"] == pytest.approx(math.radians(30))
    assert rec["total_mass"] == pytest.approx(1.5)
    assert set(rec["gains"]) == {"q2", "q3", "both", "opposed"}
    for g in rec["gains"].values():
        assert set(g) >= {"G_v", "G_omega", "G_m", "G_o", "Y1", "Y2"}
    assert rec["undefined"] == []


def test_gains_json_spatial(capsys):
    code, out, err = run(["gains", "spatial_double_pendulum", "-q", "hx=0.2", "-f", "json"], capsys)
    assert code == 0, err
    rec = json.loads(out)
    assert rec["analysis"] == "spatial"
    assert len(rec["gains"]["hx"]["G_v"]) == 2
    assert len(rec["gains"]["hx"]["G_omega"]) == 3
    assert set(rec["G_min"]) == {"inf", "2"}


def test_gains_json_undefined_is_null_with_reason(capsys):
    code, out, err = run(["gains", "impossible_balancer", "-q", "q2=180deg", "-f", "json"], capsys)
    assert code == 0
    rec = json.loads(out)
    assert rec["gains"]["q2"]["G_omega"] is None
    assert rec["gains"]["q2"]["G_v"] is not None
    assert any("|c| = 0" in r for r in rec["undefined"])


def test_gains_csv_and_table(capsys):
    code, out, _ = run(["gains", "double_pendulum", "-q", "q2=0.5", "-f", "csv"], capsys)
    assert code == 0
    header, row = out.strip().splitlines()
    cols = header.split(",")
    assert cols[:2] == ["q1", "q2"] and "q2.G_omega" in cols
    assert float(row.split(",")[1]) == 0.5
    code, out, _ = run(["gains", "double_pendulum"], capsys)
    assert code == 0 and "G_omega" in out


def test_methods_agree_on_cli(capsys):
    vals = []
    for m in ("jacobian", "direct", "augmented"):
        code, out, _ = run(["gains", "knife_edge", "-q", "hip=0.3", "-f", "json", "--method", m],
                           capsys)
        assert code == 0
        vals.append(json.loads(out)["gains"]["hip"]["G_omega"])
    assert max(vals) - min(vals) < 1e-13


def test_models_lists_shipped(capsys):
    code, out, _ = run(["models"], capsys)
    assert code == 0
    for p in MODELS.glob("*.xml"):
        assert p.stem in out
    assert "hyq" in out


def test_console_script_help():
    r = subprocess.run([sys.executable, "-m", "velgain_cli", "--help"], capture_output=True,
                       text=True)
    assert r.returncode == 0 and "gains" in r.stdout


def _files(tmp):
    (tmp / "broken.xml").write_text("<mujoco><worldbody><body name='a'><joint type='hinge'/>")
    (tmp / "broken.urdf").write_text("<robot name='r'><link name='a'>")
    (tmp / "neg.urdf").write_text(
        "<robot name='r'><link name='a'><inertial><mass value='-1'/>"
        "<inertia ixx='1' iyy='1' izz='1' ixy='0' ixz='0' iyz='0'/></inertial></link></robot>")
    (tmp / "syntax.yaml").write_text("contact: {type: point, joint: q1\nactuated: [q2")
    (tmp / "unknown_key.yaml").write_text("contacts: {type: point, joint: q1}\n")
    (tmp / "unknown_joint.yaml").write_text("contact: {type: point, joint: q11}\n")
    (tmp / "wrong_type.yaml").write_text("contact: {type: line, joint: contact}\n")
    (tmp / "bad_contact.yaml").write_text("contact: {type: pointy, joint: q1}\n")
    (tmp / "act_contact.yaml").write_text("contact: {type: point, joint: q1}\nactuated: [q1, q2]\n")
    (tmp / "vj.yaml").write_text("contact: {type: point, joint: q1}\nactuated: [q2]\n"
                                 "virtual_joints: {v: {q3: 1}}\n")
    (tmp / "norm.yaml").write_text("contact: {type: point, joint: q1}\nmetric: {norm: 3}\n")
    (tmp / "nonplanar.yaml").write_text("contact: {type: point, joint: edge}\n")
    (tmp / "rolling.yaml").write_text(
        "contact: {type: rolling, joints: [x, z, q1], foot: {body: link1, shape: circle, "
        "radius: 0.1}}\n")
    (tmp / "up.yaml").write_text("up: [0, 0]\ncontact: {type: point, joint: q1}\n")
    return tmp


BAD = [
    ("missing model file", ["gains", "{tmp}/nothere.xml"], "no such model file"),
    ("unknown model name", ["gains", "tripple_pendulum_initial"], "did you mean"),
    ("corrupt MJCF", ["gains", "{tmp}/broken.xml"], "broken.xml"),
    ("corrupt URDF", ["gains", "{tmp}/broken.urdf"], "broken.urdf"),
    ("negative URDF mass", ["gains", "{tmp}/neg.urdf"], "mass"),
    ("YAML syntax error", ["gains", "double_pendulum", "-s", "{tmp}/syntax.yaml"], "line"),
    ("unknown spec key", ["gains", "double_pendulum", "-s", "{tmp}/unknown_key.yaml"],
     "did you mean 'contact'"),
    ("unknown contact joint", ["gains", "double_pendulum", "-s", "{tmp}/unknown_joint.yaml"],
     "contact.joint"),
    ("contact joint of the wrong type", ["gains", "spatial_double_pendulum", "-s",
                                         "{tmp}/wrong_type.yaml"], "ball"),
    ("unknown contact type", ["gains", "double_pendulum", "-s", "{tmp}/bad_contact.yaml"],
     "contact.type"),
    ("actuated contact joint", ["gains", "triple_pendulum_initial", "-s",
                                "{tmp}/act_contact.yaml"], "passive"),
    ("virtual joint on a non-actuated joint", ["gains", "triple_pendulum_initial", "-s",
                                               "{tmp}/vj.yaml"], "virtual_joints.v"),
    ("bad norm", ["gains", "double_pendulum", "-s", "{tmp}/norm.yaml"], "metric.norm"),
    ("non-planar robot on a point hinge", ["gains", "knife_edge", "-s", "{tmp}/nonplanar.yaml"],
     "type: line"),
    ("unsupported contact", ["gains", "double_pendulum", "-s", "{tmp}/rolling.yaml"],
     "rolling"),
    ("bad up vector", ["gains", "double_pendulum", "-s", "{tmp}/up.yaml"], "up"),
    ("missing spec file", ["gains", "double_pendulum", "-s", "{tmp}/none.yaml"], "none.yaml"),
    ("NaN value", ["gains", "double_pendulum", "-q", "q2=nan"], "finite"),
    ("not a number", ["gains", "double_pendulum", "-q", "q2=abc"], "not a number"),
    ("unknown -q joint", ["gains", "double_pendulum", "-q", "q9=1"], "did you mean"),
    ("-q without =", ["gains", "double_pendulum", "-q", "q2"], "NAME=VALUE"),
    ("-q twice", ["gains", "double_pendulum", "-q", "q2=1", "-q", "q2=2"], "twice"),
    ("zero quaternion", ["gains", "spatial_double_pendulum", "-q", "contact=0,0,0,0"], "zero"),
    ("short quaternion", ["gains", "spatial_double_pendulum", "-q", "contact=1,0,0"],
     "quaternion"),
    ("unknown format", ["gains", "double_pendulum", "--format", "xml"], "--format"),
    ("unknown option", ["gains", "double_pendulum", "--bogus"], "--bogus"),
    ("unknown method", ["gains", "double_pendulum", "--method", "magic"], "--method"),
]


@pytest.mark.parametrize("label,argv,needle", BAD, ids=[b[0] for b in BAD])
def test_bad_input(tmp_path, capsys, label, argv, needle):
    _files(tmp_path)
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    code, out, err = run(argv, capsys)
    assert code == 2, (label, err)
    lines = [line for line in err.splitlines() if not line.startswith("velgain: warning")]
    assert len(lines) == 1, err
    assert lines[0].startswith("velgain: error: ")
    assert "Traceback" not in err
    assert needle in lines[0], lines[0]
    assert out == ""


def test_bad_input_subprocess_no_traceback(tmp_path):
    r = subprocess.run([sys.executable, "-m", "velgain_cli", "gains", "double_pendulum", "-q",
                        "q2=nan"], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


EQ_NAMED = named_chain("a=b", "c")


def test_a_joint_named_with_an_equals_sign(tmp_path, capsys):
    """NAME=VALUE splits at the last '=' (no value holds one): a joint named 'a=b' can be set
    with -q and swept or mapped (it was 'unknown joint a' and "'b=...' is not START:STOP:N")."""
    import velgain_cli as vg

    m = tmp_path / "eq.xml"
    m.write_text(EQ_NAMED)
    code, out, err = run(["gains", str(m), "-q", "a=b=0.3", "-f", "json"], capsys)
    assert code == 0, err
    rec = json.loads(out)
    ref = vg.gains(vg.load(str(m)), q={"a=b": 0.3})
    assert rec["q"]["a=b"] == 0.3 and rec["gains"]["a=b"] == ref["a=b"]
    code, out, err = run(["sweep", str(m), "--param", "a=b=0:0.3:2", "--series", "c=0,1",
                          "-f", "csv"], capsys)
    assert code == 0, err
    rows = out.splitlines()
    assert rows[0].startswith("a=b,c,") and len(rows) == 5
    q = vg.gains(vg.load(str(m)), q={"a=b": 0.3, "c": 1.0})
    last = dict(zip(rows[0].split(","), rows[-1].split(",")))
    assert float(last["a=b.G_omega"]) == pytest.approx(q["a=b"]["G_omega"], rel=1e-12)
    code, out, err = run(["map", str(m), "--x", "a=b=-1:1:5", "--y", "c=-1:1:4", "-f", "csv"],
                         capsys)
    assert code == 0, err
    assert len(out.splitlines()) == 21


def test_gains_table_undefined_t_c_has_no_unit(tmp_path, capsys):
    """A hanging pendulum (CoM below the contact) has no T_c: the table says 'T_c undefined',
    not 'T_c undefined s'."""
    m = tmp_path / "hang.xml"
    m.write_text(named_chain("a=b", "c", up=-1.0))
    code, out, err = run(["gains", str(m), "-q", "a=b=0.1"], capsys)
    assert code == 0, err
    line = next(x for x in out.splitlines() if "T_c" in x)
    assert line.rstrip().endswith("T_c undefined"), line
    code, out, err = run(["gains", str(m), "-f", "json"], capsys)
    assert json.loads(out)["T_c"] is None


_BLAS_PROBE = """
import os, sys
from velgain_cli.cli import core

def main(**kw):
    import numpy, scipy.linalg
    numpy.ones((300, 300)) @ numpy.ones((300, 300))
    tasks = len(os.listdir("/proc/self/task")) if os.path.isdir("/proc/self/task") else -1
    print(os.environ.get("OPENBLAS_NUM_THREADS"), tasks)
    return 0

core.main = main
core.run()
"""


@pytest.mark.parametrize("env, want", [({}, "1"), ({"OPENBLAS_NUM_THREADS": "2"}, "2"),
                                       ({"OMP_NUM_THREADS": "2"}, "None"),
                                       ({"MKL_NUM_THREADS": "3"}, "None"),
                                       ({"OPENBLAS_NUM_THREADS": ""}, "1")])
def test_cli_process_runs_one_blas_thread_unless_told(env, want):
    """The console entry asks numpy's (and scipy's) OpenBLAS for one thread before either is
    imported, unless the user set a BLAS thread count: with it the process runs one thread
    after a large product (Linux: /proc/self/task), where numpy and scipy each start a pool
    otherwise."""
    import os

    base = {k: v for k, v in os.environ.items()
            if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    r = subprocess.run([sys.executable, "-c", _BLAS_PROBE], env=base | env, capture_output=True,
                       text=True, check=True)
    value, tasks = r.stdout.split()
    assert value == want
    if want == "1" and sys.platform.startswith("linux"):
        assert tasks == "1"
