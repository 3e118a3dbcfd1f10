"""``velgain balance``: a controller from Y1, Y2 and a time constant, run on the robot in MuJoCo."""

from __future__ import annotations

import enum
from typing import Annotated, Any, Optional

import typer

from velgain_cli.cli.common import (
    ForceOpt,
    ModelArg,
    OutOpt,
    PlotOpt,
    QOpt,
    SpecOpt,
    assignments,
    begin_outputs,
    bind_inputs,
    command_line,
    fmt,
    load_problem,
    stderr_console,
    stdout_console,
    wrote,
)
from velgain_cli.cli.core import app


class Format(str, enum.Enum):
    table = "table"
    json = "json"


@app.command("balance")
def balance_cmd(
    model: ModelArg = None,
    spec: SpecOpt = None,
    q: QOpt = None,
    *,  # the two required options (keyword-only: no default needed)
    joint: Annotated[str, typer.Option("--joint", "-j", help="The balancing joint J: one of "
                     "the spec's actuated or virtual joints, or best (the best combination of "
                     "the balancing joints at the balanced start, moved together); the others "
                     "are held.")],
    to: Annotated[Optional[str], typer.Option("--to", help="J's target value [rad or m; 'deg' "
                  "suffix for degrees]; J starts at its -q value (default the model's). "
                  "Default: J stays where it starts (a push).")] = None,
    track: Annotated[Optional[str], typer.Option("--track", help="A commanded trajectory of J "
                     "instead of --to: step(T, TO), ramp(T0, T1, TO) [s; rad or m] or a CSV "
                     "file of t,q rows.")] = None,
    preview: Annotated[float, typer.Option("--preview", help="With --track: feed the "
                       "controller the command this far ahead [s] through the reverse-time "
                       "low-pass of the plant (the robot leans before it moves); the run "
                       "without preview is reported beside it.")] = 0.0,
    time_constant: Annotated[Optional[float], typer.Option("--time-constant", "--tau",
                             help="Closed-loop time constant τ [s]: all three poles at -1/τ. "
                             "Default: the toppling time constant T_c.")] = None,
    duration: Annotated[Optional[float], typer.Option("--duration", help="Simulated time [s]. "
                        "Default: 15 τ (capped to what --max-steps allows).")] = None,
    dt: Annotated[Optional[float], typer.Option("--dt", help="Control and record interval [s] "
                  "(at most τ/10; the physics step is finer where the servo needs it). Default: "
                  "1 ms, or duration/20000 for a longer run.")] = None,
    max_steps: Annotated[int, typer.Option("--max-steps", help="Largest number of physics steps "
                         "(samples × substeps) the simulation may take; a longer run is refused "
                         "before it starts.")] = 1_000_000,
    push: Annotated[float, typer.Option("--push", help="Initial angular momentum about the "
                    "contact L0 [N m s] (a disturbance; the joint's swing shows what it costs).")]
    = 0.0,
    schedule: Annotated[bool, typer.Option("--schedule", help="Re-design the gains at every "
                        "step from the current Y1, Y2 (gain scheduling, for large moves).")]
    = False,
    max_speed: Annotated[Optional[float], typer.Option("--max-speed", help="J's speed limit "
                         "[rad/s or m/s] (default: an ideal velocity servo).")] = None,
    tol_com: Annotated[float, typer.Option("--tol-com", help="Largest final CoM offset from "
                       "above the contact [m].")] = 1e-3,
    tol_joint: Annotated[float, typer.Option("--tol-joint", help="Largest final error of J "
                         "[rad or m].")] = 1e-2,
    over: Annotated[Optional[list[str]], typer.Option("--over", help="JOINT=START:STOP:N (once "
                    "or twice): the same push or move at every posture of a 1-D or 2-D grid; "
                    "-o writes the grid (HDF5, the map layout), --plot each number against "
                    "the theory's prediction.")] = None,
    largest_push: Annotated[bool, typer.Option("--largest-push", help="With --over and "
                            "--max-speed: also find at every posture the largest push survived "
                            "under the speed limit (bisection, about ten runs a posture), "
                            "beside the linear bound u_max m g |G_v| T_c^2 / (1 + 3 T_c^2/tau^2)"
                            ".")] = False,
    workers: Annotated[int, typer.Option("--workers", help="With --over: processes sharing "
                       "the grid's runs (forked from this one; the grid is the same as with "
                       "one).")] = 1,
    scheduler: Annotated[Optional[str], typer.Option("--scheduler", help="With --over: run "
                         "the grid's points on a running Dask scheduler's workers: "
                         "tcp://HOST:PORT or its scheduler file (as study).")] = None,
    output: OutOpt = None,
    plot: PlotOpt = None,
    format_: Annotated[Format, typer.Option("--format", "-f", help="table or json.")] = Format.table,
    force: ForceOpt = False,
) -> None:
    """A balance controller from Y1, Y2 and a time constant (IJRR Fig. 12), run in MuJoCo; exit 1
    when the robot falls or does not settle at the target."""
    from velgain_cli.balance import balance
    from velgain_cli.balance.records import balance_record, tracking_record, write_balance_h5
    from velgain_cli.balance.start import check_joint, check_problem
    from velgain_cli.balance.track import parse_track
    from velgain_cli.errors import InputError
    from velgain_cli.problem import joint_value
    from velgain_cli.runtime.progress import progress_bar

    tx = begin_outputs([("-o", output), ("--plot", plot)], model, spec, force)
    problem = load_problem(model, spec)
    bind_inputs(tx, problem)
    check_problem(problem)  # a spec balance cannot run is refused before its options are read
    check_joint(problem, joint)
    m = problem.model
    qpos = problem.configuration(assignments(q))
    command = None
    if track is not None:
        if to is not None:
            raise InputError("--to and --track: give one (--track's last value is the target)")
        command = parse_track(track)
    elif preview:
        raise InputError(f"--preview {preview:g}: previews a --track command; give --track")
    target: float | None = None  # J's start (or the command's end, with --track)
    if to is None:
        pass
    elif joint in problem.actuated_names:
        target = float(joint_value(m, m.joint(joint).id, to, "--to")[0])
    else:  # a virtual joint: its coordinate θ_a
        try:
            target = float(to)
        except ValueError:
            raise InputError(f"--to {to}: a virtual joint's target is a number (its θ_a)") from None
    def one(p: float, progress: Any) -> Any:
        return balance(problem, qpos, joint, target, tau=time_constant, duration=duration, dt=dt,
                       push=push, schedule=schedule, tol_com=tol_com, tol_joint=tol_joint,
                       max_speed=max_speed, progress=progress, track=command, preview=p,
                       max_steps=max_steps)

    if workers != 1 and not over:
        raise InputError(f"--workers {workers}: shares the runs of an --over grid; give --over")
    if scheduler is not None and not over:
        raise InputError(f"--scheduler {scheduler}: runs the points of an --over grid; give "
                         "--over")
    if largest_push and not over:
        raise InputError("--largest-push: searched at every posture of an --over grid; give "
                         "--over")
    if over:
        if command is not None:
            raise InputError("--over and --track: a grid runs a push or a move, not a track")
        _grid(problem, qpos, joint, target, over, tx, output, plot, format_, push=push,
              workers=workers, scheduler=scheduler, largest_push=largest_push,
              tau=time_constant, duration=duration, dt=dt, schedule=schedule, tol_com=tol_com,
              tol_joint=tol_joint, max_speed=max_speed, max_steps=max_steps)
        return
    baseline = None
    with progress_bar(1000 * (2 if command is not None and preview else 1),
                      f"balance {joint}") as tick:
        run = one(preview, tick)
        if command is not None and preview:
            baseline = one(0.0, None if tick is None else lambda k: tick(1000 + k))
    for w in run.warnings:
        stderr_console().print(f"velgain: warning: {w}", markup=False)
    with tx:
        if output is not None:
            with tx.writing("-o") as h5:
                write_balance_h5(h5, run.problem or problem, run, command_line())
        if plot is not None:
            from velgain_cli.plots import balance_figure
            from velgain_cli.plots.balance import tracking_figure

            with tx.writing("--plot") as fig:
                if command is not None:
                    tracking_figure(run.problem or problem,
                                    [r for r in (baseline, run) if r is not None], fig,
                                    plot.suffix.lstrip(".").lower())
                else:
                    balance_figure(run.problem or problem, run, fig,
                                   plot.suffix.lstrip(".").lower())
    rec = balance_record(run.problem or problem, run)
    if command is not None:
        rec["tracking"] = tracking_record(run, baseline)
    if format_ is Format.json:
        from velgain_cli.outputs import strict as strict_json

        typer.echo(strict_json.dumps(rec, indent=2))
    else:
        _table(run.problem or problem, rec)
        if command is not None:
            _tracking_table(rec["tracking"])
        wrote(stdout_console(), [("HDF5", output), ("figure", plot)])
    if not run.balanced:
        raise typer.Exit(code=1)


