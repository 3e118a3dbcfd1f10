"""Options, parsing helpers and renderers shared by the commands."""

from __future__ import annotations

import enum
import math
import shlex
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Optional

import typer

from velgain_cli.cli.core import ARGV
from velgain_cli.cli.plain import Out
from velgain_cli.errors import InputError

if TYPE_CHECKING:
    from velgain_cli.runtime.transaction import OutputTransaction


class Format(str, enum.Enum):
    table = "table"
    json = "json"
    csv = "csv"


class StreamFormat(str, enum.Enum):
    csv = "csv"
    json = "json"


class Bands(str, enum.Enum):
    paper = "paper"
    auto = "auto"


class SortKey(str, enum.Enum):
    G_omega = "G_omega"
    G_v = "G_v"
    name = "name"
    file = "file"


class Method(str, enum.Enum):
    jacobian = "jacobian"
    direct = "direct"
    augmented = "augmented"


class Compression(str, enum.Enum):
    lzf = "lzf"
    auto = "auto"
    gzip = "gzip"
    none = "none"


CompressionOpt = Annotated[Compression, typer.Option(
    "--compression", help="HDF5 compression of -o's gridded datasets: lzf (byte shuffle + LZF, "
    "every dataset; smooth gains shrink by 15-20 %), auto (LZF for the status bits and masks, "
    "and for gains where a sample shrinks by a quarter or more - many NaN, zeros or repeats; "
    "smooth gains stored plain: a humanoid's map ~1.2x faster), gzip (shuffle + gzip level 1, "
    "readable by every HDF5 tool) or none (plain).")]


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
    typer.Option("-q", "--q", help="Joint value NAME=VALUE (repeatable). Hinge/slide: a number "
                 "[rad, m], 'deg' suffix for degrees (q2=30deg). Ball: w,x,y,z or rpy:a,b,c "
                 "(R = Rz(c) Ry(b) Rx(a)). Free: x,y,z,w,qx,qy,qz or x,y,z,rpy:a,b,c. "
                 "key=NAME starts from the MJCF keyframe NAME (the other -q values apply on "
                 "top of it). '-q -' reads CSV rows from stdin."),
]
LevelOpt = Annotated[bool, typer.Option("--level", help="Floating base: turn the base at every "
                     "configuration so the contact is level (a foot back to its reference-pose "
                     "orientation; two feet: the foot line horizontal); the pose is reported.")]
BalancedOpt = Annotated[bool, typer.Option("--balanced", help="Floating base: level, then turn the "
                        "robot about the contact until the CoM is above it.")]
OutOpt = Annotated[Optional[Path], typer.Option("-o", "--output", help="HDF5 file to write "
                   "(design document §5 layout; written atomically).")]
PlotOpt = Annotated[Optional[Path], typer.Option("--plot", help="Figure to write: .png, .svg "
                    "or .pdf.")]
WorkersOpt = Annotated[int, typer.Option("--workers", help="Score designs in this many "
                      "processes forked on this machine (1: in this process).")]
SchedulerOpt = Annotated[Optional[str], typer.Option("--scheduler", help="Score designs on a "
                         "running Dask scheduler: tcp://HOST:PORT or its scheduler file (the "
                         "workers need velgain and the model file at the same path).")]
StreamOpt = Annotated[Optional[StreamFormat], typer.Option("--format", "-f", help="Stream every "
                      "point to stdout as CSV rows or JSON lines.")]


def stderr_console() -> Out:
    """Messages on stderr (rich's console only on a terminal)."""
    def make(file: Any) -> Any:
        from rich.console import Console

        return Console(file=file, highlight=False, soft_wrap=True, emoji=False)

    return Out(stderr=True, make=make)


def stdout_console() -> Out:
    """Tables and lines on stdout: never cut when stdout is not a terminal (rich's console only
    on a terminal; piped, :class:`~.plain.Out` writes rich's text itself)."""
    import sys

    tty = sys.stdout.isatty()

    def make(file: Any) -> Any:
        from rich.console import Console

        if tty:
            return Console(file=file, highlight=False, emoji=False)
        return Console(file=file, highlight=False, width=10_000, soft_wrap=True, emoji=False)

    return Out(make=make)


def assignments(q: Sequence[str] | None, where: str = "-q") -> dict[str, str]:
    """``NAME=VALUE`` items → ``{name: text}``; a name given twice is an error."""
    from velgain_cli.values import split_assignment

    out: dict[str, str] = {}
    for item in q or []:
        name, value = split_assignment(item, where)
        if name in out:
            raise InputError(f"{where} {name}: given twice")
        out[name] = value
    return out


