"""The ``velgain`` command line (design document §3). Thin: each command parses its options,
calls one library function and renders; :mod:`.app` holds the Typer app and the one place that
turns failures into one line and an exit code.

A new command is a module here with ``@app.command()`` and one import line below.
"""

from . import (  # noqa: F401  (commands)
    balance,
    check,
    gains,
    hyq,
    map,
    models,
    optimize,
    spec,
    stance,
    study,
    sweep,
    verify,
)
from .app import EXIT_INTERNAL, app, main, run

__all__ = ["EXIT_INTERNAL", "app", "main", "run"]
