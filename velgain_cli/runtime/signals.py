"""SIGINT and SIGTERM handled alike at every stage of a run.

The CLI installs :func:`install`: a signal sets a flag and raises :class:`Interrupted` in the main
thread. Code that calls into libraries that may swallow the exception (h5py's weakref callbacks
catch a KeyboardInterrupt and go on) calls :func:`checkpoint` between chunks, which raises again
while the flag is set — an interrupt is never lost. Inside :func:`deferred` (the final renames of
an output transaction) the handler only sets the flag; the block finishes first.

Exit codes: 128 + the signal number (130 for SIGINT, 143 for SIGTERM).

``VELGAIN_TEST_PAUSE=stage`` (tests only) makes the process stop at ``stage`` — touching the file
named by ``VELGAIN_TEST_PAUSE_FILE`` — until a signal arrives, so that a test can deliver a signal
at a known stage without sleeping.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

#: The signals handled (both end the run: temporaries removed, exit 128 + number).
SIGNALS = (signal.SIGINT, signal.SIGTERM)

_state = {"signum": 0, "defer": 0, "installed": False}


class Interrupted(BaseException):
    """The run was interrupted by a signal (a BaseException, like KeyboardInterrupt)."""

    def __init__(self, signum: int, committed: bool = False) -> None:
        self.signum = signum
        self.committed = committed  # it arrived while the outputs were being renamed into place
        #: what the run had written when the signal came (said instead of "no output file was
        #: changed"), e.g. a study's resumable file written before its figure
        self.kept: str | None = None
        super().__init__(f"interrupted by {signal.Signals(signum).name}")

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


def _handler(signum: int, frame: object) -> None:
    _state["signum"] = _state["signum"] or signum
    if not _state["defer"]:
        raise Interrupted(signum)


def install() -> Callable[[], None]:
    """Install the handlers (main thread only; a no-op elsewhere); returns a function that puts
    the previous handlers back (the CLI called in-process leaves its caller as it was)."""
    try:
        previous = {s: signal.signal(s, _handler) for s in SIGNALS}
    except ValueError:  # not the main thread
        return lambda: None
    if hasattr(signal, "SIGXFSZ"):  # a file-size limit: EFBIG from the write, not a core dump
        previous[signal.SIGXFSZ] = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    _state["installed"] = True
    _state["signum"] = 0
    default = sys.unraisablehook

    def unraisable(u: Any) -> None:  # an interrupt swallowed inside a library: no message
        if isinstance(u.exc_value, (Interrupted, KeyboardInterrupt)):
            return
        default(u)

    sys.unraisablehook = unraisable

    def restore() -> None:
        for s, h in previous.items():
            with contextlib.suppress(ValueError, TypeError):
                signal.signal(s, h)
        sys.unraisablehook = default
        _state["installed"] = False
        _state["signum"] = 0

    return restore


def pending() -> int:
    """The number of the signal received so far, or 0."""
    return int(_state["signum"])


def checkpoint() -> None:
    """Raise :class:`Interrupted` if a signal has arrived (even one whose exception was lost)."""
    if _state["signum"]:
        raise Interrupted(int(_state["signum"]))


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Run a block that must not be cut (signals are noted, acted on at the end)."""
    _state["defer"] += 1
    try:
        yield
    finally:
        _state["defer"] -= 1
    if not _state["defer"] and _state["signum"]:
        raise Interrupted(int(_state["signum"]), committed=True)


def hold_to_exit() -> None:
    """From here to the process's exit a signal is only noted (the work is done: nothing is left
    to stop)."""
    _state["defer"] += 1


def child_after_fork() -> None:
    """In a forked worker: die with the parent (Linux ``PR_SET_PDEATHSIG``), and if the parent
    is already gone, stop now."""
    parent = os.getppid()
    with contextlib.suppress(Exception):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent or parent == 1:
        os._exit(1)


def test_pause(stage: str, poll: Callable[[], None] | None = None) -> None:
    """Stop here until a signal arrives when ``VELGAIN_TEST_PAUSE`` names ``stage`` (tests);
    ``poll`` is called while waiting (it may raise, e.g. when a worker died)."""
    if os.environ.get("VELGAIN_TEST_PAUSE") != stage:
        return
    marker = os.environ.get("VELGAIN_TEST_PAUSE_FILE")
    if marker:
        _write_marker(marker)
    while True:
        checkpoint()
        if poll is not None:
            poll()
        time.sleep(0.005)


def test_mark(stage: str) -> None:
    """Touch the ``VELGAIN_TEST_PAUSE_FILE`` marker when ``VELGAIN_TEST_PAUSE`` names ``stage``
    (tests), without stopping: for stages that wait on something else (a Dask worker) and
    must act on a signal themselves."""
    if os.environ.get("VELGAIN_TEST_PAUSE") != stage:
        return
    marker = os.environ.get("VELGAIN_TEST_PAUSE_FILE")
    if marker and not os.path.exists(marker):
        _write_marker(marker)


def _write_marker(marker: str) -> None:
    """This process's pid in the test's marker file, written whole and then renamed: a test that
    sees the file can read the pid."""
    tmp = Path(f"{marker}.{os.getpid()}.tmp")
    tmp.write_text(f"{os.getpid()}\n")
    os.replace(tmp, marker)