def fmt(x: Any, digits: int = 6) -> str:
    """A number, a list of numbers, or ``undefined`` for None."""
    if x is None:
        return "undefined"
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(fmt(v, digits) for v in x) + "]"
    return "NaN" if not math.isfinite(x) else f"{x + 0.0:.{digits}g}"  # + 0.0: no "-0"


BandsOpt = Annotated[Bands, typer.Option("--bands", help="G_omega colour bands of the figure: "
                     "paper (IJRR Fig. 8's fixed -1 ... -0.06) or auto (the same bands scaled to "
                     "the data, for robots whose gains are all small).")]

ForceOpt = Annotated[bool, typer.Option("--force", help="Replace output files even when they "
                     "are read-only.")]



def stance_line(pose: dict) -> str:
    """The table line of a record's ``stance_pose``: the raised legs' configuration and the
    torso height."""
    which = f"config '{pose['config']}'" if pose["config"] is not None else "the joints given"
    return f"stance: {which}, torso height {fmt(pose['height'])} m ({pose['height_definition']})"

def begin_outputs(items: Sequence[tuple[str, Path | None]], model: str | Path | None = None,
                  spec: str | Path | None = None, force: bool = False,
                  inputs: Sequence[tuple[str, Path | None]] = ()) -> OutputTransaction:
    """The run's output transaction (velgain_cli.runtime.transaction): every output checked now, before long
    work — writable, not read-only (unless ``force``), not an input of the run, not another
    output; figures must have a known format."""
    from velgain_cli.names import FIGURE_FORMATS as FORMATS
    from velgain_cli.runtime.transaction import OutputTransaction

    for where, p in items:
        if p is not None and where in ("--plot", "--render") and p.suffix.lower() not in FORMATS:
            raise InputError(f"{where} {p}: unknown figure format '{p.suffix}' "
                             f"(valid: {', '.join(FORMATS)})")
    given: list[tuple[str, Path | None]] = [("-s", Path(spec) if spec is not None else None)]
    if model is not None and Path(model).exists():
        given.insert(0, ("MODEL", Path(model)))
    tx = OutputTransaction(force, [*given, *inputs])
    for where, p in items:
        tx.add(where, p)
    return tx


def bind_inputs(tx: OutputTransaction, problem: Any) -> None:
    """The model and spec files the problem was read from are inputs too (a spec found beside
    the model, a model named by the spec)."""
    tx.add_input("model", problem.loaded.path)
    tx.add_input("spec", problem.spec.path)


def check_outputs(out: Path | None, plot: Path | None, plot_where: str = "--plot") -> None:
    """Fail before long work when outputs cannot be written or clash (no transaction)."""
    begin_outputs([("-o", out), (plot_where, plot)])


def command_line() -> str:
    """This run's command line, shell-quoted."""
    return "velgain " + " ".join(shlex.quote(a) for a in ARGV)


def limit_warnings(model: Any, qpos: Any, prefix: str = "") -> None:
    from velgain_cli.model import limit_warnings as lw

    for w in lw(model, qpos):
        stderr_console().print(f"velgain: warning: {prefix}{w}", markup=False)


def wrote(con: Out, items: Sequence[tuple[str, Path | None]]) -> None:
    for label, p in items:
        if p is not None:
            con.print(f"wrote {label}: {p}", markup=False)


def load_problem(model: str | None, spec: Any, level: bool = False, balanced: bool = False) -> Any:
    """``api.load`` and then :func:`bound_checks`: every command takes the whole spec as
    ``velgain spec FILE`` does (a section it does not use that is invalid is refused too)."""
    from velgain_cli import api

    problem = api.load(model, spec, level=level, balanced=balanced)
    bound_checks(problem)
    return problem


def bound_checks(problem: Any) -> list[str]:
    """The checks the commands make after binding, run on ``problem`` without computing
    anything: the parameters (sweep, optimize, study), the check rules (``check``), the design
    (``optimize``) and the stance configurations (``stance``). Returns what was checked."""
    spec = problem.spec
    done = []
    if spec.parameters:
        from velgain_cli.parameters import check_parameters

        check_parameters(problem)
        done.append("parameters")
    if spec.check:
        from velgain_cli.check import check_rules

        check_rules(problem)
        done.append("check rules")
    if spec.optimize is not None:
        from velgain_cli.design.scoring import Design

        Design(problem)
        done.append("optimize")
    if spec.stance is not None and spec.stance.configs:
        from velgain_cli.stance import configurations

        configurations(problem)
        done.append("stance configurations")
    return done
