"""Design figures: a study's scores against each parameter with the best design's G_omega over
the first optimisation region, and optimize's G_omega there before and after (maps for a region
of two or more joints, curves for one: :mod:`~velgain_cli.plots.regions`)."""

from __future__ import annotations

import math

import numpy as np

from velgain_cli.parameters import UNITS
from velgain_cli.plots._mpl import _legend, _plt, _save, band_scale
from velgain_cli.plots.regions import draw_curves, draw_map, region_slice
from velgain_cli.problem import Problem


def before_after_figure(before: Problem, after: Problem, target, n: int = 121,
                        bands: str = "paper") -> None:
    """G_omega of the balancing joints over the first optimisation region: start vs optimised.

    A region of two or more joints: maps over its first two (a row per design; further joints
    held, :mod:`~velgain_cli.plots.regions`); of one joint: one panel per balancing joint with
    a curve per design. ``bands``: ``paper`` or ``auto`` (one scale for both designs,
    :func:`~velgain_cli.plots.band_scale`).
    """
    plt = _plt()
    opt = before.spec.optimize
    assert opt is not None  # optimize runs only with an optimize: section
    joints = list(opt.joints)
    slices = {"start": region_slice(before, n), "optimised": region_slice(after, n)}
    scale = band_scale([sl.grid.get(j, "G_omega") for sl in slices.values() for j in joints]) \
        if bands == "auto" else 1.0
    one = len(slices["start"].axes) == 1
    fig, axs = plt.subplots(1 if one else 2, len(joints), squeeze=False,
                            figsize=(5.2 * len(joints), 5.4 if one else 9.0))
    for col, j in enumerate(joints):
        if one:
            draw_curves(axs[0, col], slices, j, f"G_omega of {j}: start and optimised", scale)
            continue
        for row, (label, sl) in enumerate(slices.items()):
            draw_map(axs[row, col], sl, j, f"{label}: G_omega of {j}", scale)
    note = slices["start"].held_note()
    fig.suptitle(f"{before.loaded.path.name}: before and after optimisation"
                 + (f"\n{note}" if note else ""), fontsize=11)
    _legend(fig, scale)
    fig.tight_layout(rect=(0, 0.13 if one else 0.09, 1, 0.95 if note else 0.97))
    _save(fig, target, thin_ticks=True)
    plt.close(fig)


def study_figure(problem: Problem, best: Problem, res, sens, target, n: int = 121,
                 bands: str = "paper") -> None:
    """A design study: the score against each parameter (every computed design, the binned
    means as a partial-dependence line, the best design starred), then the best design's
    G_omega over the first optimisation region (maps over its first two joints, further ones
    held; curves for a region of one joint).

    Args:
        best: the problem with the best design's parameter values.
        res: a :class:`~velgain_cli.study.StudyResult`; sens: its per-parameter
            :class:`~velgain_cli.study.Sensitivity` list.
    """
    plt = _plt()
    P = len(res.names)
    ncol = min(P, 3)
    nrow = math.ceil(P / ncol)
    opt = problem.spec.optimize
    assert opt is not None  # a study runs only with an optimize: section
    joints = list(opt.joints)
    fig = plt.figure(figsize=(4.6 * max(ncol, len(joints)), 3.3 * nrow + 5.6))
    top, bottom = fig.subfigures(2, 1, height_ratios=[3.3 * nrow, 5.6])
    axs = np.atleast_1d(top.subplots(nrow, ncol, squeeze=False)).ravel()
    ok = res.done
    i = res.best_index
    for k, (name, s) in enumerate(zip(res.names, sens)):
        a = axs[k]
        x = res.designs[ok, k]
        a.scatter(x, res.score[ok], s=6, alpha=0.35, color="#2c7fb8", lw=0,
                  label="designs")
        a.plot(s.centers, s.means, "-o", color="k", ms=3, lw=1.4, label="binned mean")
        if i is not None:
            a.plot([res.designs[i, k]], [res.score[i]], "*", color="#e0301e", ms=13, mec="k",
                   mew=0.6, label="best")
        prm = problem.spec.parameters[name]
        unit = UNITS.get(prm.field, "")
        how = "" if res.free[k] else ", from a sum"
        a.set_xlabel(f"{name} [{unit or '-'}]{how}")
        a.set_title(f"{name}: correlation {s.correlation:.2f}, effect {s.effect:.3g}",
                    fontsize=9)
        a.grid(alpha=0.3)
        if k % ncol == 0:
            a.set_ylabel("score [-]")
    for a in axs[P:]:
        a.axis("off")
    axs[0].legend(fontsize=7, loc="best")
    top.subplots_adjust(top=0.88, bottom=0.1, hspace=0.55, wspace=0.25)
    done = int(ok.sum())
    top.suptitle(f"{problem.loaded.path.name}: {done} designs ({res.method}, seed {res.seed})"
                 + ("" if i is None else f"; best score {res.score[i]:.4g} (design {i})"),
                 fontsize=11)
    maps = bottom.subplots(1, len(joints), squeeze=False)[0]
    sl = region_slice(best, n)
    scale = band_scale([sl.grid.get(j, "G_omega") for j in joints]) if bands == "auto" else 1.0
    for a, j in zip(maps, joints):
        if len(sl.axes) == 1:
            draw_curves(a, {"best design": sl}, j, f"best design: G_omega of {j}", scale)
        else:
            draw_map(a, sl, j, f"best design: G_omega of {j}", scale)
    lines = [] if i is None else \
        ["best design: " + ", ".join(f"{nm} = {v:.4g}" for nm, v in zip(res.names, res.designs[i]))]
    lines += [sl.held_note()] if sl.held else []
    if lines:
        bottom.suptitle("\n".join(lines), fontsize=10)
    bottom.subplots_adjust(bottom=0.27, top=0.88 if len(lines) < 2 else 0.84, wspace=0.25)
    _legend(bottom, scale)
    _save(fig, target, thin_ticks=True)
    plt.close(fig)
