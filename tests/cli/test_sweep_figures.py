"""Sweep figures that scale to a humanoid (MPLBACKEND=Agg: axes, labels, legends and their
bounding boxes as matplotlib's renderer places them — not pixels): Talos's 32 balancing
directions drawn as at most 12 (the map's rule), every panel's x axis named and ticked, the
legends beside the panels and within the figure, each curve of a panel in a style of its own."""

from __future__ import annotations

import numpy as np
import pytest

import velgain_cli as vg
from tests.builders import erd_urdf, run_cli
from velgain_cli import plots as plotting
from velgain_cli.plots import sweeps
from velgain_cli.plots.panels import MAX_PANELS

# Talos's figures (~2-5 s each): left to make test, which runs them all
pytestmark = pytest.mark.slow

TALOS_SPEC = """floating_base: true
contact:
  type: area
  foot: {{body: left_sole_link, size: [0.2, 0.1], center: [0, 0, 0]}}
  stiffness: 20000
model: {model}
"""


@pytest.fixture(scope="module")
def talos_spec(tmp_path_factory):
    spec = tmp_path_factory.mktemp("talos") / "talos_area.yaml"
    spec.write_text(TALOS_SPEC.format(model=erd_urdf("talos_reduced.urdf")))
    return spec


@pytest.fixture(scope="module")
def talos(talos_spec):
    return vg.load(None, str(talos_spec))


def _capture(monkeypatch):
    """The figure sweeps saves, drawn (so every box is where the PNG has it)."""
    seen = {}
    orig = sweeps._save

    def keep(fig, target):
        orig(fig, target)  # drawn: every box is where the PNG has it
        seen["fig"] = fig
        seen["panels"] = [a for a in fig.axes if a.get_label() != "<colorbar>"]
        seen["renderer"] = fig._get_renderer()

    monkeypatch.setattr(sweeps, "_save", keep)
    return seen


def _inside(inner, outer, tol: float = 1.0) -> bool:
    return (inner.x0 >= outer.x0 - tol and inner.y0 >= outer.y0 - tol
            and inner.x1 <= outer.x1 + tol and inner.y1 <= outer.y1 + tol)


def _check_layout(seen) -> None:
    """Nothing cut off (every panel with its labels, the legends, the notes and the title
    within the figure, which is saved as laid out), no legend over a panel, every panel's x
    axis named and its ticks labelled."""
    from matplotlib.transforms import Bbox

    fig, panels, r = seen["fig"], seen["panels"], seen["renderer"]
    box = fig.bbox
    for a in fig.axes:
        assert _inside(a.get_tightbbox(r), box), a.get_title()
    for t in [*fig.texts, fig._suptitle]:
        assert _inside(t.get_window_extent(r), box), t.get_text()
    for leg in fig.legends:
        lb = leg.get_window_extent(r)
        assert _inside(lb, box)
        for a in panels:
            assert not Bbox.intersection(lb, a.get_tightbbox(r)), a.get_title()
    for a in panels:
        assert "[" in a.get_xlabel(), a.get_title()
        labels = [t for t in a.get_xticklabels() if t.get_visible() and t.get_text()]
        assert len(labels) >= 2, a.get_title()
    # the panels do not overlap one another
    boxes = [a.get_tightbbox(r) for a in panels]
    for i, b in enumerate(boxes):
        for c in boxes[i + 1:]:
            inter = Bbox.intersection(b, c)
            assert inter is None or inter.width * inter.height < 4.0


def _distinct_styles(a) -> None:
    curves = [ln for ln in a.get_lines() if len(ln.get_xdata()) > 2]
    styles = [(str(ln.get_color()), ln.get_linestyle()) for ln in curves]
    assert len(set(styles)) == len(styles), a.get_ylabel()


