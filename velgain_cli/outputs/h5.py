"""HDF5 files of maps and sweeps (design document §5): the root attributes of a run, the axes
as dimension scales, chunked and losslessly compressed gridded datasets labelled for xarray,
zero crossings and position gains; the output transactions that make writes atomic (a
temporary file beside the target, renamed into place only when complete)."""

from __future__ import annotations

import contextlib
import datetime
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from velgain_cli import gainmath as gm
from velgain_cli.errors import InputError
from velgain_cli.names import UNITS, axis_key, field_key, h5_name
from velgain_cli.outputs.compress import memory_file, write_whole
from velgain_cli.outputs.records import joint_values
from velgain_cli.problem import Problem, g_v_direction
from velgain_cli.runtime.signals import checkpoint, test_pause
from velgain_cli.runtime.transaction import OutputTransaction, atomic_path
from velgain_cli.version import __version__


@contextlib.contextmanager
def atomic_paths(items: list[tuple[str | Path | None, str]]):
    """One output transaction over several files (velgain_cli.runtime.transaction): yield a temporary path
    (or None) per ``(target, where)``; all are renamed into place only if the whole block
    succeeds."""
    tx = OutputTransaction(force=True)
    for t, w in items:
        tx.add(w, t)
    with tx:
        yield [None if t is None else tx.temp(w) for t, w in items]


def probe_writable(target: str | Path | None, where: str) -> None:
    """Fail early (before long work) if ``target`` cannot be written; writes nothing there."""
    OutputTransaction(force=True).add(where, target)


def base_attrs(f, problem: Problem, poses: np.ndarray, same: bool | None = None) -> None:
    """Root attributes of the base pose: how it was chosen, the free joint, and the pose itself
    where every point shares it (``same``: whether they do, when ``poses`` holds only the first
    one — a streamed map)."""
    info = problem.mapping.base_pose(problem.model.qpos0)
    if info is not None:
        f.attrs["base_joint"] = info["joint"]
        f.attrs["base_level"] = bool(info["level"])
        f.attrs["base_balanced"] = bool(info["balanced"])
    if same is None:
        same = bool(len(poses)) and bool(np.allclose(poses, poses[0], rtol=0, atol=1e-12))
    if same:
        f.attrs["base_pose"] = [float(x) for x in poses[0]]


#: HDF5 compression of the gridded datasets: ``lzf`` (with byte shuffle, every dataset: the
#: layout's default, "losslessly compressed"; fast), ``auto`` (LZF where it pays,
#: :data:`AUTO_STORED`), ``gzip`` (shuffle + gzip level 1; readable by every HDF5 tool) or
#: ``none`` (chunked, uncompressed)
COMPRESSIONS = ("lzf", "auto", "gzip", "none")
#: ``auto``: a dataset of floats is stored with LZF when LZF stores a sample of its values in
#: at most this share of their bytes (a gain's smooth float64 values shrink only to ~0.8-0.85,
#: which costs a humanoid's map a fifth of its run; NaN, zeros and repeated values shrink
#: far more); the status bits and masks (integers, booleans) always are
AUTO_STORED = 0.75
#: ``auto``: the sample's segments, and the values in each (evenly spaced along the rows)
SAMPLE_SEGMENTS, SAMPLE_VALUES = 8, 1024
_FILTERS = {"lzf": {"compression": "lzf", "shuffle": True},
            "gzip": {"compression": "gzip", "compression_opts": 1, "shuffle": True},
            "none": {}}


