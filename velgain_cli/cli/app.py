"""The Typer application and the entry point: one place turns every failure into one line.

A :class:`~velgain_cli.errors.VelgainError` or a usage error → one line on stderr, exit 2; an
unexpected internal error → ``velgain: internal error: …``, exit 70 (the traceback only with
``VELGAIN_DEBUG=1``); SIGINT → exit 130.
"""

from __future__ import annotations

import os
import sys
import warnings

import typer

from ..errors import VelgainError

app = typer.Typer(
    name="velgain",
    help="Balance velocity gains (Featherstone, IJRR 2016) for any URDF/MJCF robot: how "
    "physically able it is to balance. Units: rad and m (a 'deg' suffix means degrees).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

@app.callback()
def _options(
    strict_inertia: bool = typer.Option(False, "--strict-inertia", help="Refuse models whose "
                                        "inertias MuJoCo would refuse, instead of repairing them "
                                        "(nearest valid inertia, one warning per model)."),
) -> None:
    """Options for every command (before the command name)."""
    from .. import problem

    problem.STRICT_INERTIA = strict_inertia


#: The command line of this run (for provenance in output files).
ARGV: list[str] = []
#: Exit code of an unexpected internal error (BSD sysexits EX_SOFTWARE).
EXIT_INTERNAL = 70


def one_line(msg: object) -> str:
    """``msg`` folded onto one line."""
    return " ".join(str(msg).split())


def main(argv: list[str] | None = None) -> int:
    """Run the CLI and return its exit code (see the module docstring)."""
    try:  # typer >= 0.20 vendors click
        from typer._click import exceptions as click
    except ImportError:  # pragma: no cover - older typer
        import click.exceptions as click  # type: ignore[no-redef]

    def _warn(message, category, filename, lineno, file=None, line=None):  # type: ignore[no-untyped-def]
        sys.stderr.write(f"velgain: warning: {one_line(message)}\n")

    warnings.showwarning = _warn
    ARGV[:] = list(sys.argv[1:] if argv is None else argv)
    cmd = typer.main.get_command(app)
    try:
        rv = cmd.main(args=argv, prog_name="velgain", standalone_mode=False)
        return rv if isinstance(rv, int) else 0
    except VelgainError as e:
        sys.stderr.write(f"velgain: error: {one_line(e)}\n")
        return 2
    except click.NoArgsIsHelpError as e:
        sys.stderr.write((e.ctx.get_help() if e.ctx else "") + "\n")
        return 2
    except click.UsageError as e:
        where = f" (see velgain {e.ctx.info_name} --help)" if e.ctx and e.ctx.info_name != \
            "velgain" else " (see velgain --help)"
        sys.stderr.write(f"velgain: error: {one_line(e.format_message())}{where}\n")
        return 2
    except typer.Exit as e:
        return int(getattr(e, "exit_code", 0) or 0)
    except typer.Abort:
        sys.stderr.write("velgain: interrupted\n")
        return 130
    except KeyboardInterrupt:
        sys.stderr.write("velgain: interrupted; no output file was written\n")
        return 130
    except BrokenPipeError:
        return 0
    except Exception as e:  # the last resort: one line, not a traceback
        if os.environ.get("VELGAIN_DEBUG") == "1":
            import traceback

            traceback.print_exc()
        sys.stderr.write(f"velgain: internal error: {type(e).__name__}: {one_line(e)[:500]} "
                         "(please report it; VELGAIN_DEBUG=1 shows the traceback)\n")
        return EXIT_INTERNAL


def run() -> None:
    """Console entry point. Exits without the interpreter's teardown (freeing every array and
    module of a large map takes a noticeable part of a second); output is flushed first."""
    code = main()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except BrokenPipeError:
        pass
    os._exit(code)
