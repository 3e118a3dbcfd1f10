"""``velgain models``: the shipped models and specs."""

from __future__ import annotations

import sys
from pathlib import Path

import typer

from .app import app
from .common import stdout_console


@app.command()
def models() -> None:
    """The shipped models and specs."""
    from rich.table import Table

    from ..model import shipped_models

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
    stdout_console().print(t)


def _describe(path: Path) -> str:
    text = path.read_text(errors="replace")
    if "<!--" in text:
        body = text.split("<!--", 1)[1].split("-->", 1)[0].strip()
        return body.splitlines()[0].strip().rstrip(".")
    return ""