def test_talos_series_sweep_draws_12_directions_each_labelled(talos, tmp_path, monkeypatch):
    s = vg.sweep(talos, ("leg_left_4_joint", np.linspace(0, 2.6, 13)),
                 series=("leg_left_5_joint", [-1, -0.5, 0, 0.5]), gains=["G_omega", "G_v"])
    assert len(talos.direction_names) == 32
    seen = _capture(monkeypatch)
    plotting.sweep_figure(talos, s.grid, ["G_omega", "G_v"], tmp_path / "s.png",
                          position=s.position, zero=s.zero_series)
    fig, panels = seen["fig"], seen["panels"]
    gain_panels = [a for a in panels if not a.get_title().startswith("position gain")]
    assert len(gain_panels) == 2 * MAX_PANELS  # 12 directions (no best: spatial) x 2 gains
    assert len(panels) == 2 * MAX_PANELS + 2  # and the swept joint's two position gains
    # the 12: the largest 98th percentile of |G_omega| over the sweep, as on a map
    p98 = {d: float(np.percentile(np.linalg.norm(s.gain(d, "G_omega"), axis=-1), 98))
           for d in talos.direction_names}
    top = sorted(p98, key=lambda d: -p98[d])[:MAX_PANELS]
    assert {a.get_title() for a in gain_panels} == set(top)
    w, h = fig.get_size_inches() * fig.dpi
    assert w <= 2100 and h <= 3000
    _check_layout(seen)
    (leg,) = fig.legends
    assert len(leg.get_texts()) == 4
    note = " ".join(t.get_text() for t in fig.texts).replace("\n", " ")
    assert "12 of 32 directions" in note and "--directions" in note and "sweep" in note


def test_talos_path_sweep_one_legend_distinct_lines(talos, tmp_path, monkeypatch):
    names = ["leg_left_3_joint", "leg_left_4_joint", "leg_left_5_joint"]
    t = np.linspace(0, 1, 11)
    qpos = np.stack([talos.configuration(dict(zip(names, (-0.5 * v, v, -0.5 * v))))
                     for v in t])
    s = vg.sweep_path(talos, qpos, gains=["G_omega", "G_v"])
    seen = _capture(monkeypatch)
    plotting.sweep_figure(talos, s.grid, ["G_omega", "G_v"], tmp_path / "p.png",
                          position=s.position)
    fig, panels = seen["fig"], seen["panels"]
    _check_layout(seen)
    (leg,) = fig.legends  # one legend of the directions, for every panel
    assert len(leg.get_texts()) <= MAX_PANELS + 1  # (+ the path's own position gain)
    for a in panels:
        assert len([ln for ln in a.get_lines() if len(ln.get_xdata()) > 2]) <= MAX_PANELS
        _distinct_styles(a)
    assert all(a.get_legend() is None for a in panels)


def test_triple_pendulum_series_every_column_labelled(tmp_path, monkeypatch):
    p = vg.load("triple_pendulum_improved")
    s = vg.sweep(p, ("q2", np.linspace(0, 3, 13)), series=("q3", [-1.0, 0.0, 1.0]),
                 gains=["G_omega", "G_v"])
    seen = _capture(monkeypatch)
    plotting.sweep_figure(p, s.grid, ["G_omega", "G_v"], tmp_path / "s.png",
                          position=s.position, zero=s.zero_series)
    panels = seen["panels"]
    assert len(panels) == 2 * 5 + 2  # 4 directions + best, 2 gains; q2's position gains
    _check_layout(seen)
    for a in panels:
        _distinct_styles(a)


def test_triple_pendulum_line_sweep_directions_distinct(tmp_path, monkeypatch):
    p = vg.load("triple_pendulum_improved")
    s = vg.sweep(p, ("q2", np.linspace(0, 3, 13)), gains=["G_omega", "G_v"])
    seen = _capture(monkeypatch)
    plotting.sweep_figure(p, s.grid, ["G_omega", "G_v"], tmp_path / "s.png",
                          position=s.position)
    panels = seen["panels"]
    assert [a.get_ylabel() for a in panels] == [
        "G_omega [-]", "G_v [m]", "position gain\nfrom G_omega [rad]", "position gain\nfrom G_v [m]"]
    _check_layout(seen)
    for a in panels:
        _distinct_styles(a)


def test_sweep_cli_directions(talos_spec, tmp_path, capsys, monkeypatch):
    seen = _capture(monkeypatch)
    args = ["sweep", "-s", str(talos_spec), "--param", "leg_left_4_joint=0:2.6:5", "--series",
            "leg_left_5_joint=0,0.5", "--plot", str(tmp_path / "s.png")]
    code, _, err = run_cli(args + ["--directions", "leg_left_5_joint,torso_1_joint"], capsys)
    assert code == 0, err
    titles = [a.get_title() for a in seen["panels"]]
    assert titles[:2] == ["leg_left_5_joint", "torso_1_joint"] and len(titles) == 2 * 2 + 2
    assert not any("directions drawn" in t.get_text() for t in seen["fig"].texts)
    code, _, err = run_cli(args + ["--directions", "leg_left_5_joitn"], capsys)
    assert code == 2 and "did you mean 'leg_left_5_joint'" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
