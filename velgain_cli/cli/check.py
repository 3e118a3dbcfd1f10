"""``velgain check``: the CI gate on the spec's ``check:`` rules."""

from __future__ import annotations

import csv
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from velgain_cli.cli.common import (
    ForceOpt,
    Format,
    ModelArg,
    QOpt,
    SpecOpt,
    assignments,
    begin_outputs,
    bind_inputs,
    load_problem,
    stdout_console,
)
from velgain_cli.cli.core import app


@app.command()
def check(
    model: ModelArg = None,
    spec: SpecOpt = None,
    q: QOpt = None,
    format_: Annotated[Format, typer.Option("--format", "-f", help="table or json (csv: one row "
                       "per rule).")] = Format.table,
    junit: Annotated[Optional[Path], typer.Option("--junit", help="Also write a JUnit XML "
                     "report (one test case per rule).")] = None,
    force: ForceOpt = False,
) -> None:
    """CI gate: evaluate the spec's check: rules. Exit 0 if all pass, 1 if any fails."""
    from velgain_cli.check import junit_xml, run_checks

    tx = begin_outputs([("--junit", junit)], model, spec, force)
    problem = load_problem(model, spec)
    bind_inputs(tx, problem)
    results = run_checks(problem, problem.configuration(assignments(q)))
    suite = f"velgain check {problem.loaded.path.name}"
    with tx:
        if junit is not None:
            with tx.writing("--junit") as tmp:
                tmp.write_text(junit_xml(results, suite), encoding="utf-8")
    failed = [r for r in results if not r.passed]
    if format_ is Format.json:
        from velgain_cli.outputs import strict as strict_json

        typer.echo(strict_json.dumps({"model": str(problem.loaded.path), "passed": not failed,
                               "rules": [r.__dict__ for r in results]}, indent=2))
    elif format_ is Format.csv:
        w = csv.writer(sys.stdout, lineterminator="\n")
        w.writerow(["rule", "passed", "limit", "worst_value", "points", "message"])
        for r in results:
            w.writerow([r.name, int(r.passed), r.limit, r.worst_value, r.points, r.message])
    else:
        from velgain_cli.cli.plain import Markup, Table

        t = Table(title=suite)
        for c in ("rule", "result", "limit", "points", "worst point"):
            t.add_column(c)
        for r in results:
            t.add_row(r.name, Markup("[green]pass[/]") if r.passed else Markup("[red]FAIL[/]"), r.limit,
                      str(r.points), r.message)
        con = stdout_console()
        con.print(t)
        con.print(f"{len(results) - len(failed)} passed, {len(failed)} failed")
    if failed:
        raise typer.Exit(code=1)
