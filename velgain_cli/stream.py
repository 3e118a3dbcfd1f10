"""Input text read within bounds, and many configurations from CSV text (``velgain gains -q -``,
``sweep --path``): a header of joint names, then one row of values per configuration (``deg``
suffixes allowed). CSV per RFC 4180: quoted cells, CRLF line ends and a UTF-8 byte-order mark
are accepted."""

from __future__ import annotations

import contextlib
import csv
import io
import os
import stat
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TextIO

import numpy as np

from .errors import InputError, UnknownName
from .model import joint_id, joint_qpos
from .problem import Problem, joint_value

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


def _read_limited(fh, limit: int, where: str, name: str, error: type[Exception]):  # type: ignore[no-untyped-def]
    data = fh.read(limit + 1)
    if len(data) > limit:
        raise error(f"{where} {name}: more than the {limit} byte limit")
    return data


@contextlib.contextmanager
def open_bounded(path: str | Path, where: str) -> Iterator[TextIO]:
    """:func:`read_bounded` as a text stream."""
    yield io.StringIO(read_bounded(path, where), newline="")


def _header_and_rows(lines: Iterable[tuple[int, str]], where: str) -> Iterator[tuple[int, list[str]]]:
    """(line number, cells) of each CSV record; blank and ``#`` lines skipped, BOM dropped."""
    first = True
    for n, line in lines:
        if first:
            line = line.removeprefix("\ufeff")
            first = False
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        try:
            cells = next(csv.reader([line.rstrip("\r\n")]))
        except csv.Error as e:
            raise InputError(f"{where} line {n}: not CSV: {e}") from None
        yield n, [c.strip() for c in cells]


class Configurations:
    """Parses a header, then rows into qpos, one row at a time (constant memory)."""

    def __init__(self, problem: Problem, header: list[str], where: str) -> None:
        m = problem.model
        valid = problem.input_joints()
        for h in header:
            if h not in valid:
                raise UnknownName("joint", h[:80], valid, f"{where} header")
        if len(set(header)) != len(header):
            raise InputError(f"{where} header: a joint is named twice")
        self.problem, self.header, self.where = problem, header, where
        self.cols = [(joint_id(m, h), joint_qpos(m, joint_id(m, h))) for h in header]

    def row(self, n: int, cells: list[str]) -> np.ndarray:
        m = self.problem.model
        if len(cells) != len(self.header):
            raise InputError(f"{self.where} line {n}: {len(cells)} values for "
                             f"{len(self.header)} columns")
        q = m.qpos0.copy()
        for (jid, adr), h, text in zip(self.cols, self.header, cells):
            q[adr] = joint_value(m, jid, text[:80], f"{self.where} line {n}, column {h}")
        return q


def numbered_lines(stream: TextIO | Iterable[str]) -> Iterator[tuple[int, str]]:
    return ((i, line) for i, line in enumerate(stream, start=1))


def read_configurations(problem: Problem, stream: TextIO,
                        where: str = "stdin") -> tuple[list[str], np.ndarray]:
    """Parse CSV rows into qpos (N, nq); joints not in the header keep their reference values."""
    records = _header_and_rows(numbered_lines(stream), where)
    try:
        _, header = next(records)
    except StopIteration:
        raise InputError(f"{where}: no CSV header (joint names) and no rows") from None
    conf = Configurations(problem, header, where)
    rows = [conf.row(n, cells) for n, cells in records]
    if not rows:
        raise InputError(f"{where}: a header but no rows")
    return header, np.array(rows)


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
