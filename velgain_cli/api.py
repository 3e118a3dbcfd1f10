"""The public Python API: load a robot, then gains at a configuration; maps and sweeps are
:mod:`velgain_cli.api_grid`'s (``vg.map`` and ``vg.sweep`` reach either without importing it).

Everything the command line prints comes from these functions, so a notebook gets exactly the
CLI's numbers::

    import velgain_cli as vg

    p = vg.load("triple_pendulum_initial")             # a shipped name or a path; spec beside it
    g = vg.gains(p, q={"q2": 0.3, "q3": -0.2})          # joint values [rad, m]
    g.to_dict()["gains"]["q2"]["G_omega"]               # = velgain gains -f json
    m = vg.map(p, x=("q2", np.linspace(0, 3, 61)), y=("q3", np.linspace(-1, 1, 41)))
    m.gain("q2", "G_omega").shape                        # (61, 41), as in the HDF5 file

Library calls never fork worker processes unless asked (``workers=2``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from velgain_cli.arguments import arg
from velgain_cli.bind import build_problem
from velgain_cli.errors import InputError, UnknownName
from velgain_cli.evaluate import Evaluation, evaluate, gyroscopic, one_sided
from velgain_cli.mapping import PrincipalRadius
from velgain_cli.model import joint_id, limit_warnings, warn_model
from velgain_cli.names import GAIN_FIELDS
from velgain_cli.outputs.records import json_number, json_vector, record
from velgain_cli.problem import JointValue, Problem
from velgain_cli.status import CURVATURE_STEP
from velgain_cli.values import parse_number


def load(model: str | Path | None, spec: str | Path | None = None, level: bool = False,
         balanced: bool = False) -> Problem:
    """Load a model (a shipped model's name or a URDF/MJCF path) and bind its spec.

    Without ``spec``, a spec beside the model (same name, ``.yaml``) is used, else the default:
    the root's first joint is the contact and every other joint balances — as the CLI does.
    ``level`` / ``balanced`` (``--level`` / ``--balanced``) switch on the spec keys of the same
    names: the floating base turned so the contact is level (and the CoM above it).
    """
    return build_problem(model, spec, level=level, balanced=balanced)


# ---- one configuration ------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class GainsResult:
    """Gains at one configuration.

    Attributes:
        problem: the bound problem.
        qpos: (nq,) the configuration (dependent joints filled in).
        evaluation: the raw :class:`~velgain_cli.evaluate.Evaluation` (one point).
        record: the ``velgain gains -f json`` object.
    """

    problem: Problem
    qpos: np.ndarray
    evaluation: Evaluation
    record: dict = field(repr=False)

    def to_dict(self) -> dict:
        """The ``velgain gains -f json`` object (a deep copy)."""
        import copy

        return copy.deepcopy(self.record)

    def __getitem__(self, direction: str) -> dict:
        """The gains of one balancing direction: ``{G_v, G_omega, G_m, G_o, ...}`` as numbers
        (floats; a spatial robot's vector gains (3,) arrays), NaN where undefined (the status
        bits say why) — the record's JSON holds ``null`` there."""
        try:
            rec = self.record["gains"][direction]
        except KeyError:
            raise UnknownName("balancing direction", direction, list(self.record["gains"])) from None
        return _numbers(rec, self.evaluation, list(self.evaluation.names).index(direction))


def _numbers(rec: dict, ev: Evaluation, k: int) -> dict:
    """A direction's JSON gains ``rec`` (column ``k`` of ``ev``) as numbers: the gains and
    Y1, Y2 from the evaluation's arrays, any other null NaN (a gyroscopic gain's of the gains'
    shape), lists as arrays."""
    shape = np.shape(ev.result.G_v[0, k])
    out: dict = {}
    for key, val in rec.items():
        arr = getattr(ev.result, key) if key in GAIN_FIELDS else \
            getattr(ev, key) if key in ("Y1", "Y2") else None
        if arr is not None:
            val = arr[0, k]
        elif val is None:  # a gyroscopic gain has the gains' shape; the rank is one number
            val = np.full(shape if key.startswith("G_") else (), math.nan)
        elif not isinstance(val, list):
            out[key] = val  # the rank: an integer
            continue
        val = np.array(val, float)
        out[key] = float(val) if val.ndim == 0 else val
    return out


def gains(problem: Problem, q: Mapping[str, JointValue] | None = None, method: str = "jacobian",
          v: Mapping[str, float | str] | None = None) -> GainsResult:
    """All gains at one configuration (what ``velgain gains`` prints).

    Args:
        q: joint values, ``{name: value}`` [rad, m]; text such as ``"30deg"`` also works; ball
            and free joints take sequences in MuJoCo's qpos order. Unset joints keep the
            model's reference value (a stance's raised legs: its default configuration,
            the first of ``stance.configs``; the record's ``stance_pose`` names it).
        method: ``jacobian`` (Eq. 22), ``direct`` (Eq. 20) or ``augmented`` (Eqs. 23–24).
        v: joint velocities before the impulse [rad/s] (gyroscopic gains, Sec. 8).
    """
    qpos = problem.configuration(q or {})
    warn_model(limit_warnings(problem.model, qpos))
    ev = evaluate(problem, qpos[None, :], method=method)
    rec = record(problem, ev, 0)
    if problem.spec.spinning or v:
        _add_gyroscopic(problem, ev.qpos[0], rec, v or {})
    rec.update(contact_info(problem, ev.qpos[0], ev))
    rec.update(problem.mapping.pose_report(ev.qpos[0]))
    return GainsResult(problem, ev.qpos[0], ev, rec)


def contact_info(problem: Problem, qpos: np.ndarray, ev: Evaluation) -> dict:
    """Rolling contacts: the foot's radius of curvature at the contact and what it means for an
    equilibrium here (stable if it exceeds |c|, Sec. 3); at a curvature step, the gains from
    either side (Fig. 2). Empty for a sharp contact.

    ``contact_radius`` is one number: a planar foot's radius of curvature at the contact (None
    on a flat side), a 3-D foot's smaller principal radius (a compliant sole's smaller
    equivalent radius K l²/(m g)). A 3-D foot also has ``contact_radii``: both principal
    radii, each with its axis (:func:`radii_records`)."""
    rho = problem.mapping.contact_radius(qpos)
    if rho is None:
        return {}
    note = problem.mapping.note()
    cn = float(np.linalg.norm(ev.result.c[0]))
    out: dict = {"contact_radius": rho if math.isfinite(rho) else None,
                 "equilibrium": ("stable" if rho > cn else "unstable")
                 + " (if balanced here: foot radius of curvature vs |c|, IJRR Sec. 3)"}
    radii = problem.mapping.contact_radii(qpos)
    if radii is not None:
        out["contact_radii"] = radii_records(radii)
    if note is not None:
        out["note"] = note
    if int(ev.status[0]) & CURVATURE_STEP:
        left, right = one_sided(problem, qpos[None, :])
        out["one_sided"] = {
            side: {name: {"G_v": json_number(e.result.G_v[0, k]),
                          "G_omega": json_number(e.result.G_omega[0, k])}
                   for k, name in enumerate(e.names)}
            for side, e in (("left", left), ("right", right))}
    return out


def radii_records(radii: Sequence[PrincipalRadius]) -> list[dict]:
    """JSON objects of a 3-D foot's principal radii: ``radius`` [m] (None if infinite), ``body``
    (the foot), ``axis`` (``x``, ``y`` or ``z`` where the section's tangent is that body axis,
    else None), ``body_axis`` (the tangent in the foot's frame) and ``direction`` (in the
    world)."""
    out = []
    for r in radii:
        named = [n for n, e in zip("xyz", np.eye(3)) if abs(float(np.dot(r.body_axis, e))) > 1 - 1e-12]
        out.append({"radius": r.radius if math.isfinite(r.radius) else None, "body": r.body,
                    "axis": named[0] if named else None, "body_axis": list(r.body_axis),
                    "direction": list(r.direction)})
    return out


#: Largest |-v| joint velocity [rad/s, m/s]: the gyroscopic gains keep ~1e-9 relative accuracy.
MAX_VELOCITY = 1e6


def _add_gyroscopic(problem: Problem, qpos: np.ndarray, rec: dict,
                    v: Mapping[str, float | str]) -> None:
    """G_gv, G_gomega per direction (Sec. 8) into a gains record."""
    qvel = {}
    for name, val in v.items():
        joint_id(problem.model, name, arg("v"))
        where = arg("v", name)
        if isinstance(val, str):
            qvel[name] = parse_number(val, where)
        else:
            try:
                qvel[name] = float(val)
            except (TypeError, ValueError):
                raise InputError(f"{where}: {val!r} is not a velocity (a number)") from None
        if not math.isfinite(qvel[name]):
            raise InputError(f"{where}: {val!r} is not a finite velocity")
        if abs(qvel[name]) > MAX_VELOCITY:
            raise InputError(f"{where}: {qvel[name]:g} rad/s is beyond {MAX_VELOCITY:g}: the "
                             "unit velocity step is lost in round-off against it (relative error "
                             "~ 2e-16 x |v|), so the gyroscopic gains would be noise or exactly 0")
    gv, gw = gyroscopic(problem, qpos, qvel)
    scalar = problem.frame.scalar
    for k, name in enumerate(problem.direction_names):
        g = rec["gains"][name]
        g["G_gv"] = json_number(gv[k]) if scalar else json_vector(gv[k])
        g["G_gomega"] = json_number(gw[k]) if scalar else json_vector(gw[k])
    rec["spinning"] = dict(problem.spec.spinning)
    if qvel:
        rec["qvel"] = qvel


#: the grid half of the API, which moved to :mod:`velgain_cli.api_grid` (so that ``velgain
#: gains`` does not import the grid engine): still reachable here (``from velgain_cli.api
#: import map_to_h5``), imported on first use
MOVED = ("AxisSpec", "GridRun", "StreamedMap", "can_stream", "map", "map_to_h5", "parse_gains",
         "sweep", "sweep_path", "sweep_to_text", "zero_crossings", "zero_crossings_series")


def __getattr__(name: str) -> object:
    if name in MOVED:
        from velgain_cli import api_grid

        return getattr(api_grid, name)
    raise AttributeError(f"module 'velgain_cli.api' has no attribute {name!r}")


__all__ = ["GainsResult", "contact_info", "gains", "load"]
