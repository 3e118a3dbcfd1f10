"""``velgain optimize``: design optimisation over the spec's ``parameters:``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from velgain_cli.cli.common import (
    Bands,
    BandsOpt,
    ForceOpt,
    Format,
    ModelArg,
    PlotOpt,
    SchedulerOpt,
    SpecOpt,
    WorkersOpt,
    begin_outputs,
    bind_inputs,
    load_problem,
    stdout_console,
    wrote,
)
from velgain_cli.cli.core import app
from velgain_cli.errors import InputError


@app.command()
def optimize(
    model: ModelArg = None,
    spec: SpecOpt = None,
    output_model: Annotated[Optional[Path], typer.Option("--output-model", help="Write the "
                            "optimised model (MJCF).")] = None,
    plot: PlotOpt = None,
    bands: BandsOpt = Bands.paper,
    format_: Annotated[Format, typer.Option("--format", "-f", help="table or json.")] = Format.table,
    workers: WorkersOpt = 1,
    scheduler: SchedulerOpt = None,
    force: ForceOpt = False,
) -> None:
    """Design optimisation over the spec's parameters (the spec's optimize: section). With
    differential evolution, --workers (forked local processes) or --scheduler (Dask) score each population."""
    from velgain_cli.design.optimize import optimize as run_opt
    from velgain_cli.parameters import output_model_xml, with_values
    from velgain_cli.runtime.progress import progress_bar

    tx = begin_outputs([("--output-model", output_model), ("--plot", plot)], model, spec, force)
    problem = load_problem(model, spec)
    bind_inputs(tx, problem)
    if problem.spec.optimize is None:
        raise InputError(f"{problem.spec.path or 'spec'}: optimize: the spec has no optimize: "
                         "section")
    total = problem.spec.optimize.maxiter
    with progress_bar(total, "optimize") as tick:
        res = run_opt(problem, None if tick is None else (lambda n, s: tick(min(n, total))),
                      workers=workers, scheduler=scheduler)
    best = with_values(problem, res.values, "optimize")
    with tx:
        if output_model is not None:
            with tx.writing("--output-model") as tmp:
                tmp.write_text(output_model_xml(best), encoding="utf-8")
        if plot is not None:
            from velgain_cli.plots import before_after_figure

            with tx.writing("--plot") as tmp:
                before_after_figure(problem, best, tmp, bands=bands.value)
    if format_ is Format.json:
        from velgain_cli.outputs import strict as strict_json

        typer.echo(strict_json.dumps({"score": res.score, "start_score": res.start_score,
                               "values": res.values, "start_values": res.start_values,
                               "evaluations": res.evaluations}, indent=2))
        return
    from velgain_cli.cli.plain import Table

    t = Table(title=f"optimize {problem.loaded.path.name}: score {res.start_score:.6g} -> "
              f"{res.score:.6g} ({res.evaluations} designs evaluated)")
    for c in ("parameter", "start", "best", "bounds"):
        t.add_column(c)
    for n, v in res.values.items():
        b = problem.spec.parameters[n].bounds
        t.add_row(n, f"{res.start_values[n]:.6g}", f"{v:.6g}",
                  f"[{b[0]:g}, {b[1]:g}]" if b is not None else "")
    con = stdout_console()
    con.print(t)
    wrote(con, [("model", output_model), ("figure", plot)])
