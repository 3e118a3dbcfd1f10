"""Fig. 8-style contour maps of a gain over two axes, with stick drawings of marked configurations."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from velgain_cli.dynamics import subtree_bodies
from velgain_cli.errors import InputError
from velgain_cli.grid.axes import check_within
from velgain_cli.names import UNITS
from velgain_cli.plots._mpl import _legend, _mesh, _plt, _save, band_plot, band_scale
from velgain_cli.plots.panels import choose_panels, hatch_outside, limits_note
from velgain_cli.problem import Problem


def _grid_shape(n: int) -> tuple[int, int]:
    """(rows, columns) of ``n`` panels: one or two columns for a few, up to four for many."""
    ncol = 1 if n == 1 else 2 if n <= 4 else 3 if n <= 9 else 4
    return math.ceil(n / ncol), ncol


def map_figure(problem: Problem, grid, gain: str, target, marks=None, title: str = "",
               bands: str = "paper", directions=None) -> None:
    """One panel per balancing direction (and the best combination) of ``gain`` over the grid;
    at most :data:`~velgain_cli.plots.panels.MAX_PANELS` panels (the most informative ones,
    :func:`~velgain_cli.plots.panels.choose_panels`, or ``directions``), the legend beside them.
    ``gain`` ``G_min`` (spatial robots) draws its ∞- and 2-norm maps. Values past the model's
    joint limits are hatched.

    Args:
        marks: ``[(label, x, y, qpos)]`` configurations to mark, each with a stick drawing.
        bands: ``paper`` (IJRR Fig. 8's fixed G_omega bands) or ``auto`` (the same bands scaled
            to the data, one scale for every panel: :func:`band_scale`).
        directions: ``--directions``: the names to draw (``best``: the best combination).
    """
    ax_x, ax_y = grid.axes
    for lab, mx, my, _ in marks or []:  # a mark off the map would stretch its axes
        check_within((ax_x, ax_y), (mx, my), f"marks {lab}")
    plt = _plt()
    note = ""
    if gain == "G_min":
        panels = [(("G_min", k), f"G_min ({'∞' if k == 'inf' else k}-norm)")
                  for k in ("inf", "2") if ("G_min", k) in grid.fields]
        if not panels:
            raise InputError("--plot-gain G_min: G_min is defined for spatial robots only "
                             "(this analysis is planar)")
    else:
        chosen, note = choose_panels(problem.direction_names, grid, gain, directions)
        panels = [((g, gain), lab) for g, lab in chosen]
    arrays = [grid.get(*key) for key, _ in panels]
    scale = band_scale(arrays) if bands == "auto" else 1.0
    n = len(panels)
    nrow, ncol = _grid_shape(n)
    pw, ph = (5.0, 4.2) if ncol <= 2 else (3.7, 3.2)
    banded = gain == "G_omega" and all(Z.ndim == 2 for Z in arrays)
    side = 2.6 if banded else 0.0
    fig, axs = plt.subplots(nrow, ncol, figsize=(pw * ncol + side, ph * nrow + 1.0),
                            squeeze=False)
    units = {"rad": "rad", "m": "m"}
    xl = f"{ax_x.name} [{units.get(ax_x.units, ax_x.units)}]"
    yl = f"{ax_y.name} [{units.get(ax_y.units, ax_y.units)}]"
    hatched = False
    for a, ((_, gn), label), Z in zip(axs.flat, panels, arrays):
        if gn == "inf" or gn == "2":  # G_min: a non-negative length
            magnitude_plot(a, ax_x.values, ax_y.values, Z, f"{label} [m]", xl, yl, "m")
        elif Z.ndim > 2:  # a vector gain of a spatial robot: drawn as its norm
            magnitude_plot(a, ax_x.values, ax_y.values, np.linalg.norm(Z, axis=-1),
                           f"|{gain}| of {label} (norm)", xl, yl, UNITS.get(gain, ""))
        elif gain == "G_omega":
            band_plot(a, ax_x.values, ax_y.values, Z, f"{gain} of {label}", xl, yl, scale)
        else:
            signed_plot(a, ax_x.values, ax_y.values, Z, f"{gain} of {label}", xl, yl,
                        UNITS.get(gain, ""))
        hatched |= hatch_outside(a, ax_x, ax_y, problem.model)
        for lab, mx, my, q in marks or []:
            a.plot([mx], [my], "ko", ms=4)
            a.annotate(lab, (mx, my), textcoords="offset points", xytext=(5, 5), fontsize=9,
                       fontweight="bold")
            if q is not None:
                _inset_stick(a, problem, q, mx, my, ax_x.values, ax_y.values, lab)
    for a in axs.flat[n:]:
        a.axis("off")
    fig.suptitle(title or f"{problem.loaded.path.name}: {gain}", fontsize=11)
    notes = [note] if note else []
    if hatched:
        notes.append(limits_note(problem.model, (ax_x, ax_y)))
    if notes:
        fig.text(0.01, 0.005, "\n".join(notes), fontsize=7, ha="left", va="bottom", wrap=True)
    bottom = 0.03 * len(notes) / max(nrow, 1) + (0.02 if notes else 0.0)
    if banded:
        right = 1.0 - side / (pw * ncol + side)
        fig.tight_layout(rect=(0, bottom, right, 0.97))
        _legend(fig, scale, side=True, x=right + 0.005)
    else:
        fig.tight_layout(rect=(0, bottom, 1, 0.97))
    _save(fig, target)
    plt.close(fig)


def magnitude_plot(ax, x, y, Z, title: str, xlabel: str, ylabel: str, unit: str = "") -> None:
    """A non-negative quantity (a vector gain's norm) on a sequential colour scale."""
    from matplotlib.colors import Normalize

    hi = float(np.nanmax(Z)) if np.isfinite(Z).any() else 1.0
    _mesh(ax, x, y, Z, "viridis", Normalize(0.0, hi if hi > 0 else 1.0), unit)
    ax.set_title(title, fontsize=10)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)


