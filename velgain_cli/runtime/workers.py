"""Forked helper processes and the pipes they answer through (process plumbing, no physics).

A helper is forked by :func:`start_helper` to run one job and exit (0: done, 1: the job failed);
it dies with its parent (:func:`~velgain_cli.runtime.signals.child_after_fork`). What it makes
comes back through a pipe as length-prefixed records (:func:`send_record`: the length in 8
bytes, then that many bytes; an empty record ends a batch), read as they arrive
(:meth:`Helper.receive`, :meth:`Helper.batch`). The parent watches the helper between its own
pieces of work (:meth:`Helper.poll`) and reaps it (:meth:`Helper.finish`, :meth:`Helper.stop`):
a helper that dies is one :class:`WorkerFailed` naming what it was doing.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable

from velgain_cli.errors import VelgainError
from velgain_cli.runtime.signals import checkpoint, child_after_fork


class WorkerFailed(VelgainError):
    """The forked worker process died (killed, out of memory): the run stops."""


def describe(status: int, doing: str = "evaluating the grid",
             then: str = "no output was written") -> str:
    """The one-line error of a worker that ended with ``status`` (as from ``os.waitpid``)."""
    if os.WIFSIGNALED(status):
        import signal

        cause = f"was killed by {signal.Signals(os.WTERMSIG(status)).name}"
    else:
        cause = f"failed (exit status {os.WEXITSTATUS(status)})"
    return f"the worker process {doing} {cause}; {then}"


def usable_cpus() -> int:
    """The processors this process may run on (its affinity: ``taskset``, a container's CPU
    set), else the machine's count: how many processes a run splits its work between, at
    most."""
    get = getattr(os, "sched_getaffinity", None)
    if get is not None:
        with contextlib.suppress(OSError):
            return max(1, len(get(0)))
    return os.cpu_count() or 1


def start_helper(job: Callable[[int | None], object], doing: str = "evaluating the grid",
                 then: str = "no output was written", pipe: bool = True,
                 pipe_size: int | None = None) -> Helper:
    """Fork a helper that runs ``job(w)`` and exits: 0 when it returns, 1 when it raises.

    Args:
        job: the helper's work; ``w`` is the write end of its pipe (:func:`send_record`), None
            without one.
        doing, then: the words of its :class:`WorkerFailed` (:func:`describe`).
        pipe: whether the helper answers through a pipe (:attr:`Helper.fd` its read end).
        pipe_size: the pipe's capacity to ask for [bytes] (Linux; fewer, larger transfers).
    """
    r = w = None
    if pipe:
        r, w = os.pipe()
        if pipe_size:
            with contextlib.suppress(Exception):  # fewer, larger transfers (Linux)
                import fcntl

                fcntl.fcntl(w, getattr(fcntl, "F_SETPIPE_SZ", 1031), pipe_size)
    pid = os.fork()
    if pid == 0:  # the helper
        code = 0
        try:
            if r is not None:
                os.close(r)
            child_after_fork()  # dies with its parent
            job(w)
        except BaseException:
            code = 1
        os._exit(code)
    if w is not None:
        os.close(w)
    return Helper(pid, r, doing, then)


class Helper:
    """A forked helper the parent watches between its own pieces of work, and the read end of
    its pipe (``fd``, None without one); ``doing`` and ``then`` word the error when it dies
    (:func:`describe`)."""

    def __init__(self, pid: int, fd: int | None = None, doing: str = "evaluating the grid",
                 then: str = "no output was written") -> None:
        self.pid, self.fd = pid, fd
        self.status: int | None = None
        self.words = (doing, then)

    def poll(self) -> None:
        """Raise :class:`WorkerFailed` if the helper has died (a no-op while it runs)."""
        if self.status is None:
            p, st = os.waitpid(self.pid, os.WNOHANG)
            if p:
                self.status = st
        if self.status is not None and self.status != 0:
            raise WorkerFailed(describe(self.status, *self.words))

    def wait(self) -> int:
        """Wait for the helper to end (acting on signals meanwhile); its exit status."""
        while self.status is None:
            p, st = os.waitpid(self.pid, os.WNOHANG)
            if p:
                self.status = st
                break
            checkpoint()
            time.sleep(0.002)
        return int(self.status)

    def finish(self) -> None:
        """Wait for the helper; raise :class:`WorkerFailed` unless it ended well."""
        self.wait()
        self.poll()

    def stop(self) -> None:
        """Kill the helper unless it has ended (and reap it)."""
        if self.status is None:
            with contextlib.suppress(OSError):
                os.kill(self.pid, 9)
                os.waitpid(self.pid, 0)

    def close(self) -> None:
        """Close the read end of the pipe (once)."""
        if self.fd is not None:
            with contextlib.suppress(OSError):
                os.close(self.fd)
            self.fd = None

    def receive(self, buf: bytearray | None = None) -> bytes | memoryview | None:
        """The helper's next record, or None where its pipe ended first (it died, or ended
        without sending it). With ``buf``: a view of the record read into ``buf``
        (:func:`read_into`; release it before the next one), else the bytes."""
        assert self.fd is not None  # a helper started with a pipe
        head = _read_exact(self.fd, 8)
        size = int.from_bytes(head, "little") if len(head) == 8 else -1
        if size < 0:
            return None
        if buf is None:
            data = _read_exact(self.fd, size)
            return data if len(data) == size else None
        view = read_into(self.fd, size, buf)
        if len(view) != size:
            view.release()
            return None
        return view

    def batch(self, put: Callable[[bytes | memoryview], object],
              buf: bytearray | None = None) -> None:
        """``put(record)`` for each record up to the empty one that ends a batch (views into
        ``buf``, if given, released as ``put`` returns). Where the pipe ends first, the helper
        is reaped and :class:`WorkerFailed` raised: its own failure, or as an exit status 1."""
        while True:
            data = self.receive(buf)
            if data is None:
                self.finish()
                raise WorkerFailed(describe(1 << 8, *self.words))
            try:
                if not len(data):
                    return
                put(data)
            finally:
                if isinstance(data, memoryview):
                    data.release()


def send_record(fd: int, data: bytes) -> None:
    """Write ``data`` to a pipe, its length (8 bytes) first: a record the reader takes with
    :meth:`Helper.receive` (the length, then that many bytes)."""
    for view in (memoryview(len(data).to_bytes(8, "little")), memoryview(data)):
        while view:
            view = view[os.write(fd, view):]


def read_record(fd: int) -> bytes:
    """The next record :func:`send_record` wrote to ``fd`` (blocking); b"" where the pipe ended
    first or the record is empty."""
    head = _read_exact(fd, 8)
    if len(head) < 8:
        return b""
    size = int.from_bytes(head, "little")
    data = _read_exact(fd, size)
    return data if len(data) == size else b""


def read_into(fd: int, n: int, buf: bytearray) -> memoryview:
    """``n`` bytes from ``fd`` (fewer only at its end) read into ``buf``, grown to ``n`` if it
    is shorter: a buffer reused for record after record takes no fresh memory."""
    if len(buf) < n:  # with room to spare: the next record may be a little longer
        buf.extend(bytes(max(n, len(buf) * 5 // 4) - len(buf)))
    view, got = memoryview(buf), 0
    while got < n:
        k = os.readv(fd, [view[got:min(n, got + (1 << 20))]])
        if not k:
            break
        got += k
    return view[:got]


def _read_exact(fd: int, n: int) -> bytes:
    """``n`` bytes from ``fd``, fewer only at its end."""
    parts, got = [], 0
    while got < n:
        b = os.read(fd, min(n - got, 1 << 20))
        if not b:
            break
        parts.append(b)
        got += len(b)
    return b"".join(parts)


__all__ = ["Helper", "WorkerFailed", "describe", "read_into", "read_record", "send_record",
           "start_helper", "usable_cpus"]
