"""The model's joint limits against the configurations a run evaluates: which axes pass them,
and the one warning every command gives for that (map, sweep and its paths, check, controller
--schedule, balance --over, verify). The figures draw the same ranges
(:func:`~velgain_cli.plots.panels.hatch_outside`)."""

from __future__ import annotations

from collections.abc import Collection, Sequence

import numpy as np

from velgain_cli.grid.axes import Axis
from velgain_cli.model import joint_id, joint_kind, limit_warnings, warn_model

#: what a warning says of the values past the limits, where a figure hatches them
HATCHED = "values outside them are hatched in the figure"
#: ... where a figure draws a curve per value (a sweep's series): dotted
DOTTED = "curves of values outside them are dotted in the figure"
#: ... and where nothing draws them: they are evaluated as any other
EVALUATED = "values outside them are evaluated all the same"


def axis_limits(model, axis) -> tuple[float, float] | None:
    """(lower, upper) of a joint axis whose joint the model limits, None otherwise."""
    if getattr(axis, "kind", "") != "joint":
        return None
    j = joint_id(model, axis.name)
    if not model.jnt_limited[j] or joint_kind(model, j) not in ("hinge", "slide"):
        return None
    lo, hi = (float(v) for v in model.jnt_range[j])
    return lo, hi


def outside_limits(model, axes: Sequence[Axis]) -> list[str]:
    """One phrase ``NAME = a..b UNITS passes its joint's limits [lo, hi]`` (a, b the axis's
    smallest and largest values) per axis whose values pass its joint's limits (an empty list
    when none does)."""
    out = []
    for a in axes:
        lim = axis_limits(model, a)
        if lim is None:
            continue
        v = np.asarray(a.values, float)
        if v.size and (v.min() < lim[0] - 1e-9 or v.max() > lim[1] + 1e-9):
            out.append(f"{a.name} = {v.min():.4g}..{v.max():.4g} {a.units} passes its joint's "
                       f"limits [{lim[0]:.4g}, {lim[1]:.4g}]")
    return out


def joint_columns(model, qpos: np.ndarray) -> tuple[Axis, ...]:
    """The limited hinges and slides of ``qpos`` (N, nq) as axes of their values along it (a
    path's joints, checked as any axis)."""
    out = []
    for j in range(model.njnt):
        kind = joint_kind(model, j)
        if model.jnt_limited[j] and kind in ("hinge", "slide"):
            out.append(Axis(model.joint(j).name, qpos[:, int(model.jnt_qposadr[j])], "joint",
                            "rad" if kind == "hinge" else "m"))
    return tuple(out)


def warn_limits(model, base: np.ndarray | None, axes: Sequence[Axis] = (),
                what: str = "axis", note: str = EVALUATED, skip: Collection[str] = (),
                stacklevel: int = 3) -> None:
    """The warnings (:class:`~velgain_cli.model.ModelWarning`) of a run whose configurations
    pass the model's joint limits: each joint of ``base`` (nq,; None: not checked) outside its
    range, as ``gains`` warns — the axes' own joints and ``skip`` aside (their values replace
    base's); then ``"<what> NAME = a..b UNITS passes its joint's limits [lo, hi] (<note>)"``
    per axis whose values pass them (``map``: ``what`` "map axis", ``note`` :data:`HATCHED`)."""
    if base is not None:
        names = {a.name for a in axes if a.kind == "joint"} | set(skip)
        warn_model(limit_warnings(model, base, skip=names), stacklevel=stacklevel)
    warn_model((f"{what} {a} ({note})"
                for a in outside_limits(model, axes)), stacklevel=stacklevel)


__all__ = ["DOTTED", "EVALUATED", "HATCHED", "axis_limits", "joint_columns", "outside_limits",
           "warn_limits"]
