"""Joint limits: every command that evaluates configurations past a joint's limits warns as
``map`` does (one shared function, velgain_cli.grid.limits), and the sweep figure hatches the
stretch past them as the map's figure does."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from builders import DPL_XML, problem_from, run_cli

import velgain_cli as vg
from velgain_cli import plots as plotting
from velgain_cli.balance.export import controller_export
from velgain_cli.balance.over import balance_over
from velgain_cli.check import run_checks
from velgain_cli.grid.limits import joint_columns, outside_limits
from velgain_cli.model import ModelWarning
from velgain_cli.plots import sweeps
from velgain_cli.verify import verify

SPEC = "contact: {type: point, joint: ankle}\nactuated: [hip]\n"
PAST = "hip = -3..3 rad passes its joint's limits [-1, 1]"


def past(lo: str, hi: str) -> str:
    return f"hip = {lo}..{hi} rad passes its joint's limits [-1, 1]"


@pytest.fixture
def dpl(tmp_path):
    return problem_from(DPL_XML, SPEC, tmp_path, "dpl")


def _said(fn) -> list[str]:
    """The ModelWarnings ``fn()`` issues."""
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        fn()
    return [str(x.message) for x in w if issubclass(x.category, ModelWarning)]


def test_outside_limits_and_path_columns(dpl):
    m = dpl.model
    q = np.zeros((3, m.nq))
    q[:, m.joint("hip").qposadr[0]] = [0.0, 0.5, 1.5]
    (hip,) = joint_columns(m, q)  # the ankle is not limited
    assert hip.name == "hip" and list(hip.values) == [0.0, 0.5, 1.5]
    assert outside_limits(m, [hip]) == [past("0", "1.5")]
    q[:, m.joint("hip").qposadr[0]] = [-1.0, 0.0, 1.0]  # at the limits is inside
    assert outside_limits(m, joint_columns(m, q)) == []


def test_sweep_warns_past_the_limits(dpl):
    said = _said(lambda: vg.sweep(dpl, "hip=-3:3:31", gains="G_omega"))
    assert said == [f"sweep axis {PAST} (values outside them are hatched in the figure)"]
    assert _said(lambda: vg.sweep(dpl, "hip=-1:1:5", gains="G_omega")) == []
    said = _said(lambda: vg.sweep(dpl, "ankle=-1:1:5", series=("hip", [0.0, 2.0]),
                                  gains="G_omega"))
    assert said == [f"sweep series {past('0', '2')} (curves of values outside them are dotted in the "
                    "figure)"]
    said = _said(lambda: vg.sweep(dpl, "ankle=-1:1:5", q={"hip": 3.0}, gains="G_omega"))
    assert said == ["joint 'hip' = 3 rad is outside its range [-1, 1]"]


def test_sweep_path_warns_past_the_limits(dpl):
    m = dpl.model
    q = np.zeros((2, m.nq))
    q[:, m.joint("hip").qposadr[0]] = [2.0, 3.0]
    said = _said(lambda: vg.sweep_path(dpl, q, gains="G_omega"))
    assert said == [f"path joint {past('2', '3')} (values outside them are evaluated all the same)"]


@pytest.mark.slow  # (a few seconds: the whole suite runs it, make test-fast not)
def test_check_controller_balance_verify_warn(dpl, tmp_path):
    p = problem_from(DPL_XML, SPEC + 'check: [{joint: hip, over: {hip: "-3:3:31"}, max: 0}]\n',
                     tmp_path, "dplc")
    said = _said(lambda: run_checks(p, p.configuration({})))
    assert len(said) == 1 and said[0].endswith(f"check[0].over {PAST} (values outside them "
                                               "are evaluated all the same)")
    q0 = dpl.configuration({})
    said = _said(lambda: controller_export(dpl, q0, "hip", schedule="hip=-3:3:3"))
    assert said == [f"controller schedule {PAST} (values outside them are evaluated all the "
                    "same)"]
    said = _said(lambda: balance_over(dpl, q0, "hip", ["hip=0.5:2:2"], duration=0.2))
    assert f"balance grid axis {past('0.5', '2')} (values outside them are evaluated all the same)" in said
    said = _said(lambda: verify(dpl, dpl.configuration({"hip": 3.0})))
    assert said == ["joint 'hip' = 3 rad is outside its range [-1, 1]"]


@pytest.mark.slow  # (a few seconds: the whole suite runs it, make test-fast not)
def test_cli_sweep_check_controller_warn(tmp_path, capsys):
    xml = tmp_path / "dpl.xml"
    xml.write_text(DPL_XML)
    spec = tmp_path / "dpl.yaml"
    spec.write_text('check: [{joint: hip, over: {hip: "-3:3:31"}, max: 0}]\n')
    for argv in (["sweep", str(xml), "--param", "hip=-3:3:31", "--gains", "G_omega"],
                 ["check", str(xml), "--spec", str(spec)],
                 ["controller", str(xml), "-j", "hip", "--schedule", "hip=-3:3:3"]):
        code, _, err = run_cli(argv, capsys)
        assert code == 0, err
        assert "velgain: warning: " in err and PAST in err, (argv, err)


def test_sweep_figure_hatches_past_the_limits(dpl, tmp_path, monkeypatch):
    with pytest.warns(ModelWarning, match="passes its joint's limits"):
        s = vg.sweep(dpl, "hip=-3:3:31", gains=["G_omega", "G_v"])
    seen = {}

    def keep(fig, target):
        seen["axes"] = [a for a in fig.axes if a.axison]
        seen["texts"] = [t.get_text() for t in fig.texts]

    monkeypatch.setattr(sweeps, "_save", keep)
    plotting.sweep_figure(dpl, s.grid, ["G_omega", "G_v"], tmp_path / "s.png",
                          position=s.position)
    assert len(seen["axes"]) == 4  # G_omega, G_v, the position gains from each
    for a in seen["axes"]:
        spans = [p for p in a.patches if p.get_hatch() == "//"]
        assert len(spans) == 2  # [-3, -1] and [1, 3]
        xs = sorted((round(p.get_x(), 9), round(p.get_x() + p.get_width(), 9)) for p in spans)
        assert xs == [(-3.0, -1.0), (1.0, 3.0)]
    assert any(f"hatched //: past the model's joint limits ({PAST})" in t
               for t in seen["texts"])
    # within the limits: nothing hatched, no note
    s = vg.sweep(dpl, "hip=-1:1:11", gains=["G_omega"])
    plotting.sweep_figure(dpl, s.grid, ["G_omega"], tmp_path / "s.png")
    assert not any(p.get_hatch() for a in seen["axes"] for p in a.patches)
    assert not any("hatched" in t for t in seen["texts"])


def test_sweep_figure_dots_series_past_the_limits(dpl, tmp_path, monkeypatch):
    with pytest.warns(ModelWarning, match="sweep series hip"):
        s = vg.sweep(dpl, "ankle=-1:1:11", series=("hip", [0.0, 2.0]), gains=["G_omega"])
    seen = {}

    def keep(fig, target):
        seen["axes"] = [a for a in fig.axes if a.axison]
        seen["texts"] = [t.get_text() for t in fig.texts]

    monkeypatch.setattr(sweeps, "_save", keep)
    plotting.sweep_figure(dpl, s.grid, ["G_omega"], tmp_path / "s.png")
    lines = [ln for ln in seen["axes"][0].get_lines() if "hip =" in str(ln.get_label())]
    assert [ln.get_linestyle() for ln in lines] == ["-", ":"]
    assert "past its limits" in lines[1].get_label()
    assert any("dotted curves: hip" in t for t in seen["texts"])
