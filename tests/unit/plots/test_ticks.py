"""Tick labels never run together: readable_ticks thins an axis whose labels touch, measured
with matplotlib's renderer, on 2-D and 3-D axes and on the figures velgain writes."""

from __future__ import annotations

import numpy as np
import pytest
from builders import small_spec

from velgain_cli.plots._mpl import _plt
from velgain_cli.plots.ticks import GAP, drawn_ticks, label_boxes, readable_ticks


def min_gap(fig) -> float:
    """The least distance between two tick labels of one axis (or, on a 3-D axes, of two of its
    axes) anywhere in ``fig``, in font sizes (negative: they overlap)."""
    fig.draw_without_rendering()
    worst = np.inf
    for ax in fig.get_axes():
        axes = [ax.xaxis, ax.yaxis] + ([ax.zaxis] if hasattr(ax, "zaxis") else [])
        boxes = [(k, b) for k, a in enumerate(axes) for b in label_boxes(a)]
        for i, (ka, a) in enumerate(boxes):
            for kb, b in boxes[i + 1:]:
                if ka != kb and not hasattr(ax, "zaxis"):
                    continue
                dx = max(b.x0 - a.x1, a.x0 - b.x1)
                dy = max(b.y0 - a.y1, a.y0 - b.y1)
                size = drawn_ticks(axes[ka])[0].label1.get_size() * fig.dpi / 72
                worst = min(worst, max(dx, dy) / size)
    return worst


def narrow(lo: float, hi: float, width: float):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(width, 2.0))
    ax.plot([lo, hi], [0, 1])
    ax.set_xlim(lo, hi)
    return fig, ax


@pytest.mark.parametrize("lo, hi, width, before", [
    (-0.21, -0.049, 4.6, GAP),  # the study's -0.200-0.175-0.150...: touching
    (0.1231, 0.1234, 3.6, 0.0),  # overlapping
    (-1e4, 3e4, 4.6, 0.0),
    (-1e4, 3e4, 2.2, 0.0),
])
def test_narrow_panel_labels_are_thinned_apart(lo, hi, width, before):
    fig, ax = narrow(lo, hi, width)
    assert min_gap(fig) < before  # matplotlib's own ticks run together here
    assert readable_ticks(fig) >= 1
    assert min_gap(fig) >= GAP
    assert len(drawn_ticks(ax.xaxis)) >= 2


def test_roomy_axes_and_fixed_ticks_are_left_alone():
    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    a.plot([0, 1], [0, 1])
    b.barh([0, 1, 2], [1, 2, 3])
    b.set_yticks([0, 1, 2], ["alpha", "beta", "gamma"])
    before = [list(x.get_majorticklocs()) for x in (a.xaxis, a.yaxis, b.yaxis)]
    assert readable_ticks(fig) == 0
    assert [list(x.get_majorticklocs()) for x in (a.xaxis, a.yaxis, b.yaxis)] == before


def test_3d_panel_labels_apart_corners_included():
    plt = _plt()
    fig = plt.figure(figsize=(3.0, 3.0))
    ax = fig.add_subplot(projection="3d")
    ax.plot([-0.4, 0.4], [-0.4, 0.4], [0.0, 0.8])
    ax.set_xlim(-0.4, 0.4)
    ax.set_ylim(-0.4, 0.4)
    ax.set_zlim(0.0, 0.8)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=18, azim=-60)
    assert min_gap(fig) < GAP
    readable_ticks(fig)
    assert min_gap(fig) >= GAP


@pytest.mark.slow  # (a few seconds: the whole suite runs it, make test-fast not)
def test_study_figure_with_narrow_bounds_has_readable_ticks(tmp_path, monkeypatch):
    from velgain_cli.bind import build_problem
    from velgain_cli.design.study import run_study, sensitivity
    from velgain_cli.parameters import with_values
    from velgain_cli.plots import _mpl, studies

    spec = small_spec(tmp_path)
    text = spec.read_text().replace(
        "  m3: {body: link3, field: mass, bounds: [0.1, 1.2]}\n",
        "  m3: {body: link3, field: mass, bounds: [0.1, 1.2]}\n"
        "  X3: {body: link3, field: ipos, index: 0, bounds: [-0.2, -0.05]}\n")
    assert "X3" in text
    spec.write_text(text)
    p = build_problem(None, spec)
    res = run_study(p, 24)
    figs = []

    def keep(fig, target, thin_ticks=False):
        figs.append(fig)
        _mpl._save(fig, target, thin_ticks)

    monkeypatch.setattr(studies, "_save", keep)
    studies.study_figure(p, with_values(p, res.best_values()), res,
                         sensitivity(res.designs, res.score), tmp_path / "s.png", n=11)
    assert (tmp_path / "s.png").exists()
    x3 = [a for a in figs[0].get_axes() if a.get_xlabel().startswith("X3")][0]
    assert drawn_ticks(x3.xaxis)[0].label1.get_text() in ("−0.2", "−0.20")
    assert min_gap(figs[0]) >= GAP