class H5Grid:
    """Gridded datasets of a map or sweep in an open HDF5 file (design document §5): chunked in
    blocks of rows (about 1 MiB each), losslessly compressed where that pays (``compression``,
    :data:`COMPRESSIONS`), and labelled for xarray — the
    axes are HDF5 dimension scales at ``/axes/<name>``, hard-linked into every group that holds
    gridded data (h5netcdf finds a group's coordinates among its own members), vector gains'
    last dimension a scale ``<gain>_component`` of its own.

    ``dataset(path, tail, dtype)`` creates one; its rows can then be written block by block.
    """

    def __init__(self, f, axes, compression: str = "lzf", axis_labels: dict | None = None,
                 problem: Problem | None = None, chunk_rows: int | None = None) -> None:
        self.problem = problem
        self.chunk_rows = chunk_rows  # every dataset's chunks this many rows (blocks of them)
        self.keys: dict[str, str] = {}  # escaped group name -> the result key
        if compression not in COMPRESSIONS:
            raise InputError(f"compression={compression}: choose one of "  # no CLI option
                             f"{', '.join(COMPRESSIONS)}")
        self.f, self.axes = f, list(axes)
        self.shape = tuple(len(a.values) for a in self.axes)
        self.compression = compression
        self.filters: dict = _FILTERS["lzf" if compression == "auto" else compression]
        self._probe: Any = None  # auto: the in-memory h5py file samples are compressed in
        self.scales = []
        for a in self.axes:
            ds = f.create_dataset(f"axes/{h5_name(axis_key(a.name))}", data=a.values)
            ds.attrs["name"] = a.name
            ds.attrs["units"] = a.units
            ds.attrs["kind"] = a.kind
            if axis_labels and a.name in axis_labels:
                ds.attrs["labels"] = list(axis_labels[a.name])
            ds.make_scale(h5_name(axis_key(a.name)))
            self.scales.append(ds)

    def _group(self, path: str):
        parent = path.rpartition("/")[0]
        g = self.f.require_group(parent) if parent else self.f
        for a, sc in zip(self.axes, self.scales):
            link = h5_name(axis_key(a.name))  # never a result's name (AXIS_RESERVED)
            if link not in g:
                g[link] = sc  # a hard link: the same dataset, visible in this group
        return g

    def dataset(self, path: str, tail: tuple[int, ...] = (), dtype=np.float64, ndim: int | None = None,
                sample: np.ndarray | None = None):
        """A chunked, compressed dataset shaped by the first ``ndim`` axes (default all) plus
        ``tail``, its dimensions attached to the axes' scales. Under ``auto`` a dataset of
        floats is compressed only if ``sample`` (its values, or its first block's: rows along
        the first axis) shows that LZF pays (:meth:`pays`); without one it is."""
        lead = self.shape[:len(self.shape) if ndim is None else ndim]
        shape = lead + tuple(tail)
        row = max(1, math.prod(shape[1:])) * np.dtype(dtype).itemsize
        most = max(1, min(shape[0], 2**20 // row))  # rows of at most ~1 MiB a chunk,
        count = max(1, -(-shape[0] // most))  # as even as can be
        chunks = (max(1, -(-shape[0] // count)),) + shape[1:]
        if self.chunk_rows is not None:  # a map written in blocks of whole chunks
            chunks = (min(shape[0], self.chunk_rows),) + shape[1:]
        g = self._group(path)
        filters = self.filters
        if self.compression == "auto" and np.dtype(dtype).kind == "f" and sample is not None \
                and not self.pays(sample):
            filters = _FILTERS["none"]
        ds = self.f.create_dataset(path, shape=shape, dtype=dtype, chunks=chunks, **filters)
        if self.problem is not None and path.count("/") == 2:  # a result group's real name
            _name_group(g, self.keys.get(path.split("/")[1], path.split("/")[1]), self.problem)
        for i in range(len(lead)):
            ds.dims[i].attach_scale(self.scales[i])
        if tail:
            name = f"{path.rpartition('/')[2]}_component"
            if name not in g:
                c = g.create_dataset(name, data=np.arange(tail[0]))
                c.make_scale(name)
            ds.dims[len(lead)].attach_scale(g[name])
        ds.attrs["axes"] = [a.name for a in self.axes[:len(lead)]]
        return ds

    def pays(self, values: np.ndarray) -> bool:
        """Whether LZF (with byte shuffle) stores ``values`` in at most :data:`AUTO_STORED` of
        their bytes (HDF5's own filter, on a file in memory): all of them up to
        :data:`SAMPLE_SEGMENTS` × :data:`SAMPLE_VALUES`, else that many runs of whole rows,
        about :data:`SAMPLE_VALUES` values each, disjoint and evenly spaced along the first
        axis."""
        a = np.asarray(values)
        if a.size == 0:
            return True
        if a.size <= SAMPLE_SEGMENTS * SAMPLE_VALUES:  # small: all of it
            sample = np.ravel(a)
        else:  # runs that do not overlap (LZF would find one in the next)
            per_row = max(1, a.size // a.shape[0])
            rows = max(1, min(-(-SAMPLE_VALUES // per_row), a.shape[0] // SAMPLE_SEGMENTS))
            # (not np.unique: its first call imports numpy.ma, ~10 ms)
            starts = sorted({int(s) for s in np.linspace(0, a.shape[0] - rows, SAMPLE_SEGMENTS)})
            sample = np.concatenate([np.ravel(a[s:s + rows]) for s in starts])
        probe = self._probe
        if probe is None:
            probe = self._probe = memory_file()
        name = f"s{len(probe)}"
        ds = probe.create_dataset(name, data=sample, chunks=sample.shape, **_FILTERS["lzf"])
        stored = ds.id.get_storage_size()
        del probe[name]
        return stored <= AUTO_STORED * sample.nbytes

    def close(self) -> None:
        """Close the sample file of ``auto`` (if any)."""
        if self._probe is not None:
            self._probe.close()
            self._probe = None


def h5_path(group: str, gain: str) -> str:
    """Where a result array lives in the HDF5 file (design document §5)."""
    if group in ("status", "T_c", "base_pose"):
        return group
    if group in ("G_min", "G_min_omega"):
        return f"{group}/{gain}"
    return f"gains/{h5_name(group)}/{gain}"


def h5_attrs(ds, problem: Problem, group: str, gain: str) -> None:
    """The units and meaning attributes of a result dataset."""
    if group == "status":
        ds.attrs["reasons"] = json.dumps({str(b): t for b, t in gm.REASONS.items()})
        ds.attrs["meaning"] = "bitmask per point; 0 = all gains defined"
    elif group == "base_pose":  # the floating base as levelled / balanced
        ds.attrs["columns"] = ["x", "y", "z", "qw", "qx", "qy", "qz"]
        ds.attrs["units"] = "m, quaternion"
        ds.attrs["meaning"] = "the floating base's pose used at each point"
    elif group == "T_c":
        ds.attrs["units"] = UNITS["T_c"]
    elif group in ("G_min", "G_min_omega"):
        ds.attrs["units"] = UNITS[group]
    else:
        ds.attrs["units"] = UNITS.get(gain, "")
        if gain == "combination":
            ds.attrs["joints"] = list(problem.actuated_names)


def h5_header(f, problem: Problem, command: str, base: np.ndarray | None = None) -> None:
    """The root attributes of a run's file; ``base`` (nq,), the configuration the run's axes vary
    (a map's), goes into ``base_q`` (JSON ``{joint: value or [values]}``, MuJoCo's qpos order)."""
    f.attrs["velgain_version"] = __version__
    f.attrs["model"] = f"{problem.loaded.path} sha256:{problem.loaded.sha256}"
    f.attrs["model_sha256"] = problem.loaded.sha256
    f.attrs["spec"] = problem.spec.text or "# default spec (no file)"
    f.attrs["command"] = command
    f.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat()
    f.attrs["analysis"] = problem.frame.kind
    f.attrs["total_mass"] = problem.mass
    f.attrs["G_v_direction"] = np.asarray(g_v_direction(problem.frame), float)
    if problem.frame.scalar and len(problem.axis_sign):
        f.attrs["axis_sign"] = json.dumps(
            {n: int(x) for n, x in zip(problem.actuated_names, problem.axis_sign)})
    if problem.signs:
        f.attrs["tree_sign"] = json.dumps(
            {n: s.tree for n, s in zip(problem.actuated_names, problem.signs)})
        f.attrs["sign"] = json.dumps(
            {n: s.record() for n, s in zip(problem.actuated_names, problem.signs)})
    if base is not None:
        f.attrs["base_q"] = json.dumps(joint_values(problem, base))


def write_h5(target: str | Path, problem: Problem, grid, command: str,
             zero: dict | None = None, position: dict | None = None,
             axis_labels: dict | None = None, compression: str = "lzf",
             base: np.ndarray | None = None, workers: int | None = 1,
             budget: int | None = None) -> None:
    """Write a map or sweep in the HDF5 layout of design document §5 (atomically).

    Args:
        grid: a :class:`~velgain_cli.grid.GridArrays`.
        zero: ``{(group, gain): (K, n_axes) points}`` where the gain changes sign.
        position: ``{(group, gain): cumulative position gain}`` (sweeps).
        compression: one of :data:`COMPRESSIONS`.
        base: (nq,) the configuration the axes vary (root attribute ``base_q``).
        workers, budget: whether part of a large file may be compressed in a forked helper
            (:func:`~velgain_cli.outputs.compress.write_whole`): 1 (the default) compresses
            here; None forks one where two processors are free and its copy fits a quarter
            of the memory ``budget`` [bytes].
    """
    import h5py

    axes = [a.name for a in grid.axes]
    image = io.BytesIO()  # HDF5 defers its writes (a full disk would surface in destructors)
    with atomic_path(target) as tmp:
        with h5py.File(image, "w") as f:
            h5_header(f, problem, command, base)
            out = H5Grid(f, grid.axes, compression, axis_labels, problem)
            out.keys.update({h5_name(g): g for g, _ in grid.fields})
            items = []
            for (group, gain), arr in grid.fields.items():
                data = arr.reshape(grid.shape + arr.shape[1:])
                ds = out.dataset(h5_path(group, gain), arr.shape[1:], arr.dtype, sample=data)
                h5_attrs(ds, problem, group, gain)
                if group == "base_pose":
                    base_attrs(f, problem, arr)
                items.append((ds, data))
            pending = write_whole(items, workers, budget)  # part compressed in a helper
            if pending is not None:
                with pending.abandoned_on_error():
                    test_pause("h5")
                pending.finish()
            for n, (ds, data) in enumerate([] if pending is not None else items):
                step = ds.chunks[0] * 16
                for s in range(0, data.shape[0], step):
                    ds[s:s + step] = data[s:s + step]
                    checkpoint()
                if n == 0:
                    test_pause("h5")
            write_h5_extras(f, out, axes, zero, position, problem)
            out.close()
        write_image(tmp, image)


def write_h5_extras(f, out: H5Grid, axes: list[str], zero: dict | None,
                    position: dict | None, problem: Problem) -> None:
    """The zero crossings and position gains of a run."""
    for (group, gain), pts in (zero or {}).items():
        ds = f.create_dataset(f"zero_crossings/{h5_name(group)}/{gain}", data=pts)
        _name_group(f[f"zero_crossings/{h5_name(group)}"], group, problem)
        ds.attrs["axes"] = axes
        ds.attrs["meaning"] = "points where the gain changes sign (balancing impossible)"
    for (group, gain), arr in (position or {}).items():
        # shaped by the run's axes like the gains (a series: one integral per value, along
        # the first axis), plus a vector gain's components
        n = len(out.shape)
        ds = out.dataset(f"position_gain/{h5_name(group)}/{gain}", arr.shape[n:], arr.dtype,
                         ndim=n, sample=arr)
        _name_group(f[f"position_gain/{h5_name(group)}"], group, problem)
        ds[...] = arr
        ds.attrs["total"] = arr[-1] if arr.ndim == 1 else arr[-1].tolist()
        ds.attrs["meaning"] = "cumulative integral of the velocity gain along the first axis"


def _name_group(g, key: str, problem: Problem) -> None:  # type: ignore[no-untyped-def]
    """The real name of an (escaped) result group, and what it is."""
    if "name" in g.attrs:
        return
    directions = {field_key(d): d for d in problem.direction_names}
    if key in directions:
        g.attrs["name"] = directions[key]
        g.attrs["kind"] = "virtual joint" if directions[key] in problem.spec.virtual_joints \
            else "joint"
    else:
        g.attrs["name"] = key
        g.attrs["kind"] = "best combination" if key == "best" else "result"


def write_image(tmp: Path, image: io.BytesIO) -> None:
    """The finished file image to disk in blocks: a full disk or a size limit is an OSError
    here, a signal is acted on between blocks."""
    view = image.getbuffer()
    try:
        with open(tmp, "wb") as fh:
            for s in range(0, len(view), 1 << 24):
                fh.write(view[s:s + (1 << 24)])
                checkpoint()
    finally:
        view.release()


__all__ = ["COMPRESSIONS", "H5Grid", "atomic_paths", "base_attrs", "h5_attrs", "h5_header", "h5_path",
           "probe_writable", "write_h5", "write_h5_extras", "write_image"]