def _table(problem: Any, rec: dict) -> None:
    from velgain_cli.cli.plain import Table

    con = stdout_console()
    d, o = rec["design"], rec["outcome"]
    from velgain_cli.model import joint_kind

    def mujoco_id(model: Any, name: str) -> int:
        import mujoco

        return int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name))

    m = problem.model
    jid = mujoco_id(m, rec["joint"])
    unit = "rad" if jid < 0 or joint_kind(m, jid) == "hinge" else "m"
    start = rec["start"]
    con.parts((problem.loaded.path.name, "bold"), f"  balancing joint {rec['joint']}: "
              f"{start:.6g} → {rec['target']:.6g} {unit}  passive {rec['passive']}  "
              f"push L0 = {rec['push']:.6g} N m s{'  (gain scheduling)' if rec['schedule'] else ''}")
    if rec.get("combination"):
        con.print(f"{rec['joint']} moves " + ", ".join(f"{j} {c:+.6g}" for j, c in
                                                     rec["combination"].items())
                  + " together (sign-normalised joint motions)", markup=False)
    t = Table(title="design (Eq. 46 plant, all poles at -1/τ)")
    for c in ("quantity", "value", "unit"):
        t.add_column(c, justify="right" if c == "value" else "left")
    poles = ", ".join(f"{p['re']:.5g}" + (f"{p['im']:+.1e}j" if abs(p["im"]) > 0 else "")
                      for p in d["poles"])
    for name, v, u in (("T_c", d["T_c"], "s"), ("τ", d["tau"], "s"), ("G_v", d["G_v"], "m/rad"),
                       ("Y1", d["Y1"], "rad/(N m s²)"), ("Y2", d["Y2"], "rad/(N m)"),
                       ("k_q", d["gains"]["k_q"], "1/s"),
                       ("k_L", d["gains"]["k_L"], "rad/(N m s²)"),
                       ("k_Ldot", d["gains"]["k_Ldot"], "rad/(N m s)")):
        t.add_row(name, fmt(v), u)
    t.add_row("poles", poles, "1/s")
    con.print(t)
    con.print(f"gains in {rec['coordinate']['meaning']}", markup=False)
    con.print(f"contact in the simulation: {rec['contact_model']}", markup=False)
    t = Table(title="outcome (MuJoCo, nonlinear)")
    for c in ("quantity", "value", "unit"):
        t.add_column(c, justify="right" if c == "value" else "left")
    for name, v, u in (("settling time", o["settling_time"], "s"),
                       ("final CoM offset", o["final_com_offset"], "m"),
                       ("final joint error", o["final_joint_error"], unit),
                       ("largest lean", o["largest_lean"], "rad"),
                       ("largest CoM offset", o["largest_com_offset"], "m"),
                       (f"swing of {rec['passive']} (passive)", o["passive_swing"], "rad"),
                       (f"swing of {rec['joint']}", o["joint_swing"], unit),
                       (f"peak speed of {rec['joint']}", o["peak_command"], f"{unit}/s")):
        t.add_row(name, fmt(v), u)
    con.print(t)
    if o["balanced"]:
        con.print(f"[green]balanced at the target[/] (CoM within {o['tol_com']:g} m, joint within "
                  f"{o['tol_joint']:g} {unit}, for the last {o['duration'] - o['settling_time']:.3g} s)")
    else:
        con.parts(("NOT balanced:", "red"), f" {o['reason']}")


