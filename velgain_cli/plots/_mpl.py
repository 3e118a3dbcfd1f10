"""What every figure shares: the lazy matplotlib loader, the atomic save, and IJRR Fig. 8's
G_omega bands (contour bands, their scaling to the data, the legend)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from velgain_cli.names import FIGURE_FORMATS
from velgain_cli.plots.ticks import readable_ticks
from velgain_cli.runtime.signals import checkpoint, test_pause
from velgain_cli.runtime.transaction import atomic_path

#: Contour bands of IJRR Fig. 8: > 0 (the paper's white; drawn here in :data:`POSITIVE_BANDS`'
#: palette), red 0..-0.06, orange -0.06..-0.1, then better. A positive G_omega is usable with the
#: opposite joint motion ("reversed sign"); only the zero crossing, where the gain vanishes,
#: makes balancing impossible.
BANDS = [
    (0.0, math.inf, "white", "> 0 (reversed sign)"),
    (-0.06, 0.0, "#e0301e", "0 to -0.06 (bad)"),
    (-0.1, -0.06, "#ff8c1a", "-0.06 to -0.1 (poor)"),
    (-0.15, -0.1, "#ffe14d", "-0.1 to -0.15 (OK)"),
    (-0.2, -0.15, "#7ccd52", "-0.15 to -0.2 (good)"),
    (-0.3, -0.2, "#2ca25f", "-0.2 to -0.3"),
    (-0.5, -0.3, "#41b6c4", "-0.3 to -0.5"),
    (-1.0, -0.5, "#2c7fb8", "-0.5 to -1"),
    (-math.inf, -1.0, "#253494", "< -1"),
]
FORMATS = FIGURE_FORMATS


#: The attribute :func:`fit_layout` sets on a figure it laid out.
LAID_OUT = "_velgain_laid_out"


def _plt():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg"):
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _savefig(fig, path, fmt: str, thin_ticks: bool = False) -> None:
    """Write ``fig`` to ``path`` in ``fmt``, cropped to what is drawn; a figure laid out by
    :func:`fit_layout` (everything within it) is saved as laid out, which spares matplotlib a
    drawing of the whole figure. With ``thin_ticks`` its overlapping tick labels are thinned
    first (:func:`~velgain_cli.plots.ticks.readable_ticks`: a draw of the whole figure more,
    ~0.3 s for a map with its robot insets, so only the figures whose axes can crowd ask for
    it: a study's narrow parameter panels, the 3-D stance renders)."""
    if thin_ticks:
        readable_ticks(fig)
    fig.savefig(path, format=fmt, dpi=130,
                bbox_inches=None if getattr(fig, LAID_OUT, False) else "tight")


def _save(fig, target: str | Path, thin_ticks: bool = False) -> None:
    """``fig`` to ``target`` (its suffix the format), atomically (:func:`_savefig`)."""
    target = Path(target)
    with atomic_path(target, "--plot") as tmp:
        test_pause("plot")
        _savefig(fig, tmp, target.suffix.lstrip(".").lower(), thin_ticks)
        checkpoint()


def band_scale(arrays) -> float:
    """The factor of ``--bands auto``: the paper's band edges (−1 … −0.06, Fig. 8) times this
    factor span the data — the 98th percentile of the negative values maps onto the paper's −1
    (rounded to 1, 2 or 5 × a power of ten, so the legend reads plainly). 1 without negative
    values."""
    neg = np.concatenate([np.asarray(a, float)[np.isfinite(a) & (np.asarray(a) < 0)].ravel()
                          for a in arrays]) if arrays else np.empty(0)
    if neg.size == 0:
        return 1.0
    top = float(np.percentile(-neg, 98))
    if not top > 0:
        return 1.0
    e = math.floor(math.log10(top))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * 10.0**e >= top:
            return m * 10.0**e
    return 10.0 ** (e + 1)


#: Positive G_omega ("reversed sign": usable with the opposite joint motion), shaded by
#: magnitude in its own palette on the mirrored band edges (0 .. +0.06, ..., > +1), light to dark.
POSITIVE_BANDS = [
    (0.0, 0.06, "#efedf5"),
    (0.06, 0.1, "#dadaeb"),
    (0.1, 0.15, "#bcbddc"),
    (0.15, 0.2, "#9e9ac8"),
    (0.2, 0.3, "#807dba"),
    (0.3, 0.5, "#6a51a3"),
    (0.5, 1.0, "#54278f"),
    (1.0, math.inf, "#3f007d"),
]


def band_levels(Z, scale: float = 1.0) -> tuple[list[float], list[str]]:
    """The contour levels (ascending, finite: the outer ones reach past the data) and the colour
    of each band between them: the paper's negative bands (Fig. 8, × ``scale``), then the
    positive ("reversed sign") bands in :data:`POSITIVE_BANDS`' palette."""
    neg = [b[0] * scale for b in reversed(BANDS)][1:]  # -1, -0.5, ..., -0.06, 0 (× scale)
    pos = [b[1] * scale for b in POSITIVE_BANDS[:-1]]  # 0.06, ..., 1 (× scale)
    fin = np.asarray(Z, float)[np.isfinite(Z)]
    lo = float(fin.min()) if fin.size else -scale
    hi = float(fin.max()) if fin.size else scale
    edges = [min(lo, -scale) - scale] + neg + pos + [max(hi, scale) + scale]
    colors = [b[2] for b in reversed(BANDS)][:-1] + [b[2] for b in POSITIVE_BANDS]
    return edges, colors


def band_plot(ax, x, y, Z, title: str, xlabel: str, ylabel: str, scale: float = 1.0):
    """Filled contour bands of ``Z`` (len(x), len(y)) with the Fig. 8 colours for negative values
    and a purple scale for positive ones (:func:`band_levels`), the zero crossing drawn;
    ``scale`` multiplies the band edges (:func:`band_scale`, ``--bands auto``). Undefined
    points are hatched."""
    from matplotlib.colors import BoundaryNorm, ListedColormap

    edges, colors = band_levels(Z, scale)
    cmap = ListedColormap(colors)
    norm = BoundaryNorm(edges, cmap.N)
    X, Y = np.meshgrid(x, y, indexing="ij")
    Zm = np.ma.masked_invalid(Z)
    ax.contourf(X, Y, Zm, levels=edges, cmap=cmap, norm=norm)
    if np.nanmin(Z) < 0 < np.nanmax(Z):
        ax.contour(X, Y, Zm, levels=[0.0], colors="k", linewidths=1.2)
    if np.ma.is_masked(Zm):
        ax.contourf(X, Y, np.isnan(Z).astype(float), levels=[0.5, 1.5], colors="none",
                    hatches=["xxx"])
    ax.set_title(title, fontsize=10)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)


