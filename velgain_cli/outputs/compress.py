"""Compressing a whole run's HDF5 datasets in two processes: HDF5 compresses in one thread
(LZF on float64 at ~100 MB/s a core), so a forked helper compresses part of the datasets into
an in-memory file while this process compresses the rest, and its stored chunks come back
through a pipe, stored as HDF5 itself would have stored them (``write_direct_chunk``). Used by
the streamed map of one block (:mod:`~velgain_cli.outputs.streamed`) and the in-memory maps
and sweeps (:func:`~velgain_cli.outputs.h5.write_h5`)."""

from __future__ import annotations

import contextlib
import itertools
import os
import pickle
from collections.abc import Iterator
from typing import Any

from velgain_cli.runtime.workers import Helper, WorkerFailed, send_record, start_helper, usable_cpus

_MEMORY_FILES = itertools.count()


def memory_file() -> Any:
    """A new, empty HDF5 file in memory only (HDF5's core driver, no backing store: nothing is
    written to disk; HDF5 does look for a file of its name in the working directory first,
    and "w" starts it empty whatever it finds): ~20 % less CPU to compress into than a file
    on an ``io.BytesIO``, whose every write HDF5 hands back to Python. Each has a name of its
    own (HDF5 tells open files apart by it), unlikely to be a file's."""
    import h5py

    return h5py.File(f"velgain-memory-{os.getpid()}-{next(_MEMORY_FILES)}.h5", "w",
                     driver="core", backing_store=False)


#: fewest bytes of a map's datasets worth compressing in two processes (a fork costs ~10 ms)
PARALLEL_BYTES = 4 << 20
#: what this process does besides compressing its share, in bytes compressed per byte of the
#: compressed data: the block's summary and crossings (``meanwhile``: ~0.02 s against LZF's
#: 0.66 s on a humanoid's every-joint map); the helper's share is sized so that both are done
#: together (its chunks then come over, stored as they arrive)
MEANWHILE_COST = 0.03


def write_whole(items: list, workers: int | None, budget: int | None = None,
                meanwhile: bool = False) -> PendingChunks | None:
    """Write whole datasets ``[(dataset, array)]``, compressing part of the compressed
    datasets' bytes in a forked helper process at the same time (HDF5 compresses in one
    thread: LZF on float64 runs at ~100 MB/s; uncompressed datasets are written here), the
    parts sized so that both processes are done together, this one also doing the caller's
    ``meanwhile`` work (:data:`MEANWHILE_COST`); :meth:`PendingChunks.finish` then stores the
    helper's chunks as they arrive (``write_direct_chunk``), as HDF5 itself would have stored
    them. None where the compressed data is small or would not fit a quarter of the memory
    ``budget`` (the helper copies its share into an in-memory file), ``workers`` is 1 (or
    None on one processor) or there is no fork: the caller writes serially."""
    packed = [i for i, (ds, _) in enumerate(items) if ds.chunks is not None
              and ds.compression is not None]  # the others are copied: no helper for them
    total = sum(items[i][1].nbytes for i in packed)
    if workers == 1 or total < PARALLEL_BYTES or not hasattr(os, "fork") or len(packed) < 2 \
            or (budget is not None and total > budget // 4) or (workers is None and _cpus() < 2):
        return None
    mine: list[int] = sorted(set(range(len(items))) - set(packed))
    theirs: list[int] = []
    here, there = (MEANWHILE_COST * total if meanwhile else 0.0), 0.0  # the two processes' work
    for i in sorted(packed, key=lambda i: -items[i][1].nbytes):  # each to the one less busy
        if here <= there:
            mine.append(i)
            here += items[i][1].nbytes
        else:
            theirs.append(i)
            there += items[i][1].nbytes
    layout = [(items[i][0].shape, items[i][0].dtype, items[i][0].chunks, items[i][0].compression,
               items[i][0].compression_opts, items[i][0].shuffle) for i in theirs]

    def compress(w: int | None) -> None:
        """The helper: compress into an in-memory file, send the stored chunks back."""
        assert w is not None
        for rec in _compressed_chunks(layout, [items[i][1] for i in theirs]):
            send_record(w, rec)

    pending = PendingChunks(start_helper(compress, "compressing the map"), items, theirs)
    with pending.abandoned_on_error():
        for i in mine:  # compressed now (a flush), while the helper compresses its part
            items[i][0][...] = items[i][1]
            items[i][0].flush()
    return pending


def _compressed_chunks(layout: list, arrays: list):
    """The stored chunks (index, offset, filter mask, bytes) of ``arrays`` written with the
    given layouts (shape, dtype, chunks, compression, options, shuffle), each pickled, one at
    a time (the reader stores each as it arrives)."""
    with memory_file() as f:
        for n, ((shape, dtype, chunks, comp, opts, shuffle), a) in enumerate(zip(layout, arrays)):
            f.create_dataset(f"d{n}", shape=shape, dtype=dtype, chunks=chunks, compression=comp,
                             compression_opts=opts, shuffle=shuffle)[...] = a
        f.flush()
        for n in range(len(arrays)):
            dsid = f[f"d{n}"].id
            for c in range(dsid.get_num_chunks()):
                off = dsid.get_chunk_info(c).chunk_offset
                mask, data = dsid.read_direct_chunk(off)
                yield pickle.dumps((n, off, mask, data), protocol=pickle.HIGHEST_PROTOCOL)
    yield b""  # the end: every chunk sent


class PendingChunks:
    """The helper process of :func:`write_whole` and its datasets. Until :meth:`finish` the
    caller holds a running helper: whatever it does meanwhile goes in
    :meth:`abandoned_on_error`, so that an error or a signal there stops the helper."""

    def __init__(self, helper: Helper, items: list, theirs: list[int]) -> None:
        self.helper, self.items, self.theirs = helper, items, theirs
        self.stored = 0  #: chunks stored as the helper compressed them

    def finish(self) -> None:
        """Store the helper's chunks as they arrive; should it fail, write its datasets here
        instead (a chunk already stored is simply written again; nothing is lost)."""

        def store(rec: bytes | memoryview) -> None:
            n, off, mask, data = pickle.loads(rec)
            self.items[self.theirs[n]][0].id.write_direct_chunk(off, data, mask)
            self.stored += 1

        try:
            self.helper.batch(store)
            self.helper.finish()
            failed = False
        except WorkerFailed:
            failed = True
        except BaseException:
            self.abandon()
            raise
        self.helper.close()
        if failed:
            self.stored = 0
            for i in self.theirs:
                self.items[i][0][...] = self.items[i][1]

    @contextlib.contextmanager
    def abandoned_on_error(self) -> Iterator[None]:
        """Stop the helper (:meth:`abandon`) if the block raises."""
        try:
            yield
        except BaseException:
            self.abandon()
            raise

    def abandon(self) -> None:
        self.helper.stop()
        self.helper.close()


def _cpus() -> int:
    """The processors this process may run on (:func:`~velgain_cli.runtime.workers.usable_cpus`;
    a function of this module's, for the tests to set)."""
    return usable_cpus()


__all__ = ["MEANWHILE_COST", "PARALLEL_BYTES", "PendingChunks", "memory_file", "write_whole"]
