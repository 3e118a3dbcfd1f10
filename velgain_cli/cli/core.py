"""The Typer application and the entry point: one place turns every failure into one line.

Exit codes (design document §3):

* 0 success; also when the reader of stdout goes away (a broken pipe ends the run quietly, as
  ``head`` expects, so ``set -o pipefail`` pipelines do not fail);
* 1 a rule, tolerance or balance failed (``check``, ``verify``);
* 2 bad input, or an I/O fault (a full disk, a file-size limit, an I/O error, a closed stdin or
  stdout): one line ``velgain: error: …`` naming the file or stream and the cause;
* 70 an internal error (one line; the traceback only with ``VELGAIN_DEBUG=1``);
* 130 / 143 interrupted by SIGINT / SIGTERM (every output as it was, no temporaries left).
"""

from __future__ import annotations

import contextlib
import os
import sys
import warnings
from collections.abc import Callable, MutableMapping
from typing import Any

import typer

from velgain_cli.errors import VelgainError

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
    ctx: typer.Context,
    strict_inertia: bool = typer.Option(False, "--strict-inertia", help="Refuse models whose "
                                        "inertias MuJoCo would refuse, instead of repairing them "
                                        "(nearest valid inertia, one warning per model)."),
) -> None:
    """Options for every command (before the command name)."""
    from velgain_cli import bind
    from velgain_cli.arguments import cli_names
    from velgain_cli.values import memory_budget

    memory_budget()  # VELGAIN_MEMORY, read by any command: refused alike by every one of them
    bind.STRICT_INERTIA = strict_inertia
    # while the command runs, the library's messages name its options (-q, --workers, ...), not
    # the Python keywords (q, workers, ...): velgain_cli/arguments.py
    ctx.with_resource(cli_names())


#: Every command and the module of this package that defines it, in the order ``--help`` lists
#: them. A run imports only the module of its command (each import costs start-up time).
COMMANDS: dict[str, str] = {
    "gains": "gains", "map": "map", "sweep": "sweep", "check": "check", "verify": "verify",
    "balance": "balance", "controller": "controller", "stance": "stance", "compare": "stance", "hyq": "hyq",
    "optimize": "optimize", "study": "study", "view": "view", "spec": "spec", "models": "models",
}


def load_commands(argv: list[str] | None) -> None:
    """Register the command that ``argv`` names (its first word that is not an option), or every
    command when it names none or an unknown one (help, suggestions)."""
    import importlib

    name = next((a for a in argv if not a.startswith("-")), None) if argv is not None else None
    mods = [COMMANDS[name]] if name in COMMANDS else list(dict.fromkeys(COMMANDS.values()))
    for mod in mods:
        importlib.import_module(f"{__package__}.{mod}")


#: The command line of this run (for provenance in output files).
ARGV: list[str] = []
#: Exit code of an unexpected internal error (BSD sysexits EX_SOFTWARE).
EXIT_INTERNAL = 70


def one_line(msg: object) -> str:
    """``msg`` folded onto one line."""
    return " ".join(str(msg).split())


def main(argv: list[str] | None = None, *, to_exit: bool = False) -> int:
    """Run the CLI and return its exit code (see the module docstring); the caller's signal
    handlers are put back afterwards. ``to_exit`` (the console entry point, :func:`run`):
    velgain's handlers stay to the process's exit instead, where Python's own would raise
    KeyboardInterrupt, with a traceback, into the last steps; a signal on the way out of a
    finished command is one line (every output was written), after it only noted."""
    signals, restore = _prepare()
    try:
        code = _main(argv, signals)
        if to_exit:
            signals.hold_to_exit()
    except signals.Interrupted as e:
        if not to_exit:
            restore()
            raise
        signals.hold_to_exit()
        sys.stderr.write(f"velgain: {e}; every output was written first\n")
        return e.exit_code
    except BaseException:
        if not to_exit:
            restore()
        raise
    if not to_exit:
        restore()
    return code


def _prepare() -> tuple[Any, Callable[[], None]]:
    """Warnings as one line each, velgain's signal handlers installed: the signals module and
    the function that puts the previous handlers back."""

    def _warn(message, category, filename, lineno, file=None, line=None):  # type: ignore[no-untyped-def]
        sys.stderr.write(f"velgain: warning: {one_line(message)}\n")

    warnings.showwarning = _warn
    from velgain_cli.runtime import signals
    return signals, signals.install()


