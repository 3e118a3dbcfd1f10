"""Which directions a map or sweep figure draws, and the joint limits drawn on them.

A robot with many balancing directions gets at most :data:`MAX_PANELS` of them (a map's panels,
a sweep's curves or columns): the best combination (the headline) and the directions whose gain
is largest over the map or sweep — ranked by the 98th percentile of |gain| over its defined
points (a vector gain by its norm), ties in file order. A direction whose gain is small
everywhere (a wrist on a humanoid) carries the least; the HDF5 file (``-o``) holds every
direction. ``--directions a,b,c`` chooses them instead.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from velgain_cli.errors import InputError, UnknownName
from velgain_cli.grid.limits import axis_limits, outside_limits
from velgain_cli.names import field_key

#: The most panels a map figure draws (the best combination included).
MAX_PANELS = 12


def informative(Z: np.ndarray, ndim: int = 2) -> float:
    """The rank key of one panel: the 98th percentile of |Z| over its defined points (a vector
    gain's norm: ``Z`` has more than ``ndim`` dimensions, the grid's), −1 where no point is
    defined."""
    A = np.asarray(Z, float)
    if A.ndim > ndim:
        A = np.linalg.norm(A, axis=-1)
    fin = np.abs(A[np.isfinite(A)])
    return float(np.percentile(fin, 98)) if fin.size else -1.0


def choose_panels(directions: Sequence[str], grid, gain: str,
                  chosen: Sequence[str] | None = None,
                  max_panels: int = MAX_PANELS, where: str = "map"
                  ) -> tuple[list[tuple[str, str]], str]:
    """The panels ``[(group key, label)]`` of a map (or sweep) of ``gain`` and a note saying
    which were left out and by what rule ('' when every direction is drawn).

    Args:
        directions: the problem's balancing directions, in file order.
        chosen: ``--directions``: names among ``directions`` (and ``best``), drawn in that order.
        where: what the figure draws over, in the note (``map``, ``sweep``).
    """
    avail = [(field_key(d), d) for d in directions if (field_key(d), gain) in grid.fields]
    has_best = ("best", gain) in grid.fields
    if chosen:
        by_name = dict((d, k) for k, d in avail)
        valid = list(by_name) + (["best"] if has_best else [])
        out = []
        for name in chosen:
            if name == "best" and has_best:
                out.append(("best", "best combination"))
            elif name in by_name:
                out.append((by_name[name], name))
            else:
                raise UnknownName(f"balancing direction with {gain}", name, valid, "--directions")
        if len(out) > max_panels:
            raise InputError(f"--directions: {len(out)} names; a figure draws at most "
                             f"{max_panels} panels (the HDF5 file, -o, holds every direction)")
        return list(dict.fromkeys(out)), ""
    panels = avail + ([("best", "best combination")] if has_best else [])
    if len(panels) <= max_panels:
        return panels, ""
    keep = max_panels - (1 if has_best else 0)
    ndim = len(getattr(grid, "axes", ())) or 2
    score = [informative(grid.get(k, gain), ndim) for k, _ in avail]
    order = sorted(range(len(avail)), key=lambda i: (-score[i], i))[:keep]
    picked = [avail[i] for i in sorted(order)]  # drawn in file order
    note = (f"{keep} of {len(avail)} directions drawn: those with the largest |{gain}| over the "
            f"{where} (98th percentile){', and the best combination' if has_best else ''}; "
            "--directions a,b,c chooses; the HDF5 file (-o) holds all")
    return picked + ([("best", "best combination")] if has_best else []), note


def hatch_outside(ax, axis_x, axis_y, model) -> bool:
    """Hatch ('//') the parts of a panel past the joint limits of its axes (``axis_y`` None: a
    sweep's panel, its x axis only), the limits drawn as dashed lines; True where anything was
    hatched."""
    drew = False
    for k, a in enumerate((axis_x, axis_y)):
        lim = None if a is None else axis_limits(model, a)
        if lim is None:
            continue
        v = np.asarray(a.values, float)
        span = (float(v.min()), float(v.max()))
        for lo, hi in ((span[0], lim[0]), (lim[1], span[1])):
            if hi <= lo:
                continue
            kw = {"facecolor": "none", "edgecolor": "0.25", "hatch": "//", "lw": 0.0,
                  "zorder": 3}
            if k == 0:
                ax.axvspan(lo, hi, **kw)
            else:
                ax.axhspan(lo, hi, **kw)
            drew = True
        for b in lim:
            if span[0] < b < span[1]:
                (ax.axvline if k == 0 else ax.axhline)(b, color="0.25", lw=0.9, ls="--",
                                                       zorder=3)
    return drew


def limits_note(model, axes) -> str:
    """The figure's note on what :func:`hatch_outside` drew ('' when no axis passes its joint's
    limits)."""
    past = outside_limits(model, axes)
    return ("hatched //: past the model's joint limits (" + "; ".join(past)
            + "), dashed: the limits") if past else ""


__all__ = ["MAX_PANELS", "choose_panels", "hatch_outside", "informative", "limits_note"]
