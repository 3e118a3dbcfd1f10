"""The same push or move at every point of a 1-D or 2-D grid of postures (``balance --over``),
against the linear theory's prediction from the gains.

At each point the axes' joints are set in the start configuration, the run is
:func:`~velgain_cli.balance.balance` (designed at that point's balanced start), and the
prediction is the linear closed loop of Eq. 46 from the same design
(:meth:`~velgain_cli.balance.BalanceRun.linear_prediction`): for a push L0 with τ = T_c the peak
joint speed is |u(0)| = |k_L L0| = 4 |L0| / (m g |G_v| T_c²) (in general (1 + 3 T_c²/τ²) |L0| /
(m g |G_v| T_c²)) and the excursion 1.47 |L0| / (m g |G_v| T_c). "Peak speed" is the peak of the
velocity command u, the joint speed of the ideal velocity servo the theory assumes;
``peak_servo_speed`` is the joint's speed in MuJoCo (from the recorded positions), which the
critically damped servo overshoots by up to ~10 % for a sudden command.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from velgain_cli.arguments import arg
from velgain_cli.balance.simulate import BalanceRun, balance
from velgain_cli.balance.start import BEST, for_balance
from velgain_cli.design.backend import Backend, ProblemKey, problem_for, remember_problem
from velgain_cli.errors import CannotBalance, InputError
from velgain_cli.grid.axes import Axis, AxisSpec, parse_axis
from velgain_cli.grid.limits import warn_limits
from velgain_cli.problem import Problem
from velgain_cli.runtime.signals import checkpoint

#: name → (unit, with ``{a}`` J's unit; meaning) of a grid's fields.
FIELDS: dict[str, tuple[str, str]] = {
    "peak_speed": ("{a}/s", "max |u|: the commanded joint speed (an ideal velocity servo)"),
    "peak_servo_speed": ("{a}/s", "max |dq/dt| of J in MuJoCo (the servo's response)"),
    "excursion": ("{a}", "max - min of J over the run"),
    "settling_time": ("s", "until it stays within tolerance (NaN: never)"),
    "balanced": ("-", "1: ended balanced at the target"),
    "fell": ("-", "1: the lean passed 75 deg"),
    "predicted_peak_speed": ("{a}/s", "max |u| of the linear closed loop (Eq. 46)"),
    "predicted_excursion": ("{a}", "max - min of J in the linear closed loop"),
    "predicted_settling_time": ("s", "settling time of the linear closed loop"),
    "G_v": ("m/{a}", "balance velocity gain at the balanced start"),
    "T_c": ("s", "toppling time constant at the balanced start"),
    "tau": ("s", "closed-loop time constant"),
}


#: Fields of ``largest_push=True`` (a speed limit given): name → (unit, meaning).
PUSH_FIELDS: dict[str, tuple[str, str]] = {
    "largest_push": ("N m s", "the largest push L0 (of --push's sign) after which the robot "
                     "still ends balanced at the target, under the speed limit (bisection to 0.5 %)"),
    "predicted_largest_push": ("N m s", "the largest push whose command stays within the speed "
                               "limit in the linear closed loop: u_max m g |G_v| T_c^2 / "
                               "(1 + 3 T_c^2/tau^2)"),
}
#: ``--joint best``: the fields ``combination:<joint>`` hold each point's coefficients (of the
#: sign-normalised joint motions), written as one dataset ``/balance/combination``
COMBINATION = "combination:"
#: relative width of the bracket the bisection of the largest push stops at
PUSH_TOL = 0.005
#: doublings of the first bracket's top before giving up (the robot survives every push
#: up to 2^PUSH_DOUBLINGS times the predicted one: reported as that bound, a lower bound)
PUSH_DOUBLINGS = 6
#: at most this many bisection steps (from 2× the bound down to 0.5 % of it: about 9)
PUSH_STEPS = 16


@dataclass(frozen=True)
class BalanceGrid:
    """The runs of a grid: ``fields`` name → array shaped by the axes (NaN where J cannot
    balance the robot, ``reasons`` says why)."""

    joint: str
    unit: str
    push: float
    target: float | None
    axes: tuple[Axis, ...]
    fields: dict[str, np.ndarray]
    reasons: dict[tuple[int, ...], str]

    def correlation(self, name: str) -> float:
        """Pearson r of ``name`` and ``predicted_<name>`` over the balanced points (the largest
        push: over the points where one was found, whatever ``--push`` did there; NaN with
        fewer than 3)."""
        ok = np.isfinite(self.fields[name]) if name == "largest_push" else \
            self.fields["balanced"] == 1
        a, b = self.fields[name][ok], self.fields[f"predicted_{name}"][ok]
        ok2 = np.isfinite(a) & np.isfinite(b)
        if ok2.sum() < 3 or np.ptp(a[ok2]) == 0 or np.ptp(b[ok2]) == 0:
            return math.nan
        return float(np.corrcoef(a[ok2], b[ok2])[0, 1])


def _settling(t: np.ndarray, cx: np.ndarray, qa: np.ndarray, target: float, tol_com: float,
              tol_joint: float) -> float:
    inside = (np.abs(cx) <= tol_com) & (np.abs(qa - target) <= tol_joint)
    out = np.flatnonzero(~inside)
    k = 0 if not len(out) else int(out[-1]) + 1
    return float(t[k]) if k < len(t) else math.nan


def _largest_push(problem: Problem, q: np.ndarray, joint: str, target: float | None,
                  push: float, u_max: float, run: BalanceRun, options: dict
                  ) -> dict[str, float]:
    """:data:`PUSH_FIELDS` at ``q``: the prediction from ``run``'s design, then the largest
    |L0| (of ``push``'s sign) that still ends balanced, bracketed from the prediction up (by
    doublings) and bisected to :data:`PUSH_TOL`."""
    d = run.design
    pred = abs(u_max) * d.mass * d.g * abs(d.G_v) * d.T_c ** 2 / (1 + 3 * d.T_c ** 2 / d.tau ** 2)
    sign = -1.0 if push < 0 else 1.0

    def survives(L: float) -> bool:
        try:
            return balance(problem, q, joint, target, push=sign * L, **options).balanced
        except CannotBalance:
            return False

    if not (math.isfinite(pred) and pred > 0):
        return {"largest_push": math.nan, "predicted_largest_push": math.nan}
    if not (run.balanced if push == 0.0 else survives(0.0)):  # the move alone fails: no push
        return {"largest_push": math.nan, "predicted_largest_push": pred}
    lo, hi = 0.0, 2.0 * pred
    for _ in range(PUSH_DOUBLINGS):
        if not survives(hi):
            break
        lo, hi = hi, 2.0 * hi
    else:  # survived every push tried: a lower bound
        return {"largest_push": lo, "predicted_largest_push": pred}
    for _ in range(PUSH_STEPS):  # to PUSH_TOL, or down to PUSH_TOL of the bound (then 0)
        if hi - lo <= PUSH_TOL * hi or hi < PUSH_TOL * pred:
            break
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if survives(mid) else (lo, mid)
    return {"largest_push": lo, "predicted_largest_push": pred}


def point_fields(run: BalanceRun) -> dict[str, float]:
    """One grid point's measured and predicted numbers."""
    d = run.design
    lin = run.linear_prediction()
    cx = -lin["L_dot"] / (d.mass * d.g)
    return {
        "peak_speed": run.peak_command,
        "peak_servo_speed": float(np.max(np.abs(np.diff(run.q_a)))) / run.dt
        if len(run.t) > 1 else math.nan,
        "excursion": run.joint_swing, "settling_time": run.settling_time,
        "balanced": float(run.balanced), "fell": float(run.fell),
        "predicted_peak_speed": float(np.max(np.abs(lin["u"]))),
        "predicted_excursion": float(np.ptp(lin["q_a"])),
        "predicted_settling_time": _settling(run.t, cx, lin["q_a"], run.target, run.tol_com,
                                             run.tol_joint),
        "G_v": d.G_v, "T_c": d.T_c, "tau": d.tau,
    }


