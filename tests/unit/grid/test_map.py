"""Maps and sweeps: agreement with single points, the HDF5 contract, pipelines, zero crossings,
the position gain, and bad input (the paper's Sec. 7.1 findings: tests/physics/test_sec71.py;
the figures: tests/unit/plots/test_map_figures.py)."""

from __future__ import annotations

import hashlib
import io
import json
import math
import sys

import h5py
import numpy as np
import pytest
from builders import MODELS
from builders import run_cli as run

from velgain_cli.bind import build_problem
from velgain_cli.grid import make_axis, position_gain, run_grid, zero_crossings_1d

PI = math.pi


def test_map_equals_single_points(tmp_path, capsys):
    h5 = tmp_path / "m.h5"
    code, _, err = run(["map", "triple_pendulum_improved", "--x", "q2=0:3:31", "--y",
                        "q3=-3:3:41", "-q", "q1=0.3", "-o", str(h5), "--gains", "all"], capsys)
    assert code == 0, err
    with h5py.File(h5) as f:
        q2, q3 = f["axes/q2"][()], f["axes/q3"][()]
        rng = np.random.default_rng(0)
        for _ in range(12):
            i, j = rng.integers(len(q2)), rng.integers(len(q3))
            code, out, _ = run(["gains", "triple_pendulum_improved", "-q", "q1=0.3", "-q",
                                f"q2={float(q2[i])!r}", "-q", f"q3={float(q3[j])!r}", "-f", "json"], capsys)
            rec = json.loads(out)
            for d in ("q2", "q3", "both", "opposed"):
                for g in ("G_omega", "G_v", "G_m", "G_o", "Y1", "Y2"):
                    assert f[f"gains/{d}/{g}"][i, j] == pytest.approx(rec["gains"][d][g],
                                                                      abs=1e-12, rel=1e-12)
            assert f["gains/best/G_omega"][i, j] == pytest.approx(rec["best"]["G_omega"],
                                                                  abs=1e-12)


def test_h5_contract(tmp_path, capsys):
    h5 = tmp_path / "imp.h5"
    code, _, err = run(["map", "impossible_balancer", "--x", "q1=-1:1:5", "--y",
                        "q2=0:180deg:7", "-o", str(h5)], capsys)
    assert code == 0, err
    spec = (MODELS / "impossible_balancer.yaml").read_text()
    sha = hashlib.sha256((MODELS / "impossible_balancer.xml").read_bytes()).hexdigest()
    with h5py.File(h5) as f:
        for key in ("velgain_version", "model", "spec", "command", "created"):
            assert key in f.attrs
        assert sha in f.attrs["model"]
        assert f.attrs["spec"] == spec
        assert "velgain map impossible_balancer" in f.attrs["command"] or \
            "map" in f.attrs["command"]
        assert f["axes/q2"].attrs["units"] == "rad"
        np.testing.assert_allclose(f["axes/q2"][-1], PI)
        G = f["gains/q2/G_omega"]
        assert G.shape == (5, 7) and list(G.attrs["axes"]) == ["q1", "q2"]
        status = f["status"][()]
        reasons = json.loads(f["status"].attrs["reasons"])
        # |c| = 0 there (bit 1), and so the CoM is not above the contact (16: whatever gains
        # the map asked for, as when it asks for T_c)
        assert np.all(np.isnan(G[:, -1])) and np.all(status[:, -1] == 1 | 16)
        assert "|c| = 0" in reasons["1"]
        # elsewhere G_omega is zero (the impossible balancer) and defined; the CoM dips below
        # the contact at the far corner (16, T_c's bit, set whatever the gains asked)
        assert np.all(status[:, :-1] & 0xEF == 0) and np.all(np.abs(G[:, :-1]) < 1e-12)
        assert np.all(np.isfinite(f["gains/q2/G_v"][()]))


def test_csv_stream_and_json_lines(capsys):
    code, out, _ = run(["map", "double_pendulum", "--x", "q1=0:1:3", "--y", "q2=0:1:4",
                        "-f", "csv"], capsys)
    assert code == 0
    lines = out.strip().splitlines()
    assert lines[0].startswith("q1,q2,q2.G_omega,q2.G_v")
    assert len(lines) == 1 + 12
    code, out, _ = run(["map", "double_pendulum", "--x", "q1=0:1:3", "--y", "q2=0:1:4",
                        "-f", "json"], capsys)
    recs = [json.loads(x) for x in out.strip().splitlines()]
    assert len(recs) == 12 and recs[5]["q1"] == 0.5 and "q2.G_omega" in recs[5]


