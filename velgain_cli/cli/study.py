"""``velgain study``: a sampled design study over the spec's ``parameters:``."""

from __future__ import annotations

import enum
import math
import os
import signal
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from velgain_cli.cli.common import (
    Bands,
    BandsOpt,
    ForceOpt,
    ModelArg,
    OutOpt,
    PlotOpt,
    SchedulerOpt,
    SpecOpt,
    WorkersOpt,
    begin_outputs,
    bind_inputs,
    command_line,
    load_problem,
    stderr_console,
    stdout_console,
    wrote,
)
from velgain_cli.cli.core import app


class SampleMethod(str, enum.Enum):
    sobol = "sobol"
    lhs = "lhs"
    grid = "grid"


class SummaryFormat(str, enum.Enum):
    table = "table"
    json = "json"


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


@app.command()
def study(
    model: ModelArg = None,
    spec: SpecOpt = None,
    *,
    samples: Annotated[int, typer.Option("--samples", "-n", help="Designs to sample (grid: at "
                       "most this many, k per free parameter).", show_default=False)],
    seed: Annotated[int, typer.Option("--seed", help="Seed of the sampling.")] = 0,
    method: Annotated[SampleMethod, typer.Option("--method", help="Sampling: scrambled Sobol, "
                      "Latin hypercube or a full grid over the free parameters.")]
    = SampleMethod.sobol,
    workers: WorkersOpt = 1,
    scheduler: SchedulerOpt = None,
    output: OutOpt = None,
    plot: PlotOpt = None,
    bands: BandsOpt = Bands.paper,
    format_: Annotated[SummaryFormat, typer.Option("--format", "-f", help="table or json.")]
    = SummaryFormat.table,
    force: ForceOpt = False,
) -> None:
    """A sampled design study: the optimize score of many designs, in parallel. Samples the spec's
    parameters within their bounds (and sums), scores each design with the spec's optimize:
    section, writes /designs and /score to -o (rerun to resume), prints the best design and
    each parameter's sensitivity; Ctrl-C stops, keeping finished batches."""
    from velgain_cli.design.study import run_study
    from velgain_cli.runtime import signals
    from velgain_cli.runtime.progress import progress_bar
    from velgain_cli.runtime.transaction import real

    # -o is the study's own resumable file (rewritten whole as batches finish); the figure is
    # an output transaction of its own
    tx = begin_outputs([("-o", output), ("--plot", plot)], model, spec, force)
    problem = load_problem(model, spec)
    bind_inputs(tx, problem)
    try:
        with progress_bar(samples, "study") as tick:
            res = run_study(problem, samples, seed, method.value, workers, scheduler, output,
                            command_line(), progress=None if tick is None else tick,
                            handle_signals=True)
    except KeyboardInterrupt:  # a second Ctrl-C: the finished batches are in the file
        kept = f"; finished batches kept in {output}: rerun to resume" \
            if output is not None and output.is_file() else ""
        sys.stderr.write(f"velgain: interrupted{kept}\n")
        raise typer.Exit(code=130) from None
    try:
        _report(problem, res, tx, plot, format_, workers, scheduler, output, bands.value)
    except signals.Interrupted as e:  # the study file is written already: say so
        if output is not None and res.computed and Path(output).exists() \
                and not real(Path(output)) == real(Path(os.devnull)):
            e.kept = f"the study was written to {output} (rerun the command to resume)" + \
                ("; no figure written" if plot is not None else "")
        raise


def _report(problem: Any, res: Any, tx: Any, plot: Any, format_: SummaryFormat, workers: int,
            scheduler: str | None, output: Any, bands: str = "paper") -> None:
    """The figure, the summary and the interrupt's exit of a finished (or stopped) study."""
    from velgain_cli.design.study import sensitivity
    from velgain_cli.parameters import with_values

    sens = sensitivity(res.designs, res.score)
    i = res.best_index
    if plot is not None:
        if i is None:
            stderr_console().print("velgain: warning: no design computed: no figure written",
                                   markup=False)
            plot = None
        else:
            from velgain_cli.plots import study_figure

            with tx, tx.writing("--plot") as tmp:
                study_figure(problem, with_values(problem, res.best_values(), "study"), res,
                             sens, tmp, bands=bands)
    done = int(res.done.sum())
    rate = res.computed / res.seconds if res.computed and res.seconds > 0 else None
    if format_ is SummaryFormat.json:
        out: dict[str, Any] = {
            "model": str(problem.loaded.path), "output": None if output is None else str(output),
            "method": res.method, "seed": res.seed, "samples": res.samples,
            "designs": len(res.designs), "done": done, "computed": res.computed,
            "candidates": res.candidates, "feasible_share": len(res.designs) / res.candidates,
            "workers": None if scheduler else workers, "scheduler": scheduler,
            "seconds": res.seconds, "designs_per_second": rate,
            "interrupted": res.interrupted is not None,
            "best": None if i is None else {
                "index": i, "score": float(res.score[i]), "values": res.best_values(),
                "region_scores": [float(v) for v in res.region_score[i]]},
            "sensitivity": {n: {"free": f, "correlation": _num(s.correlation),
                                "effect": _num(s.effect)}
                            for n, f, s in zip(res.names, res.free, sens)},
        }
        from velgain_cli.outputs import strict as strict_json

        typer.echo(strict_json.dumps(out, indent=2))
    else:
        _table(problem, res, sens, rate, workers, scheduler, output, plot)
    if res.interrupted is not None:
        name = "SIGINT" if res.interrupted == signal.SIGINT else "SIGTERM"
        kept = f"; kept in {output}: rerun the same command to resume" \
            if output is not None and output.is_file() else ""
        sys.stderr.write(f"velgain: interrupted ({name}): {done} of {len(res.designs)} designs "
                         f"done{kept}\n")
        raise typer.Exit(code=128 + int(res.interrupted))


def _table(problem: Any, res: Any, sens: Any, rate: float | None, workers: int,
           scheduler: str | None, output: Any, plot: Any) -> None:
    from velgain_cli.cli.common import fmt
    from velgain_cli.cli.plain import Table

    i = res.best_index
    done = int(res.done.sum())
    head = f"study {problem.loaded.path.name}: {done} of {len(res.designs)} designs " \
           f"({res.method}, seed {res.seed})"
    head += "" if i is None else f", best score {res.score[i]:.6g} (design {i})"
    t = Table(title=head)
    for c in ("parameter", "best", "bounds", "correlation", "effect"):
        t.add_column(c)
    for k, (n, s) in enumerate(zip(res.names, sens)):
        b = problem.spec.parameters[n].bounds
        best = "-" if i is None else fmt(float(res.designs[i, k]))
        t.add_row(n + ("" if res.free[k] else " (sum)"), best, f"[{b[0]:g}, {b[1]:g}]",
                  fmt(s.correlation, 3), fmt(s.effect, 3))
    con = stdout_console()
    con.print(t)
    con.print("correlation: of the parameter with the score; effect: range of the mean score "
              "over the parameter's quantile bins (parameters joined by a sum move together)",
              markup=False)
    if res.computed:
        where = f"scheduler {scheduler}" if scheduler else f"{workers} worker" + \
            ("s" if workers > 1 else "")
        con.print(f"computed {res.computed} designs in {res.seconds:.3g} s "
                  f"({rate:.4g} designs/s, {where}; start-up {res.startup_seconds:.3g} s)",
                  markup=False)
    wrote(con, [("study", output if res.computed else None), ("figure", plot)])
