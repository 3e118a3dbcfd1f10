"""The ``velgain`` command line (design document §3). Thin: parse, call the library, render.

One place (:func:`main`) turns a :class:`~velgain_cli.errors.VelgainError` or a usage error into
one line on stderr and exit code 2. Heavy imports happen inside the commands.
"""

from __future__ import annotations

import enum
import json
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
) -> None:
    """All gains at one configuration (or one per stdin row with '-q -')."""
    from .evaluate import evaluate
    from .problem import build_problem
    from .tables import record

    if q == ["-"]:
        return _gains_stream(model, spec, fmt, method)
    problem = build_problem(model, spec)
    qpos = problem.configuration(_assignments(q))
    _limit_warnings(problem, qpos)
    ev = evaluate(problem, qpos[None, :], method=method.value)
    if fmt is Format.json:
        typer.echo(json.dumps(record(problem, ev, 0), indent=2))
    elif fmt is Format.csv:
        _csv_out(problem, ev)
    else:
        _table(problem, ev)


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


def _table(problem, ev) -> None:
    from rich.console import Console
    from rich.table import Table

    from .tables import record

    rec = record(problem, ev, 0)
    con = Console(highlight=False)
    con.print(f"[bold]{problem.loaded.path.name}[/]  analysis: {rec['analysis']}  "
              f"contact: {', '.join(problem.contact_joints)}  total mass: {rec['total_mass']:.6g} kg")
    con.print(f"CoM {_fmt(rec['com'])} m   c (from contact) {_fmt(rec['c'])} m"
              + (f"   T_c {_fmt(rec['T_c'])} s" if "T_c" in rec else ""))
    t = Table(title="balance velocity gains (per unit step of each joint velocity)")
    t.add_column("joint")
    cols = ["G_omega", "G_v", "G_m", "G_o"] + (["Y1", "Y2"] if problem.frame.scalar else [])
    units = {"G_omega": "[-]", "G_v": "[m]", "G_m": "", "G_o": "", "Y1": "", "Y2": ""}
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
    sys.exit(main())


if __name__ == "__main__":
    run()