def test_stdin_pipeline_equals_single_points(capsys, monkeypatch):
    rows = "q2,q3\n0.1,0.2\n30deg,-1\n2.5,2.5\n"
    monkeypatch.setattr(sys, "stdin", io.StringIO(rows))
    code, out, err = run(["gains", "triple_pendulum_improved", "-q", "-", "-f", "csv"], capsys)
    assert code == 0, err
    lines = out.strip().splitlines()
    head = lines[0].split(",")
    assert head[:2] == ["q2", "q3"] and len(lines) == 4
    col = head.index("q3.G_omega")
    code, single, _ = run(["gains", "triple_pendulum_improved", "-q", "q2=30deg", "-q", "q3=-1",
                           "-f", "json"], capsys)
    assert float(lines[2].split(",")[col]) == pytest.approx(
        json.loads(single)["gains"]["q3"]["G_omega"], abs=1e-12)


def test_parameter_sweep_equals_rebuilt_model(tmp_path, capsys):
    """A link-length sweep through MjSpec equals editing the model file by hand."""
    h5 = tmp_path / "s.h5"
    code, _, err = run(["sweep", "triple_pendulum_improved", "--param",
                        "link1_length=0.1:0.4:4", "-q", "q2=0.7", "-q", "q3=-0.4", "-o", str(h5)],
                       capsys)
    assert code == 0, err
    xml = (MODELS / "triple_pendulum_improved.xml").read_text()
    with h5py.File(h5) as f:
        L = f["axes/link1_length"][()]
        G = f["gains/q3/G_omega"][()]
    for k, length in enumerate(L):
        edited = xml.replace('<body name="link2" pos="0 0 0.2">',
                             f'<body name="link2" pos="0 0 {float(length)!r}">')
        assert xml.count('<body name="link2" pos="0 0 0.2">') == 1
        p = tmp_path / f"edit{k}.xml"
        p.write_text(edited)
        code, out, _ = run(["gains", str(p), "-s", str(MODELS / "triple_pendulum_improved.yaml"),
                            "-q", "q2=0.7", "-q", "q3=-0.4", "-f", "json"], capsys)
        assert json.loads(out)["gains"]["q3"]["G_omega"] == pytest.approx(G[k], abs=1e-12)


def test_position_gain():
    """Trapezoid integral: exact for a constant gain, and against scipy's quad for a sweep."""
    from scipy.integrate import quad

    q = np.linspace(0, 2, 11)[:, None]
    np.testing.assert_allclose(position_gain(q, np.full((11, 1), -0.3)), -0.3 * q[:, 0])
    p = build_problem("triple_pendulum_improved", None)
    from velgain_cli.evaluate import evaluate

    def g(x):
        qq = p.model.qpos0.copy()
        qq[1] = x
        return evaluate(p, qq[None, :]).result.G_omega[0, 0]

    xs = np.linspace(0, 2.0, 801)
    axes = [make_axis(p, "q2", xs, "x")]
    grid = run_grid(p, axes, p.model.qpos0, ("G_omega",))
    P = position_gain(xs[:, None], grid.get("q2", "G_omega")[:, None])
    assert P[-1] == pytest.approx(quad(g, 0, 2.0, epsabs=1e-12)[0], rel=1e-5)


def test_zero_crossings_1d():
    x = np.linspace(-1, 1, 21)
    np.testing.assert_allclose(zero_crossings_1d(x, x - 0.33), [0.33])
    assert len(zero_crossings_1d(x, np.full(21, 1e-13) * np.sign(x))) == 0  # round-off
    z = x.copy()
    z[5] = np.nan
    assert len(zero_crossings_1d(x, z)) == 1


BAD_MAP = [
    ("degenerate range", ["map", "double_pendulum", "--x", "q1=0:0:5", "--y", "q2=0:1:5"],
     "START = STOP"),
    ("single-point range", ["map", "double_pendulum", "--x", "q1=0:1:1", "--y", "q2=0:1:5"],
     "at least 2"),
    ("malformed range", ["map", "double_pendulum", "--x", "q1=0:1", "--y", "q2=0:1:5"],
     "START:STOP:N"),
    ("unknown axis", ["map", "double_pendulum", "--x", "q7=0:1:5", "--y", "q2=0:1:5"],
     "unknown joint or parameter"),
    ("same axis twice", ["map", "double_pendulum", "--x", "q2=0:1:5", "--y", "q2=0:1:5"],
     "both vary"),
    ("unwritable output", ["map", "double_pendulum", "--x", "q1=0:1:5", "--y", "q2=0:1:5",
                           "-o", "{tmp}/no/such/dir/x.h5"], "does not exist"),
    ("bad plot format", ["map", "double_pendulum", "--x", "q1=0:1:5", "--y", "q2=0:1:5",
                         "--plot", "{tmp}/x.gif"], "figure format"),
    ("unknown gain", ["map", "double_pendulum", "--x", "q1=0:1:5", "--y", "q2=0:1:5",
                      "--gains", "G_x"], "unknown gain"),
    ("axis fixed too", ["map", "double_pendulum", "--x", "q1=0:1:5", "--y", "q2=0:1:5", "-q",
                        "q1=0"], "axis"),
    ("sweep without param", ["sweep", "double_pendulum"], "--param"),
    ("unknown parameter", ["sweep", "triple_pendulum_improved", "--param", "lenght=0:1:3"],
     "unknown joint or parameter"),
    ("nonphysical parameter", ["sweep", "triple_pendulum_improved", "--param",
                               "mass1=-1:1:3"], "mass"),
    ("stdin bad header", ["gains", "double_pendulum", "-q", "-"], "unknown joint"),
]


