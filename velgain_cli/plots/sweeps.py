"""Fig. 11-style sweeps: gains against one axis, small multiples for a series.

Which directions are drawn is the map's rule (:func:`~velgain_cli.plots.panels.choose_panels`):
at most :data:`~velgain_cli.plots.panels.MAX_PANELS`, the best combination and those of largest
|gain| over the sweep (the first gain drawn, G_omega by default), or ``--directions``.
"""

from __future__ import annotations

import math

import numpy as np

from velgain_cli.grid.limits import axis_limits, outside_limits
from velgain_cli.names import SHORT_UNITS, UNITS
from velgain_cli.plots._mpl import _plt, _save, fit_layout
from velgain_cli.plots.panels import choose_panels, hatch_outside, limits_note
from velgain_cli.problem import Problem

#: Up to this many ``--series`` values get a legend; more get a colour bar.
FEW_SERIES = 6
#: A series' small multiples of more than this many directions wrap, into at most
#: :data:`MAX_COLUMNS` columns.
ONE_ROW = 5
MAX_COLUMNS = 4
#: Line styles of a panel's directions: each colour solid, then dashed (20 distinct styles, more
#: than the at most 12 directions drawn); the best combination black.
DASHES = ("-", "--", "-.", ":")


def _ylabel(gain: str, vec: bool) -> str:
    unit = SHORT_UNITS.get(gain, "") or f"[{UNITS.get(gain, '-')}]"
    return f"|{gain}| {unit} (norm)" if vec else f"{gain} {unit}"


def _pos_label(gain: str, vec: bool) -> str:
    unit = "m" if gain == "G_v" else "rad"
    return f"{'|position gain|' if vec else 'position gain'}\nfrom {gain} [{unit}]"


