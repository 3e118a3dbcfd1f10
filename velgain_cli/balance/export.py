"""Controller gains to deploy (``velgain controller``): the Eq. 46 plant, the gains and the
closed-loop poles of one balancing direction, optionally scheduled over a posture joint, each
entry validated by a closed-loop run in MuJoCo.

**One entry** is what :func:`~velgain_cli.balance.balance` designs at the balanced start
(:func:`~velgain_cli.balance.start.balanced_configuration`, then
:func:`~velgain_cli.balance.plant.design_plant` and
:func:`~velgain_cli.balance.control.make_controller`): the plant numbers Y1, Y2, T_c, G_v, H_pp,
H_pa, c_z, the gains K = (k_q, k_L, k_Ldot) of u = −k_q (θ_a − r) − k_L L − k_Ldot L̇ and the
poles. The gains act on the sign-normalised θ_a (θ_a = sign · q(J), :mod:`velgain_cli.signs`),
L about the contact along n, L̇ = −m g c_x. **Validation**: a closed-loop run at the entry's
posture — J moved by :data:`VALIDATION_MOVE` (away from a joint limit it would cross), the
design of that run must be the entry's (it is the same computation) and its verdict
(balanced, settling time, reason) goes into the file.

**A schedule** (``schedule=(joint, values)``): one entry per value of a posture joint (any
hinge or slide of the model but the passive one, J itself included), the other joints at the
start configuration, each designed and validated at its own balanced posture.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from velgain_cli.arguments import arg
from velgain_cli.balance.control import Controller
from velgain_cli.balance.plant import coordinate, direction_index
from velgain_cli.balance.simulate import BalanceRun, balance
from velgain_cli.balance.start import check_joint, for_balance, with_best
from velgain_cli.errors import InputError
from velgain_cli.grid.axes import AxisSpec, parse_axis
from velgain_cli.grid.limits import warn_limits
from velgain_cli.model import joint_kind
from velgain_cli.outputs.records import joint_values, json_number
from velgain_cli.problem import Problem
from velgain_cli.version import __version__

#: The validation run's move of J [rad, or m for a slide]: small, so the linear design applies.
VALIDATION_MOVE = {"rad": 0.05, "m": 0.01}


@dataclass(frozen=True)
class Entry:
    """One designed and validated controller.

    Attributes:
        posture: the schedule joint's value [rad or m] (NaN without a schedule).
        q_start: (nq,) the balanced start the design is at.
        design: the :class:`~velgain_cli.balance.control.Controller`.
        run: the validation run (its design is ``design``).
        move: J's move in the validation run [rad or m].
    """

    posture: float
    q_start: np.ndarray
    design: Controller
    run: BalanceRun
    move: float


@dataclass(frozen=True)
class ControllerExport:
    """What ``velgain controller`` writes: the entries and what they mean."""

    problem: Problem
    joint: str
    unit: str
    schedule: str | None
    schedule_unit: str
    entries: tuple[Entry, ...]

    @property
    def validated(self) -> bool:
        """Every entry's validation run ended balanced."""
        return all(e.run.balanced for e in self.entries)


def _unit(problem: Problem, joint: str) -> str:
    m = problem.model
    if joint in problem.actuated_names and joint_kind(m, m.joint(joint).id) == "slide":
        return "m"
    return "rad"


def _move(problem: Problem, joint: str, q: np.ndarray, unit: str) -> float:
    """+VALIDATION_MOVE, or − where + would cross J's limit."""
    step = VALIDATION_MOVE[unit]
    m = problem.model
    if joint not in problem.actuated_names:
        return step
    jid = m.joint(joint).id
    v = float(q[m.jnt_qposadr[jid]])
    if m.jnt_limited[jid] and v + step > m.jnt_range[jid][1]:
        return -step
    return step


def controller_export(problem: Problem, qpos: np.ndarray, joint: str, tau: float | None = None,
                      schedule: AxisSpec | None = None, dt: float = 1e-3,
                      progress: Callable[[int], None] | None = None) -> ControllerExport:
    """Design (and validate) the controller of direction ``joint`` at ``qpos`` (nq,), or at every
    value of ``schedule`` (``"JOINT=START:STOP:N"`` or ``(joint, values)``).

    Args:
        tau: closed-loop time constant [s]; default each entry's T_c.
        dt: the validation runs' control interval [s].
        progress: called with the permille of the entries done.

    Raises:
        CannotBalance: J cannot balance the robot at a posture (G_v = 0 there).
        InputError, UnknownName: a contact balance cannot handle, a bad joint or schedule.
    """
    problem = for_balance(problem)
    check_joint(problem, joint)
    base = np.asarray(qpos, float)
    unit = _unit(problem, joint)
    name, unit_s, postures = None, "", [(math.nan, base)]
    if schedule is not None:
        ax = parse_axis(problem, schedule, arg("schedule"))
        passive = problem.mapping.names[int(problem.mapping.passive[0])]
        if ax.kind != "joint" or ax.name == passive:
            raise InputError(f"{arg('schedule')} {ax.name}: a schedule is over a posture joint "
                             f"(one of {', '.join(problem.actuated_names)}), not "
                             + ("the passive joint" if ax.name == passive else "a model parameter"))
        m = problem.model
        warn_limits(m, base, (ax,), "controller schedule")
        col = int(m.jnt_qposadr[m.joint(ax.name).id])
        name, unit_s, postures = ax.name, ax.units, []
        for v in ax.values:
            q = base.copy()
            q[col] = v
            postures.append((float(v), q))
    entries = []
    for i, (v, q) in enumerate(postures):
        pb = with_best(problem, q, joint)  # best: the combination at this entry's start
        start = _joint_start(pb, joint, q)
        mv = _move(pb, joint, q, unit)
        run = balance(pb, q, joint, start + mv, tau=tau, dt=dt)
        entries.append(Entry(v, run.q_start, run.design, run, mv))
        if progress is not None:
            progress(round(1000 * (i + 1) / len(postures)))
    return ControllerExport(problem, joint, unit, name, unit_s, tuple(entries))