@pytest.mark.parametrize("label,argv,needle", BAD_MAP, ids=[b[0] for b in BAD_MAP])
def test_bad_map_input(tmp_path, capsys, monkeypatch, label, argv, needle):
    monkeypatch.setattr(sys, "stdin", io.StringIO("qq\n1\n"))
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    code, out, err = run(argv, capsys)
    assert code == 2, (label, err)
    assert len(err.strip().splitlines()) == 1 and needle in err, err
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_interrupt_leaves_no_file(tmp_path, capsys, monkeypatch):
    import velgain_cli.outputs.h5 as tables
    import velgain_cli.outputs.streamed as streamed

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(tables, "write_h5", boom)
    monkeypatch.setattr(streamed, "h5_header", boom)  # the streamed path (-o only) too
    code, _, err = run(["map", "double_pendulum", "--x", "q1=0:1:5", "--y", "q2=0:1:5", "-o",
                        str(tmp_path / "x.h5")], capsys)
    assert code == 130
    assert list(tmp_path.iterdir()) == []
    # and atomic_path removes its temporary file when the write fails midway
    with pytest.raises(KeyboardInterrupt):
        with tables.atomic_path(tmp_path / "y.h5") as tmp:
            tmp.write_bytes(b"partial")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_forked_workers_equal_single_process():
    """The two-process split of a large grid gives the same numbers as one process."""
    from velgain_cli.evaluate import CHUNK, evaluate_fields

    p = build_problem("triple_pendulum_improved", None)
    n = 300
    assert n * n >= 5 * CHUNK
    q2 = np.linspace(0, PI, n)
    q3 = np.linspace(-PI, PI, n)

    def qpos_of(s, e):
        i = np.arange(s, e)
        q = np.tile(p.model.qpos0, (e - s, 1))
        q[:, 1], q[:, 2] = q2[i // n], q3[i % n]
        return q

    one = evaluate_fields(p, qpos_of, n * n, ("G_omega", "G_v"), workers=1)
    two = evaluate_fields(p, qpos_of, n * n, ("G_omega", "G_v"), workers=2)
    assert one.keys() == two.keys()
    for k in one:
        np.testing.assert_array_equal(one[k], two[k])


def test_column_crossings_gathered_block_by_block_equal_the_whole_array():
    """A streamed map's crossings along its first axis, gathered a few rows at a time with what
    each column carries over, are the whole-array ones (grid._crossings: neighbours of opposite
    sign, runs of near-zeros between opposite signs, NaN breaking a line) — same points, same
    order — on random grids full of zeros, NaNs and round-off, split at random rows."""
    from velgain_cli.grid.crossings import ColumnCrossings, _crossings, _masks

    rng = np.random.default_rng(1)
    found = 0
    for trial in range(300):
        nx, ny = int(rng.integers(1, 40)), int(rng.integers(1, 12))
        Z = rng.normal(size=(nx, ny))
        Z[rng.random((nx, ny)) < rng.random() * 0.4] = 0.0
        Z[rng.random((nx, ny)) < rng.random() * 0.2] = np.nan
        Z[rng.random((nx, ny)) < 0.05] = 1e-14
        x = np.sort(rng.normal(size=nx)) if trial % 2 else np.linspace(-1.0, 2.0, nx)
        ref = _crossings(x, Z, 1e-12, axis=0, masks=_masks(Z, 1e-12))
        cc = ColumnCrossings(x, 1e-12, ny)
        r = 0
        while r < nx:
            k = int(rng.integers(1, 6))
            cc.add(r, Z[r:r + k])
            r += k
        got = cc.result()
        np.testing.assert_array_equal(got[0], ref[0])
        np.testing.assert_array_equal(got[1], ref[1])
        found += len(ref[0])
    assert found > 1000  # crossings of every kind were compared