def line_style(k: int, key: str, colors: list) -> dict:
    """The colour and dash of the ``k``-th direction drawn (``best``: black, solid)."""
    if key == "best":
        return {"color": "k", "ls": "-", "lw": 1.8}
    return {"color": colors[k % len(colors)], "ls": DASHES[(k // len(colors)) % len(DASHES)],
            "lw": 1.3}


def sweep_figure(problem: Problem, grid, gains: list[str], target, position=None,
                 zero=None, title: str = "", directions=None) -> None:
    """Gain versus the first axis, for at most 12 directions (see the module docstring).

    Without a second axis: one panel per gain and one per position gain (from G_omega [rad],
    from G_v [m]), one line per direction in a style of its own, named in one legend beside the
    panels. With a second axis (``--series``): small multiples — one panel per direction and
    gain, at most :data:`MAX_COLUMNS` columns (a gain's row wraps), then the position gains —
    with one curve per series value: up to :data:`FEW_SERIES` values named in a legend, more
    coloured along a colour bar. Every panel names its x axis. Vector gains of spatial robots
    are drawn as their norm. Values of the swept joint past the model's limits are hatched as on
    a map (:func:`~velgain_cli.plots.panels.hatch_outside`), the curves of series values past
    their joint's limits dotted; a note says so, and which directions were left out.

    Args:
        position: ``{(direction key, gain): array}`` position gains: those of the directions
            drawn (all of a joint sweep's, which has the swept joint's only).
        directions: ``--directions``: the names to draw (``best``: the best combination).
    """
    plt = _plt()
    ax0 = grid.axes[0]
    series = grid.axes[1] if len(grid.axes) > 1 else None
    chosen, note = choose_panels(problem.direction_names, grid, gains[0], directions,
                                 where="sweep")
    keys = [k for k, _ in chosen]
    pos = dict(position or {})
    if len({g for g, _ in pos}) > 1:  # a path's: of the directions drawn only
        pos = {k: v for k, v in pos.items() if k[0] in keys}
    xl = f"{ax0.name} [{ax0.units}]"
    if series is None:
        fig, legend = _lines(plt, problem, grid, gains, chosen, pos, zero or {}, xl)
        side = 0.0
    else:
        fig, legend, side = _multiples(plt, problem, grid, gains, chosen, pos, zero or {}, xl)
    for a in fig.axes:
        if a.get_label() != "<colorbar>":
            hatch_outside(a, ax0, None, problem.model)
    fig.suptitle(title or f"{problem.loaded.path.name}: sweep of {ax0.name}", fontsize=11)
    notes = [note, limits_note(problem.model, (ax0,))]
    if series is not None and outside_limits(problem.model, (series,)):
        notes.append(f"dotted curves: {series.name} past its joint's limits ("
                     + "; ".join(outside_limits(problem.model, (series,))) + ")")
    right = fit_layout(fig, legend, [n for n in notes if n], side)
    if side:
        _colour_bar(plt, fig, series, right)
    _save(fig, target)
    plt.close(fig)


def _curve(grid, g: str, gain: str):
    Z = grid.get(g, gain)
    if Z.ndim > len(grid.axes):  # a vector gain of a spatial robot: its norm
        return np.linalg.norm(Z, axis=-1), True
    return Z, False


def _norm(P):
    P = np.asarray(P)
    return (np.linalg.norm(P, axis=-1), True) if P.ndim > 1 else (P, False)


def _lines(plt, problem, grid, gains, chosen, pos, zero, xl):
    """One panel per gain and position gain, one line per direction; the legend of directions."""
    ax0 = grid.axes[0]
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    named = dict(chosen)
    chosen = list(chosen) + [(k, k) for k in dict.fromkeys(k for k, _ in pos) if k not in named]
    style = {k: line_style(i, k, colors) for i, (k, _) in enumerate(chosen)}
    label = dict(chosen)
    pgains = list(dict.fromkeys(gain for _, gain in pos))
    n = len(gains) + len(pgains)
    fig, axs = plt.subplots(n, 1, figsize=(8.5, 2.6 * n + 0.9), squeeze=False)
    for a, gain in zip(axs[:, 0], gains):
        vec = False
        for k, _ in chosen:
            if (k, gain) not in grid.fields:
                continue
            z, v = _curve(grid, k, gain)
            vec |= v
            a.plot(ax0.values, z, label=label[k], **style[k])
            for zx in zero.get((k, gain, 0), []):
                a.plot([zx], [0.0], "x", color="k", ms=8, mew=2)
        a.axhline(0, color="0.5", lw=0.8)
        a.set_ylabel(_ylabel(gain, vec))
    for a, gain in zip(axs[len(gains):, 0], pgains):
        vec = False
        for (k, g), P in pos.items():
            if g != gain:
                continue
            y, v = _norm(P)
            vec |= v
            x = ax0.values if len(y) == len(ax0.values) else np.arange(len(y))
            a.plot(x, y, label=label[k], **style[k])
        a.set_ylabel(_pos_label(gain, vec))
    for a in axs[:, 0]:
        a.grid(alpha=0.3)
        a.set_xlabel(xl)
    handles = [plt.Line2D([], [], **style[k]) for k, _ in chosen]
    legend = fig.legend(handles, [label[k] for k, _ in chosen], loc="center left", fontsize=8,
                        frameon=False, title="direction", title_fontsize=8,
                        ncol=1 if len(chosen) * 0.2 < 2.6 * n else 2)
    return fig, legend


def _multiples(plt, problem, grid, gains, chosen, pos, zero, xl):
    """Small multiples of a series: one panel per (direction, gain), then the position gains."""
    ax0, series = grid.axes
    sv = series.values
    few = len(sv) <= FEW_SERIES  # a legend, not a colour bar
    if few:
        cols = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        colours = [cols[j % len(cols)] for j in range(len(sv))]
    else:
        cmap, norm = _scale(plt, sv)
        colours = [cmap(norm(v)) for v in sv]
    lim = axis_limits(problem.model, series)
    past = np.zeros(len(sv), bool) if lim is None else \
        (sv < lim[0] - 1e-9) | (sv > lim[1] + 1e-9)
    ncol = _columns(len(chosen))
    per = math.ceil(len(chosen) / ncol)  # rows of one gain
    prows = math.ceil(len(pos) / ncol)
    rows = per * len(gains) + prows
    fig, axs = plt.subplots(rows, ncol, figsize=(3.7 * ncol, 2.8 * rows + 0.9), squeeze=False)
    used = set()
    for r0, gain in enumerate(gains):
        for i, (k, lab) in enumerate(chosen):
            rc = (r0 * per + i // ncol, i % ncol)
            if (k, gain) not in grid.fields:
                continue
            used.add(rc)
            a = axs[rc]
            Z, vec = _curve(grid, k, gain)
            for j in range(Z.shape[1]):
                a.plot(ax0.values, Z[:, j], color=colours[j], lw=1.2, ls=":" if past[j] else "-",
                       label=f"{series.name} = {sv[j]:.4g} {series.units}"
                       + (" (past its limits)" if past[j] else ""))
                for zx in zero.get((k, gain, j), []):
                    a.plot([zx], [0.0], "x", color="k", ms=6, mew=1.5)
            a.axhline(0, color="0.5", lw=0.8)
            a.set_title(lab, fontsize=10)
            a.set_ylabel(_ylabel(gain, vec))
    for i, ((k, gain), P) in enumerate(pos.items()):
        rc = (per * len(gains) + i // ncol, i % ncol)
        used.add(rc)
        a = axs[rc]
        P = np.asarray(P)  # (N, S[, d]): one integral per series value
        for j in range(P.shape[1]):
            Pj = P[:, j]
            a.plot(ax0.values, np.linalg.norm(Pj, axis=-1) if Pj.ndim > 1 else Pj,
                   color=colours[j], lw=1.2, ls=":" if past[j] else "-")
        a.set_title(f"position gain of {dict(chosen).get(k, k)}", fontsize=10)
        a.set_ylabel(f"from {gain} [{'m' if gain == 'G_v' else 'rad'}]")
    for rc, a in np.ndenumerate(axs):
        if rc not in used:
            fig.delaxes(a)
            continue
        a.grid(alpha=0.3)
        a.set_xlabel(xl)
    if not few:
        return fig, None, 1.3
    h, lab = next(a for a in fig.axes).get_legend_handles_labels()
    h, lab = h[:len(sv)], lab[:len(sv)]
    legend = fig.legend(h, lab, loc="center left", fontsize=8, frameon=False,
                        title=f"{series.name}\n(one curve each)", title_fontsize=8)
    return fig, legend, 0.0


def _columns(n: int) -> int:
    """Columns of a series' small multiples of ``n`` directions: one row each gain up to
    :data:`ONE_ROW`, else rows of at most :data:`MAX_COLUMNS`, as even as can be."""
    if n <= ONE_ROW:
        return max(n, 1)
    return math.ceil(n / math.ceil(n / MAX_COLUMNS))


def _scale(plt, sv):
    from matplotlib.colors import Normalize

    hi = float(sv.max()) if sv.max() > sv.min() else float(sv.min()) + 1
    return plt.get_cmap("viridis"), Normalize(float(sv.min()), hi)


def _colour_bar(plt, fig, series, right: float) -> None:
    """The series' colour bar in the strip right of the panels (figure fraction ``right``)."""
    from matplotlib.cm import ScalarMappable

    cmap, norm = _scale(plt, series.values)
    w = fig.get_size_inches()[0]
    cax = fig.add_axes((right + 0.15 / w, 0.2, 0.18 / w, 0.6), label="<colorbar>")
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), cax=cax,
                 label=f"{series.name} [{series.units}] (one curve per value)")
