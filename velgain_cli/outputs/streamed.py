"""Streamed maps to HDF5: each block of rows, as the grid evaluates it, written into the
chunked, compressed datasets, so that memory stays bounded whatever the grid's size (design
document §5 layout, the same file as the in-memory path, :func:`~velgain_cli.outputs.h5.write_h5`).
A map of one block is written whole, part of its datasets compressed by a forked helper
(:mod:`~velgain_cli.outputs.compress`).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable
from pathlib import Path
from types import TracebackType

import numpy as np

from velgain_cli.arguments import arg
from velgain_cli.names import h5_name
from velgain_cli.outputs.compress import write_whole
from velgain_cli.outputs.h5 import H5Grid, base_attrs, h5_attrs, h5_header, h5_path, write_h5_extras
from velgain_cli.problem import Problem
from velgain_cli.runtime.transaction import OutputError, atomic_path, real
from velgain_cli.values import format_size


class StreamedH5:
    """A map's HDF5 file written block by block: the sink of
    :func:`velgain_cli.grid.blocks.map_in_blocks` (blocks of whole rows of the first axis).

    A context manager: the file is written to a temporary path and renamed into place
    (atomically) when the block ends well, after :meth:`finish`. ``workers`` and ``budget``
    [bytes] decide whether a map of one block is compressed in two processes
    (:func:`~velgain_cli.outputs.compress.write_whole`); ``command`` goes into the file's attributes.
    """

    def __init__(self, target: str | Path, problem: Problem, axes, command: str,
                 compression: str = "lzf", workers: int | None = 1,
                 budget: int | None = None, base: np.ndarray | None = None,
                 label: str | None = None) -> None:
        self.target, self.problem, self.axes, self.command = target, problem, tuple(axes), command
        self.label = label or arg("target")  # the output in messages
        self.base = base  # (nq,) the configuration the axes vary (root attribute base_q)
        self.compression, self.workers, self.budget = compression, workers, budget
        self.shape = tuple(len(a.values) for a in self.axes)
        self.dsets: dict | None = None
        self.later: dict = {}  # auto: datasets of floats made at the first write, from its data
        self.first: np.ndarray | None = None  # the first point's base pose
        self.same = True  # whether every point shares it
        self.chunk_rows: int | None = None  # blocks of whole chunks (align)
        self._stack = contextlib.ExitStack()

    def __enter__(self) -> StreamedH5:
        self._stack.__enter__()
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> bool | None:
        return self._stack.__exit__(kind, exc, tb)

    def row_bytes(self, example: dict) -> int:
        return 0  # a block's rows go straight into the datasets

    def reserve(self, points: int, per_point: int) -> None:
        """Refuse a map whose file could never fit on the disk it goes to
        (:func:`check_disk`)."""
        check_disk(self.target, points, per_point, self.label, self.shape)

    def align(self, rows: int) -> None:
        """Chunk every dataset in ``rows`` rows of the first axis: each block then writes
        whole chunks, which go to the file as they are written (:meth:`open`)."""
        self.chunk_rows = int(rows)

    def open(self, example: dict) -> None:
        """The output file and its datasets, for results like ``example``: done while the
        forked worker starts on the first block (h5py's import and the file's layout overlap
        the evaluation). The file has no chunk cache: every write is of whole chunks (a
        block of whole chunks, :meth:`align`, or the whole map), and HDF5's cache (1 MiB a
        dataset by default) would hold the last of each dataset's, hundreds of MB for a
        humanoid's every-joint map, outside the memory budget."""
        if self.dsets is not None:
            return
        import h5py

        tmp = self._stack.enter_context(atomic_path(self.target))
        f = self._stack.enter_context(h5py.File(tmp, "w", rdcc_nbytes=0))
        h5_header(f, self.problem, self.command, self.base)
        out = H5Grid(f, self.axes, self.compression, problem=self.problem,
                     chunk_rows=self.chunk_rows)
        out.keys.update({h5_name(g): g for g, _ in example})
        self.f, self.out = f, out
        dsets = {}
        for key, v in example.items():
            if self.compression == "auto" and v.dtype.kind == "f":
                self.later[key] = (v.shape[1:], v.dtype)  # whether LZF pays: seen in its data
                continue
            dsets[key] = self._dataset(key, v.shape[1:], v.dtype)
        self.dsets = dsets

    def _dataset(self, key, tail: tuple[int, ...], dtype, sample: np.ndarray | None = None):
        ds = self.out.dataset(h5_path(*key), tail, dtype, sample=sample)
        h5_attrs(ds, self.problem, *key)
        return ds

    def write(self, start: int, stop: int, block: dict,
              meanwhile: Callable[[], None] | None = None) -> None:
        """Points [start, stop) (whole rows) into the datasets; ``meanwhile()`` after the
        write, or, for the whole map, while a forked helper compresses part of it."""
        assert self.dsets is not None  # opened
        nx, ny = self.shape
        r0, r1 = start // ny, stop // ny
        if ("base_pose", "") in block:  # the base's pose: shared by every point?
            bp = block[("base_pose", "")]
            self.first = bp[0].copy() if self.first is None else self.first
            self.same = self.same and bool(np.allclose(bp, self.first, rtol=0, atol=1e-12))
        for k in [k for k in self.later if k in block]:  # auto: the first block decides
            tail, dtype = self.later.pop(k)
            self.dsets[k] = self._dataset(k, tail, dtype, block[k].reshape((r1 - r0, ny) + tail))
        items = [(self.dsets[k], a.reshape((r1 - r0, ny) + a.shape[1:])) for k, a in block.items()]
        pending = write_whole(items, self.workers, self.budget, meanwhile is not None) \
            if r1 - r0 == nx else None
        if pending is None:
            for ds, a in items:
                ds[r0:r1] = a
            if meanwhile is not None:
                meanwhile()
            return
        with pending.abandoned_on_error():
            if meanwhile is not None:
                meanwhile()
        pending.finish()

    def finish(self, zero: dict) -> None:
        """The base pose's attributes and the zero crossings ``{(group, gain): (K, 2)}``."""
        assert self.dsets is not None  # opened
        if self.first is not None:
            base_attrs(self.f, self.problem, self.first[None, :], self.same)
        write_h5_extras(self.f, self.out, [a.name for a in self.axes], zero, None, self.problem)
        self.out.close()


__all__ = ["StreamedH5"]


#: The best LZF compression a map's file is assumed to reach (gains compress ~1.4:1): a file
#: larger than this many times the free space could never be written.
BEST_COMPRESSION = 4.0


def check_disk(target: str | Path, points: int, per_point: int, label: str,
               shape: tuple[int, ...]) -> None:
    """Refuse, before any work, a map whose file could never fit on the disk it goes to: its
    datasets uncompressed (``per_point`` bytes a point) over :data:`BEST_COMPRESSION` exceed
    the free space there.

    Raises:
        OutputError: both sizes, and the directory.
    """
    import errno
    import shutil

    where = real(Path(target)).parent
    try:
        free = shutil.disk_usage(where).free
    except OSError:
        return
    need = points * max(1, per_point)
    if need / BEST_COMPRESSION > free:
        dims = " x ".join(str(n) for n in shape)
        raise OutputError(f"{label}: cannot write: {os.strerror(errno.ENOSPC)} for the {dims} "
                          f"map's file: it needs about {format_size(need)} (at least "
                          f"{format_size(need / BEST_COMPRESSION)} compressed), more than the "
                          f"{format_size(free)} free in {where}; map fewer points or write it "
                          "elsewhere")
