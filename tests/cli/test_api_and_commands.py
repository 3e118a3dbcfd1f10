"""The public Python API against the CLI, every command on every shipped model, the docs' and
README's examples and links (the architecture's rules: tests/unit/test_architecture.py; the spec
reference: tests/unit/spec/test_reference.py)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from builders import COMMAND_CASES, MODELS, ROOT, invocations
from builders import run_cli as run

import velgain_cli as vg
from velgain_cli.cli import main

# ---- the public API --------------------------------------------------------------------------


def test_public_api_names():
    for name in ("load", "gains", "map", "sweep", "Problem", "GainsResult", "GridRun"):
        assert name in vg.__all__
        assert name in dir(vg)
        assert getattr(vg, name) is not None
    assert callable(vg.gains) and callable(vg.map)


def test_evaluate_is_the_module_before_and_after_loads(tmp_path):
    """``vg.evaluate`` is the lower layer's module whenever it is asked for (a cached function
    of that name once shadowed the module, and the streamed map, which imports the module by
    that name, then failed)."""
    import subprocess
    import sys

    code = (
        "import numpy as np, velgain_cli as vg\n"
        "first = vg.evaluate\n"
        "p = vg.load('triple_pendulum_initial')\n"
        "assert first is vg.evaluate and first.__name__ == 'velgain_cli.evaluate'\n"
        "ev = vg.evaluate.evaluate(p, np.atleast_2d(p.configuration({'q2': 0.3})))\n"
        "assert isinstance(ev, vg.Evaluation)\n"
        "from velgain_cli.api_grid import map_to_h5\n"
        f"map_to_h5(p, 'q2=0:1:5', 'q3=0:1:5', {str(tmp_path / 'm.h5')!r}, 'cmd')\n"
        "print('ok')\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr


@pytest.mark.parametrize("model, q", [
    ("triple_pendulum_initial", {"q2": 0.4, "q3": -0.3}),
    ("spatial_double_pendulum", {"hx": 0.2, "hy": -0.1}),
    ("wheel_pendulum", {"tilt": 0.3}),
    ("gyro_balancer", {}),
])
def test_api_gains_equal_cli_json(model, q, capsys):
    """vg.gains(...).to_dict() is the CLI's JSON for the same model, spec and configuration."""
    p = vg.load(model)
    rec = vg.gains(p, q=q).to_dict()
    argv = ["gains", model, "-f", "json"] + [a for k, v in q.items() for a in ("-q", f"{k}={v!r}")]
    code, out, err = run(argv, capsys)
    assert code == 0, err
    assert json.loads(out) == json.loads(json.dumps(rec))


def test_api_map_equals_single_points():
    p = vg.load("triple_pendulum_improved")
    xs, ys = np.linspace(0.1, 2.5, 13), np.linspace(-1.0, 1.0, 9)
    m = vg.map(p, x=("q2", xs), y=("q3", ys), gains=("G_omega", "G_v"))
    Z = m.gain("q2", "G_omega")
    assert Z.shape == (13, 9)
    assert m.gain("q3", "G_v").shape == (13, 9)
    rng = np.random.default_rng(1)
    for i, j in rng.integers(0, [13, 9], size=(6, 2)):
        single = vg.gains(p, q={"q2": float(xs[i]), "q3": float(ys[j])})
        assert Z[i, j] == pytest.approx(single["q2"]["G_omega"], rel=1e-12, abs=1e-14)
        assert m.gain("q3", "G_v")[i, j] == pytest.approx(single["q3"]["G_v"], rel=1e-12,
                                                           abs=1e-14)


def test_api_sweep_and_text_axes():
    p = vg.load("triple_pendulum_initial")
    s = vg.sweep(p, "q2=0:1.5:16", gains=["G_omega"])
    assert s.gain("q2", "G_omega").shape == (16,)
    single = vg.gains(p, q={"q2": "1.5"})
    assert s.gain("q2", "G_omega")[-1] == pytest.approx(single["q2"]["G_omega"], rel=1e-12)
    assert ("q2", "G_omega") in s.position  # the position gain along a joint sweep
    with pytest.raises(vg.VelgainError):
        s.gain("q2", "no_such_gain")


