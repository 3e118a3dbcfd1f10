"""``velgain controller``: the balance controller's plant, gains and poles to deploy (JSON, YAML
or a C header), optionally scheduled over a posture joint, each entry validated in MuJoCo."""

from __future__ import annotations

import enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from velgain_cli.cli.common import (
    ForceOpt,
    ModelArg,
    QOpt,
    SpecOpt,
    assignments,
    begin_outputs,
    bind_inputs,
    command_line,
    load_problem,
    stderr_console,
)
from velgain_cli.cli.core import app


class Format(str, enum.Enum):
    json = "json"
    yaml = "yaml"
    c = "c"


@app.command("controller")
def controller_cmd(
    model: ModelArg = None,
    spec: SpecOpt = None,
    q: QOpt = None,
    *,
    joint: Annotated[str, typer.Option("--joint", "-j", help="The balancing joint J (an actuated "
                     "or virtual joint of the spec, or best: their best combination at each "
                     "entry's balanced start); the others are held.")],
    time_constant: Annotated[Optional[float], typer.Option("--time-constant", "--tau",
                             help="Closed-loop time constant τ [s]: all three poles at -1/τ. "
                             "Default: each entry's T_c.")] = None,
    schedule: Annotated[Optional[str], typer.Option("--schedule", help="JOINT=START:STOP:N: one "
                        "entry per posture of JOINT (rad or m; 'deg' allowed), each designed and "
                        "validated at its own balanced posture.")] = None,
    format_: Annotated[Optional[Format], typer.Option("--format", "-f", help="json, yaml or c "
                       "(a C header). Default: from the -o suffix (.json, .yaml, .h), else "
                       "json.")] = None,
    output: Annotated[Optional[Path], typer.Option("-o", "--output", help="File to write "
                      "(default: standard output).")] = None,
    force: ForceOpt = False,
) -> None:
    """The balance controller of IJRR Eq. 46 to deploy: Y1, Y2, T_c, G_v, H_pp, c_z, the gains
    and the closed-loop poles; exit 1 when an entry's validation run did not end balanced."""
    from velgain_cli.balance.export import controller_export, controller_record
    from velgain_cli.balance.render import SUFFIXES, render
    from velgain_cli.runtime.progress import progress_bar

    fmt = format_.value if format_ is not None else \
        SUFFIXES.get(output.suffix.lower(), "json") if output is not None else "json"
    tx = begin_outputs([("-o", output)], model, spec, force)
    problem = load_problem(model, spec)
    bind_inputs(tx, problem)
    with progress_bar(1000, f"controller {joint}") as tick:
        export = controller_export(problem, problem.configuration(assignments(q)), joint,
                                   tau=time_constant, schedule=schedule, progress=tick)
    text = render(controller_record(export, command_line()), fmt)
    with tx:
        if output is not None:
            with tx.writing("-o") as path:
                Path(path).write_text(text, encoding="utf-8")
    if output is None:
        typer.echo(text, nl=False)
    for e in export.entries:
        if not e.run.balanced:
            where = "" if export.schedule is None else f" at {export.schedule} = {e.posture:.6g}"
            stderr_console().print(f"velgain: warning: the validation run{where} did not end "
                                   f"balanced: {e.run.reason}", markup=False)
    if not export.validated:
        raise typer.Exit(code=1)
