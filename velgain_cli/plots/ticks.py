"""Readable tick labels on the figures whose axes can crowd: a numeric axis whose labels run
together is given fewer ticks.

matplotlib's default locator picks ticks for the axis's length in inches, not for the width
of their labels: on a narrow panel with long labels (bounds [−0.2, −0.05] step by 0.025 and
print as −0.200, −0.175, …; a 3-D panel's foreshortened axes) they touch or overlap.
:func:`readable_ticks` draws the figure without rendering, measures the labels' boxes and, on
each axis whose labels come closer than :data:`GAP`, replaces its locator by a
:class:`~matplotlib.ticker.MaxNLocator` with fewer bins (steps of 1, 2, 4 or 5 times a power
of ten: short labels) until they do not; an x axis whose labels still touch at two ticks gets
them slanted. At a corner of a 3-D box, where one axis's last label meets the next axis's
first, the later axis's label is left blank. Axes with fixed ticks (names on a bar chart) and
log axes are left alone. :func:`~velgain_cli.plots._mpl._savefig` calls it for the figures
that ask (``thin_ticks``: a study's panels, the 3-D stance renders; it costs a draw of the figure).
"""

from __future__ import annotations

import math

#: The least space between two tick labels, in units of their font size (0.5: about two spaces'
#: width, so that "0.4" and "-0.4" never read as one label).
GAP = 0.5


def _axes_of(ax) -> list:
    """The x, y (and a 3-D axes' z) axis of ``ax``."""
    return [ax.xaxis, ax.yaxis] + ([ax.zaxis] if hasattr(ax, "zaxis") else [])


def drawn_ticks(axis) -> list:
    """``axis``'s major ticks with a visible, non-empty label as last drawn, in tick order.

    Read from the ticks themselves: ``axis.get_ticklabels()`` would lay a 3-D axis's labels out
    again in 2-D. A 3-D axis draws no tick in the outer 1/48 · 23/24 of its view (its automatic
    margin, ``axes3d.automargin``, as matplotlib's ``Axis._update_ticks``).
    """
    import matplotlib

    lo, hi = sorted(axis.get_view_interval())
    if hasattr(axis.axes, "zaxis") and matplotlib.rcParams["axes3d.automargin"]:
        m = (hi - lo) / 48 * 23 / 24
        lo, hi = lo + m, hi - m
    tol = 1e-10 * (hi - lo)
    ticks = axis.get_major_ticks(len(axis.get_majorticklocs()))
    return [t for t in ticks if lo - tol <= t.get_loc() <= hi + tol
            and t.label1.get_visible() and t.label1.get_text()]


def label_boxes(axis, renderer=None) -> list:
    """The window extents [pixels] of the labels of :func:`drawn_ticks` (``renderer`` None:
    the figure's own, whatever its backend)."""
    return [t.label1.get_window_extent(renderer) for t in drawn_ticks(axis)]


def gap_pixels(axis, gap: float = GAP) -> float:
    """``gap`` font sizes of ``axis``'s tick labels in pixels at the figure's dpi."""
    ticks = drawn_ticks(axis)
    size = ticks[0].label1.get_size() if ticks else 10.0
    return gap * size * axis.get_figure(root=True).dpi / 72.0


def overlapping(boxes, pad: float) -> bool:
    """True where two of ``boxes`` come closer than ``pad`` pixels."""
    grown = [b.padded(pad / 2) for b in boxes]
    return any(a.overlaps(b) for i, a in enumerate(grown) for b in grown[i + 1:])


def _touching(ticks, boxes, others, pad: float) -> set[float]:
    """The values of ``ticks`` (with label ``boxes``) whose label comes within ``pad`` pixels
    of one of ``others``."""
    grown = [o.padded(pad / 2) for o in others]
    return {t.get_loc() for t, b in zip(ticks, boxes)
            if any(b.padded(pad / 2).overlaps(o) for o in grown)}


def _blanking(inner, blank: set[float]):
    """A tick formatter that is ``inner`` (its offset text included) but leaves the labels at
    the values in ``blank`` empty."""
    from matplotlib.ticker import Formatter

    class Blanking(Formatter):
        def set_axis(self, axis) -> None:
            self.axis = axis
            inner.set_axis(axis)

        def __call__(self, x, pos=None) -> str:
            return "" if _hidden(x) else inner(x, pos)

        def format_ticks(self, values) -> list[str]:
            return ["" if _hidden(v) else s for v, s in zip(values, inner.format_ticks(values))]

        def get_offset(self) -> str:
            return inner.get_offset()

    def _hidden(x: float) -> bool:
        return any(math.isclose(x, b, rel_tol=1e-9, abs_tol=1e-12) for b in blank)

    return Blanking()


def readable_ticks(fig, gap: float = GAP, rounds: int = 10) -> int:
    """Thin the ticks of every axis of ``fig`` whose tick labels come closer than ``gap`` font
    sizes, and blank the label of a 3-D axis that meets another axis's at a corner of the box
    (see the module's docstring). Returns how many axes were changed."""
    from matplotlib.ticker import MaxNLocator

    def numeric(axis) -> bool:
        return isinstance(axis.get_major_locator(), MaxNLocator) and \
            axis.get_scale() == "linear"

    bins: dict = {}  # axis -> the nbins of its new locator
    blank: dict = {}  # axis -> the tick values whose labels are left blank
    changed: set = set()
    for _ in range(rounds):
        fig.draw_without_rendering()
        more = False
        for ax in fig.get_axes():
            axes = [a for a in _axes_of(ax) if numeric(a)]
            ticks = {a: drawn_ticks(a) for a in axes}
            boxes = {a: label_boxes(a) for a in axes}
            pad = {a: gap_pixels(a, gap) for a in axes}
            for a in axes:
                if not overlapping(boxes[a], pad[a]):
                    continue
                changed.add(a)
                nb = bins[a] - 1 if a in bins else len(boxes[a]) - 2
                if nb >= 1:
                    bins[a] = nb
                    a.set_major_locator(MaxNLocator(nbins=nb, steps=[1, 2, 4, 5, 10]))
                    more = True
                elif a.axis_name == "x" and not hasattr(ax, "zaxis"):
                    a.set_tick_params(labelrotation=30)  # two long labels: slant them
            for i, a in enumerate(axes if hasattr(ax, "zaxis") else ()):
                for b in axes[i + 1:]:  # a corner of the 3-D box: the later axis gives way
                    hit = _touching(ticks[b], boxes[b], boxes[a], pad[b])
                    if hit - blank.get(b, set()):
                        if b not in blank:
                            blank[b] = set()
                            b.set_major_formatter(_blanking(b.get_major_formatter(), blank[b]))
                        blank[b].update(hit)
                        changed.add(b)
                        more = True
        if not more:
            break
    return len(changed)


__all__ = ["GAP", "drawn_ticks", "gap_pixels", "label_boxes", "overlapping", "readable_ticks"]
