"""``velgain sweep``: gains along a joint, a model parameter or a path (IJRR Figure 11 style)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Optional

import typer

from velgain_cli.cli.common import (
    BalancedOpt,
    Compression,
    CompressionOpt,
    ForceOpt,
    LevelOpt,
    Method,
    ModelArg,
    OutOpt,
    PlotOpt,
    QOpt,
    SpecOpt,
    StreamOpt,
    assignments,
    begin_outputs,
    bind_inputs,
    command_line,
    load_problem,
)
from velgain_cli.cli.core import app
from velgain_cli.cli.map import MemoryOpt, _size, directions_of, summary
from velgain_cli.errors import InputError

if TYPE_CHECKING:
    import numpy as np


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
    level: LevelOpt = False,
    balanced: BalancedOpt = False,
    output: OutOpt = None,
    plot: PlotOpt = None,
    format_: StreamOpt = None,
    gains_: Annotated[str, typer.Option("--gains", help="Gains: comma list or all.")] = "all",
    directions: Annotated[Optional[str], typer.Option("--directions", help="Directions of the "
                          "figure: a comma list of balancing directions (best: the best "
                          "combination). Default: all, or with more than 12 the best combination "
                          "and the 11 with the largest |gain| over the sweep (98th percentile of "
                          "the first gain drawn, G_omega).")] = None,
    method: Annotated[Method, typer.Option(help="Calculation method.")] = Method.augmented,
    force: ForceOpt = False,
    memory: MemoryOpt = None,
    compression: CompressionOpt = Compression.lzf,
) -> None:
    """Gains along one joint or model parameter, or along a path (IJRR Figure 11 style), with
    the position gain (integral of the velocity gain) along joint sweeps and paths."""
    import numpy as np

    from velgain_cli import api_grid
    from velgain_cli.runtime.progress import progress_bar
    from velgain_cli.values import parse_number, split_assignment

    wanted = api_grid.parse_gains(gains_)
    if (param is None) == (path is None):
        raise InputError("--param: give exactly one of --param NAME=START:STOP:N or --path FILE")
    tx = begin_outputs([("-o", output), ("--plot", plot)], model, spec, force,
                       inputs=[("--path", path)])
    problem = load_problem(model, spec, level=level, balanced=balanced)
    bind_inputs(tx, problem)
    chosen = directions_of(problem, directions)  # checked before the sweep is computed
    fixed = assignments(q)
    if path is not None:
        if series is not None:
            raise InputError("--series: not with --path (a path is one curve)")
        qpos = _read_path(problem, path, fixed)
        run = api_grid.sweep_path(problem, qpos, wanted, method.value)
        label = f"along {path.name} ({len(qpos)} points, {{gain}})"
    else:
        assert param is not None  # exactly one of --param, --path (checked above)
        ser = None
        if series is not None:
            name, vals = split_assignment(series, "--series")
            ser = (name, np.array([parse_number(v, f"--series {name}") for v in vals.split(",")]))
        n = _size(problem, param) * (len(ser[1]) if ser is not None else 1)
        if format_ is not None and output is None and plot is None:
            from velgain_cli.api_grid import sweep_to_text

            if _joint_axes(problem, [param.rpartition("=")[0]] + ([] if ser is None else [ser[0]])):
                # only the table: compute and write it block by block
                with progress_bar(n, f"sweep {param.rpartition('=')[0]}") as tick:
                    sweep_to_text(problem, param, sys.stdout, format_.value, ser, wanted, fixed,
                                  method.value, tick, workers=None, memory=memory)
                return
        with progress_bar(n, f"sweep {param.rpartition('=')[0]}") as tick:
            run = api_grid.sweep(problem, param, ser, wanted, fixed, method.value, tick, workers=None,
                            memory=memory)
        ax = run.axes[0]
        label = f"of {{g}} ({{gain}}) over {ax.name} = {ax.values[0]:.4g}..{ax.values[-1]:.4g}"
    with tx:
        if output is not None:
            from velgain_cli.outputs.h5 import write_h5
            from velgain_cli.values import budget_of

            with tx.writing("-o") as tmp:
                write_h5(tmp, problem, run.grid, command_line(), zero=run.zero,
                         position=run.position, compression=compression.value, workers=None,
                         budget=budget_of(memory))
        if plot is not None:
            from velgain_cli.plots import sweep_figure

            shown: list[str] = [g for g in ("G_omega", "G_v") if g in wanted] or list(wanted[:1])
            with tx.writing("--plot") as tmp:
                sweep_figure(problem, run.grid, shown, tmp, position=run.position,
                             zero=run.zero_series, directions=chosen)
    if format_ is not None:
        from velgain_cli.outputs.text import stream_grid

        stream_grid(sys.stdout, run.grid, format_.value, workers=None)
        return
    if path is None:
        summary(problem, run, output, plot)
    ser_axis = run.axes[1] if len(run.axes) > 1 else None
    for (g, gain), P in run.position.items():
        totals = np.asarray(P[-1])  # (S[, d]) with a series: one position gain per curve
        for j, at in enumerate([""] if ser_axis is None else
                               [f" at {ser_axis.name} = {v:.4g}" for v in ser_axis.values]):
            total = np.array2string(totals if ser_axis is None else totals[j], precision=6)
            typer.echo(f"position gain {label.format(g=g, gain=gain)}{at}: {total}")


def _joint_axes(problem, names: list[str]) -> bool:  # type: ignore[no-untyped-def]
    """Whether every axis is a joint (bad names: False, the in-memory path reports them)."""
    import numpy as np

    from velgain_cli.errors import VelgainError
    from velgain_cli.grid import make_axis

    try:
        return all(make_axis(problem, n, np.zeros(1), "--param").kind == "joint" for n in names)
    except VelgainError:
        return False


def _read_path(problem, path: Path, fixed: dict) -> np.ndarray:  # type: ignore[no-untyped-def]
    from velgain_cli.configurations import read_configurations
    from velgain_cli.model import joint_id, joint_qpos
    from velgain_cli.problem import joint_value
    from velgain_cli.runtime.textio import open_bounded

    with open_bounded(path, "--path") as fh:
        _, qpos = read_configurations(problem, fh, f"--path {path}")
    for n, v in fixed.items():
        jid = joint_id(problem.model, n, "-q")
        qpos[:, joint_qpos(problem.model, jid)] = joint_value(problem.model, jid, v, f"-q {n}")
    return qpos
