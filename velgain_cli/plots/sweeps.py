"""Fig. 11-style sweeps: gains against one axis, small multiples for a series."""

from __future__ import annotations

import numpy as np

from velgain_cli.grid.limits import axis_limits, outside_limits
from velgain_cli.names import SHORT_UNITS, UNITS, field_key
from velgain_cli.plots._mpl import _plt, _save
from velgain_cli.plots.panels import hatch_outside, limits_note
from velgain_cli.problem import Problem

#: Up to this many ``--series`` values get a legend; more get a colour bar.
FEW_SERIES = 6


def _ylabel(gain: str, vec: bool) -> str:
    unit = SHORT_UNITS.get(gain, "") or f"[{UNITS.get(gain, '-')}]"
    return f"|{gain}| {unit} (norm)" if vec else f"{gain} {unit}"


def sweep_figure(problem: Problem, grid, gains: list[str], target, position=None,
                 zero=None, title: str = "") -> None:
    """Gain versus the first axis.

    Without a second axis: one panel per gain, one line per direction, the legend outside on
    the right. With a second axis (``--series``): small multiples — one column per direction,
    one row per gain — with one curve per series value: up to :data:`FEW_SERIES` values named
    in a legend, more coloured along a colour bar, so that many series stay readable; the
    position gains one row each, in the swept direction's column. Vector gains of spatial robots
    are drawn as their norm. Values of the swept joint past the model's limits are hatched as on
    a map (:func:`~velgain_cli.plots.panels.hatch_outside`), the curves of series values past
    their joint's limits dotted; a note says so.
    """
    plt = _plt()
    ax0 = grid.axes[0]
    series = grid.axes[1] if len(grid.axes) > 1 else None
    few = False
    groups = [field_key(g) for g in problem.direction_names
              if (field_key(g), gains[0]) in grid.fields]
    if ("best", gains[0]) in grid.fields:
        groups.append("best")

    def curve(g: str, gain: str):
        Z = grid.get(g, gain)
        if Z.ndim > len(grid.axes):  # a vector gain of a spatial robot: its norm
            return np.linalg.norm(Z, axis=-1), True
        return Z, False

    xl = f"{ax0.name} [{ax0.units}]"
    if series is None:
        panels = list(gains) + (["position"] if position else [])
        fig, axs = plt.subplots(len(panels), 1, figsize=(8.5, 3.0 * len(panels) + 0.6),
                                squeeze=False, sharex=True)
        colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        for a, gain in zip(axs[:, 0], gains):
            vec = False
            for k, g in enumerate(groups):
                if (g, gain) not in grid.fields:
                    continue
                z, v = curve(g, gain)
                vec |= v
                a.plot(ax0.values, z, color=colors[k % len(colors)], label=g)
                for zx in (zero or {}).get((g, gain, 0), []):
                    a.plot([zx], [0.0], "x", color="k", ms=8, mew=2)
            a.axhline(0, color="0.5", lw=0.8)
            a.set_ylabel(_ylabel(gain, vec))
            a.grid(alpha=0.3)
            a.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
        if position:
            a = axs[-1, 0]
            for (g, gain), P in position.items():
                P = np.asarray(P)
                a.plot(ax0.values[:len(P)] if len(P) == len(ax0.values) else np.arange(len(P)),
                       np.linalg.norm(P, axis=-1) if P.ndim > 1 else P,
                       label=f"{g} ({gain})")
            a.set_ylabel("position gain [m from G_v, rad from G_omega]")
            a.grid(alpha=0.3)
            a.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
        axs[-1, 0].set_xlabel(xl)
        for a in axs[:, 0]:
            hatch_outside(a, ax0, None, problem.model)
    else:
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize

        cmap = plt.get_cmap("viridis")
        sv = series.values
        norm = Normalize(float(sv.min()), float(sv.max()) if sv.max() > sv.min() else sv.min() + 1)
        few = len(sv) <= FEW_SERIES  # a legend, not a colour bar
        if few:
            cols = plt.rcParams["axes.prop_cycle"].by_key()["color"]

            def colour(j: int):  # noqa: ANN202
                return cols[j % len(cols)]
        else:
            def colour(j: int):  # noqa: ANN202
                return cmap(norm(sv[j]))
        lim = axis_limits(problem.model, series)
        past = np.zeros(len(sv), bool) if lim is None else \
            (sv < lim[0] - 1e-9) | (sv > lim[1] + 1e-9)
        pos = list((position or {}).items())
        rows = len(gains) + len(pos)
        fig, axs = plt.subplots(rows, len(groups),
                                figsize=(3.6 * len(groups) + 1.4, 2.9 * rows + 0.8),
                                squeeze=False, sharex=True)
        for r, gain in enumerate(gains):
            for c, g in enumerate(groups):
                a = axs[r, c]
                if (g, gain) not in grid.fields:
                    a.axis("off")
                    continue
                Z, vec = curve(g, gain)
                for j in range(Z.shape[1]):
                    a.plot(ax0.values, Z[:, j], color=colour(j), lw=1.2,
                           ls=":" if past[j] else "-",
                           label=f"{series.name} = {sv[j]:.4g} {series.units}"
                           + (" (past its limits)" if past[j] else ""))
                    for zx in (zero or {}).get((g, gain, j), []):
                        a.plot([zx], [0.0], "x", color="k", ms=6, mew=1.5)
                a.axhline(0, color="0.5", lw=0.8)
                a.grid(alpha=0.3)
                if r == 0:
                    a.set_title("best combination" if g == "best" else g, fontsize=10)
                if c == 0:
                    a.set_ylabel(_ylabel(gain, vec))
                if r == rows - 1:
                    a.set_xlabel(xl)
        for r, ((g, gain), P) in enumerate(pos, start=len(gains)):
            for c, col in enumerate(groups):
                a = axs[r, c]
                if col != g:
                    a.axis("off")
                    continue
                P = np.asarray(P)  # (N, S[, d]): one integral per series value
                for j in range(P.shape[1]):
                    Pj = P[:, j]
                    a.plot(ax0.values, np.linalg.norm(Pj, axis=-1) if Pj.ndim > 1 else Pj,
                           color=colour(j), lw=1.2, ls=":" if past[j] else "-")
                a.set_title(f"position gain of {g}", fontsize=10)
                a.set_ylabel(f"from {gain} [{'m' if gain == 'G_v' else 'rad'}]")
                a.grid(alpha=0.3)
                if r == rows - 1:
                    a.set_xlabel(xl)
        for a in axs.flat:
            if a.axison:
                hatch_outside(a, ax0, None, problem.model)
        if few:
            h, lab = axs[0, 0].get_legend_handles_labels()
            fig.legend(h, lab, loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8,
                       frameon=False, title=f"{series.name} (one curve each)", title_fontsize=8)
        else:
            fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=axs, shrink=0.8,
                         label=f"{series.name} [{series.units}] (one curve per value)")
    fig.suptitle(title or f"{problem.loaded.path.name}: sweep of {ax0.name}", fontsize=11)
    notes = [limits_note(problem.model, (ax0,))]
    if series is not None and outside_limits(problem.model, (series,)):
        notes.append(f"dotted curves: {series.name} past its joint's limits ("
                     + "; ".join(outside_limits(problem.model, (series,))) + ")")
    notes = [n for n in notes if n]
    if notes:
        fig.text(0.01, 0.005, "\n".join(notes), fontsize=7, ha="left", va="bottom", wrap=True)
    if series is None or few:
        fig.tight_layout(rect=(0, 0.025 * len(notes) + (0.01 if notes else 0.0), 1, 1))
    _save(fig, target)
    plt.close(fig)