def _joint_start(problem: Problem, joint: str, q: np.ndarray) -> float:
    """J's value at ``q`` in the user's units (a joint's q, a virtual joint's θ_a)."""
    m = problem.model
    if joint in problem.actuated_names:
        return float(q[m.jnt_qposadr[m.joint(joint).id]])
    return coordinate(problem, direction_index(problem, joint), q)


#: The units of a record's numbers; ``{a}`` is θ_a's unit (rad, or m for a slide).
UNITS = {
    "T_c": "s", "tau": "s", "Y1": "{a}/(N m s^2)", "Y2": "{a}/(N m)", "G_v": "m/{a}",
    "H_pp": "kg m^2", "H_pa": "kg m^2/{a}", "c_z": "m", "c_x": "m", "total_mass": "kg",
    "g": "m/s^2", "k_q": "1/s", "k_L": "{a}/(N m s^2)", "k_Ldot": "{a}/(N m s)", "poles": "1/s",
}


def controller_record(export: ControllerExport, command: str = "") -> dict:
    """The JSON/YAML object of a :class:`ControllerExport` (strict JSON: undefined values are
    null)."""
    p, a = export.problem, export.unit
    first = export.entries[0].run
    sign = first.sign
    if export.joint in p.actuated_names:
        theta = f"theta_a = {sign:+g} * q({export.joint}) [{a}]"
    else:
        theta = f"theta_a = the virtual joint {export.joint}'s coordinate [{a}]"
    entries = []
    for e in export.entries:
        d, pl, r = e.design, e.design.plant, e.run
        entries.append({
            "posture": None if export.schedule is None else {export.schedule: e.posture},
            "combination": r.combination,
            "joint_rates": r.joint_rates,
            "q_start": joint_values(p, e.q_start),
            "plant": {"Y1": pl.Y1, "Y2": pl.Y2, "T_c": pl.T_c, "G_v": pl.G_v, "H_pp": pl.H_pp,
                      "H_pa": pl.H_pa, "c_z": pl.c_z, "c_x": pl.c_x, "total_mass": d.mass,
                      "g": d.g},
            "tau": d.tau,
            "gains": dict(zip(("k_q", "k_L", "k_Ldot"), (float(k) for k in d.gains))),
            "poles": [{"re": float(z.real), "im": float(z.imag)} for z in d.poles],
            "validation": {
                "balanced": r.balanced, "reason": r.reason, "move": e.move,
                "target": r.target, "duration": float(r.t[-1]),
                "settling_time": json_number(r.settling_time),
                "final_com_offset": r.final_com_offset,
                "final_joint_error": r.final_joint_error, "largest_lean": r.largest_lean,
                "peak_command": r.peak_command, "contact_model": r.contact_model,
            },
        })
    return {
        "velgain_version": __version__,
        "model": str(p.loaded.path), "model_sha256": p.loaded.sha256, "command": command,
        "joint": export.joint, "passive": first.passive,
        "coordinate": {
            "balancing": export.joint, "sign": sign, "passive": first.passive,
            "n": [float(x) for x in p.frame.n],
            "meaning": f"{theta} (sign-normalised: a unit step turns the side farther from the "
                       "contact positively about n); L [N m s] the angular momentum about the "
                       "contact along n; L_dot = -total_mass * g * c_x [N m]; u = "
                       f"d(theta_a)/dt [{a}/s]"},
        "control_law": "u = -(k_q * (theta_a - r) + k_L * L + k_Ldot * L_dot), r the target "
                       "of theta_a; all poles of the linear closed loop at -1/tau",
        "units": {k: v.format(a=a) for k, v in UNITS.items()},
        "schedule": None if export.schedule is None else {
            "parameter": export.schedule, "units": export.schedule_unit,
            "values": [e.posture for e in export.entries]},
        "validated": export.validated,
        "entries": entries,
    }


__all__ = ["VALIDATION_MOVE", "ControllerExport", "Entry", "controller_export",
           "controller_record"]