@dataclass(frozen=True)
class GridJob:
    """What every point of a grid runs, picklable for a worker process: the balancing joint,
    the target, the push, the other keywords of ``balance`` and the grid (the qpos columns the
    axes set, their values, the start configuration)."""

    joint: str
    target: float | None
    push: float
    largest_push: bool
    options: tuple[tuple[str, Any], ...]
    base: tuple[float, ...]
    cols: tuple[int, ...]
    values: tuple[tuple[float, ...], ...]
    names: tuple[str, ...]

    def points(self) -> list[tuple[int, ...]]:
        return list(np.ndindex(*(len(v) for v in self.values)))


def _point(problem: Problem, job: GridJob, idx: tuple[int, ...]) -> tuple[list[float], str]:
    """One point's numbers (in ``job.names`` order) and why it did not balance ("" if it did);
    ``problem`` is one :func:`for_balance` returned."""
    q = np.array(job.base, float)
    for c, vals, j in zip(job.cols, job.values, idx):
        q[c] = vals[j]
    options = dict(job.options)
    try:
        run = balance(problem, q, job.joint, job.target, push=job.push, **options)
    except CannotBalance as e:
        return [0.0 if k in ("balanced", "fell") else math.nan for k in job.names], str(e)
    f = point_fields(run)
    comb = run.combination or {}
    for n in job.names:  # best: the combination chosen at this point
        if n.startswith(COMBINATION):
            f[n] = comb.get(n[len(COMBINATION):], 0.0)
    u_max = options.get("max_speed")
    if job.largest_push and u_max is not None:
        f.update(_largest_push(problem, q, job.joint, job.target, job.push, float(u_max), run,
                               options))
    return [f[k] for k in job.names], "" if run.balanced else run.reason


