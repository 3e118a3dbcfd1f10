"""``velgain spec``: the spec reference (JSON Schema or Markdown), or check a spec file."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from velgain_cli.cli.common import bound_checks
from velgain_cli.cli.core import app
from velgain_cli.errors import InputError


@app.command("spec")
def spec_cmd(
    file: Annotated[Optional[Path], typer.Argument(help="A spec file to check (parsed, and bound "
                    "to MODEL when given).", show_default=False)] = None,
    model: Annotated[Optional[str], typer.Option("--model", "-m", help="Model to bind the spec "
                     "to (a path or a shipped name); default: the spec's model:.")] = None,
    schema: Annotated[bool, typer.Option("--schema", help="Print the spec's JSON Schema.")] = False,
    reference: Annotated[bool, typer.Option("--reference", help="Print the spec reference "
                         "(Markdown: every key, type, default, unit, meaning).")] = False,
) -> None:
    """The spec's JSON Schema (--schema) or reference (--reference), or check a spec file."""
    from velgain_cli.spec import reference as spec_reference

    if sum([schema, reference, file is not None]) != 1:
        raise InputError("velgain spec: give exactly one of --schema, --reference or a spec FILE")
    if schema:
        typer.echo(spec_reference.json_schema_text())
        return
    if reference:
        typer.echo(spec_reference.markdown(), nl=False)
        return
    assert file is not None
    from velgain_cli.spec import load_spec

    parsed = load_spec(file)
    if model is not None or parsed.model is not None:
        from velgain_cli import api

        p = api.load(model, file)
        checked = bound_checks(p)
        typer.echo(f"{file}: valid; bound to {p.loaded.path.name}: {p.frame.kind} analysis, "
                   f"contact {', '.join(p.contact_joints)}, balancing "
                   f"{', '.join(p.direction_names)}" + (f"; checked {', '.join(checked)}" if checked else ""))
    else:
        typer.echo(f"{file}: valid (not bound to a model: give --model to check the names)")
