"""Maps and sweeps over joints computed in blocks sized to the memory budget, each block handed
to a sink (an output writer: the streamed HDF5 file, the CSV/JSON table) as soon as it is
evaluated and folded into the summary statistics and the zero crossings, so that memory stays
bounded whatever the grid's size.

Zero crossings along the second axis come from each block's rows; along the first axis from
the whole columns of a one-block map (in memory), else gathered block by block, each column
carrying over what the next block needs (:class:`~velgain_cli.grid.crossings.ColumnCrossings`,
about twice the cost per point of the whole-column pass), so both equal the in-memory ones.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Protocol

import numpy as np

from velgain_cli import evaluate as ev
from velgain_cli.arguments import arg
from velgain_cli.errors import BudgetError
from velgain_cli.grid.axes import Axis
from velgain_cli.grid.crossings import ColumnCrossings, _crossings, _masks, column_crossings, crossable
from velgain_cli.grid.summary import SummaryStats, noted_bits
from velgain_cli.model import joint_id
from velgain_cli.names import ZERO_TOL
from velgain_cli.problem import Problem
from velgain_cli.values import budget_words, format_size


class Sink(Protocol):
    """Where a run in blocks puts its results: an output writer."""

    def row_bytes(self, example: dict) -> int:
        """Memory a point costs the sink while its block is written, beyond its results [bytes]."""

    def reserve(self, points: int, per_point: int) -> None:
        """Refuse now, before any work, ``points`` results of ``per_point`` bytes the sink
        could never hold (a file larger than its disk's free space)."""

    def align(self, rows: int) -> None:
        """Every block but the last will be a whole multiple of ``rows`` rows of the first
        axis, and ``rows`` is at most ~1 MiB of any field's values: storage chunked in
        ``rows`` takes each block as whole chunks (called before :meth:`open`; a map of one
        block does not call it)."""

    def open(self, example: dict) -> None:
        """Ready for blocks of results like ``example`` (one point's fields, keyed by
        ``(group, gain)``); called again, a no-op. It may be called while the first block is
        evaluated (a forked worker computing meanwhile)."""

    def write(self, start: int, stop: int, block: dict,
              meanwhile: Callable[[], None] | None = None) -> None:
        """Points [start, stop) of the grid (C order), their fields; ``meanwhile()`` once,
        while the write goes on or after it."""


@dataclass(frozen=True)
class StreamedMap:
    """What a streamed map leaves besides its file: the summary table and crossing counts."""

    axes: tuple
    shape: tuple[int, ...]
    summary_rows: list  # of SummaryRow
    undefined: int
    zero_counts: dict
    reasons: dict  # status bit -> points with that bit
    noted: int = 0  # the bits that leave none of the results undefined (noted_bits)

    def status_counts(self) -> dict[int, int]:
        return dict(self.reasons)

    def noted_bits(self) -> int:
        """The status bits that leave none of this map's results undefined
        (:func:`~velgain_cli.grid.summary.noted_bits`)."""
        return self.noted

    def summary(self) -> tuple[list, int]:
        """The summary table's rows (:class:`~velgain_cli.grid.summary.SummaryRow`, numbers)
        and the number of points with undefined gains, as :meth:`GridRun.summary`."""
        return self.summary_rows, self.undefined


def _one_point(problem: Problem, wanted: tuple[str, ...]) -> dict:
    """The fields of one point (the model's reference configuration): the results' keys,
    shapes and types."""
    return ev.point_fields(problem, problem.model.qpos0[None, :], wanted)


def map_in_blocks(problem: Problem, ax_x: Axis, ax_y: Axis, base: np.ndarray,
                  wanted: tuple[str, ...], method: str, progress: Callable[[int], None] | None,
                  workers: int | None, budget: int, sink: Sink,
                  given_budget: bool = True) -> tuple[StreamedMap, dict]:
    """A map over two joints in blocks of rows sized to the memory ``budget`` [bytes], each
    handed to ``sink``: only one block's results are in memory at a time (two where the sink
    writes one while a forked worker evaluates the next). Returns the summary and the zero
    crossings ``{(group, gain): (K, 2) points}``."""
    nx, ny = len(ax_x.values), len(ax_y.values)
    # the shapes of the results, from one point; a block's results and its crossing masks
    # share the budget with the chunks' work
    one = _one_point(problem, wanted)
    per_point = sum(v.nbytes for v in one.values()) + 48
    sink.reserve(nx * ny, per_point - 48)
    work = ev.work_bytes(problem)
    rows_per_block = int((budget // 2) // max(1, ny * per_point))
    if rows_per_block < 1:
        label, remedy = budget_words(given_budget) or (arg("memory"),
                                                      arg("memory", value="SIZE"))
        raise BudgetError(
            f"{label}: one row of the {nx} x {ny} grid needs {format_size(ny * per_point)}, "
            f"more than half the memory budget of {format_size(budget)}; raise it ({remedy})")
    # blocks: each written while the next is evaluated, two in memory (of rows of at most a
    # quarter of the budget each; a row of more is evaluated and written before the next)
    overlap = rows_per_block >= 2
    if rows_per_block < nx:
        rows_per_block = max(1, rows_per_block // 2)
    rows_per_block = min(nx, rows_per_block)
    if rows_per_block < nx:
        # blocks of whole chunks: the rows of ~1 MiB of the widest field (or a whole block,
        # if less), so that no block leaves a chunk half written for the next (a file's
        # chunk cache, ~1 MiB a dataset, would hold it: hundreds of MB for a humanoid's
        # every-joint map, outside the budget)
        chunk_rows = max(1, min(rows_per_block, (1 << 20) // max(
            1, ny * max(v.nbytes for v in one.values()))))
        rows_per_block -= rows_per_block % chunk_rows
        sink.align(chunk_rows)
    chunk = int(min(ev.CHUNK, max(1, (budget // 4) // (2 * work))))
    m = problem.model
    cols = [int(m.jnt_qposadr[joint_id(m, a.name)]) for a in (ax_x, ax_y)]
    stats = SummaryStats(wanted)
    scalar_keys = [k for k, v in one.items() if v.ndim == 1 and crossable(*k) and k[1] in wanted]
    row_zero: dict = {k: [] for k in scalar_keys}
    zero = {}
    slab = max(1, min(ny, int((budget // 4) // max(1, nx * 8 * 3))))  # a one-block map's columns
    # crossings along the first axis of a map in blocks: what each column carries over, and
    # rows at a time of at most a sixteenth of the budget in transient masks (~32 B a point)
    columns = {k: ColumnCrossings(ax_x.values, ZERO_TOL, ny) for k in scalar_keys}
    slab_rows = max(1, int((budget // 16) // max(1, 32 * ny)))

    def account(r0: int, r1: int, block: dict, whole: bool) -> None:
        """A written block's share of the summary and the crossings."""
        stats.add(block)
        for key in scalar_keys:
            Z = block[key].reshape(r1 - r0, ny)
            if not np.isfinite(Z).all():  # ±inf breaks a line like NaN (as in memory)
                Z = np.where(np.isfinite(Z), Z, np.nan)
            r, py = _crossings(ax_y.values, Z, ZERO_TOL, axis=1, masks=_masks(Z, ZERO_TOL))
            row_zero[key].append(np.column_stack([ax_x.values[r + r0], py]))
            if whole:  # the columns are in memory too
                zero[key] = np.concatenate(row_zero[key] + column_crossings(
                    ax_x.values, ax_y.values, Z, slab)).reshape(-1, 2)
                continue
            for s0 in range(0, r1 - r0, slab_rows):  # along the columns, block by block
                columns[key].add(r0 + s0, Z[s0:s0 + slab_rows])

    previous: list = []  # the block evaluated last, (r0, r1, results), not yet written

    def write_previous() -> None:
        """Write and account the previous block: called while the worker evaluates the
        next one (it takes more of that block's pieces meanwhile), or at the end. The sink
        opens first (its set-up overlaps the evaluation of the first block)."""
        sink.open(one)
        if not previous:
            return
        r0, r1, block = previous.pop()
        sink.write(r0 * ny, r1 * ny, block, partial(account, r0, r1, block, False))

    for r0 in range(0, nx, rows_per_block):
        r1 = min(nx, r0 + rows_per_block)

        def qpos_of(s: int, e: int, r0: int = r0) -> np.ndarray:
            i, j = np.divmod(np.arange(s, e) + r0 * ny, ny)
            qq = np.tile(base, (e - s, 1))
            qq[:, cols[0]] = ax_x.values[i]
            qq[:, cols[1]] = ax_y.values[j]
            return qq

        tick = None if progress is None else (lambda n, d=r0 * ny: progress(d + n))
        block = ev.evaluate_fields(problem, qpos_of, (r1 - r0) * ny, wanted, method,
                                   tick, workers=workers, chunk=chunk, total=nx * ny,
                                   meanwhile=write_previous)
        write_previous()  # where the block was evaluated without a worker
        if r0 > 0 or r1 < nx:
            previous.append((r0, r1, block))
            del block
            if not overlap:
                write_previous()
            continue
        # one block: written whole (the sink may compress part of it in a forked helper
        # meanwhile), its crossings along both axes from memory
        sink.write(0, nx * ny, block, partial(account, 0, nx, block, True))
        del block
    write_previous()  # the last block
    for key in scalar_keys:  # blocks: the crossings along the first axis gathered above
        if key not in zero:
            c, px = columns[key].result()
            zero[key] = np.concatenate(
                row_zero[key] + [np.column_stack([px, ax_y.values[c]])]).reshape(-1, 2)
    rows, bad = stats.rows(zero)
    return StreamedMap((ax_x, ax_y), (nx, ny), rows, bad, {k: len(v) for k, v in zero.items()},
                       dict(stats.reasons), noted_bits(one)), zero


def sweep_in_blocks(problem: Problem, axes: list[Axis], base: np.ndarray,
                    wanted: tuple[str, ...], method: str, progress: Callable[[int], None] | None,
                    workers: int | None, budget: int, sink: Sink) -> int:
    """A joint sweep (``axes``: the swept joint, and the series' if any) computed block by
    block within the memory ``budget`` [bytes], each block handed to ``sink`` before the next
    is computed. Returns the number of points."""
    shape = tuple(len(a.values) for a in axes)
    N = math.prod(shape)
    one = _one_point(problem, wanted)
    # per row: the results and what the sink holds of them while it writes
    per_row = sum(v.nbytes for v in one.values()) + sink.row_bytes(one)
    block = int(max(1, min(1 << 21, (budget // 2) // per_row)))  # rows computed at a time
    chunk = int(min(ev.CHUNK, max(1, (budget // 4) // (2 * ev.work_bytes(problem)))))
    m = problem.model
    cols = [int(m.jnt_qposadr[joint_id(m, a.name)]) for a in axes]
    sink.open(one)
    for s in range(0, N, block):
        e = min(N, s + block)

        def qpos_of(a: int, b: int, s: int = s) -> np.ndarray:
            idx = np.unravel_index(np.arange(a, b) + s, shape)
            qq = np.tile(base, (b - a, 1))
            for c, ax, ix in zip(cols, axes, idx):
                qq[:, c] = ax.values[ix]
            return qq

        tick = None if progress is None else (lambda n, d=s: progress(d + n))
        f = ev.evaluate_fields(problem, qpos_of, e - s, wanted, method, tick, workers=workers,
                               chunk=chunk, total=N)
        sink.write(s, e, f)
        del f
    return N


__all__ = ["Sink", "StreamedMap", "map_in_blocks", "sweep_in_blocks"]
