"""Input text read within bounds: a spec, a --path file or standard input as one string of at
most a limit of bytes, and CSV streams as numbered lines in blocks (constant memory)."""

from __future__ import annotations

import contextlib
import errno
import io
import os
import stat
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TextIO

from velgain_cli.errors import InputError

#: Largest spec or --path file read [bytes].
MAX_INPUT_BYTES = 16 * 1024 * 1024
#: Longest line of a CSV stream [bytes].
MAX_LINE_BYTES = 1024 * 1024


def read_bounded(path: str | Path, where: str, limit: int = MAX_INPUT_BYTES,
                 error: type[Exception] = InputError) -> str:
    """The text of a regular file (or stdin for ``-``) of at most ``limit`` bytes.

    A FIFO, a device (``/dev/zero``), a directory or a larger file is refused at once, without
    reading it.
    """
    p = str(path)
    if p == "-":
        if stdin_closed():
            raise error(f"{where} -: standard input is closed; pipe the text into velgain "
                        "(... < FILE) or give the file's name instead of -")
        data = _read_limited(sys.stdin.buffer if hasattr(sys.stdin, "buffer") else sys.stdin,
                             limit, where, "standard input", error)
    else:
        try:
            st = os.stat(p)
        except OSError as e:
            raise error(f"{where} {p}: cannot read: {e.strerror}") from None
        if not stat.S_ISREG(st.st_mode):
            kind = ("a FIFO" if stat.S_ISFIFO(st.st_mode) else "a directory"
                    if stat.S_ISDIR(st.st_mode) else "a device" if stat.S_ISCHR(st.st_mode)
                    or stat.S_ISBLK(st.st_mode) else "not a regular file")
            raise error(f"{where} {p}: is {kind}; give a regular file (or - for stdin)")
        if st.st_size > limit:
            raise error(f"{where} {p}: {st.st_size} bytes is larger than the {limit} byte limit")
        try:
            with open(p, "rb") as fh:
                data = _read_limited(fh, limit, where, p, error)
        except OSError as e:
            raise error(f"{where} {p}: cannot read: {e.strerror}") from None
    try:
        text = data.decode("utf-8") if isinstance(data, bytes) else data
    except UnicodeDecodeError:
        raise error(f"{where} {p}: is not UTF-8 text") from None
    return text.removeprefix("\ufeff")


def stdin_closed() -> bool:
    """Whether standard input was closed when velgain started (its stand-in, or a stream whose
    descriptor is gone, fails with EBADF)."""
    try:
        sys.stdin.fileno()
    except OSError as e:
        return e.errno == errno.EBADF
    except (ValueError, AttributeError, io.UnsupportedOperation):
        return False  # closed by the program, or no descriptor (a test's stand-in)
    return False


def _read_limited(fh, limit: int, where: str, name: str, error: type[Exception]):  # type: ignore[no-untyped-def]
    data = fh.read(limit + 1)
    if len(data) > limit:
        raise error(f"{where} {name}: more than the {limit} byte limit")
    return data


@contextlib.contextmanager
def open_bounded(path: str | Path, where: str) -> Iterator[TextIO]:
    """:func:`read_bounded` as a text stream."""
    yield io.StringIO(read_bounded(path, where), newline="")


def numbered_lines(stream: TextIO | Iterable[str]) -> Iterator[tuple[int, str]]:
    return ((i, line) for i, line in enumerate(stream, start=1))


def blocks(stream: TextIO, where: str, max_rows: int = 256) -> Iterator[list[tuple[int, str]]]:
    """Numbered lines of ``stream`` in blocks: each block holds the complete lines available
    now (at most ``max_rows``), so a caller answers every line as soon as it has arrived.

    Reads the file descriptor directly where there is one (a pipe, a file); else line by line.
    """
    try:
        fd = stream.fileno()
    except (OSError, ValueError, AttributeError, io.UnsupportedOperation):
        fd = None
    if fd is None or getattr(stream, "buffer", None) is None:
        for n, line in numbered_lines(stream):
            yield [(n, line)]
        return
    buf = b""
    n = 0
    while True:
        data = os.read(fd, 1 << 16)
        if not data:
            if buf:
                yield [(n + 1, _decode(buf, n + 1, where))]
            return
        buf += data
        *lines, buf = buf.split(b"\n")
        if len(buf) > MAX_LINE_BYTES:
            raise InputError(f"{where} line {n + len(lines) + 1}: longer than {MAX_LINE_BYTES} "
                             "bytes (not CSV text)")
        for s in range(0, len(lines), max_rows):
            out = []
            for raw in lines[s:s + max_rows]:
                n += 1
                out.append((n, _decode(raw, n, where)))
            yield out


def _decode(raw: bytes, n: int, where: str) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{where} line {n}: not UTF-8 text") from None
