"""A map's --mark is a point of the map: one outside the map's ranges is refused (exit 2, one
line naming the mark, its value and the ranges) before the map is computed, and the library's
figure refuses it alike (it would stretch the axes and shrink the map into a corner)."""

from __future__ import annotations

import numpy as np
import pytest
from builders import DPL_XML, problem_from, run_cli

import velgain_cli as vg
from velgain_cli import plots as plotting
from velgain_cli.errors import InputError
from velgain_cli.grid import check_within, make_axis
from velgain_cli.plots import maps

SPEC = "contact: {type: point, joint: ankle}\nactuated: [hip]\n"


@pytest.fixture
def dpl(tmp_path):
    return problem_from(DPL_XML, SPEC, tmp_path, "dpl")


def test_check_within(dpl):
    axes = (make_axis(dpl, "hip", np.linspace(-0.5, 0.5, 11), "x"),
            make_axis(dpl, "ankle", np.linspace(-0.5, 0.5, 11), "y"))
    check_within(axes, (0.5, -0.5), "--mark A=0.5:-0.5")  # the corners are on the map
    with pytest.raises(InputError, match=r"--mark B=5:5: hip = 5 is outside the map \(hip = "
                       r"-0.5..0.5 rad, ankle = -0.5..0.5 rad\)"):
        check_within(axes, (5.0, 5.0), "--mark B=5:5")
    with pytest.raises(InputError, match="ankle = -0.51 is outside"):
        check_within(axes, (0.0, -0.51), "--mark C=0:-0.51")


def test_cli_refuses_a_mark_off_the_map(tmp_path, capsys):
    xml = tmp_path / "dpl.xml"
    xml.write_text(DPL_XML)
    png = tmp_path / "mk.png"
    args = ["map", str(xml), "--x", "hip=-0.5:0.5:11", "--y", "ankle=-0.5:0.5:11", "--plot",
            str(png)]
    code, out, err = run_cli(args + ["--mark", "B=5:5"], capsys)
    assert code == 2 and not png.exists() and out == ""
    (line,) = err.strip().splitlines()
    assert line.startswith("velgain: error: --mark B=5:5: hip = 5 is outside the map")
    assert "hip = -0.5..0.5 rad, ankle = -0.5..0.5 rad" in line
    code, _, err = run_cli(args + ["--mark", "A=0.2:-0.3"], capsys)
    assert code == 0 and png.exists(), err


def test_map_figure_refuses_a_mark_off_the_map(dpl, tmp_path, monkeypatch):
    m = vg.map(dpl, "hip=-0.5:0.5:5", "ankle=-0.5:0.5:5", gains=["G_omega"])
    monkeypatch.setattr(maps, "_save", lambda fig, target: None)
    with pytest.raises(InputError, match="marks B: hip = 5 is outside the map"):
        plotting.map_figure(dpl, m.grid, "G_omega", tmp_path / "m.png",
                            marks=[("B", 5.0, 5.0, None)])