def _main(argv: list[str] | None, signals: Any) -> int:
    try:  # typer >= 0.20 vendors click
        from typer._click import exceptions as click
    except ImportError:  # pragma: no cover - older typer
        import click.exceptions as click  # type: ignore[no-redef]

    _guard_std_streams()
    ARGV[:] = list(sys.argv[1:] if argv is None else argv)
    load_commands(ARGV)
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
    except signals.Interrupted as e:
        what = "every output was written first" if e.committed else \
            e.kept or "no output file was changed"
        sys.stderr.write(f"velgain: {e}; {what}\n")
        return e.exit_code
    except (typer.Abort, KeyboardInterrupt):
        sys.stderr.write("velgain: interrupted by SIGINT; no output file was changed\n")
        return 130
    except BrokenPipeError:
        _quiet_stdout()
        return 0
    except SystemExit as e:  # click turns a broken pipe into exit(1) behind a flush wrapper
        if type(sys.stdout).__name__ == "PacifyFlushWrapper":
            _quiet_stdout()
            return 0
        return e.code if isinstance(e.code, int) else 2
    except UnicodeEncodeError as e:  # CSV/text data holding a name stdout cannot encode
        import codecs

        enc = getattr(sys.stdout, "encoding", None) or ""
        bad = e.object[e.start:e.end] if isinstance(e.object, str) else ""
        try:  # by codec, not by name: 'latin-1' is 'iso8859-1', cp1252 says 'charmap'
            enc = codecs.lookup(enc).name
            bad.encode(enc)
        except UnicodeEncodeError:
            pass  # stdout's encoding is the one that cannot hold it
        except LookupError:
            return _internal(e)
        else:
            return _internal(e)
        sys.stderr.write(f"velgain: error: standard output's encoding ({enc}) cannot hold "
                         f"{bad!r}; set PYTHONIOENCODING=utf-8 (or write to a file)\n")
        return 2
    except OSError as e:  # an I/O fault outside an output transaction: stdout, mostly
        where = getattr(e, "filename", None) or "standard output"
        what = one_line(e.strerror or e)[:300]
        sys.stderr.write(f"velgain: error: {what if what.startswith(where) else where + ': ' + what}\n")
        return 2
    except Exception as e:  # the last resort: one line, not a traceback
        return _internal(e)


def _internal(e: BaseException) -> int:
    """An unexpected error: one line on stderr (the traceback with VELGAIN_DEBUG=1), exit 70."""
    if os.environ.get("VELGAIN_DEBUG") == "1":
        import traceback

        traceback.print_exception(e)
    sys.stderr.write(f"velgain: internal error: {type(e).__name__}: {one_line(e)[:500]} "
                     "(please report it; VELGAIN_DEBUG=1 shows the traceback)\n")
    return EXIT_INTERNAL


class _Closed:
    """Stands for a standard stream that was closed when velgain started."""

    encoding = "utf-8"
    errors = "strict"
    closed = False

    def __init__(self, name: str) -> None:
        self.name = name

    def _fail(self, *args: object, **kw: object) -> None:
        import errno

        raise OSError(errno.EBADF, f"standard {self.name} is closed", f"standard {self.name}")

    write = read = readline = flush = fileno = _fail

    def isatty(self) -> bool:
        return False

    def __iter__(self) -> _Closed:
        self._fail()
        return self


def _guard_std_streams() -> None:
    """A closed fd 0/1/2 gets /dev/null underneath (so that no file opened later — an output's
    temporary — takes its number and receives stray writes), and the Python stream a stand-in
    that fails with one clear line when used."""
    for fd, mode in ((0, os.O_RDONLY), (1, os.O_WRONLY), (2, os.O_WRONLY)):
        try:
            os.fstat(fd)
        except OSError:
            nul = os.open(os.devnull, mode)
            if nul != fd:
                os.dup2(nul, fd)
                os.close(nul)
            if fd == 0:
                sys.stdin = _Closed("input")  # type: ignore[assignment]
            elif fd == 1:
                sys.stdout = _Closed("output")  # type: ignore[assignment]
            elif fd == 2:
                sys.stderr = open(os.devnull, "w")  # noqa: SIM115
    if sys.stdin is None:
        sys.stdin = _Closed("input")  # type: ignore[assignment]
    if sys.stdout is None:
        sys.stdout = _Closed("output")  # type: ignore[assignment]


def _quiet_stdout() -> None:
    """After a broken pipe: nothing more reaches stdout, and the final flush does not fail."""
    try:
        nul = os.open(os.devnull, os.O_WRONLY)
        os.dup2(nul, sys.stdout.fileno())
        os.close(nul)
    except (OSError, ValueError, AttributeError):
        pass


#: Environment variables that set how many threads numpy's BLAS runs (OpenBLAS, which numpy's
#: and scipy's wheels bundle; OpenMP builds; MKL). If none is set, a velgain process asks
#: OpenBLAS for one.
BLAS_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def one_blas_thread(environ: MutableMapping[str, str]) -> None:
    """One BLAS thread unless the user chose a number: velgain's matrices are small and it runs
    its own worker processes, so a BLAS thread pool only competes with them (starting one costs
    ~0.1 s of CPU in every process, spinning after large products more). Must run before numpy
    is imported."""
    if not any(environ.get(v) for v in BLAS_THREAD_VARS):
        environ["OPENBLAS_NUM_THREADS"] = "1"


def run() -> None:
    """Console entry point. Exits without the interpreter's teardown (freeing every array and
    module of a large map takes a noticeable part of a second); output is flushed first."""
    one_blas_thread(os.environ)
    code = main(to_exit=True)
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        pass
    except OSError as e:  # e.g. a full disk behind a redirected stdout
        if code == 0:
            sys.stderr.write(f"velgain: error: standard output: {e.strerror or e}\n")
            code = 2
    with contextlib.suppress(OSError, ValueError):
        sys.stderr.flush()
    os._exit(code)
