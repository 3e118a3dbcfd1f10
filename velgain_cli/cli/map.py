"""``velgain map``: 2-D maps of the gains (IJRR Figure 8)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any, Optional

import typer

from velgain_cli.cli.common import (
    BalancedOpt,
    Bands,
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
    stdout_console,
    wrote,
)
from velgain_cli.cli.core import app
from velgain_cli.errors import InputError
from velgain_cli.names import MAP_EXTRAS

MemoryOpt = Annotated[Optional[str], typer.Option(
    "--memory", metavar="SIZE", help="Memory budget (e.g. 512M, 2G; default 512M): chunk sizes "
    "follow from it; a grid whose results do not fit is refused before it starts.")]


@app.command("map")
def map_cmd(
    model: ModelArg = None,
    spec: SpecOpt = None,
    x: Annotated[str, typer.Option("--x", help="First axis NAME=START:STOP:N (joint or spec "
                                   "parameter; 'deg' allowed).")] = ...,  # type: ignore[assignment]
    y: Annotated[str, typer.Option("--y", help="Second axis NAME=START:STOP:N.")] = ...,  # type: ignore[assignment]
    q: QOpt = None,
    level: LevelOpt = False,
    balanced: BalancedOpt = False,
    output: OutOpt = None,
    plot: PlotOpt = None,
    format_: StreamOpt = None,
    gains_: Annotated[str, typer.Option("--gains", help="Gains to compute and write: a comma "
                      "list of G_omega, G_v, G_m, G_o, Y1, Y2, combination (the best "
                      "combination's joint mix), or all. Spatial robots: G_min (of G_v) comes "
                      "with G_v, G_min_omega with G_omega; G_min names both, to draw them with "
                      "--plot-gain G_min.")] = "G_omega,G_v",
    plot_gain: Annotated[str, typer.Option("--plot-gain", help="Gain drawn in the figure "
                         "(vector gains of spatial robots are drawn as their norm; G_min: its "
                         "two norms).")] = "G_omega",
    directions: Annotated[Optional[str], typer.Option("--directions", help="Panels of the "
                          "figure: a comma list of balancing directions (best: the best "
                          "combination). Default: all, or with more than 12 the best combination "
                          "and the 11 with the largest |gain| over the map (98th percentile).")] = None,
    mark: Annotated[Optional[list[str]], typer.Option("--mark", help="Mark a configuration "
                    "LABEL=X:Y on the figure, with a stick drawing (repeatable).")] = None,
    bands: Annotated[Bands, typer.Option("--bands", help="G_omega colour bands: paper (IJRR "
                     "Fig. 8's fixed -1 ... -0.06) or auto (the same bands scaled to the data, "
                     "for robots whose gains are all small).")] = Bands.paper,
    method: Annotated[Method, typer.Option(help="Calculation method.")] = Method.augmented,
    force: ForceOpt = False,
    memory: MemoryOpt = None,
    compression: CompressionOpt = Compression.lzf,
) -> None:
    """2-D maps of the gains over two joints or parameters (IJRR Figure 8), one per balancing
    joint, virtual joint and the best combination."""
    from velgain_cli import api_grid
    from velgain_cli.runtime.progress import progress_bar

    wanted = api_grid.parse_gains(gains_, extras=MAP_EXTRAS)
    if plot is not None and plot_gain not in wanted:
        raise InputError(f"--plot-gain {plot_gain}: not among --gains {','.join(wanted)}")
    tx = begin_outputs([("-o", output), ("--plot", plot)], model, spec, force)
    problem = load_problem(model, spec, level=level, balanced=balanced)
    bind_inputs(tx, problem)
    chosen = directions_of(problem, directions)  # checked before the map is computed
    if plot is not None:
        from velgain_cli.evaluate import undefined_gain

        why = undefined_gain(problem, plot_gain)
        if why:
            raise InputError(f"--plot-gain {plot_gain}: nothing to draw: {why}")
    fixed = assignments(q)
    marks = _marks(problem, x, y, mark, fixed)  # checked before the map is computed
    if output is not None and plot is None and format_ is None and not mark:
        from velgain_cli.api_grid import can_stream, map_to_h5

        if can_stream(problem, x, y):  # only the file: stream it, one block of rows at a time
            with tx, tx.writing("-o") as tmp, progress_bar(
                    _size(problem, x, y), f"map {x.rpartition('=')[0]} x {y.rpartition('=')[0]}") as tick:
                res = map_to_h5(problem, x, y, tmp, command_line(), wanted, fixed,
                                method.value, tick, workers=None, memory=memory,
                                compression=compression.value, label=f"-o {output}")
            summary(problem, res, output, None)
            return
    with progress_bar(_size(problem, x, y), f"map {x.rpartition('=')[0]} x {y.rpartition('=')[0]}") as tick:
        run = api_grid.map(problem, x, y, wanted, fixed, method.value, tick, workers=None,
                      memory=memory)
    with tx:
        if output is not None:
            from velgain_cli.outputs.h5 import write_h5
            from velgain_cli.values import budget_of

            with tx.writing("-o") as tmp:
                write_h5(tmp, problem, run.grid, command_line(), zero=run.zero, base=run.base,
                         compression=compression.value, workers=None, budget=budget_of(memory))
        if plot is not None:
            from velgain_cli.plots import map_figure

            with tx.writing("--plot") as tmp:
                map_figure(problem, run.grid, plot_gain, tmp, marks, bands=bands.value,
                           directions=chosen)
    if format_ is not None:
        from velgain_cli.outputs.text import stream_grid

        stream_grid(sys.stdout, run.grid, format_.value, workers=None)
    else:
        summary(problem, run, output, plot)


def directions_of(problem: Any, text: str | None) -> list[str] | None:
    """``--directions a,b,best`` (map and sweep figures): the names, each a balancing direction
    of ``problem`` or ``best``; None when not given."""
    if text is None:
        return None
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise InputError("--directions: name at least one balancing direction")
    for name in names:
        if name != "best" and name not in problem.direction_names:
            from velgain_cli.errors import UnknownName

            raise UnknownName("balancing direction", name, [*problem.direction_names, "best"],
                              "--directions")
    return names


def _size(problem: Any, *axes: str) -> int:
    n = 1
    for a in axes:
        parts = a.rsplit(":", 1)
        n *= int(parts[1]) if len(parts) == 2 and parts[1].strip().isdigit() else 1
    return n


def _marks(problem: Any, x: str, y: str, mark: list[str] | None, fixed: dict) -> list:
    """The ``--mark`` configurations ``[(label, x, y, qpos or None)]``, each a point of the map
    (one outside its ranges is refused)."""
    from velgain_cli.grid import check_within, parse_axis
    from velgain_cli.values import parse_number, split_assignment

    if not mark:
        return []
    ax_x, ax_y = parse_axis(problem, x, "--x"), parse_axis(problem, y, "--y")
    base = problem.configuration(fixed)
    marks = []
    for item in mark or []:
        lab, val = split_assignment(item, "--mark")
        parts = val.split(":")
        if len(parts) != 2:
            raise InputError(f"--mark {item}: expected LABEL=X:Y (values of {ax_x.name} and "
                             f"{ax_y.name})")
        mx, my = (parse_number(v, f"--mark {lab}") for v in parts)
        check_within((ax_x, ax_y), (mx, my), f"--mark {item}")
        qm = None
        if ax_x.kind == ax_y.kind == "joint":
            m = problem.model
            qm = base.copy()
            qm[m.jnt_qposadr[m.joint(ax_x.name).id]] = mx
            qm[m.jnt_qposadr[m.joint(ax_y.name).id]] = my
        marks.append((lab, mx, my, qm))
    return marks


def summary(problem: Any, run: Any, output: Path | None, plot: Path | None) -> None:
    """The summary table of a map or sweep, then the files written."""
    from velgain_cli.cli.plain import Table

    rows, bad = run.summary()
    con = stdout_console()
    t = Table(title=f"{problem.loaded.path.name}: {' x '.join(a.name for a in run.axes)} "
              f"({_points(run)} points)")
    for c in ("direction", "gain", "min", "max", "share <= -0.1", "share > 0 (reversed sign)",
              "zero-crossing points"):
        t.add_column(c, justify="right" if c not in ("direction", "gain") else "left")
    for r in rows:
        t.add_row(*summary_cells(r))
    con.print(t)
    counts, noted = run.status_counts(), run.noted_bits()
    where = f"bits per point in {output}:/status" if output else "-o FILE writes /status per point"
    if bad or any(bit & noted for bit in counts):
        from velgain_cli.status import REASONS
    if bad:
        con.parts((f"{bad} point(s) with an undefined value (NaN; {where}):", "yellow"))
        for bit, k in counts.items():
            if not bit & noted:
                con.print(f"  {k} point(s), status {bit}: {REASONS[bit]}", markup=False)
    for bit, k in counts.items():  # bits that leave every value asked for defined
        if bit & noted:
            con.print(f"{k} point(s) with status {bit}, every value asked for defined "
                      f"({where}): {REASONS[bit]}", markup=False)
    wrote(con, [("HDF5", output), ("figure", plot)])


def summary_cells(r: Any) -> tuple[str, ...]:
    """A summary row's numbers (:class:`~velgain_cli.grid.summary.SummaryRow`) as table cells:
    4 significant digits, shares in per cent, blank where a column does not apply."""
    import math

    if r.count == 0:
        return (r.direction, r.label, "undefined", "", "", "", "")

    def share(x: float) -> str:
        return f"{x:.1%}" if math.isfinite(x) else ""

    return (r.direction, r.label, f"{r.min:.4g}", f"{r.max:.4g}", share(r.share_le),
            share(r.share_reversed),
            str(int(r.zero_crossings)) if math.isfinite(r.zero_crossings) else "")


def _points(run: Any) -> int:
    n = 1
    for s in run.shape:
        n *= s
    return n