def test_api_does_not_fork(monkeypatch):
    """Library maps stay in this process unless asked (workers=1 by default)."""
    import os

    def no_fork():
        raise AssertionError("the library forked a worker")

    monkeypatch.setattr(os, "fork", no_fork)
    p = vg.load("triple_pendulum_initial")
    m = vg.map(p, x=("q2", np.linspace(0, 3, 300)), y=("q3", np.linspace(-1, 1, 300)))
    assert m.gain("q2", "G_omega").shape == (300, 300)


# ---- every command on every shipped model ------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("cmd, model", COMMAND_CASES)
def test_every_command_on_every_model(cmd, model, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for argv in invocations(cmd, model):
        code, out, err = run(argv, capsys)
        assert "Traceback" not in err and "Traceback" not in out, (argv, err)
        assert code in (0, 1, 2), (argv, code, err)
        if code == 2:
            assert len(err.strip().splitlines()) == 1, (argv, err)


@pytest.mark.parametrize("argv", [
    ["gains", "wheel_pendulum", "-v", "tilt=1"],
    ["gains", "ellipse_foot", "-v", "hip=1"],
    ["gains", "sphere_balancer", "-v", "bx=1"],
    ["sweep", "spatial_double_pendulum", "--param", "hx=0:1:5"],
    ["map", "spatial_double_pendulum", "--x", "hx=0:1:5", "--y", "hy=0:1:5", "--plot", "m.png"],
    ["sweep", "spatial_double_pendulum", "--param", "hx=0:1:5", "--plot", "s.png"],
])
def test_former_traceback_inputs(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(argv, capsys)
    assert code == 0, err
    assert "Traceback" not in err


def test_spatial_map_summary_has_rows(capsys):
    code, out, err = run(["map", "spatial_double_pendulum", "--x", "hx=0:1:5", "--y", "hy=0:1:5"],
                         capsys)
    assert code == 0, err
    assert "|G_v|" in out and "G_min (inf-norm)" in out and "G_min (2-norm)" in out


def test_gyroscopic_gains_of_rolling_foot_are_zero_without_spin(capsys):
    """A joint velocity alone (no spinning joint) has no gyroscopic part: after subtracting the
    same computation with the spinning speeds at zero nothing may remain."""
    code, out, err = run(["gains", "wheel_pendulum", "-v", "tilt=1", "-f", "json"], capsys)
    rec = json.loads(out)
    for g in rec["gains"].values():
        assert g["G_gv"] == 0.0 and g["G_gomega"] == 0.0


def test_internal_error_is_one_line_exit_70(capsys, monkeypatch):
    import velgain_cli.api as api

    def boom(*a, **k):
        raise ZeroDivisionError("synthetic")

    monkeypatch.setattr(api, "gains", boom)
    code, out, err = run(["gains", "double_pendulum"], capsys)
    assert code == 70
    assert err.count("\n") == 1 and "internal error" in err and "Traceback" not in err
    monkeypatch.setenv("VELGAIN_DEBUG", "1")
    code, out, err = run(["gains", "double_pendulum"], capsys)
    assert code == 70 and "Traceback" in err


# ---- architecture rules -------------------------------------------------------------------------


def test_help_shows_ball_and_free_joint_forms(capsys):
    code = main(["gains", "--help"])
    out, _ = capsys.readouterr()
    text = " ".join(out.split())
    assert code == 0
    assert "w,x,y,z" in text and "rpy:a,b,c" in text and "x,y,z,w,qx,qy,qz" in text


def test_models_dir_is_top_level():
    assert (ROOT / "models").is_dir() and Path(vg.__file__).parent.name == "velgain_cli"


def test_strict_inertia_option_and_shipped_spec_names(capsys):
    """velgain --strict-inertia refuses a model whose inertia is repaired by default; -s takes a
    shipped spec's name from any directory."""
    from velgain_cli import bind

    try:
        code, out, err = run(["--strict-inertia", "gains", "go1", "-s",
                              str(MODELS / "stance" / "hyq.yaml")], capsys)
        assert code == 2 and "strict_inertia" in err and "triangle inequality" in err
    finally:
        bind.STRICT_INERTIA = False
    code, out, err = run(["check", "-s", "triple_pendulum_improved", "-f", "json"], capsys)
    assert code == 0, err
    assert json.loads(out)["passed"] is True


def test_readme_python_example_runs():
    """The README's Python API example runs as written (the docs cannot drift from the API)."""
    text = (ROOT / "README.md").read_text()
    block = text.split("## Python API", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    ns: dict = {}
    exec(compile(block, "README.md", "exec"), ns)
    assert ns["Z"].shape == (301, 301)
    assert ns["r"]["q2"]["G_omega"] == ns["r"].to_dict()["gains"]["q2"]["G_omega"]


def test_docs_links_resolve():
    """Every relative link of the README and docs/ names a file that exists and, with #anchor, one of
    its headings (GitHub's anchors); the README links every page of docs/."""

    def anchors(page: Path) -> set[str]:
        heads = re.findall(r"^#+ (.+)$", page.read_text(), flags=re.M)
        return {re.sub(r"[^\w\- ]", "", h.lower()).replace(" ", "-") for h in heads}

    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    broken = []
    for page in pages:
        for target in re.findall(r"\]\(([^)\s]+)\)", page.read_text()):
            if re.match(r"[a-z]+:", target):
                continue
            path, _, anchor = target.partition("#")
            dest = (page.parent / path) if path else page
            if not dest.is_file() or (anchor and anchor not in anchors(dest)):
                broken.append(f"{page.name}: {target}")
    assert broken == []
    readme = (ROOT / "README.md").read_text()
    assert [p.name for p in pages[1:] if f"(docs/{p.name})" not in readme] == []


def test_best_combination_switch_is_not_a_zero_crossing():
    """Where the best joint mix switches (the triple pendulum near q2 = 2.97) its G_v jumps
    through zero: that is no zero crossing (balancing stays possible there), while the joints'
    own sign changes are still found."""
    p = vg.load("triple_pendulum_improved")
    s = vg.sweep(p, ("q2", np.linspace(0, 3.1, 311)), gains=("G_omega", "G_v", "combination"))
    comb = s.gain("best", "combination")
    switches = np.nonzero(np.any(np.sign(comb[1:]) != np.sign(comb[:-1]), axis=1))[0]
    gv = s.gain("best", "G_v")
    assert len(switches) and np.any(np.sign(gv[switches]) != np.sign(gv[switches + 1]))
    assert ("best", "G_v") not in s.zero and not any(k[:2] == ("best", "G_v") for k in s.zero_series)
    assert ("q2", "G_omega") in s.zero  # the joints' own sign changes are still found


@pytest.mark.parametrize("extra", [[], ["--plot", "m.png"]])  # streamed, and from memory
def test_map_compression_option(tmp_path, monkeypatch, capsys, extra):
    """`--compression` sets the filters of -o's gridded datasets (gzip, none) and nothing else:
    the same values, names and scales as the default shuffle + LZF file."""
    import h5py

    monkeypatch.chdir(tmp_path)
    files = {}
    for c in ("lzf", "auto", "gzip", "none"):  # lzf: the default
        argv = ["map", "spatial_double_pendulum", "--x", "hx=0:1:7", "--y", "hy=0:1:6",
                "-o", f"{c}.h5", *extra, *([] if c == "lzf" else ["--compression", c])]
        if extra:
            argv[argv.index("m.png")] = f"{c}.png"
        code, _, err = run(argv, capsys)
        assert code == 0, err
        files[c] = tmp_path / f"{c}.h5"

    def datasets(path):
        out = {}
        with h5py.File(path, "r") as f:
            f.visititems(lambda n, o: out.__setitem__(n, (o[()], o.compression))
                         if isinstance(o, h5py.Dataset) and o.chunks else None)
        return out

    ref = datasets(files["lzf"])
    assert ("gains/hx/G_omega" in ref) and ref["gains/hx/G_omega"][1] == "lzf"
    for c, want in (("gzip", "gzip"), ("none", None), ("auto", None)):
        got = datasets(files[c])
        assert set(got) == set(ref)
        for name, (a, comp) in got.items():
            if c == "auto":  # shuffle + LZF for the status bits, else where it pays
                want = "lzf" if a.dtype.kind != "f" else comp
                assert comp in ("lzf", None), name
            assert comp == want, name
            assert np.array_equal(a, ref[name][0], equal_nan=True), name
    assert datasets(files["auto"])["status"][1] == "lzf"
