"""``velgain view``: the robot, its CoM and gains live in a browser (localhost)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from velgain_cli.cli.common import BalancedOpt, LevelOpt, ModelArg, QOpt, SpecOpt, assignments, load_problem
from velgain_cli.cli.core import app


@app.command()
def view(
    model: ModelArg = None,
    spec: SpecOpt = None,
    q: QOpt = None,
    level: LevelOpt = False,
    balanced: BalancedOpt = False,
    map_: Annotated[Optional[Path], typer.Option("--map", help="A map file (velgain map -o "
                    "FILE.h5) of this model and spec: its gain as an image; clicking a cell "
                    "poses the robot there.")] = None,
    host: Annotated[str, typer.Option("--host", help="Address to listen on (default: this "
                    "machine only).")] = "127.0.0.1",
    port: Annotated[int, typer.Option("--port", help="Port (0: any free one).")] = 8080,
) -> None:
    """The robot, its CoM and gains live in a browser: a slider per balancing joint, the gains
    ranked, the CoM velocity step as an arrow, a map to click. Ctrl-C stops it."""
    import sys

    from velgain_cli.errors import InputError
    from velgain_cli.view import serve

    if q == ["-"]:
        raise InputError("-q -: not with view (one configuration; give NAME=VALUE)")
    fixed = assignments(q)

    def load(lv: bool, bal: bool):  # type: ignore[no-untyped-def]
        return load_problem(model, spec, level=lv, balanced=bal)

    def ready(addr) -> None:  # type: ignore[no-untyped-def]
        sys.stdout.write(f"velgain view: serving {addr.url} (Ctrl-C stops)\n")
        sys.stdout.flush()

    serve(load, fixed, level, balanced, map_, host, port, ready)
