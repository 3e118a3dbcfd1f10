"""The ``velgain`` command line (design document §3). Thin: parse, call the library, render.

One place (:func:`main`) turns a :class:`~velgain_cli.errors.VelgainError` or a usage error into
one line on stderr and exit code 2. Heavy imports happen inside the commands.
"""

from __future__ import annotations

import enum
import json
import os
import sys
import warnings
from pathlib import Path
from typing import Annotated, Optional

import typer

from .errors import InputError, VelgainError

app = typer.Typer(
    name="velgain",
    help="Balance velocity gains (Featherstone, IJRR 2016) for any URDF/MJCF robot: how "
    "physically able it is to balance. Units: rad and m (a 'deg' suffix means degrees).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


class Format(str, enum.Enum):
    table = "table"
    json = "json"
    csv = "csv"


class Method(str, enum.Enum):
    jacobian = "jacobian"
    direct = "direct"
    augmented = "augmented"


ModelArg = Annotated[
    Optional[str],
    typer.Argument(help="Model file (URDF or MJCF) or a shipped model's name (velgain models); "
                   "may be omitted when the spec names one.", show_default=False),
]
SpecOpt = Annotated[
    Optional[Path],
    typer.Option("-s", "--spec", help="YAML spec: contact, actuated and virtual joints, metric. "
                 "Default: MODEL.yaml beside the model, else the root joint is the contact."),
]
QOpt = Annotated[
    Optional[list[str]],
    typer.Option("-q", "--q", help="Joint value NAME=VALUE (repeatable; 'deg' suffix for "
                 "degrees; ball: w,x,y,z or rpy:a,b,c). '-q -' reads CSV rows from stdin."),
]


def _stderr():
    from rich.console import Console

    return Console(stderr=True, highlight=False, soft_wrap=True)


def _assignments(q: list[str] | None) -> dict[str, str]:
    from .values import split_assignment

    out: dict[str, str] = {}
    for item in q or []:
        name, value = split_assignment(item, "-q")
        if name in out:
            raise InputError(f"-q {name}: given twice")
        out[name] = value
    return out


@app.command()
def gains(
    model: ModelArg = None,
    spec: SpecOpt = None,
    q: QOpt = None,
    fmt: Annotated[Format, typer.Option("--format", "-f", help="Output format.")] = Format.table,
    method: Annotated[Method, typer.Option(help="Calculation method: CoM Jacobian (Eq. 22), "
                      "direct (Eq. 20) or augmented inertia (Eqs. 23-24).")] = Method.jacobian,
    v: Annotated[Optional[list[str]], typer.Option("-v", "--v", help="Joint velocity before the "
                 "impulse NAME=VALUE [rad/s] (gyroscopic gains; default 0).")] = None,
) -> None:
    """All gains at one configuration, or one row per stdin row with '-q -'."""
    from .evaluate import evaluate
    from .problem import build_problem
    from .tables import record

    if q == ["-"]:
        return _gains_stream(model, spec, fmt, method)
    problem = build_problem(model, spec)
    qpos = problem.configuration(_assignments(q))
    _limit_warnings(problem, qpos)
    ev = evaluate(problem, qpos[None, :], method=method.value)
    rec = record(problem, ev, 0)
    if problem.spec.spinning or v:
        _add_gyroscopic(problem, qpos, rec, v)
    _add_contact_info(problem, qpos, ev, rec)
    if fmt is Format.json:
        typer.echo(json.dumps(rec, indent=2))
    elif fmt is Format.csv:
        _csv_out(problem, ev)
    else:
        _table(problem, ev, rec)


def _add_contact_info(problem, qpos, ev, rec) -> None:
    """Rolling contacts: the foot's radius of curvature at the contact and what it means for
    an equilibrium here (stable if it exceeds |c|, Sec. 3); at a curvature step, the gains
    from either side (Fig. 2)."""
    import math

    import numpy as np

    from .evaluate import one_sided
    from .gains import CURVATURE_STEP

    mp = problem.mapping
    if not hasattr(mp, "contact_radius"):
        return
    rho = mp.contact_radius(qpos)
    cn = float(np.linalg.norm(ev.result.c[0]))
    rec["contact_radius"] = rho if math.isfinite(rho) else None
    rec["equilibrium"] = ("stable" if rho > cn else "unstable") + \
        " (if balanced here: foot radius of curvature vs |c|, IJRR Sec. 3)"
    if int(ev.status[0]) & CURVATURE_STEP:
        left, right = one_sided(problem, qpos[None, :])
        rec["one_sided"] = {
            side: {name: {"G_v": float(e.result.G_v[0, k]), "G_omega": float(e.result.G_omega[0, k])}
                   for k, name in enumerate(e.names)}
            for side, e in (("left", left), ("right", right))}


def _add_gyroscopic(problem, qpos, rec, v) -> None:
    """G_gv, G_gomega per direction (Sec. 8) into a gains record."""
    from .evaluate import gyroscopic
    from .model import joint_id
    from .values import parse_number

    qvel = {}
    for name, text in _assignments(v).items():
        joint_id(problem.model, name, "-v")
        qvel[name] = parse_number(text, f"-v {name}")
    gv, gw = gyroscopic(problem, qpos, qvel)
    scalar = problem.frame.scalar
    for k, name in enumerate(problem.direction_names):
        g = rec["gains"][name]
        g["G_gv"] = _num_or_list(gv[k], scalar)
        g["G_gomega"] = _num_or_list(gw[k], scalar)
    rec["spinning"] = dict(problem.spec.spinning)
    if qvel:
        rec["qvel"] = qvel


def _num_or_list(x, scalar):
    import math

    import numpy as np

    if scalar:
        x = float(x)
        return x if math.isfinite(x) else None
    a = np.asarray(x, float)
    return [float(t) for t in a] if np.all(np.isfinite(a)) else None


def _gains_stream(model, spec, fmt: Format, method: Method) -> None:
    from .evaluate import evaluate
    from .problem import build_problem
    from .stream import read_configurations
    from .tables import record

    problem = build_problem(model, spec)
    names, qpos = read_configurations(problem, sys.stdin)
    m = "augmented" if method is Method.jacobian else method.value
    ev = evaluate(problem, qpos, method=m if len(qpos) > 16 else method.value)
    if fmt is Format.json:
        for i in range(len(ev)):
            typer.echo(json.dumps(record(problem, ev, i)))
    else:
        _csv_out(problem, ev, axes=(names, qpos))


def _csv_out(problem, ev, axes=None) -> None:
    import numpy as np

    from .tables import csv_columns, csv_matrix, format_rows, joint_values

    if axes is None:
        names = [n for n, v in joint_values(problem, ev.qpos[0]).items() if not isinstance(v, list)]
        from .model import joint_id

        cols = [int(problem.model.jnt_qposadr[joint_id(problem.model, n)]) for n in names]
        ax = ev.qpos[:, cols]
    else:
        names, _ = axes
        ax = axes[1][:, [int(problem.model.jnt_qposadr[problem.model.joint(n).id]) for n in names]]
    out = sys.stdout
    out.write(",".join([*names, *csv_columns(problem, ev)]) + "\n")
    for line in format_rows(np.hstack([ax, csv_matrix(problem, ev)])):
        out.write(line + "\n")


def _limit_warnings(problem, qpos) -> None:
    from .model import limit_warnings

    for w in limit_warnings(problem.model, qpos):
        _stderr().print(f"velgain: warning: {w}")


def _fmt(x, digits: int = 6) -> str:
    import math

    if x is None:
        return "undefined"
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(_fmt(v, digits) for v in x) + "]"
    return "NaN" if not math.isfinite(x) else f"{x:.{digits}g}"


def _table(problem, ev, rec) -> None:
    from rich.console import Console
    from rich.table import Table

    con = Console(highlight=False)
    con.print(f"[bold]{problem.loaded.path.name}[/]  analysis: {rec['analysis']}  "
              f"contact: {', '.join(problem.contact_joints)}  total mass: {rec['total_mass']:.6g} kg")
    con.print(f"CoM {_fmt(rec['com'])} m   c (from contact) {_fmt(rec['c'])} m"
              + (f"   T_c {_fmt(rec['T_c'])} s" if "T_c" in rec else ""))
    t = Table(title="balance velocity gains (per unit step of each joint velocity)")
    t.add_column("joint")
    cols = ["G_omega", "G_v", "G_m", "G_o"] + (["Y1", "Y2"] if problem.frame.scalar else [])
    if "spinning" in rec:
        cols += ["G_gomega", "G_gv"]
    units = {"G_omega": "[-]", "G_v": "[m]", "G_m": "", "G_o": "", "Y1": "", "Y2": "",
             "G_gomega": "[1/s]", "G_gv": "[m/s]"}
    for c in cols:
        t.add_column(f"{c} {units[c]}".strip(), justify="right")
    for name, g in rec["gains"].items():
        t.add_row(name, *(_fmt(g[c]) for c in cols))
    con.print(t)
    if "best" in rec:
        b = rec["best"]
        comb = ", ".join(f"{k}: {v:.4g}" for k, v in b["combination"].items())
        con.print(f"best combination ({rec['metric']['norm']}-norm): G_omega {_fmt(b['G_omega'])}"
                  f", G_v {_fmt(b['G_v'])} m  at  {comb}")
    if "G_min" in rec:
        con.print(f"G_min (smallest |G_v| over horizontal directions): inf-norm "
                  f"{_fmt(rec['G_min']['inf'])} m, 2-norm {_fmt(rec['G_min']['2'])} m")
    for reason in rec["undefined"]:
        con.print(f"[yellow]undefined:[/] {reason}")
    if "equilibrium" in rec:
        con.print(f"contact radius of curvature {_fmt(rec['contact_radius'])} m, |c| "
                  f"{_fmt(float(sum(x * x for x in rec['c'])) ** 0.5)} m: {rec['equilibrium']}")
    for side, vals in rec.get("one_sided", {}).items():
        con.print(f"{side}-hand limit: " + ", ".join(
            f"{n}: G_omega {_fmt(g['G_omega'])}, G_v {_fmt(g['G_v'])}" for n, g in vals.items()))


class StreamFormat(str, enum.Enum):
    csv = "csv"
    json = "json"


ALL_GAINS = ("G_omega", "G_v", "G_m", "G_o", "Y1", "Y2", "combination")
OutOpt = Annotated[Optional[Path], typer.Option("-o", "--output", help="HDF5 file to write "
                   "(design document §5 layout; written atomically).")]
PlotOpt = Annotated[Optional[Path], typer.Option("--plot", help="Figure to write: .png, .svg "
                    "or .pdf.")]
StreamOpt = Annotated[Optional[StreamFormat], typer.Option("--format", "-f", help="Stream every "
                      "point to stdout as CSV rows or JSON lines.")]


def _gain_list(text: str, where: str = "--gains") -> tuple[str, ...]:
    if text.strip() == "all":
        return ALL_GAINS
    out = tuple(g.strip() for g in text.split(",") if g.strip())
    from .errors import UnknownName

    for g in out:
        if g not in ALL_GAINS:
            raise UnknownName("gain", g, list(ALL_GAINS), where)
    if not out:
        raise InputError(f"{where}: name at least one gain ({', '.join(ALL_GAINS)} or all)")
    return out


def _axis(problem, text: str, where: str):
    from .grid import make_axis
    from .values import parse_range, split_assignment

    name, rng = split_assignment(text, where)
    return make_axis(problem, name, parse_range(rng, f"{where} {name}").values(), where)


def _check_outputs(out, plot) -> None:
    from .plotting import FORMATS
    from .tables import probe_writable

    if plot is not None and plot.suffix.lower() not in FORMATS:
        raise InputError(f"--plot {plot}: unknown figure format '{plot.suffix}' "
                         f"(valid: {', '.join(FORMATS)})")
    if out is not None and plot is not None and out.resolve() == plot.resolve():
        raise InputError("-o and --plot name the same file")
    probe_writable(out, "-o")
    probe_writable(plot, "--plot")


_ARGV: list[str] = []


def _command_line() -> str:
    import shlex

    return "velgain " + " ".join(shlex.quote(a) for a in _ARGV)


def _stream_grid(problem, grid, fmt: StreamFormat) -> None:
    import numpy as np

    from .tables import format_rows

    axes = [a.name for a in grid.axes]
    keys = [k for k in grid.fields if k[0] != "status" and grid.fields[k].ndim == 1]
    cols = [f"{g}.{n}" if n else g for g, n in keys]
    idx = np.indices(grid.shape).reshape(len(axes), -1).T
    ax = np.column_stack([a.values[idx[:, i]] for i, a in enumerate(grid.axes)])
    M = np.column_stack([ax] + [grid.fields[k] for k in keys] +
                        [grid.fields[("status", "")].astype(float)])
    out = sys.stdout
    if fmt is StreamFormat.csv:
        out.write(",".join(axes + cols + ["status"]) + "\n")
        for line in format_rows(M):
            out.write(line + "\n")
    else:
        names = axes + cols + ["status"]
        for row in M:
            rec = {n: (float(v) if np.isfinite(v) else None) for n, v in zip(names, row)}
            rec["status"] = int(row[-1])
            out.write(json.dumps(rec) + "\n")


def _zero_crossings(grid, gains) -> dict:
    from .grid import zero_crossings_1d, zero_crossings_2d

    out = {}
    groups = sorted({g for g, _ in grid.fields if g not in ("status", "T_c", "G_min",
                                                            "G_min_omega")})
    for g in groups:
        for gain in gains:
            if (g, gain) not in grid.fields or grid.fields[(g, gain)].ndim != 1:
                continue
            Z = grid.get(g, gain)
            xs = [a.values for a in grid.axes]
            if Z.ndim == 2:
                pts = zero_crossings_2d(xs[0], xs[1], Z)
            else:
                pts = zero_crossings_1d(xs[0], Z)[:, None]
            out[(g, gain)] = pts
    return out


@app.command("map")
def map_cmd(
    model: ModelArg = None,
    spec: SpecOpt = None,
    x: Annotated[str, typer.Option("--x", help="First axis NAME=START:STOP:N (joint or spec "
                                   "parameter; 'deg' allowed).")] = ...,
    y: Annotated[str, typer.Option("--y", help="Second axis NAME=START:STOP:N.")] = ...,
    q: QOpt = None,
    output: OutOpt = None,
    plot: PlotOpt = None,
    fmt: StreamOpt = None,
    gains_: Annotated[str, typer.Option("--gains", help="Gains to compute and write: a comma "
                      "list of G_omega, G_v, G_m, G_o, Y1, Y2, combination (the best "
                      "combination's joint mix), or all.")] = "G_omega,G_v",
    plot_gain: Annotated[str, typer.Option("--plot-gain", help="Gain drawn in the figure.")] =
    "G_omega",
    mark: Annotated[Optional[list[str]], typer.Option("--mark", help="Mark a configuration "
                    "LABEL=X:Y on the figure, with a stick drawing (repeatable).")] = None,
    method: Annotated[Method, typer.Option(help="Calculation method.")] = Method.augmented,
) -> None:
    """2-D maps of the gains over two joints or parameters (IJRR Figure 8), one per balancing
    joint, virtual joint and the best combination."""
    from .grid import run_grid
    from .problem import build_problem
    from .progress import progress_bar
    from .values import parse_number

    wanted = _gain_list(gains_)
    if plot is not None and plot_gain not in wanted:
        raise InputError(f"--plot-gain {plot_gain}: not among --gains {','.join(wanted)}")
    _check_outputs(output, plot)
    problem = build_problem(model, spec)
    ax_x, ax_y = _axis(problem, x, "--x"), _axis(problem, y, "--y")
    if ax_x.name == ax_y.name:
        raise InputError(f"--x and --y both vary '{ax_x.name}'")
    fixed = _assignments(q)
    for a in (ax_x, ax_y):
        if a.name in fixed:
            raise InputError(f"-q {a.name}: this joint is an axis of the map")
    base = problem.configuration(fixed)
    marks = []
    for item in mark or []:
        from .values import split_assignment

        lab, val = split_assignment(item, "--mark")
        parts = val.split(":")
        if len(parts) != 2:
            raise InputError(f"--mark {item}: expected LABEL=X:Y (values of {ax_x.name} and "
                             f"{ax_y.name})")
        mx, my = (parse_number(v, f"--mark {lab}") for v in parts)
        qm = None
        if ax_x.kind == ax_y.kind == "joint":
            qm = base.copy()
            qm[problem.model.jnt_qposadr[problem.model.joint(ax_x.name).id]] = mx
            qm[problem.model.jnt_qposadr[problem.model.joint(ax_y.name).id]] = my
        marks.append((lab, mx, my, qm))
    N = len(ax_x.values) * len(ax_y.values)
    with progress_bar(N, f"map {ax_x.name} x {ax_y.name}") as tick:
        grid = run_grid(problem, [ax_x, ax_y], base, wanted, method.value, tick)
    zero = _zero_crossings(grid, wanted)
    if output is not None:
        from .tables import write_h5

        write_h5(output, problem, grid, _command_line(), zero=zero)
    if plot is not None:
        from .plotting import map_figure

        map_figure(problem, grid, plot_gain, plot, marks)
    if fmt is not None:
        _stream_grid(problem, grid, fmt)
    else:
        _grid_summary(problem, grid, wanted, zero, output, plot)


def _grid_stats(grid, wanted, zero) -> tuple[list[tuple[str, ...]], int]:
    """The summary table's rows (per direction and gain) and the number of undefined points."""
    import numpy as np

    rows = []
    for (g, gain), arr in grid.fields.items():
        if gain not in wanted or arr.ndim != 1:
            continue
        ok = np.isfinite(arr)
        if not ok.any():
            rows.append((g, gain, "undefined", "", "", "", ""))
            continue
        a = arr[ok]
        rows.append((g, gain, f"{a.min():.4g}", f"{a.max():.4g}", f"{np.mean(a <= -0.1):.1%}",
                     f"{np.mean(a > 1e-10):.1%}", str(len(zero.get((g, gain), [])))))
    return rows, int(np.count_nonzero(grid.fields[("status", "")]))


def _grid_summary(problem, grid, wanted, zero, output, plot, stats=None) -> None:
    import numpy as np
    from rich.console import Console
    from rich.table import Table

    rows, bad = stats if stats is not None else _grid_stats(grid, wanted, zero)
    con = Console(highlight=False)
    t = Table(title=f"{problem.loaded.path.name}: {' x '.join(a.name for a in grid.axes)} "
              f"({int(np.prod(grid.shape))} points)")
    for c in ("direction", "gain", "min", "max", "share <= -0.1", "share > 0",
              "zero-crossing points"):
        t.add_column(c, justify="right" if c not in ("direction", "gain") else "left")
    for r in rows:
        t.add_row(*r)
    con.print(t)
    if bad:
        con.print(f"[yellow]{bad} point(s) with undefined gains (NaN; reason codes in /status)[/]")
    for label, p in (("HDF5", output), ("figure", plot)):
        if p is not None:
            con.print(f"wrote {label}: {p}")


@app.command()
def sweep(
    model: ModelArg = None,
    spec: SpecOpt = None,
    param: Annotated[Optional[str], typer.Option("--param", help="Swept joint or spec parameter "
                     "NAME=START:STOP:N.")] = None,
    series: Annotated[Optional[str], typer.Option("--series", help="A second joint or parameter "
                      "NAME=V1,V2,...: one curve per value.")] = None,
    path: Annotated[Optional[Path], typer.Option("--path", help="CSV file of configurations "
                    "(header of joint names) to evaluate in order, with the position gain "
                    "along it.")] = None,
    q: QOpt = None,
    output: OutOpt = None,
    plot: PlotOpt = None,
    fmt: StreamOpt = None,
    gains_: Annotated[str, typer.Option("--gains", help="Gains: comma list or all.")] = "all",
    method: Annotated[Method, typer.Option(help="Calculation method.")] = Method.augmented,
) -> None:
    """Gains along one joint or model parameter, or along a path (IJRR Figure 11 style), with
    the position gain (integral of the velocity gain) along joint sweeps and paths."""
    import numpy as np

    from .grid import make_axis, run_grid
    from .problem import build_problem
    from .progress import progress_bar
    from .values import parse_number, split_assignment

    wanted = _gain_list(gains_)
    if (param is None) == (path is None):
        raise InputError("--param: give exactly one of --param NAME=START:STOP:N or --path FILE")
    _check_outputs(output, plot)
    problem = build_problem(model, spec)
    fixed = _assignments(q)
    if path is not None:
        return _sweep_path(problem, path, fixed, wanted, output, plot, fmt, method)
    ax = _axis(problem, param, "--param")
    axes = [ax]
    if series is not None:
        name, vals = split_assignment(series, "--series")
        values = np.array([parse_number(v, f"--series {name}") for v in vals.split(",")])
        axes.append(make_axis(problem, name, values, "--series"))
        if axes[1].name == ax.name:
            raise InputError(f"--series {name}: the same name as --param")
    for a in axes:
        if a.name in fixed:
            raise InputError(f"-q {a.name}: this joint is swept")
    base = problem.configuration(fixed)
    N = int(np.prod([len(a.values) for a in axes]))
    with progress_bar(N, f"sweep {ax.name}") as tick:
        grid = run_grid(problem, axes, base, wanted, method.value, tick)
    zero = _zero_crossings_sweep(grid, wanted)
    position = {}
    if ax.kind == "joint" and ax.name in problem.actuated_names and series is None:
        from .grid import position_gain

        for gain in ("G_omega", "G_v"):
            if (ax.name, gain) in grid.fields:
                position[(ax.name, gain)] = position_gain(ax.values[:, None],
                                                          grid.get(ax.name, gain)[:, None])
    zero_h5 = {(g, gain): np.array([[v, grid.axes[1].values[j]] if len(axes) > 1 else [v]
                                    for j in range(grid.shape[1] if len(axes) > 1 else 1)
                                    for v in zero.get((g, gain, j), [])]).reshape(-1, len(axes))
               for (g, gain) in {(k[0], k[1]) for k in zero}}
    if output is not None:
        from .tables import write_h5

        write_h5(output, problem, grid, _command_line(), zero=zero_h5, position=position)
    if plot is not None:
        from .plotting import sweep_figure

        shown = [g for g in ("G_omega", "G_v") if g in wanted] or list(wanted[:1])
        sweep_figure(problem, grid, shown, plot, position=position, zero=zero)
    if fmt is not None:
        _stream_grid(problem, grid, fmt)
    else:
        _grid_summary(problem, grid, wanted, zero_h5, output, plot)
        for (g, gain), P in position.items():
            typer.echo(f"position gain of {g} ({gain}) over {ax.name} = "
                       f"{ax.values[0]:.4g}..{ax.values[-1]:.4g}: {P[-1]:.6g}")


def _zero_crossings_sweep(grid, gains) -> dict:
    from .grid import zero_crossings_1d

    out = {}
    x = grid.axes[0].values
    for (g, gain), arr in grid.fields.items():
        if gain not in gains or arr.ndim != 1:
            continue
        Z = grid.get(g, gain)
        cols = [Z] if Z.ndim == 1 else [Z[:, j] for j in range(Z.shape[1])]
        for j, z in enumerate(cols):
            zc = zero_crossings_1d(x, z)
            if len(zc):
                out[(g, gain, j)] = zc
    return out


def _sweep_path(problem, path: Path, fixed, wanted, output, plot, fmt, method) -> None:
    import numpy as np

    from .evaluate import evaluate, fields
    from .grid import Axis, GridResult, position_gain
    from .stream import read_configurations

    try:
        with open(path) as fh:
            names, qpos = read_configurations(problem, fh, str(path))
    except OSError as e:
        raise InputError(f"--path {path}: cannot read: {e.strerror}") from None
    for n, v in fixed.items():
        from .model import joint_id, joint_qpos
        from .problem import joint_value

        jid = joint_id(problem.model, n, "-q")
        qpos[:, joint_qpos(problem.model, jid)] = joint_value(problem.model, jid, v, f"-q {n}")
    ev = evaluate(problem, qpos, method=method.value if len(qpos) > 16 else "jacobian")
    f = fields(problem, ev, wanted)
    s = np.arange(len(qpos), dtype=float)
    grid = GridResult((Axis("index", s, "path", "-"),), f, problem.direction_names)
    adr = [int(problem.model.jnt_qposadr[problem.model.joint(a).id])
           for a in problem.actuated_names]
    qa = qpos[:, adr]
    na = len(adr)
    position = {}
    for gain in ("G_omega", "G_v"):
        if gain in wanted:
            G = getattr(ev.result, gain)[:, :na]
            position[("path", gain)] = position_gain(qa, G)
    if output is not None:
        from .tables import write_h5

        write_h5(output, problem, grid, _command_line(), position=position)
    if plot is not None:
        from .plotting import sweep_figure

        sweep_figure(problem, grid, [g for g in ("G_omega", "G_v") if g in wanted] or
                     list(wanted[:1]), plot, position=position)
    if fmt is not None:
        _stream_grid(problem, grid, fmt)
    else:
        for (_, gain), P in position.items():
            tot = np.array2string(np.asarray(P[-1]), precision=6)
            typer.echo(f"position gain along {path.name} ({len(qpos)} points, {gain}): {tot}")


@app.command()
def check(
    model: ModelArg = None,
    spec: SpecOpt = None,
    q: QOpt = None,
    fmt: Annotated[Format, typer.Option("--format", "-f", help="table or json (csv: one row "
                   "per rule).")] = Format.table,
    junit: Annotated[Optional[Path], typer.Option("--junit", help="Also write a JUnit XML "
                     "report (one test case per rule).")] = None,
) -> None:
    """CI gate: evaluate the spec's check: rules. Exit 0 if all pass, 1 if any fails."""
    from .check import junit_xml, run_checks
    from .problem import build_problem
    from .tables import atomic_path, probe_writable

    probe_writable(junit, "--junit")
    problem = build_problem(model, spec)
    base = problem.configuration(_assignments(q))
    results = run_checks(problem, base)
    suite = f"velgain check {problem.loaded.path.name}"
    if junit is not None:
        with atomic_path(junit, "--junit") as tmp:
            tmp.write_text(junit_xml(results, suite))
    failed = [r for r in results if not r.passed]
    if fmt is Format.json:
        typer.echo(json.dumps({"model": str(problem.loaded.path), "passed": not failed,
                               "rules": [r.__dict__ for r in results]}, indent=2))
    elif fmt is Format.csv:
        typer.echo("rule,passed,limit,worst_value,points,message")
        import csv as _csv

        w = _csv.writer(sys.stdout)
        for r in results:
            w.writerow([r.name, int(r.passed), r.limit, r.worst_value, r.points, r.message])
    else:
        from rich.console import Console
        from rich.table import Table

        t = Table(title=suite)
        for c in ("rule", "result", "limit", "points", "worst point"):
            t.add_column(c)
        for r in results:
            t.add_row(r.name, "[green]pass[/]" if r.passed else "[red]FAIL[/]", r.limit,
                      str(r.points), r.message)
        con = Console(highlight=False)
        con.print(t)
        con.print(f"{len(results) - len(failed)} passed, {len(failed)} failed")
    if failed:
        raise typer.Exit(code=1)


@app.command()
def optimize(
    model: ModelArg = None,
    spec: SpecOpt = None,
    output_model: Annotated[Optional[Path], typer.Option("--output-model", help="Write the "
                            "optimised model (MJCF).")] = None,
    plot: PlotOpt = None,
    fmt: Annotated[Format, typer.Option("--format", "-f", help="table or json.")] = Format.table,
) -> None:
    """Design optimisation over the spec's parameters (the spec's optimize: section)."""
    from .optimize import optimize as run_opt
    from .parameters import with_values
    from .problem import build_problem
    from .progress import progress_bar
    from .tables import atomic_path, probe_writable

    _check_outputs(None, plot)
    probe_writable(output_model, "--output-model")
    problem = build_problem(model, spec)
    if problem.spec.optimize is None:
        raise InputError(f"{problem.spec.path or 'spec'}: optimize: the spec has no optimize: "
                         "section")
    total = problem.spec.optimize.maxiter
    with progress_bar(total, "optimize") as tick:
        res = run_opt(problem, None if tick is None else (lambda n, s: tick(min(n, total))))
    best = with_values(problem, res.values, "optimize")
    if output_model is not None:
        with atomic_path(output_model, "--output-model") as tmp:
            from .parameters import model_xml

            tmp.write_text(model_xml(best.loaded.spec))
    if plot is not None:
        from .plotting import before_after_figure

        before_after_figure(problem, best, plot)
    if fmt is Format.json:
        typer.echo(json.dumps({"score": res.score, "start_score": res.start_score,
                               "values": res.values, "start_values": res.start_values,
                               "evaluations": res.evaluations}, indent=2))
        return
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"optimize {problem.loaded.path.name}: score {res.start_score:.6g} -> "
              f"{res.score:.6g} ({res.evaluations} designs evaluated)")
    for c in ("parameter", "start", "best", "bounds"):
        t.add_column(c)
    for n, v in res.values.items():
        b = problem.spec.parameters[n].bounds
        t.add_row(n, f"{res.start_values[n]:.6g}", f"{v:.6g}", f"[{b[0]:g}, {b[1]:g}]")
    con = Console(highlight=False)
    con.print(t)
    for label, p in (("model", output_model), ("figure", plot)):
        if p is not None:
            con.print(f"wrote {label}: {p}")