def _tracking_table(tr: dict) -> None:
    from velgain_cli.cli.plain import Table

    t = Table(title=f"tracking {tr['command']} (MuJoCo)")
    for c in ("run", "max error", "RMS error", "peak lean [rad]", "peak speed"):
        t.add_column(c, justify="left" if c == "run" else "right")
    for key, label in (("without_preview", "no preview"), ("with_preview",
                                                            f"preview {tr['preview']:g} s")):
        r = tr.get(key)
        if r is not None:
            t.add_row(label, fmt(r["error_max"]), fmt(r["error_rms"]), fmt(r["largest_lean"]),
                      fmt(r["peak_speed"]))
    stdout_console().print(t)


def _grid(problem: Any, qpos: Any, joint: str, target: float | None, over: list[str], tx: Any,
          output: Any, plot: Any, format_: Format, **options: Any) -> None:
    """``balance --over``: the grid of runs, its HDF5 file, figure and summary."""
    from velgain_cli.balance.over import balance_over
    from velgain_cli.balance.records import grid_record, write_balance_grid_h5
    from velgain_cli.runtime.progress import progress_bar

    with progress_bar(1000, f"balance {joint} over the grid") as tick:
        grid = balance_over(problem, qpos, joint, over, target, progress=tick, **options)
    with tx:
        if output is not None:
            with tx.writing("-o") as h5:
                write_balance_grid_h5(h5, problem, grid, command_line())
        if plot is not None:
            from velgain_cli.plots.balance import grid_figure

            with tx.writing("--plot") as fig:
                grid_figure(problem, grid, fig, plot.suffix.lstrip(".").lower())
    rec = grid_record(grid)
    if format_ is Format.json:
        from velgain_cli.outputs import strict as strict_json

        typer.echo(strict_json.dumps(rec, indent=2))
    else:
        from velgain_cli.cli.plain import Table

        con = stdout_console()
        con.print(f"{problem.loaded.path.name}: {joint} balancing at {rec['points']} postures, "
                  f"push L0 = {grid.push:g} N m s: {rec['balanced']} balanced, {rec['fell']} "
                  "fell", markup=False)
        t = Table(title="measured (MuJoCo) against the linear prediction, where balanced")
        for c in ("quantity", "correlation r", "max |measured/predicted - 1|"):
            t.add_column(c, justify="left" if c == "quantity" else "right")
        for name in ("peak_speed", "excursion", "settling_time"):
            t.add_row(name.replace("_", " "), fmt(rec[name]["correlation"]),
                      fmt(rec[name]["max_relative_deviation"]))
        con.print(t)
        lp = rec.get("largest_push")
        if lp is not None:
            r = lp["ratio_to_predicted"]
            con.print(f"largest push survived under the speed limit: {fmt(lp['min'])} to "
                      f"{fmt(lp['max'])} N m s, {fmt(r['min'])} to {fmt(r['max'])} times the "
                      f"linear bound (correlation {fmt(lp['correlation'])})", markup=False)
        wrote(con, [("HDF5", output), ("figure", plot)])
    if rec["balanced"] < rec["points"]:
        raise typer.Exit(code=1)