def signed_plot(ax, x, y, Z, title: str, xlabel: str, ylabel: str, unit: str = "") -> None:
    """A signed scalar gain (G_v, G_m, Y1, ...) on a diverging scale centred at zero, with the
    zero crossing drawn."""
    from matplotlib.colors import TwoSlopeNorm

    fin = Z[np.isfinite(Z)]
    lim = float(np.max(np.abs(fin))) if fin.size else 1.0
    lim = lim if lim > 0 else 1.0
    _mesh(ax, x, y, Z, "RdBu_r", TwoSlopeNorm(0.0, -lim, lim), unit)
    if fin.size and fin.min() < 0 < fin.max():
        X, Y = np.meshgrid(x, y, indexing="ij")
        ax.contour(X, Y, np.ma.masked_invalid(Z), levels=[0.0], colors="k", linewidths=1.2)
    ax.set_title(title, fontsize=10)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)


def _extent(problem: Problem, q: np.ndarray) -> float:
    """Width / height of the robot at ``q`` projected on the analysis plane (x̂, up)."""
    m = problem.model
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    bodies = subtree_bodies(m, problem.root)
    P = np.array([[d.xpos[b] @ problem.frame.xhat, d.xpos[b] @ problem.frame.up] for b in bodies])
    w, h = np.ptp(P, axis=0) if len(P) else (1.0, 1.0)
    return float(max(w, 1e-3) / max(h, 1e-3))


def _inset_stick(ax, problem, q, mx, my, xs, ys, label: str = "") -> None:
    """The robot at a marked configuration, drawn beside its mark (titled with the mark's label;
    the white dot is the CoM). The inset covers about 7 % of the panel, shaped like the robot
    (a standing humanoid gets a tall, narrow inset, at most 45 % of the panel's height)."""
    r = _extent(problem, q)
    h = min(0.45, max(0.16, math.sqrt(0.07 / r)))
    w = min(0.35, max(0.12, 0.07 / h))
    fx = (mx - xs.min()) / (np.ptp(xs) or 1)
    fy = (my - ys.min()) / (np.ptp(ys) or 1)
    # up and right of the mark, or on the other side where that would leave the axes (so the
    # drawing never hides its own mark)
    x0 = fx + 0.03 if fx + 0.03 + w <= 1 else fx - 0.03 - w
    y0 = fy + 0.03 if fy + 0.03 + h <= 0.95 else fy - 0.03 - h
    x0, y0 = min(max(x0, 0.0), 1 - w), min(max(y0, 0.0), 0.95 - h)
    ins = ax.inset_axes([x0, y0, w, h])
    stick(ins, problem, q)
    ins.set_title(f"{label}: robot, ○ CoM" if label else "robot, ○ CoM", fontsize=6, pad=1.5)
    ins.patch.set_alpha(0.75)


def stick(ax, problem: Problem, q: np.ndarray) -> None:
    """A stick drawing of the robot at ``q`` projected on the analysis plane (x̂, up)."""
    m = problem.model
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    ex = problem.frame.xhat
    ey = problem.frame.up

    def P(p):
        return float(p @ ex), float(p @ ey)

    bodies = subtree_bodies(m, problem.root)
    for b in bodies:
        kids = [c for c in bodies if m.body_parentid[c] == b]
        pts = [d.xpos[c] for c in kids] or [d.xipos[b]]
        for p in pts:
            (x0, y0), (x1, y1) = P(d.xpos[b]), P(p)
            ax.plot([x0, x1], [y0, y1], "-", color="0.15", lw=1.5)
        if m.body_mass[b] > 1e-6:
            ax.plot(*P(d.xipos[b]), "o", color="0.3", ms=3)
    c = d.subtree_com[problem.root]
    ax.plot(*P(c), "o", mfc="white", mec="k", ms=5)
    ax.axhline(P(problem.mapping.apply(q[None, :]).contact[0])[1], color="0.5", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
