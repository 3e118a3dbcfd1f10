"""CSV and JSON text tables (design document §3): a point's gains as CSV rows, ``gains -q -``
answered row by row, and the tables of maps and sweeps written block by block (the values
formatted in C, the shortest text that reads back to the same float; a forked helper may format
every other block)."""

from __future__ import annotations

import errno
import json
import math
import os
from collections.abc import Callable, Sequence
from types import SimpleNamespace
from typing import TextIO

import numpy as np

from velgain_cli.configurations import Configurations, _header_and_rows
from velgain_cli.errors import InputError
from velgain_cli.evaluate import Evaluation, evaluate
from velgain_cli.names import GAIN_FIELDS, axis_key, field_key
from velgain_cli.outputs.formatting import csv_bytes, format_rows, json_bytes
from velgain_cli.outputs.records import joint_values, record
from velgain_cli.outputs.strict import dumps as strict_dumps
from velgain_cli.problem import Problem
from velgain_cli.runtime.signals import checkpoint, test_pause
from velgain_cli.runtime.textio import blocks
from velgain_cli.runtime.workers import Helper, send_record, start_helper, usable_cpus


def csv_columns(problem: Problem, ev: Evaluation) -> list[str]:
    """Gain column names ``<direction>.<gain>`` (vector gains get ``[i]`` suffixes)."""
    cols = []
    scalar = problem.frame.scalar
    for direction in ev.names:
        name = field_key(direction)  # 'best' the joint is '%best', 'best' the combination
        for f in GAIN_FIELDS:
            if scalar:
                cols.append(f"{name}.{f}")
            else:
                n = 2 if f in ("G_v", "G_m") else 3
                cols += [f"{name}.{f}[{j}]" for j in range(n)]
        if scalar:
            cols += [f"{name}.Y1", f"{name}.Y2"]
    if ev.best is not None:
        cols += ["best.G_omega", "best.G_v"]
    if ev.G_min is not None:
        cols += ["G_min.inf", "G_min.2"]
    if scalar:
        cols.append("T_c")
    cols.append("status")
    return cols


def csv_matrix(problem: Problem, ev: Evaluation) -> np.ndarray:
    """(N, len(csv_columns)) values in the order of :func:`csv_columns`."""
    r = ev.result
    N = len(ev)
    parts = []
    scalar = problem.frame.scalar
    for k in range(len(ev.names)):
        for f in GAIN_FIELDS:
            v = getattr(r, f)[:, k]
            parts.append(v.reshape(N, -1))
        if scalar:
            assert ev.Y1 is not None and ev.Y2 is not None  # planar/line
            parts += [ev.Y1[:, k:k + 1], ev.Y2[:, k:k + 1]]
    if ev.best is not None:
        assert ev.best_G_v is not None
        parts += [ev.best[:, None], ev.best_G_v[:, None]]
    if ev.G_min is not None:
        parts += [ev.G_min["inf"][:, None], ev.G_min["2"][:, None]]
    if scalar:
        assert ev.T_c is not None
        parts.append(ev.T_c[:, None])
    parts.append(r.status[:, None].astype(float))
    return np.hstack(parts)


def write_csv(out: TextIO, problem: Problem, ev: Evaluation,
              axes: tuple[list[str], np.ndarray] | None = None, header: bool = True) -> None:
    """CSV rows of an evaluation: the input joints' values (or ``axes`` = (names, qpos)), then
    :func:`csv_columns`."""
    m = problem.model
    if axes is None:
        names = [n for n, v in joint_values(problem, ev.qpos[0]).items() if not isinstance(v, list)]
    else:
        names = list(axes[0])
    cols = [int(m.jnt_qposadr[m.joint(n).id]) for n in names]
    if header:
        out.write(encodable(out, ",".join(csv_quote(c) for c in [*map(axis_key, names),
                                                                *csv_columns(problem, ev)]))
                  + "\n")
    for line in format_rows(np.hstack([ev.qpos[:, cols], csv_matrix(problem, ev)])):
        out.write(line + "\n")


def encodable(out: TextIO, text: str) -> str:
    """``text`` if ``out``'s encoding holds every character of it (encodings compared by their
    codec, so ``latin-1`` is ``iso8859-1``); else one clear error before anything is written.

    A CSV's column names are data: a joint name such as ``τ2`` written as ``?2`` would name a
    joint the model does not have, so velgain refuses rather than replaces (docs/decisions.md).

    Raises:
        InputError: a character ``out``'s encoding cannot hold.
    """
    import codecs

    enc = getattr(out, "encoding", None) or "utf-8"
    try:
        name = codecs.lookup(enc).name
        text.encode(name)
    except LookupError:
        return text
    except UnicodeEncodeError as e:
        bad = text[e.start:e.end]
        raise InputError(f"standard output's encoding ({name}) cannot hold {bad!r} of the "
                         "column names; set PYTHONIOENCODING=utf-8 (velgain does not replace "
                         "the characters of names in data)") from None
    return text


