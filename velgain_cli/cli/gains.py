"""``velgain gains``: all gains at one configuration, or one row per stdin row (``-q -``)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any, Optional

import typer

from velgain_cli.cli.common import (
    BalancedOpt,
    ForceOpt,
    Format,
    LevelOpt,
    Method,
    ModelArg,
    QOpt,
    SortKey,
    SpecOpt,
    assignments,
    begin_outputs,
    bind_inputs,
    fmt,
    load_problem,
    stance_line,
    stdout_console,
    wrote,
)
from velgain_cli.cli.core import app
from velgain_cli.errors import InputError


@app.command()
def gains(
    model: ModelArg = None,
    spec: SpecOpt = None,
    q: QOpt = None,
    level: LevelOpt = False,
    balanced: BalancedOpt = False,
    format_: Annotated[Format, typer.Option("--format", "-f", help="Output format.")] = Format.table,
    method: Annotated[Method, typer.Option(help="Calculation method: CoM Jacobian (Eq. 22), "
                      "direct (Eq. 20) or augmented inertia (Eqs. 23-24).")] = Method.jacobian,
    v: Annotated[Optional[list[str]], typer.Option("-v", "--v", help="Joint velocity before the "
                 "impulse NAME=VALUE [rad/s] (gyroscopic gains; default 0).")] = None,
    plot: Annotated[Optional[Path], typer.Option("--plot", help="Figure: for spatial robots the "
                    "achievable CoM velocity steps (IJRR Fig. 6: inf-norm zonotope, 2-norm "
                    "ellipse, G_min marked); planar: the gains per direction.")] = None,
    sort: Annotated[SortKey, typer.Option("--sort", help="Order of the table's rows: by "
                    "|G_omega| (largest first), by |G_v|, by name, or the file's order (JSON and "
                    "CSV keep file order; JSON gives each direction's rank by |G_omega|).")]
    = SortKey.G_omega,
    force: ForceOpt = False,
) -> None:
    """All gains at one configuration, or one row per stdin row with '-q -'."""
    from velgain_cli import api

    if q == ["-"]:
        if plot is not None:
            raise InputError("--plot: not with '-q -' (one figure per configuration)")
        return _stream(model, spec, format_, method, level, balanced)
    tx = begin_outputs([("--plot", plot)], model, spec, force)
    problem = load_problem(model, spec, level=level, balanced=balanced)
    bind_inputs(tx, problem)
    res = api.gains(problem, assignments(q), method=method.value, v=assignments(v, "-v") or None)
    with tx:
        if plot is not None:
            from velgain_cli.plots import velocity_set_figure

            with tx.writing("--plot") as tmp:
                velocity_set_figure(problem, res.to_dict(), tmp)
    if format_ is Format.json:
        from velgain_cli.outputs import strict as strict_json

        typer.echo(strict_json.dumps(res.to_dict(), indent=2))
    elif format_ is Format.csv:
        from velgain_cli.outputs.text import write_csv

        write_csv(sys.stdout, problem, res.evaluation)
    else:
        _table(problem, res.to_dict(), sort.value)
        wrote(stdout_console(), [("figure", plot)])


def _stream(model: str | None, spec: Any, format_: Format, method: Method, level: bool,
            balanced: bool) -> None:
    from velgain_cli.outputs.text import stream_gains
    from velgain_cli.runtime.textio import stdin_closed

    if spec is not None and str(spec) == "-":
        raise InputError("-s -: not with '-q -' (both would read standard input)")
    if stdin_closed():
        raise InputError("-q -: standard input is closed; pipe the configurations into velgain "
                         "as CSV (a header of joint names, one row per configuration: ... -q - < "
                         "FILE.csv) or give the joint values as -q NAME=VALUE")
    problem = load_problem(model, spec, level=level, balanced=balanced)
    stream_gains(problem, sys.stdin, sys.stdout, format_.value, method.value)


def _table(problem: Any, rec: dict, sort: str = "G_omega") -> None:
    from velgain_cli.cli.plain import Table
    from velgain_cli.names import SHORT_UNITS
    from velgain_cli.outputs.ranking import magnitude, order
    from velgain_cli.signs import summary as sign_summary

    con = stdout_console()
    con.parts((problem.loaded.path.name, "bold"), f"  analysis: {rec['analysis']}  contact: "
              f"{', '.join(problem.contact_joints)}  total mass: {rec['total_mass']:.6g} kg")
    con.print(f"CoM {fmt(rec['com'])} m   c (from contact) {fmt(rec['c'])} m"
              + (f"   T_c {fmt(rec['T_c'])}{' s' if rec['T_c'] is not None else ''}"
                 if "T_c" in rec else ""))
    how = {"G_omega": "by |G_omega|, largest first", "G_v": "by |G_v|, largest first",
           "name": "by name", "file": "in file order"}[sort]
    t = Table(title=f"balance velocity gains (per unit step of each joint velocity; {how})")
    t.add_column("rank", justify="right")
    t.add_column("joint")
    scalar = problem.frame.scalar
    cols = ["G_omega", "G_v", "G_m", "G_o"] + (["Y1", "Y2"] if scalar else [])
    if "spinning" in rec:
        cols += ["G_gomega", "G_gv"]
    if not scalar:  # vectors: their lengths first, so the table ranks at a glance
        t.add_column("|G_omega| [-]", justify="right")
        t.add_column("|G_v| [m]", justify="right")
    for c in cols:
        t.add_column(f"{c} {SHORT_UNITS.get(c, '')}".strip(), justify="right")
    gains = rec["gains"]
    for name in order(gains, sort):
        g = gains[name]
        norms = [] if scalar else [fmt(_defined(magnitude(g[c]))) for c in ("G_omega", "G_v")]
        rank = g.get("rank")
        t.add_row("-" if rank is None else str(rank), name, *norms, *(fmt(g[c]) for c in cols))
    con.print(t)
    best = _best_single(problem, gains)
    if best:
        con.print(best, markup=False)
    gvd = rec.get("G_v_direction")
    if gvd is not None:
        if problem.frame.scalar:
            con.print(f"G_v along x̂ = up × n = {fmt(gvd)}; gains per unit rotation about n = "
                      f"{fmt(list(problem.frame.n))} (per unit translation along x̂ for slides)",
                      markup=False)
        else:
            con.print(f"G_v components along e1 = {fmt(gvd[0])}, e2 = {fmt(gvd[1])}", markup=False)
    line = sign_summary(problem.actuated_names, problem.signs)
    if line:
        con.print(line, markup=False)
    if "best" in rec:
        b = rec["best"]
        comb = ", ".join(f"{k}: {v:.4g}" for k, v in b["combination"].items())
        con.print(f"best combination ({rec['metric']['norm']}-norm): G_omega {fmt(b['G_omega'])}"
                  f", G_v {fmt(b['G_v'])} m  at  {comb}", markup=False)
    if "G_min" in rec:
        con.print(f"G_min (smallest |G_v| over horizontal directions): inf-norm "
                  f"{fmt(rec['G_min']['inf'])} m, 2-norm {fmt(rec['G_min']['2'])} m")
    if "stance_pose" in rec:
        con.print(stance_line(rec["stance_pose"]), markup=False)
    if "base_pose" in rec:
        bp = rec["base_pose"]
        how = "balanced" if bp["balanced"] else "level" if bp["level"] else "as given"
        con.print(f"base '{bp['joint']}' ({how}): position {fmt(bp['position'])} m, quaternion "
                  f"(w, x, y, z) {fmt(bp['quaternion'])}", markup=False)
    from velgain_cli.status import REASONS, ZERO_GV

    reasons = rec["undefined"]
    if any(r.startswith("G_v = 0 for '") for r in reasons):  # per direction: the generic line repeats
        reasons = [r for r in reasons if r != REASONS[ZERO_GV]]
    for reason in reasons:
        con.parts(("undefined:", "yellow"), f" {reason}")
    if "equilibrium" in rec:
        con.print(f"contact radius of curvature {fmt(rec['contact_radius'])} m, |c| "
                  f"{fmt(float(sum(x * x for x in rec['c'])) ** 0.5)} m: {rec['equilibrium']}",
                  markup=False)
    if "contact_radii" in rec:
        con.print(_radii_line(rec["contact_radii"]), markup=False)
    if "spinning" in rec and not any(v for v in rec["spinning"].values()):
        con.print("gyroscopic gains G_gomega, G_gv are zero because nothing spins: they are the "
                  "change against the same impulse with the spinning joints' speeds set to zero "
                  "(IJRR Sec. 8), and no joint spins at a nonzero speed here (the spec's "
                  "spinning: NAME: speed); -v speeds alone are in both terms", markup=False)
    for side, vals in rec.get("one_sided", {}).items():
        con.print(f"{side}-hand limit: " + ", ".join(
            f"{n}: G_omega {fmt(g['G_omega'])}, G_v {fmt(g['G_v'])}" for n, g in vals.items()),
            markup=False)


def _radii_line(radii: list[dict]) -> str:
    """'principal radii of curvature of 'FOOT' at the contact: R1 m along its x (world [...]),
    R2 m along its y (world [...])'; an axis off the body's own as its vector in the foot's
    frame."""
    parts = []
    for r in radii:
        along = f"its {r['axis']}" if r["axis"] else f"{fmt(r['body_axis'])} in its frame"
        parts.append(f"{fmt(r['radius'])} m along {along} (world {fmt(r['direction'])})")
    return (f"principal radii of curvature of '{radii[0]['body']}' at the contact: "
            + ", ".join(parts))


def _defined(x: float) -> float | None:
    return None if x != x else x


def _best_single(problem: Any, gains: dict) -> str | None:
    """'best single joint: NAME, |G_omega| ... (G_omega ..., G_v ...)' among the actuated joints
    (virtual joints and combinations are not single joints); None when none is defined."""
    from velgain_cli.outputs.ranking import magnitude, order

    joints = {n: gains[n] for n in problem.actuated_names if n in gains}
    ranked = [n for n in order(joints, "G_omega") if magnitude(joints[n]["G_omega"]) == magnitude(
        joints[n]["G_omega"])]
    if not ranked:
        return None
    n = ranked[0]
    g = joints[n]
    return (f"best single joint: {n}, |G_omega| {fmt(magnitude(g['G_omega']))} (G_omega "
            f"{fmt(g['G_omega'])}, G_v {fmt(g['G_v'])} m; the largest |G_omega| of the "
            f"{len(joints)} balancing joints)")
