"""The axes of maps and sweeps: a joint (its values go into qpos) or a spec parameter (each
value rebuilds the model, :mod:`velgain_cli.parameters`), as users give them; the gains lists
asked for; the configuration the other joints keep."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from velgain_cli.arguments import arg, values_array
from velgain_cli.errors import ArgumentError, InputError, UnknownName, clip
from velgain_cli.model import joint_id, joint_kind
from velgain_cli.names import MAP_GAINS
from velgain_cli.parameters import SPEC_AXES, UNITS
from velgain_cli.problem import MAX_COORDINATE, JointValue, Problem
from velgain_cli.values import parse_range, split_assignment

#: Axis values as users give them: ``"NAME=START:STOP:N"`` or ``(name, values)``.
AxisSpec = str | tuple[str, Sequence[float] | np.ndarray]


@dataclass(frozen=True)
class Axis:
    """One axis of a map or sweep."""

    name: str
    values: np.ndarray
    kind: str  # "joint" | "parameter"
    units: str


def make_axis(problem: Problem, name: str, values: np.ndarray, where: str) -> Axis:
    """The axis ``name`` over ``values``: a spec parameter, else an input hinge or slide
    (``where``: the option that named it, for errors)."""
    m = problem.model
    if name in SPEC_AXES and problem.spec.contact is not None and \
            problem.spec.contact.type == "area":
        return Axis(name, values, "parameter", SPEC_AXES[name][0])
    if name in problem.spec.parameters:
        p = problem.spec.parameters[name]
        return Axis(name, values, "parameter", UNITS.get(p.field, "-"))
    names = problem.input_joints()
    if name not in names:
        raise UnknownName("joint or parameter", name, names + list(problem.spec.parameters), where)
    kind = joint_kind(m, joint_id(m, name))
    if kind not in ("hinge", "slide"):
        raise InputError(f"{where} {name}: a {kind} joint cannot be an axis (hinge or slide only)")
    if values.size and float(np.max(np.abs(values))) > MAX_COORDINATE:
        raise InputError(f"{where} {name}: values beyond {MAX_COORDINATE:g} "
                         f"{'rad' if kind == 'hinge' else 'm'}: positions and inertias computed "
                         "from them would overflow")
    return Axis(name, values, "joint", "rad" if kind == "hinge" else "m")


def parse_axis(problem: Problem, spec: AxisSpec, where: str) -> Axis:
    """The axis ``spec`` names (``where``: the option that gave it, for errors)."""
    if isinstance(spec, str):
        name, rng = split_assignment(spec, where)
        return make_axis(problem, name, parse_range(rng, f"{where} {name}").values(), where)
    try:
        name, values = spec
    except (TypeError, ValueError):
        raise ArgumentError(f"{where}: expected 'NAME=START:STOP:N' or (name, values), got "
                            f"{clip(repr(spec))}") from None
    if not isinstance(name, str):
        raise ArgumentError(f"{where}: the axis name must be a string, got {clip(repr(name))}")
    return make_axis(problem, name, values_array(values, f"{where} {name}"), where)


def parse_gains(wanted: str | Sequence[str], where: str | None = None,
                extras: Sequence[str] = ()) -> tuple[str, ...]:
    """The gains asked for (names of :data:`~velgain_cli.names.MAP_GAINS` and ``extras``, such as
    a map's ``G_min``; a comma list or ``all``), each once, in order (``where``: default the
    ``gains`` argument)."""
    where = arg("gains") if where is None else where
    if isinstance(wanted, str):
        if wanted.strip() == "all":
            return MAP_GAINS
        wanted = [g.strip() for g in wanted.split(",") if g.strip()]
    out = tuple(dict.fromkeys(wanted))
    for g in out:
        if g not in MAP_GAINS and g not in extras:
            raise UnknownName("gain", g, list(MAP_GAINS) + list(extras), where)
    if not out:
        raise InputError(f"{where}: name at least one gain ({', '.join(MAP_GAINS)} or all)")
    return out


def base_configuration(problem: Problem, q: Mapping[str, JointValue] | None,
                       axes: Sequence[Axis]) -> np.ndarray:
    """(nq,) the configuration of a run's points before its axes' values go in: ``q`` for the
    other joints (none of them an axis)."""
    fixed = dict(q or {})
    for a in axes:
        if a.name in fixed:
            raise InputError(f"{arg('q', a.name)}: this joint is an axis of the run")
    return problem.configuration(fixed)


def check_within(axes: Sequence[Axis], point: Sequence[float], what: str) -> None:
    """Refuse ``point`` (one value per axis) outside the axes' ranges (``what``: the point, as
    the message names it: ``--mark B=5:5``); the ends themselves are inside.

    Raises:
        InputError: a value below the smallest or above the largest of its axis's values.
    """
    for a, v in zip(axes, point):
        lo, hi = float(np.min(a.values)), float(np.max(a.values))
        tol = 1e-9 * max(1.0, hi - lo)
        if not lo - tol <= float(v) <= hi + tol:
            ranges = ", ".join(f"{b.name} = {float(np.min(b.values)):.4g}.."
                               f"{float(np.max(b.values)):.4g} {b.units}" for b in axes)
            raise InputError(f"{what}: {a.name} = {float(v):.4g} is outside the map ({ranges}); "
                             "a mark is a point of the map")


__all__ = ["Axis", "AxisSpec", "base_configuration", "check_within", "make_axis", "parse_axis",
           "parse_gains"]