def csv_quote(text: str) -> str:
    """One CSV cell, quoted per RFC 4180 where it holds a comma, quote or line break."""
    if any(ch in text for ch in ',"\r\n'):
        return '"' + text.replace('"', '""') + '"'
    return text


def stream_gains(problem: Problem, inp: TextIO, out: TextIO, fmt: str, method: str,
                 where: str = "stdin") -> None:
    """``velgain gains -q -``: CSV configurations on ``inp`` → one output row each on ``out``,
    answered as they arrive (each block of lines available is evaluated and flushed before more
    input is read; constant memory).

    Formats: ``csv`` (a header, then rows), ``json`` (one object per line), ``table`` (the csv
    columns, aligned in fixed-width text columns; a header line, then one line per row). A bad
    row stops the stream with an error naming its line; the rows before it are already written.
    """
    conf: Configurations | None = None
    widths: list[int] | None = None
    total = 0
    for block in blocks(inp, where):
        records = list(_header_and_rows(block, where))
        if conf is None:
            if not records:
                continue
            conf = Configurations(problem, records.pop(0)[1], where)
        rows: list[np.ndarray] = []
        error: Exception | None = None
        for n, cells in records:
            try:
                rows.append(conf.row(n, cells))
            except InputError as e:
                error = e
                break
        if rows:
            qpos = np.array(rows)
            ev = evaluate(problem, qpos, method=method)
            if fmt == "json":
                for i in range(len(ev)):
                    out.write(strict_dumps(record(problem, ev, i)) + "\n")
            elif fmt == "table":
                widths = _table_rows(out, problem, ev, conf.header, qpos, widths)
            else:
                write_csv(out, problem, ev, axes=(conf.header, qpos), header=total == 0)
            total += len(rows)
            out.flush()
        if error is not None:
            raise error
    if conf is None:
        raise InputError(f"{where}: no CSV header (joint names) and no rows")
    if total == 0:
        raise InputError(f"{where}: a header but no rows")


def _table_rows(out: TextIO, problem: Problem, ev: Evaluation, names: list[str],
                qpos: np.ndarray, widths: list[int] | None) -> list[int]:
    """Rows of the streamed ``table`` format: fixed-width columns, 6 significant digits."""
    m = problem.model
    cols = [*map(axis_key, names), *csv_columns(problem, ev)]
    if widths is None:
        widths = [max(len(c), 12) for c in cols]
        out.write("  ".join(c.rjust(w) for c, w in zip(cols, widths)).rstrip() + "\n")
    adr = [int(m.jnt_qposadr[m.joint(n).id]) for n in names]
    M = np.hstack([qpos[:, adr], csv_matrix(problem, ev)])
    for row in M:
        cells = [f"{x:.6g}" if math.isfinite(x) else "nan" for x in row]
        cells[-1] = str(int(row[-1]))
        out.write("  ".join(c.rjust(w) for c, w in zip(cells, widths)).rstrip() + "\n")
    return widths


def grid_columns(grid) -> tuple[list[str], list[tuple[tuple[str, str], int]]]:
    """The columns of :func:`stream_grid`: names, and per result array its key and width."""
    names = [axis_key(a.name) for a in grid.axes]
    parts = []
    for g, n in (k for k in grid.fields if k[0] != "status"):
        arr = grid.fields[(g, n)]
        name = f"{g}.{n}" if n else g
        width = 1 if arr.ndim == 1 else int(np.prod(arr.shape[1:]))
        names += [name] if arr.ndim == 1 else [f"{name}[{j}]" for j in range(width)]
        parts.append(((g, n), width))
    return names + ["status"], parts


def grid_block(grid, parts, s: int, e: int, fields: dict | None = None) -> np.ndarray:
    """Rows [s, e) of the table of :func:`stream_grid` (axis values, results, status); the
    results from ``fields`` (arrays of those rows only) when given, else from the grid's."""
    idx = np.unravel_index(np.arange(s, e), grid.shape)
    cols = [a.values[idx[i]][:, None] for i, a in enumerate(grid.axes)]
    f, lo = (grid.fields, s) if fields is None else (fields, 0)
    for key, width in parts:
        cols.append(f[key][lo:lo + e - s].reshape(e - s, width))
    cols.append(f[("status", "")][lo:lo + e - s].astype(float)[:, None])
    return np.hstack(cols)