def _band_label(lo: float, hi: float, label: str, scale: float) -> str:
    if scale == 1.0:
        return label
    if lo == -math.inf:
        return f"< {hi * scale:.3g}"
    return f"{hi * scale:.3g} to {lo * scale:.3g}"


def _legend_handles(scale: float = 1.0) -> list:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    def fmt(v: float) -> str:
        return f"{v * scale:.3g}"

    handles: list = []
    for lo, hi, c in reversed(POSITIVE_BANDS):
        lab = f"> +{fmt(lo)}" if hi == math.inf else f"+{fmt(lo)} to +{fmt(hi)}"
        handles.append(Patch(facecolor=c, edgecolor="0.4", label=lab + " (reversed sign)"))
    handles += [Patch(facecolor=c, edgecolor="0.4", label=_band_label(lo, hi, lab, scale))
                for lo, hi, c, lab in BANDS[1:]]
    handles.append(Patch(facecolor="white", edgecolor="k", hatch="xxx", label="undefined"))
    handles.append(Line2D([], [], color="k", lw=1.2, label="zero crossing (balancing impossible)"))
    return handles


def _legend_title(scale: float) -> str:
    return "G_omega bands (IJRR Fig. 8;\npositive: reversed sign)" if scale == 1.0 else \
        f"G_omega bands: IJRR Fig. 8's\nscaled by {scale:g} to the data\n(--bands auto)"


def _legend(fig, scale: float = 1.0, side: bool = False, x: float = 0.8):
    """The bands' legend: below the panels, or ``side`` beside them (one column from figure
    fraction ``x``)."""
    if side:
        return fig.legend(handles=_legend_handles(scale), loc="center left",
                          bbox_to_anchor=(x, 0.5), ncol=1, fontsize=7, frameon=False,
                          title=_legend_title(scale), title_fontsize=8)
    return fig.legend(handles=_legend_handles(scale), loc="lower center", ncol=6, fontsize=7,
                      frameon=False, title=_legend_title(scale).replace("\n", " "),
                      title_fontsize=8)


def _mesh(ax, x, y, Z, cmap, norm, unit: str) -> None:
    X, Y = np.meshgrid(x, y, indexing="ij")
    Zm = np.ma.masked_invalid(Z)
    pc = ax.pcolormesh(X, Y, Zm, cmap=cmap, norm=norm, shading="auto")
    ax.figure.colorbar(pc, ax=ax, label=unit or None, shrink=0.9)
    if np.ma.is_masked(Zm):
        ax.contourf(X, Y, np.isnan(Z).astype(float), levels=[0.5, 1.5], colors="none",
                    hatches=["xxx"])
    return None


def fit_layout(fig, legend=None, notes=(), side: float = 0.0) -> float:
    """Lay the panels out so that nothing leaves the figure or covers a panel: the suptitle on
    top, the ``notes`` (wrapped to the figure's width) along the bottom, ``legend`` (a figure
    legend, ``loc="center left"``) in a strip of its own measured width on the right, or an
    empty strip ``side`` [in] wide for a colour bar. Returns the strip's left edge (figure
    fraction)."""
    import textwrap

    w, h = fig.get_size_inches()
    r = fig._get_renderer()  # (the canvas's renderer; any backend)
    text = "\n".join(textwrap.fill(n, max(40, int(w * 72 / (7 * 0.55)))) for n in notes if n)
    bottom = 0.0
    if text:
        t = fig.text(0.01, 0.005, text, fontsize=7, ha="left", va="bottom")
        bottom = (t.get_window_extent(r).height + 6) / fig.bbox.height
    right = 1.0 - side / w
    if legend is not None:
        right = 1.0 - (legend.get_window_extent(r).width + 8) / fig.bbox.width
    top = 1.0 - 0.45 / h if fig._suptitle is not None else 1.0
    fig.tight_layout(rect=(0, bottom, right, top))
    if legend is not None:
        legend.set_bbox_to_anchor((right + 2 / fig.bbox.width, (bottom + top) / 2),
                                  transform=fig.transFigure)
    setattr(fig, LAID_OUT, True)
    return right