@app.command()
def hyq(
    config: Annotated[str, typer.Option("--config", help="Raised-leg configurations of IJRR "
                      "Table 1 (A, B, C), comma separated.")] = "A,B,C",
    height: Annotated[Optional[str], typer.Option("--height", help="Torso heights "
                      "START:STOP:N [m]: the height of the trunk frame's origin above the "
                      "supporting foot points. Default: the supporting legs' reachable range.")]
    = None,
    support: Annotated[str, typer.Option("--support", help="Supporting diagonal: rf,lh or "
                       "lf,rh.")] = "rf,lh",
    raised: Annotated[Optional[str], typer.Option("--raised", help="Custom raised legs "
                      "'lf=HAA,HFE,KFE;rh=HAA,HFE,KFE' [deg] (configuration 'custom').")] = None,
    output: OutOpt = None,
    plot: PlotOpt = None,
    render: Annotated[Optional[Path], typer.Option("--render", help="Stick drawing (3D) of "
                      "each configuration at the middle height, with foot and hip lines.")]
    = None,
    fmt: Annotated[Format, typer.Option("--format", "-f", help="Output format.")] = Format.table,
    imu_noise: Annotated[Optional[str], typer.Option("--imu-noise", help="IMU noise (e.g. "
                         "0.5deg): the minimum correction noise/|G_omega| at the worst point, "
                         "and the 2-3x wobble of IJRR Sec. 7.2 against the 30 deg torso "
                         "limit.")] = None,
) -> None:
    """HyQ balancing on two diagonal feet: G_omega and G_v of the virtual double pendulum
    versus torso height (IJRR Section 7.2, Table 1, Figure 11)."""
    import math

    import numpy as np

    from . import hyq as H
    from .values import parse_number, parse_range

    _check_outputs(output, plot)
    if render is not None:
        _check_outputs(None, render)
    sup = H.parse_support(support)
    raised_legs = H.legs_of(sup)
    if raised is not None:
        configs = {"custom": H.parse_raised(raised, raised_legs)}
    else:
        configs = {c.strip().upper(): H.table1(c.strip().upper(), raised_legs)
                   for c in config.split(",") if c.strip()}
        if not configs:
            raise InputError("--config: name at least one of A, B, C")
    noise = None
    if imu_noise is not None:
        text = imu_noise.strip()
        noise = parse_number(text if text.endswith("deg") else text + "deg", "--imu-noise")
        if noise <= 0:
            raise InputError(f"--imu-noise {imu_noise}: must be > 0")
    problems = {c: H.hyq_problem(sup, r) for c, r in configs.items()}
    if height is None:
        hs = H.reachable_heights(next(iter(problems.values())))
        if not hs:
            raise InputError("--height: no torso height is reachable by the supporting legs")
        heights = np.linspace(hs[0], hs[-1], 31)
    else:
        heights = parse_range(height, "--height", allow_single=True).values()
        if np.any(heights <= 0):
            raise InputError(f"--height {height}: heights must be > 0 m")
    rows = []
    for c, p in problems.items():
        rows += H.sweep(p, c, heights)
        q0 = rows[-1].qpos
        from .model import limit_warnings

        for w in _unique(limit_warnings(p.model, q0)):
            _stderr().print(f"velgain: warning: config {c}: {w}")
        for r in rows[-len(heights):]:
            below = p.mapping.raised_feet_below_ground(r.qpos)
            if below:
                _stderr().print(f"velgain: warning: config {c} at height {r.height:.3g} m: "
                                f"raised foot {', '.join(below)} below the ground")
                break
    by = {c: np.array([r.G_omega for r in rows if r.config == c]) for c in configs}
    best = max(by, key=lambda c: float(np.mean(np.abs(by[c]))))
    worst_abs = min(float(np.min(np.abs(v))) for v in by.values())
    summary = {"best_config": best, "worst_abs_G_omega": worst_abs,
               "height_definition": "trunk frame origin above the supporting foot points [m]"}
    if noise is not None:
        corr = noise / worst_abs
        summary["imu_noise_deg"] = math.degrees(noise)
        summary["min_correction_deg"] = math.degrees(corr)
        summary["wobble_deg"] = [2 * math.degrees(corr), 3 * math.degrees(corr)]
        summary["torso_limit_deg"] = 30.0
    if output is not None:
        _hyq_h5(output, problems, configs, heights, by, rows)
    if plot is not None:
        from .plotting import hyq_figure

        hyq_figure(heights, by, plot)
    if render is not None:
        from .plotting import hyq_render

        mid = float(heights[len(heights) // 2])
        hyq_render({c: (p, p.mapping.configuration(mid)) for c, p in problems.items()}, mid,
                   render)
    if fmt is Format.json:
        typer.echo(json.dumps({"rows": [{"config": r.config, "height": r.height,
                                         "G_omega": r.G_omega, "G_v": r.G_v, "T_c": r.T_c}
                                        for r in rows], **summary}, indent=2))
        return
    if fmt is Format.csv:
        typer.echo("config,height,G_omega,G_v,abs_G_omega,T_c")
        for r in rows:
            typer.echo(f"{r.config},{r.height!r},{r.G_omega!r},{r.G_v!r},{abs(r.G_omega)!r},"
                       f"{r.T_c!r}")
        return
    from rich.console import Console
    from rich.table import Table

    from .mappings.hyq import DESCRIBE

    con = Console(highlight=False)
    t = Table(title=f"HyQ on {sup[0].upper()}+{sup[1].upper()} (torso height = trunk origin "
              "above the foot points)")
    t.add_column("height [m]", justify="right")
    for c in configs:
        t.add_column(f"{c}: G_omega", justify="right")
        t.add_column(f"{c}: G_v [m]", justify="right")
    for k, h in enumerate(heights):
        cells = []
        for c in configs:
            r = [x for x in rows if x.config == c][k]
            cells += [f"{r.G_omega:.4f}", f"{r.G_v:.4f}"]
        t.add_row(f"{h:.3f}", *cells)
    con.print(t)
    con.print(f"best configuration: {best} ({DESCRIBE.get(best, 'custom')}); "
              f"worst |G_omega| {worst_abs:.4f}")
    if noise is not None:
        con.print(f"IMU noise {summary['imu_noise_deg']:.3g} deg at |G_omega| {worst_abs:.4f}: "
                  f"minimum correction {summary['min_correction_deg']:.3g} deg; typical wobble "
                  f"{summary['wobble_deg'][0]:.3g}-{summary['wobble_deg'][1]:.3g} deg against "
                  "the 30 deg torso limit")
    for label, p in (("HDF5", output), ("figure", plot), ("drawing", render)):
        if p is not None:
            con.print(f"wrote {label}: {p}")


def _unique(items):
    seen = []
    for x in items:
        if x not in seen:
            seen.append(x)
    return seen


def _hyq_h5(output, problems, configs, heights, by, rows) -> None:
    import numpy as np

    from .grid import Axis, GridResult
    from .tables import write_h5

    names = list(configs)
    axes = (Axis("config", np.arange(len(names), dtype=float), "config", "-"),
            Axis("height", np.asarray(heights, float), "parameter", "m"))
    f = {("theta2", "G_omega"): np.concatenate([by[c] for c in names]),
         ("theta2", "G_v"): np.array([r.G_v for c in names for r in rows if r.config == c]),
         ("T_c", ""): np.array([r.T_c for c in names for r in rows if r.config == c]),
         ("status", ""): np.zeros(len(names) * len(heights), np.uint8)}
    write_h5(output, next(iter(problems.values())), GridResult(axes, f, ("theta2",)),
             _command_line(), axis_labels={"config": names})


@app.command()
def verify(
    model: ModelArg = None,
    spec: SpecOpt = None,
    q: QOpt = None,
    tol: Annotated[float, typer.Option("--tol", help="Largest relative difference allowed.")]
    = 1e-3,
    fmt: Annotated[Format, typer.Option("--format", "-f", help="table or json.")] = Format.table,
) -> None:
    """Simulated impulse in MuJoCo against the computed gains; exit 1 past the tolerance."""
    from .problem import build_problem
    from .verify import verify as run_verify

    if not tol > 0:
        raise InputError(f"--tol {tol}: must be > 0")
    problem = build_problem(model, spec)
    qpos = problem.configuration(_assignments(q))
    checks = run_verify(problem, qpos)
    worst = max(c.rel for c in checks)
    if fmt is Format.json:
        typer.echo(json.dumps({"model": str(problem.loaded.path), "tolerance": tol,
                               "passed": worst <= tol, "checks": [
                                   {"joint": c.joint, "gain": c.gain,
                                    "computed": c.computed.tolist(),
                                    "simulated": c.simulated.tolist(), "relative": c.rel}
                                   for c in checks]}, indent=2))
    else:
        from rich.console import Console
        from rich.table import Table

        t = Table(title=f"velgain verify {problem.loaded.path.name}: simulated impulse vs "
                  "computed")
        for c in ("joint", "gain", "computed", "simulated", "relative difference"):
            t.add_column(c, justify="left" if c in ("joint", "gain") else "right")
        for c in checks:
            t.add_row(c.joint, c.gain, _fmt([float(x) for x in c.computed]),
                      _fmt([float(x) for x in c.simulated]), f"{c.rel:.2e}")
        con = Console(highlight=False)
        con.print(t)
        con.print(f"worst relative difference {worst:.2e} ({'within' if worst <= tol else 'PAST'}"
                  f" the tolerance {tol:g})")
    if worst > tol:
        raise typer.Exit(code=1)


@app.command()
def models() -> None:
    """The shipped models and specs."""
    from rich.console import Console
    from rich.table import Table

    from .model import shipped_models

    rows = []
    for name, path in shipped_models().items():
        spec = path.with_suffix(".yaml")
        rows.append((name, spec.name if spec.is_file() else "-", _describe(path)))
    rows.append(("hyq", "-", "HyQ quadruped URDF from example-robot-data (floating base)"))
    if not sys.stdout.isatty():  # plain tab-separated lines for pipelines
        for r in rows:
            typer.echo("\t".join(r))
        return
    t = Table(title="shipped models (use the name as MODEL)")
    for c in ("name", "spec", "what"):
        t.add_column(c)
    for r in rows:
        t.add_row(*r)
    Console(highlight=False).print(t)


def _describe(path: Path) -> str:
    text = path.read_text(errors="replace")
    if "<!--" in text:
        body = text.split("<!--", 1)[1].split("-->", 1)[0].strip()
        return body.splitlines()[0].strip().rstrip(".")
    return ""


# ---- entry point -----------------------------------------------------------------------------


def _one_line(msg: str) -> str:
    return " ".join(str(msg).split())


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; every failure a user can cause ends as one stderr line and exit code 2."""
    try:  # typer >= 0.20 vendors click
        from typer._click import exceptions as click
    except ImportError:  # pragma: no cover - older typer
        import click.exceptions as click

    def _warn(message, category, filename, lineno, file=None, line=None):
        sys.stderr.write(f"velgain: warning: {_one_line(message)}\n")

    warnings.showwarning = _warn
    _ARGV[:] = list(sys.argv[1:] if argv is None else argv)
    cmd = typer.main.get_command(app)
    try:
        rv = cmd.main(args=argv, prog_name="velgain", standalone_mode=False)
        return rv if isinstance(rv, int) else 0
    except VelgainError as e:
        sys.stderr.write(f"velgain: error: {_one_line(e)}\n")
        return 2
    except click.NoArgsIsHelpError as e:
        sys.stderr.write((e.ctx.get_help() if e.ctx else "") + "\n")
        return 2
    except click.UsageError as e:
        where = f" (see velgain {e.ctx.info_name} --help)" if e.ctx and e.ctx.info_name != \
            "velgain" else " (see velgain --help)"
        sys.stderr.write(f"velgain: error: {_one_line(e.format_message())}{where}\n")
        return 2
    except typer.Exit as e:
        return int(getattr(e, 'exit_code', 0) or 0)
    except typer.Abort:
        sys.stderr.write("velgain: interrupted\n")
        return 130
    except KeyboardInterrupt:
        sys.stderr.write("velgain: interrupted; no output file was written\n")
        return 130
    except BrokenPipeError:
        return 0


def run() -> None:
    """Console entry point. Exits without the interpreter's teardown (freeing every array and
    module of a large map takes a noticeable part of a second); output is flushed first."""
    code = main()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except BrokenPipeError:
        pass
    os._exit(code)


if __name__ == "__main__":
    run()