#: Rows of a table's block (:func:`stream_grid`, :meth:`TableWriter.blocks`): what this process
#: and a helper take turns at. Small, so that neither waits long for the other at the end of a
#: run or of a streamed sweep's stretch (32768 rows left one of them idle for up to a tenth of
#: a second there; JSON with every gain, 10⁶ rows: 8% slower).
STREAM_ROWS = 4096
#: Rows of a block made into text at a time (:meth:`TableWriter.parts`): the text of a few
#: hundred rows, and a JSON block's value strings, stay in the CPU's caches and in memory the
#: process already holds. A whole block at once took twice the time (JSON, 31 keys: 8.4 against
#: 3.9 µs a row), most of it the kernel mapping fresh pages for a million short-lived strings.
PIECE_ROWS = 512


def stream_grid(out: TextIO, grid, fmt: str, rows: int = STREAM_ROWS,
                workers: int | None = 1) -> None:
    """Every point of a map or sweep as CSV rows (``csv``) or JSON lines (``json``): the axis
    values, one column per scalar gain (``<direction>.<gain>``; vector gains one column per
    component ``<direction>.<gain>[i]``), then the status bits.

    Written block by block (``rows`` at a time, never the whole table); each block's values are
    formatted together in C (:func:`value_rows`: the shortest text that reads back to the same
    float), ``nan`` (CSV) or ``null`` (JSON) where undefined; with ``workers`` 2 (None: the
    processors this process may use, at most 2) every other block is formatted by a forked helper
    (:meth:`TableWriter.blocks`)."""
    names, parts = grid_columns(grid)
    N = int(np.prod(grid.shape))
    table_writer(out, names, fmt, int_first=_int_axis(grid)).blocks(
        -(-N // rows), lambda i: grid_block(grid, parts, i * rows, min(N, (i + 1) * rows)),
        workers)


def _int_axis(grid) -> bool:
    """Whether the first axis holds integers (a path's ``index``): written as integers."""
    return bool(grid.axes) and np.asarray(grid.axes[0].values).dtype.kind in "iu"


class TableStream:
    """The table of a joint sweep (or map) written as its blocks are evaluated: the sink of
    :func:`velgain_cli.grid.blocks.sweep_in_blocks`, the same rows as :func:`stream_grid` of
    the whole grid, with ``workers`` formatting each block (:meth:`TableWriter.blocks`)."""

    def __init__(self, out: TextIO, fmt: str, axes, workers: int | None = 1) -> None:
        self.out, self.fmt, self.workers = out, fmt, workers
        self.grid = SimpleNamespace(axes=list(axes), shape=tuple(len(a.values) for a in axes))
        self.parts: list = []
        self.table: TableWriter | None = None

    def row_bytes(self, example: dict) -> int:
        """What a row of a block costs here beyond its results: the table's float copy, its
        text (~25 characters a value)."""
        names, _ = grid_columns(SimpleNamespace(axes=self.grid.axes, fields=example))
        return 8 * len(names) + 2 * 25 * len(names)

    def reserve(self, points: int, per_point: int) -> None:
        """A stream has no size limit to check."""

    def align(self, rows: int) -> None:
        """A stream has no chunks to align."""

    def open(self, example: dict) -> None:
        """The header, for results like ``example`` (one point's fields)."""
        names, self.parts = grid_columns(SimpleNamespace(axes=self.grid.axes, fields=example))
        self.table = table_writer(self.out, names, self.fmt)

    def write(self, start: int, stop: int, block: dict,
              meanwhile: Callable[[], None] | None = None) -> None:
        """Points [start, stop) of the grid (``block``: their fields), :data:`STREAM_ROWS`
        rows at a time; then ``meanwhile()``."""
        assert self.table is not None  # opened

        def rows(i: int) -> np.ndarray:
            r, r1 = i * STREAM_ROWS, min(stop - start, (i + 1) * STREAM_ROWS)
            return grid_block(self.grid, self.parts, start + r, start + r1,
                              {k: v[r:r1] for k, v in block.items()})

        self.table.blocks(-(-(stop - start) // STREAM_ROWS), rows, self.workers)
        if meanwhile is not None:
            meanwhile()


class TableWriter:
    """A ``csv``/``json`` table of these columns (status last) on ``out``: the header written
    at once, then blocks of rows, each formatted a piece at a time (:func:`csv_bytes`,
    :func:`json_bytes`). Calling it with a block ``M`` (rows, columns) writes that block.

    The rows go straight to the bytes under a UTF-8 text stream (``out.buffer``: no decoding
    and encoding again), every byte of them (an unbuffered stdout, ``python -u``, may take
    part of a write); any other stream gets text. A ``TextIOWrapper`` made with
    ``newline="\r\n"`` is not seen as translating: give such a stream without ``.buffer``."""

    def __init__(self, out: TextIO, names: list[str], fmt: str, int_first: bool = False) -> None:
        import codecs
        import re

        self.out, self.fmt = out, fmt
        raw = getattr(out, "buffer", None)
        try:
            utf8 = codecs.lookup(getattr(out, "encoding", None) or "ascii").name == "utf-8"
        except LookupError:
            utf8 = False
        # a text file over bytes, UTF-8, not turning "\n" into os.linesep: no decode + encode
        self._raw = raw if utf8 and os.linesep == "\n" else None
        self._buf = bytearray()  # what a helper sends (TableWriter.blocks), reused
        if fmt == "csv":
            out.write(encodable(out, ",".join(csv_quote(n) for n in names)) + "\n")
        else:
            keys = [json.dumps(n) for n in names]
            self._pieces = [p.encode() for p in
                            ["{" + keys[0] + ": "] + [f", {k}: " for k in keys[1:]]]
        # the first column's integers (a path's index) without the float's ".0": one pass in C
        lead = b"" if fmt == "csv" else re.escape(self._pieces[0])
        self._int_first = re.compile(b"^(" + lead + rb"-?\d+)\.0(?=[,}\n])", re.M) \
            if int_first else None

    def parts(self, M: np.ndarray) -> list[bytes]:
        """The block's lines, UTF-8, formatted :data:`PIECE_ROWS` rows at a time."""
        if self.fmt == "csv":
            out = [csv_bytes(M[i:i + PIECE_ROWS]) for i in range(0, len(M), PIECE_ROWS)]
        else:
            out = [json_bytes(M[i:i + PIECE_ROWS], self._pieces)
                   for i in range(0, len(M), PIECE_ROWS)]
        if self._int_first is not None:
            out = [self._int_first.sub(rb"\1", piece) for piece in out]
        return out

    def __call__(self, M: np.ndarray) -> None:
        self._emit(self.parts(M))

    def _emit(self, parts: Sequence[bytes | memoryview]) -> None:
        if self._raw is None:
            self.out.write(b"".join(parts).decode())
            return
        self.out.flush()  # what was written as text first
        for data in parts:
            view = memoryview(data)
            while view:  # a raw (unbuffered) file may take part of it
                n = self._raw.write(view)
                if n is None:  # a non-blocking stdout that is full
                    raise BlockingIOError(errno.EAGAIN, "write could not complete without "
                                          "blocking")
                view = view[n:]

    def blocks(self, count: int, block: Callable[[int], np.ndarray],
               workers: int | None = 1) -> None:
        """Write ``block(0)``, ..., ``block(count - 1)`` (each a rows × columns array) in order.
        With ``workers`` 2 (None: the processors this process may use, at most 2) and fork available, a forked
        helper formats the odd blocks while this process formats the even ones and writes
        both, so the text costs about half the time; the helper's text comes through a pipe,
        a piece of :data:`PIECE_ROWS` rows at a time (the table stops at the end of a line if
        it dies), and it dies with this process."""
        workers = workers or min(2, usable_cpus())
        if workers < 2 or count < 2 or not hasattr(os, "fork"):
            for i in range(count):
                self(block(i))
                checkpoint()
            return

        def odd_blocks(w: int | None) -> None:  # the helper: the odd blocks' text, length first
            assert w is not None
            for i in range(1, count, 2):  # a block: its pieces, then an empty record
                for piece in (*self.parts(block(i)), b""):
                    send_record(w, piece)

        helper = start_helper(odd_blocks, "formatting the table", "the table written is incomplete",
                              pipe_size=1 << 20)
        try:
            self._take_turns(count, block, helper)
        finally:
            helper.close()
            helper.stop()

    def _take_turns(self, count: int, block: Callable[[int], np.ndarray], helper: Helper) -> None:
        """The even blocks formatted here, the odd ones' pieces written as the helper sends
        them, each read into the same small buffer: the same pages every time (after a fork,
        every page this process writes first costs the kernel a copy)."""
        test_pause("table", helper.poll)
        for i in range(count):
            if i % 2 == 0:
                self._emit(self.parts(block(i)))
            else:
                helper.batch(lambda data: self._emit([data]), self._buf)
            checkpoint()
        helper.finish()


def table_writer(out: TextIO, names: list[str], fmt: str, int_first: bool = False) -> TableWriter:
    """Write the header of a ``csv``/``json`` table of these columns (status last) and return
    its :class:`TableWriter` (``write(M)`` for a block of rows; see :func:`stream_grid`);
    ``int_first``: the first column holds integers (a path's index), written as such."""
    return TableWriter(out, names, fmt, int_first)


__all__ = ["PIECE_ROWS", "STREAM_ROWS", "TableStream", "TableWriter", "csv_columns", "csv_matrix",
           "csv_quote", "encodable", "grid_block", "grid_columns", "stream_gains", "stream_grid",
           "table_writer", "write_csv"]
