"""The first optimisation region as a design figure draws it: G_omega over its first one or two
joints (a map for two, curves for one), any further joints of the region held at one of their
values, and the panels that draw it.

A region of more than two joints is drawn as the slice through the middle of the others: each
further joint is held at the middle one of its region values (the lower middle of an even
count), a point the score was computed at; the figure says which value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from velgain_cli.grid import make_axis, run_grid
from velgain_cli.grid.axes import Axis
from velgain_cli.grid.run import GridArrays
from velgain_cli.plots._mpl import band_levels, band_plot
from velgain_cli.problem import Problem
from velgain_cli.values import parse_range

#: Line styles of the designs drawn on one panel of a one-joint region.
DESIGN_STYLES = {"start": dict(color="0.35", ls="--", lw=1.6),
                 "optimised": dict(color="k", ls="-", lw=2.0),
                 "best design": dict(color="k", ls="-", lw=2.0)}


@dataclass(frozen=True)
class RegionSlice:
    """G_omega over the drawn joints of a region.

    Attributes:
        axes: the one or two drawn joints' axes.
        held: ``(name, value, units)`` of the region's further joints, held at one value.
        grid: G_omega of every balancing joint over ``axes``.
    """

    axes: tuple[Axis, ...]
    held: tuple[tuple[str, float, str], ...]
    grid: GridArrays

    def held_note(self) -> str:
        """The figure's line on the joints held ('' when the region has at most two)."""
        if not self.held:
            return ""
        vals = ", ".join(f"{nm} = {v:.4g} {u}" for nm, v, u in self.held)
        return f"{vals} held (the middle of its region values; the score covers them all)"


def region_slice(p: Problem, n: int) -> RegionSlice:
    """G_omega of ``p`` over the first optimisation region (``n`` points per drawn joint; see
    the module's docstring for the joints held)."""
    opt = p.spec.optimize
    assert opt is not None  # optimize and study run only with an optimize: section
    over = [(nm, parse_range(t, "optimize").values()) for nm, t in opt.regions[0].over]
    axes = tuple(make_axis(p, nm, np.linspace(v[0], v[-1], n), "optimize")
                 for nm, v in over[:2])
    q0 = np.array(p.model.qpos0, float)
    held = []
    for nm, v in over[2:]:
        value = float(v[(len(v) - 1) // 2])
        q0[p.model.jnt_qposadr[p.model.joint(nm).id]] = value
        held.append((nm, value, make_axis(p, nm, v, "optimize").units))
    return RegionSlice(axes, tuple(held), run_grid(p, list(axes), q0, ("G_omega",)))


def _label(axis: Axis) -> str:
    return f"{axis.name} [{axis.units}]"


def draw_map(ax, sl: RegionSlice, joint: str, title: str, scale: float) -> None:
    """One balancing joint's G_omega over a two-joint slice: the Fig. 8 bands."""
    x, y = sl.axes
    band_plot(ax, x.values, y.values, sl.grid.get(joint, "G_omega"), title, _label(x),
              _label(y), scale)


def draw_curves(ax, slices: dict[str, RegionSlice], joint: str, title: str,
                scale: float) -> None:
    """One balancing joint's G_omega over a one-joint region, one curve per design (``slices``
    by label: start, optimised, best design), on the Fig. 8 bands as horizontal stripes."""
    curves = {label: sl.grid.get(joint, "G_omega") for label, sl in slices.items()}
    fin = np.concatenate([c[np.isfinite(c)] for c in curves.values()] + [np.zeros(1)])
    lo, hi = float(fin.min()), float(fin.max())
    span = max(hi - lo, 0.05 * scale)
    lo, hi = lo - 0.08 * span, hi + 0.08 * span
    edges, colors = band_levels(fin, scale)
    for a, b, c in zip(edges[:-1], edges[1:], colors):
        if b > lo and a < hi:
            ax.axhspan(max(a, lo), min(b, hi), color=c, alpha=0.75, lw=0, zorder=0)
    ax.axhline(0.0, color="k", lw=1.2, zorder=1)
    for label, sl in slices.items():
        ax.plot(sl.axes[0].values, curves[label], label=label, zorder=2,
                **DESIGN_STYLES.get(label, {}))
    ax.set_ylim(lo, hi)
    ax.set_xlim(sl.axes[0].values[0], sl.axes[0].values[-1])
    ax.set_title(title, fontsize=10)
    ax.set_xlabel(_label(sl.axes[0]))
    ax.set_ylabel("G_omega [-]")
    ax.legend(fontsize=8, loc="best")


__all__ = ["DESIGN_STYLES", "RegionSlice", "draw_curves", "draw_map", "region_slice"]
