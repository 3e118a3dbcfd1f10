"""optimize's and study's figures over the first optimisation region: a region of one joint
gets curves, of two maps, of three maps with the third joint's held value said."""

from __future__ import annotations

import numpy as np
import pytest
from builders import small_spec

from velgain_cli.bind import build_problem
from velgain_cli.design.study import run_study, sensitivity
from velgain_cli.parameters import with_values
from velgain_cli.plots import studies
from velgain_cli.plots.regions import region_slice

TWO = 'q2: "0:3.1416:4", q3: "-3.1416:3.1416:5"'


def spec_over(tmp_path, over: str):
    """The small design spec with its region's ``over`` replaced."""
    path = small_spec(tmp_path)
    text = path.read_text()
    assert TWO in text
    path.write_text(text.replace(TWO, over))
    return path


@pytest.fixture
def saved(monkeypatch):
    figs: list = []
    monkeypatch.setattr(studies, "_save", lambda fig, target, thin_ticks=False: figs.append(fig))
    return figs


def texts(fig) -> str:
    sub = [s for s in fig.subfigs] if fig.subfigs else []
    return " ".join(t.get_text() for f in [fig] + sub for t in f.texts)


def test_one_joint_region_before_after_draws_curves(tmp_path, saved):
    p = build_problem(None, spec_over(tmp_path, 'q2: "0:3.1416:7"'))
    after = with_values(p, {"L1": 0.2, "L2": 0.3, "L3": 0.4, "m1": 0.5, "m2": 0.5, "m3": 0.5})
    studies.before_after_figure(p, after, tmp_path / "f.png", n=31)
    axes = saved[0].get_axes()
    assert [a.get_title() for a in axes] == ["G_omega of q2: start and optimised",
                                            "G_omega of q3: start and optimised"]
    for a, j in zip(axes, ("q2", "q3")):
        assert a.get_xlabel() == "q2 [rad]" and a.get_ylabel() == "G_omega [-]"
        lines = {ln.get_label(): ln for ln in a.get_lines()}
        assert set(lines) >= {"start", "optimised"}
        for label, prob in (("start", p), ("optimised", after)):
            want = region_slice(prob, 31).grid.get(j, "G_omega")
            np.testing.assert_allclose(lines[label].get_ydata(), want)
            np.testing.assert_allclose(lines[label].get_xdata(), np.linspace(0, 3.1416, 31))
    assert "held" not in texts(saved[0])


def test_one_joint_region_study_figure(tmp_path, saved):
    p = build_problem(None, spec_over(tmp_path, 'q3: "-3.1416:3.1416:9"'))
    res = run_study(p, 8)
    best = with_values(p, res.best_values())
    studies.study_figure(p, best, res, sensitivity(res.designs, res.score), tmp_path / "f.png",
                         n=21)
    maps = [a for a in saved[0].get_axes() if a.get_title().startswith("best design")]
    assert [a.get_title() for a in maps] == ["best design: G_omega of q2",
                                            "best design: G_omega of q3"]
    for a, j in zip(maps, ("q2", "q3")):
        assert a.get_xlabel() == "q3 [rad]"
        line = [ln for ln in a.get_lines() if ln.get_label() == "best design"][0]
        np.testing.assert_allclose(line.get_ydata(), region_slice(best, 21).grid.get(j, "G_omega"))


def test_three_joint_region_holds_the_third_at_its_middle_value(tmp_path, saved):
    p = build_problem(None, spec_over(tmp_path, TWO + ', q1: "0.1:0.5:4"'))
    sl = region_slice(p, 11)
    assert [a.name for a in sl.axes] == ["q2", "q3"]
    assert sl.held == (("q1", pytest.approx(0.1 + 0.4 / 3), "rad"),)  # the lower middle of 4
    # the slice is G_omega with q1 at that value
    q = np.array(p.model.qpos0, float)
    q[p.model.jnt_qposadr[p.model.joint("q1").id]] = 0.1 + 0.4 / 3
    q[p.model.jnt_qposadr[p.model.joint("q2").id]] = sl.axes[0].values[3]
    q[p.model.jnt_qposadr[p.model.joint("q3").id]] = sl.axes[1].values[7]
    from velgain_cli.evaluate import evaluate
    g = evaluate(p, q[None], method="jacobian").result.G_omega[0]
    col = p.direction_names.index("q3")
    assert sl.grid.get("q3", "G_omega")[3, 7] == pytest.approx(g[col], rel=1e-9, abs=1e-12)
    studies.before_after_figure(p, p, tmp_path / "f.png", n=11)
    assert "q1 = 0.2333 rad held" in texts(saved[0])
    res = run_study(p, 4)
    studies.study_figure(p, with_values(p, res.best_values()), res,
                         sensitivity(res.designs, res.score), tmp_path / "g.png", n=11)
    assert "q1 = 0.2333 rad held" in texts(saved[1])


@pytest.mark.slow  # (a few seconds: the whole suite runs it, make test-fast not)
def test_cli_optimize_and_study_plot_a_one_joint_region(tmp_path):
    from velgain_cli.cli.core import main

    spec = spec_over(tmp_path, 'q2: "0:3.1416:5"')
    assert main(["optimize", "-s", str(spec), "--plot", str(tmp_path / "o.png")]) == 0
    assert main(["study", "-s", str(spec), "--samples", "4", "-o", str(tmp_path / "s.h5"),
                 "--plot", str(tmp_path / "s.png")]) == 0
    for name in ("o.png", "s.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