#: problems of grid_points, for_balance applied (a worker runs many batches of one grid)
_FOR_BALANCE: dict[ProblemKey, Problem] = {}


def grid_points(key: ProblemKey, job: GridJob, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A backend task (:class:`~velgain_cli.design.backend.Backend`): the points ``rows`` (their
    positions in the grid's C order) of ``job``, as (numbers (n, F), reasons (n,))."""
    problem = _FOR_BALANCE.get(key)
    if problem is None:
        while len(_FOR_BALANCE) >= 4:  # a long-lived worker serves many grids
            _FOR_BALANCE.pop(next(iter(_FOR_BALANCE)))
        problem = _FOR_BALANCE.setdefault(key, for_balance(problem_for(key)))
    points = job.points()
    out = [_point(problem, job, points[int(k)]) for k in rows]
    return np.array([v for v, _ in out], float), np.array([w for _, w in out], str)


def balance_over(problem: Problem, qpos: np.ndarray, joint: str, over: Sequence[AxisSpec],
                 target: float | None = None, push: float = 0.0,
                 progress: Callable[[int], None] | None = None, workers: int = 1,
                 scheduler: str | None = None, largest_push: bool = False,
                 **options: Any) -> BalanceGrid:
    """:func:`~velgain_cli.balance.balance` at every point of the grid ``over`` (one or two
    ``"JOINT=START:STOP:N"`` or ``(joint, values)``), the other joints at ``qpos`` (nq,).

    Args:
        target: J's target [rad or m] (None: where J starts at each point).
        push: L0 [N m s]; options: further keywords of ``balance`` (tau, duration, dt, ...).
        progress: called with the permille of the points done.
        workers, scheduler: where the points run, as for ``study``
            (:class:`~velgain_cli.design.backend.Backend`): ``workers`` processes forked from
            this one, or the workers of the running Dask scheduler at ``scheduler``; each takes
            the next point as it finishes one, and the grid is the same as in one process.
        largest_push: also find, at every point, the largest push survived under the speed
            limit (``max_speed`` in ``options``, required): :data:`PUSH_FIELDS`, by bisection
            (about ten runs a point).
    """
    backend = Backend(workers, scheduler,
                      words=("running the grid's balance simulations",
                             "the grid was not finished; nothing was written"))
    original = problem
    problem = for_balance(problem)
    u_max = options.get("max_speed")
    if largest_push and u_max is None:
        raise InputError(f"{arg('largest_push')}: the largest push survived is set by a speed "
                         f"limit; give {arg('max_speed')}")
    if not 1 <= len(over) <= 2:
        raise InputError(f"{arg('over')}: give one or two axes, got {len(over)}")
    axes = tuple(parse_axis(problem, s, arg("over")) for s in over)
    m = problem.model
    for ax in axes:
        if ax.kind != "joint":
            raise InputError(f"{arg('over')} {ax.name}: an axis of balance runs is a joint (a "
                             "posture), not a model parameter")
    passive = problem.mapping.names[int(problem.mapping.passive[0])]
    for ax in axes:
        if ax.name == passive:
            raise InputError(f"{arg('over')} {ax.name}: the passive joint is solved at every "
                             f"point (the balanced start); give a posture joint "
                             f"({', '.join(problem.actuated_names)})")
    if len(axes) == 2 and axes[0].name == axes[1].name:
        raise InputError(f"{arg('over')} {axes[0].name}: the same joint twice")
    warn_limits(m, np.asarray(qpos, float), axes, "balance grid axis")
    names = tuple(FIELDS) + (tuple(PUSH_FIELDS) if largest_push else ())
    if joint == BEST and BEST not in problem.direction_names:  # chosen again at every point
        names += tuple(COMBINATION + n for n in problem.actuated_names)
    job = GridJob(joint, target, push, largest_push, tuple(sorted(options.items())),
                  tuple(float(x) for x in np.asarray(qpos, float)),
                  tuple(int(m.jnt_qposadr[m.joint(ax.name).id]) for ax in axes),
                  tuple(tuple(float(v) for v in ax.values) for ax in axes), names)
    shape = tuple(len(ax.values) for ax in axes)
    fields = {k: np.full(shape, np.nan) for k in names}
    reasons: dict[tuple[int, ...], str] = {}
    slide = joint in problem.actuated_names and m.jnt_type[m.joint(joint).id] == 2  # mjJNT_SLIDE
    unit = "m" if slide else "rad"
    points = job.points()

    def put(k: int, vals: Sequence[float], why: str) -> None:
        idx = points[k]
        for name, v in zip(names, vals):
            fields[name][idx] = v
        if why:
            reasons[idx] = why

    n = len(points)
    if backend.local or n == 1:
        for k, idx in enumerate(points):
            put(k, *_point(problem, job, idx))
            if progress is not None:
                progress(round(1000 * (k + 1) / n))
    else:
        key = ProblemKey.of(original)
        remember_problem(key, original)  # forked workers inherit it
        while len(_FOR_BALANCE) >= 4:
            _FOR_BALANCE.pop(next(iter(_FOR_BALANCE)))
        _FOR_BALANCE[key] = problem
        done = 0

        def stop() -> bool:
            checkpoint()  # a signal ends the run (the batches still running are cancelled)
            return False

        with backend:
            backend.check_workers(key, problem_for)
            for k, vals, why in backend.run(key, job, [(k, np.array([k])) for k in range(n)],
                                            stop, task=grid_points):
                put(k, vals[0], str(why[0]))
                done += 1
                if progress is not None:
                    progress(round(1000 * done / n))
    return BalanceGrid(joint, unit, push, target, axes, fields, reasons)


__all__ = ["COMBINATION", "FIELDS", "PUSH_FIELDS", "BalanceGrid", "GridJob", "balance_over", "grid_points",
           "point_fields"]
