"""The HDF5 files as labelled data: xarray (h5netcdf) and plain h5py read the same arrays."""

from __future__ import annotations

import h5netcdf  # noqa: F401  (xarray's engine for the files; in the test extras)
import h5py
import numpy as np
import pytest
import xarray as xr
from builders import named_chain

import velgain_cli as vg
from velgain_cli.outputs.h5 import write_h5


@pytest.mark.parametrize("compression", ["auto", "lzf", "gzip", "none"])
def test_xarray_round_trip_of_a_map(tmp_path, compression):
    p = vg.load("triple_pendulum_initial")
    run = vg.map(p, ("q2", np.linspace(0, 3, 13)), ("q3", np.linspace(-3, 3, 17)),
                 gains="G_omega,G_v,Y1")
    h5 = tmp_path / "m.h5"
    write_h5(h5, p, run.grid, "test", zero=run.zero, compression=compression)
    ds = xr.open_dataset(h5, engine="h5netcdf", group="gains/q2")
    G = ds["G_omega"]
    assert G.dims == ("q2", "q3")
    np.testing.assert_array_equal(G.coords["q2"].values, np.linspace(0, 3, 13))
    np.testing.assert_array_equal(G.coords["q3"].values, np.linspace(-3, 3, 17))
    np.testing.assert_array_equal(G.values, run.gain("q2", "G_omega"))
    np.testing.assert_array_equal(ds["Y1"].values, run.gain("q2", "Y1"))
    from velgain_cli.names import UNITS

    assert G.attrs["units"] == UNITS["G_omega"]
    # selection by value, as labelled data allows
    assert float(G.sel(q2=1.5, q3=0.0)) == run.gain("q2", "G_omega")[6, 8]
    root = xr.open_dataset(h5, engine="h5netcdf")
    assert root["status"].dims == ("q2", "q3") and root["T_c"].dims == ("q2", "q3")
    # plain h5py: the documented layout, chunked and (unless none) compressed
    with h5py.File(h5) as f:
        np.testing.assert_array_equal(f["axes/q2"][()], np.linspace(0, 3, 13))
        d = f["gains/q2/G_omega"]
        np.testing.assert_array_equal(d[()], run.gain("q2", "G_omega"))
        assert d.chunks is not None and list(d.attrs["axes"]) == ["q2", "q3"]
        if compression == "auto":  # LZF where a sample of the values shrinks enough
            assert d.compression == ("lzf" if out_pays(f, d) else None)
            assert f["status"].compression == "lzf"
        else:
            assert d.compression == {"lzf": "lzf", "gzip": "gzip", "none": None}[compression]
        assert d.dims[0][0] == f["axes/q2"]  # the axis is the dimension scale
        np.testing.assert_array_equal(f["status"][()], run.status)


def out_pays(f, d) -> bool:
    """Whether ``auto`` would compress the dataset ``d`` (its writer's own rule, on its values)."""
    from velgain_cli.outputs.h5 import H5Grid

    g = H5Grid.__new__(H5Grid)
    g._probe = None
    try:
        return g.pays(d[()])
    finally:
        g.close()


def test_xarray_vector_gains_have_a_component_dimension(tmp_path):
    p = vg.load("spatial_double_pendulum")
    run = vg.map(p, ("hx", np.linspace(-0.5, 0.5, 5)), ("hy", np.linspace(-0.4, 0.4, 6)),
                 gains="G_omega,G_v")
    h5 = tmp_path / "s.h5"
    write_h5(h5, p, run.grid, "test", zero=run.zero)
    ds = xr.open_dataset(h5, engine="h5netcdf", group="gains/hx")
    G = ds["G_omega"]
    assert G.dims == ("hx", "hy", "G_omega_component")
    np.testing.assert_array_equal(G.values, run.gain("hx", "G_omega"))
    assert ds["G_v"].dims[:2] == ("hx", "hy")
    gm = xr.open_dataset(h5, engine="h5netcdf", group="G_min")
    np.testing.assert_array_equal(gm["2"].values, run.grid.get("G_min", "2"))


def test_xarray_reads_a_sweep(tmp_path):
    p = vg.load("triple_pendulum_initial")
    run = vg.sweep(p, ("q2", np.linspace(0, 3, 25)), gains="G_omega")
    h5 = tmp_path / "w.h5"
    write_h5(h5, p, run.grid, "test", zero=run.zero, position=run.position)
    ds = xr.open_dataset(h5, engine="h5netcdf", group="gains/q3")
    assert ds["G_omega"].dims == ("q2",)
    np.testing.assert_array_equal(ds["G_omega"].values, run.gain("q3", "G_omega"))
    pg = xr.open_dataset(h5, engine="h5netcdf", group="position_gain/q2")
    np.testing.assert_array_equal(pg["G_omega"].values, run.position[("q2", "G_omega")])


def _h5_items(path):
    out = {}
    with h5py.File(path) as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                attrs = {k: v for k, v in obj.attrs.items()
                         if k not in ("DIMENSION_LIST", "REFERENCE_LIST")}
                out[name] = (obj[()], {k: str(v) for k, v in attrs.items()}, obj.chunks)
        f.visititems(visit)
    return out


def _record_writes(monkeypatch) -> list[tuple[int, int]]:
    """The rows [r0, r1) of every block a streamed map writes."""
    from velgain_cli.outputs import streamed

    writes: list[tuple[int, int]] = []
    real = streamed.StreamedH5.write

    def write(self, start, stop, block, meanwhile=None):
        writes.append((start // self.shape[1], stop // self.shape[1]))
        return real(self, start, stop, block, meanwhile)

    monkeypatch.setattr(streamed.StreamedH5, "write", write)
    return writes


@pytest.mark.parametrize("name,x,y,gains", [
    pytest.param("triple_pendulum_initial", "q2=0:3.141592653589793:61", "q3=-3.2:3.2:73",
                 "G_omega,G_v,Y1", marks=pytest.mark.slow),  # 2-4 s
    ("triple_pendulum_initial", "q2=-3:3:15", "q3=-3.2:3.2:17", "G_omega,G_v"),
    ("spatial_double_pendulum", "hx=-1:1:23", "hy=-1:1:19", "G_omega,G_v"),
])
@pytest.mark.parametrize("blocks", ["few rows", "one block"])
def test_streamed_map_file_equals_the_in_memory_one(tmp_path, monkeypatch, name, x, y, gains,
                                                    blocks):
    """Tiny blocks (a memory budget of a few rows) and one block (whose column crossings come
    from memory, not from the file) give the same file and summary."""
    from velgain_cli.api_grid import map_to_h5

    p = vg.load(name)
    run = vg.map(p, x, y, gains=gains)
    a, b = tmp_path / "mem.h5", tmp_path / "stream.h5"
    write_h5(a, p, run.grid, "cmd", zero=run.zero)
    ny = int(y.rsplit(":", 1)[1])
    memory = ny * 400 * 5 if blocks == "few rows" else None  # a few rows a block, or one
    writes = _record_writes(monkeypatch)
    res = map_to_h5(p, x, y, b, "cmd", gains=gains, memory=memory)
    A, B = _h5_items(a), _h5_items(b)
    assert A.keys() == B.keys()
    nx = int(x.rsplit(":", 1)[1])
    for k in A:
        np.testing.assert_array_equal(A[k][0], B[k][0], err_msg=k)
        if k.startswith("zero_crossings") or A[k][2] is None:
            continue
        if blocks == "one block":
            assert A[k][2] == B[k][2], k
        else:  # blocks of whole chunks: every chunk the same rows, each block a multiple
            rows = B[k][2][0]
            assert B[k][2][1:] == A[k][2][1:] and rows * B[k][0][0].nbytes <= 2**20, k
            assert len(writes) > 1 and all(r0 % rows == 0 and (r1 % rows == 0 or r1 == nx)
                                           for r0, r1 in writes), (k, rows, writes)
        assert {n: v for n, v in A[k][1].items() if n != "created"} == \
            {n: v for n, v in B[k][1].items() if n != "created"}, k
    assert res.summary() == run.summary()
    if name == "triple_pendulum_initial":
        assert sum(len(v) for v in run.zero.values()) > 0  # crossings were compared
        assert any(len(v) and v[:, 0].min() < v[:, 0].max() and v[:, 1].min() < v[:, 1].max()
                   for v in run.zero.values())  # along both axes
    xr.open_dataset(b, engine="h5netcdf", group=f"gains/{run.axes[0].name}")


def test_streamed_map_in_blocks_with_a_worker_equals_the_in_memory_one(tmp_path, monkeypatch):
    """Blocks large enough for the forked worker (each written while it evaluates the next):
    the same file and summary as the in-memory map."""
    import os

    from velgain_cli.api_grid import map_to_h5
    from velgain_cli.evaluate import chunks as ev

    forks = []
    real = os.fork

    def fork() -> int:
        pid = real()
        if pid:
            forks.append(pid)
        return pid

    monkeypatch.setattr(ev.os, "fork", fork)
    p = vg.load("triple_pendulum_initial")
    x, y, gains = "q2=-3:3:240", "q3=-3.2:3.2:101", "G_omega,G_v"
    run = vg.map(p, x, y, gains=gains)
    a, b = tmp_path / "mem.h5", tmp_path / "stream.h5"
    write_h5(a, p, run.grid, "cmd", zero=run.zero)
    res = map_to_h5(p, x, y, b, "cmd", gains=gains, memory=4_000_000, workers=2)
    assert len(forks) >= 2  # several blocks, each with its worker
    A, B = _h5_items(a), _h5_items(b)
    assert A.keys() == B.keys()
    for k in A:
        np.testing.assert_array_equal(A[k][0], B[k][0], err_msg=k)
    assert res.summary() == run.summary()
    assert sum(len(v) for v in run.zero.values()) > 0


def _stored(path):
    """Every dataset's values and, for chunked ones, each stored chunk's offset, filter mask and
    whether it is compressed (smaller than the raw chunk)."""
    out = {}
    with h5py.File(path) as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                chunks = None
                if obj.chunks:
                    raw = int(np.prod(obj.chunks)) * obj.dtype.itemsize
                    chunks = []
                    for c in range(obj.id.get_num_chunks()):
                        info = obj.id.get_chunk_info(c)
                        chunks.append((info.chunk_offset, info.filter_mask, info.size < raw))
                out[name] = (obj[()], obj.compression, chunks)
        f.visititems(visit)
    return out


@pytest.mark.parametrize(("path", "compression"),
                         [("streamed", "lzf"), ("streamed", "auto"), ("in memory", "lzf")])
@pytest.mark.parametrize("helper_fails", [False, True])
def test_map_compressed_in_two_processes_equals_the_serial_file(tmp_path, monkeypatch, helper_fails,
                                                                path, compression):
    """A map's datasets compressed half in a forked helper (chunks stored as it made them) hold
    bit for bit the values of a serial write, in the same compressed chunks; a helper that
    fails leaves its datasets to this process (nothing lost). Under ``auto`` a file of both
    kinds (the triple pendulum's best combination compresses, most of its gains do not): the
    helper takes compressed datasets only. The streamed map's one block (map_to_h5) and the
    in-memory map's file (write_h5, as map -o with --plot writes it) alike. (LZF's bytes
    themselves need not repeat: liblzf leaves its hash table uninitialised.)"""
    import velgain_cli.outputs.compress as hs
    from velgain_cli.api_grid import map_to_h5

    if compression == "lzf":
        p, gains = vg.load("spatial_double_pendulum"), "G_omega,G_v"
        args = (p, "hx=-1:1:41", "hy=-1:1:37")
    else:
        p, gains = vg.load("triple_pendulum_initial"), "all"
        args = (p, "q2=-1:1:61", "q3=-1:1:53")
    run = vg.map(*args, gains=gains) if path == "in memory" else None
    monkeypatch.setattr(hs, "_cpus", lambda: 2)  # (whatever this machine has)

    def write(target):
        if run is None:
            map_to_h5(*args, target, "test", gains=gains, workers=None, compression=compression)
        else:
            write_h5(target, p, run.grid, "test", zero=run.zero, compression=compression,
                     workers=None)

    monkeypatch.setattr(hs, "PARALLEL_BYTES", 1 << 62)
    write(tmp_path / "serial.h5")
    monkeypatch.setattr(hs, "PARALLEL_BYTES", 0)
    if helper_fails:
        def boom(*a):
            raise RuntimeError("helper fails")
        monkeypatch.setattr(hs, "_compressed_chunks", boom)
    done, theirs = [], []
    finish = hs.PendingChunks.finish

    def spy(self):
        theirs.append(([self.items[i][0].compression for i in self.theirs], len(self.items)))
        finish(self)
        done.append(self.stored)
    monkeypatch.setattr(hs.PendingChunks, "finish", spy)
    write(tmp_path / "split.h5")
    assert len(done) == 1 and (done[0] == 0 if helper_fails else done[0] > 0)
    taken, n = theirs[0]
    assert taken and set(taken) == {"lzf"} and len(taken) < n
    a, b = _stored(tmp_path / "serial.h5"), _stored(tmp_path / "split.h5")
    assert a.keys() == b.keys() and sum(bool(v[2]) for v in a.values()) >= 6
    if compression == "auto":
        assert {v[1] for v in a.values() if v[2] is not None} == {"lzf", None}  # both kinds
    for k in a:
        (va, ca, sa), (vb, cb, sb) = a[k], b[k]
        assert ca == cb and sa == sb, k
        assert va.dtype == vb.dtype and va.shape == vb.shape, k
        assert va.tobytes() == vb.tobytes(), k  # bit for bit (NaN and -0.0 included)


@pytest.mark.parametrize("meanwhile", [False, True])
def test_compression_helper_share_ends_both_together(tmp_path, monkeypatch, meanwhile):
    """The helper's share of the compressed datasets is sized so that, in the cost model of
    _write_whole (this process compresses its share and does the caller's meanwhile work; the
    helper compresses its share), neither process is done more than one dataset's work after
    the other; the uncompressed dataset stays here."""
    import velgain_cli.outputs.compress as hs

    class Idle:  # no fork: only the split is looked at
        def stop(self) -> None: ...
        def close(self) -> None: ...

    monkeypatch.setattr(hs, "start_helper", lambda *a, **k: Idle())
    monkeypatch.setattr(hs, "_cpus", lambda: 2)  # (whatever this machine has)
    monkeypatch.setattr(hs, "MEANWHILE_COST", 0.25)  # a quarter of the compression's work
    a = np.zeros((64, 2048))  # 1 MiB each
    with h5py.File(tmp_path / "x.h5", "w") as f:
        items = [(f.create_dataset(f"d{i}", shape=a.shape, dtype="f8", chunks=(16, 2048),
                                   compression="lzf"), a) for i in range(32)]
        items.append((f.create_dataset("plain", shape=a.shape, dtype="f8", chunks=(16, 2048)), a))
        pending = hs.write_whole(items, None, None, meanwhile)
        assert pending is not None
        pending.abandon()
    theirs = set(pending.theirs)
    assert 32 not in theirs
    total, share, b = 32 * a.nbytes, len(theirs) * a.nbytes, a.nbytes
    here = (total - share) + hs.MEANWHILE_COST * total * meanwhile
    assert abs(here - share) <= b
    assert len(theirs) == (20 if meanwhile else 16)  # 32 + 8 datasets' work, shared evenly


def test_in_memory_file_forks_its_helper_only_when_asked_and_within_the_budget(tmp_path,
                                                                              monkeypatch):
    """write_h5 (map -o with --plot, sweep -o) compresses in one process unless asked
    (``workers=None``, as the CLI asks), and then only where the helper's copy fits a quarter
    of the run's memory budget; the file is the same either way."""
    import velgain_cli.outputs.compress as hs

    monkeypatch.setattr(hs, "_cpus", lambda: 2)
    monkeypatch.setattr(hs, "PARALLEL_BYTES", 0)
    forks = []
    real = hs.start_helper
    monkeypatch.setattr(hs, "start_helper", lambda *a, **k: forks.append(1) or real(*a, **k))
    p = vg.load("spatial_double_pendulum")
    run = vg.map(p, "hx=-1:1:21", "hy=-1:1:19", gains="G_omega,G_v")
    files = []
    for n, kw in enumerate([{}, {"workers": None, "budget": 1 << 10}, {"workers": None}]):
        write_h5(tmp_path / f"{n}.h5", p, run.grid, "test", zero=run.zero, **kw)
        files.append(_stored(tmp_path / f"{n}.h5"))
        assert len(forks) == (1 if n == 2 else 0), kw
    for k in files[0]:
        assert all(f[k][0].tobytes() == files[0][k][0].tobytes() for f in files[1:]), k


def test_compression_helper_only_where_it_pays_and_fits(tmp_path, monkeypatch):
    """The forked compression helper is not used for uncompressed files, nor where its copy of
    the data would not fit a quarter of the memory budget, nor when asked for one process
    (``workers=1``) or, asked for none in particular, with one processor free (the caller
    then writes serially); with ``workers=2`` it is, even on one processor."""
    import velgain_cli.outputs.compress as hs

    monkeypatch.setattr(hs, "_cpus", lambda: 2)
    a = np.zeros((512, 2048))  # 8 MiB
    with h5py.File(tmp_path / "x.h5", "w") as f:
        def lzf(name):
            return f.create_dataset(name, shape=a.shape, dtype="f8", chunks=(64, 2048),
                                    compression="lzf")

        plain = [(f.create_dataset(f"plain{i}", shape=a.shape, dtype="f8", chunks=(64, 2048)), a)
                 for i in range(2)]
        two = [(lzf("lzf"), a), (lzf("lzf2"), a + 1)]
        assert hs.write_whole(plain, None) is None
        assert hs.write_whole(two, None, budget=32 << 20) is None  # 16 MiB > 32 MiB / 4
        assert hs.write_whole(two, 1) is None
        monkeypatch.setattr(hs, "_cpus", lambda: 1)
        assert hs.write_whole(two, None) is None
        pending = hs.write_whole(two, 2, budget=1 << 30)
        assert pending is not None
        pending.finish()
        assert pending.stored > 0
        np.testing.assert_array_equal(f["lzf"][()], a)
        np.testing.assert_array_equal(f["lzf2"][()], a + 1)


#: a planar chain whose joints are named like the results around them: an axis named
#: 'status' or 'G_omega' beside the /status and G_omega datasets, a direction named 'base_pose'
#: beside the /base_pose dataset
NAMED_LIKE_RESULTS = named_chain("status", "G_omega", "base_pose")


@pytest.mark.parametrize("plot", [False, pytest.param(True, marks=pytest.mark.slow)],
                         ids=["streamed", "in-memory"])
def test_axes_and_directions_named_like_results(tmp_path, plot):
    """Axes named 'status' and 'G_omega' were left out of the root and gains groups (xarray
    could not open the file: KeyError 'status') or ended the map with an internal error (a
    link 'G_omega' beside the dataset G_omega), and a joint named 'base_pose' was written over
    the /base_pose dataset. They are keyed '%NAME' (link '%25NAME', the real name kept in the
    'name' attribute), as directions named like results are; the values are the API's."""
    from velgain_cli.cli import main

    m = tmp_path / "named.xml"
    m.write_text(NAMED_LIKE_RESULTS)
    h5 = tmp_path / "m.h5"
    argv = ["map", str(m), "--x", "status=-1:1:5", "--y", "G_omega=-1:1:4", "-o", str(h5),
            "--gains", "all"] + (["--plot", str(tmp_path / "m.png")] if plot else [])
    assert main(argv) == 0
    run = vg.map(vg.load(str(m)), ("status", np.linspace(-1, 1, 5)),
                 ("G_omega", np.linspace(-1, 1, 4)), gains="all")
    root = xr.open_dataset(h5, engine="h5netcdf")
    assert root["status"].dims == ("%25status", "%25G_omega")
    np.testing.assert_array_equal(root["status"].values, run.status)
    np.testing.assert_array_equal(root["%25status"].values, np.linspace(-1, 1, 5))
    for direction, group in (("%status", "%25status"), ("G_omega", "G_omega"),
                             ("%base_pose", "%25base_pose")):
        ds = xr.open_dataset(h5, engine="h5netcdf", group=f"gains/{group}")
        np.testing.assert_array_equal(ds["G_omega"].values, run.gain(direction, "G_omega"))
        np.testing.assert_array_equal(ds["%25G_omega"].values, np.linspace(-1, 1, 4))
    with h5py.File(h5) as f:
        assert f["axes/%25status"].attrs["name"] == "status"
        assert f["gains/%25base_pose"].attrs["name"] == "base_pose"
        assert "base_pose" not in f  # no floating base: no pose dataset


def test_sweep_rows_keep_an_axis_named_status(tmp_path, capsys):
    """JSON rows had the key 'status' twice (the joint's value, then the status bits: json
    keeps the bits) and CSV two 'status' columns: the axis column is '%status'."""
    import json

    from velgain_cli.cli import main

    m = tmp_path / "named.xml"
    m.write_text(NAMED_LIKE_RESULTS)
    assert main(["sweep", str(m), "--param", "status=-1:1:3", "-f", "json"]) == 0
    rows = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [r["%status"] for r in rows] == [-1.0, 0.0, 1.0]
    assert [r["status"] for r in rows] == [0, 0, 0]
    assert main(["sweep", str(m), "--param", "status=-1:1:3", "-f", "csv"]) == 0
    header = capsys.readouterr().out.splitlines()[0].split(",")
    assert header[0] == "%status" and header.count("status") == 1
    assert main(["gains", str(m), "-f", "csv"]) == 0
    header = capsys.readouterr().out.splitlines()[0].split(",")
    assert header.count("status") == 1 and "%status" in header


@pytest.mark.parametrize("shape", [(301, 301, 3), (1001, 1001), (145, 301, 3), (7, 5), (3000, 1, 40)])
def test_chunks_as_even_as_can_be(tmp_path, shape):
    """A gridded dataset's chunks: whole rows, at most ~1 MiB each, and the last one nearly
    full, so that an uncompressed file holds little more than its data (a 301-row map in
    chunks of 145 rows stored 435 rows) and compression has no padding to work through."""
    from velgain_cli.grid.axes import Axis
    from velgain_cli.outputs.h5 import H5Grid

    axes = [Axis(f"a{i}", np.arange(n, dtype=float), "joint", "rad")
            for i, n in enumerate(shape[:2])]
    with h5py.File(tmp_path / "c.h5", "w") as f:
        ds = H5Grid(f, axes, "none").dataset("gains/x/G", shape[2:])
        ds[...] = np.ones(shape)
        rows = ds.chunks[0]
        assert ds.chunks[1:] == shape[1:]
        assert rows * int(np.prod(shape[1:])) * 8 <= max(2**20, int(np.prod(shape[1:])) * 8)
        n = -(-shape[0] // rows)  # chunks stored
        assert n * rows - shape[0] < n  # less than a row of padding per chunk
        assert ds.id.get_storage_size() == n * rows * int(np.prod(shape[1:])) * 8
        assert ds.id.get_storage_size() < ds.nbytes * (1 + 1 / rows)


def _lzf_share(a: np.ndarray) -> float:
    """The share of its bytes a whole array takes stored with shuffle + LZF in whole-row chunks
    of ~1 MiB (written independently of velgain's writer)."""
    import io

    row = max(1, int(np.prod(a.shape[1:]))) * a.dtype.itemsize
    with h5py.File(io.BytesIO(), "w") as f:
        d = f.create_dataset("d", data=a, chunks=(max(1, min(a.shape[0], 2**20 // row)),)
                             + a.shape[1:], compression="lzf", shuffle=True)
        return d.id.get_storage_size() / a.nbytes


def test_auto_compression_only_where_it_pays(tmp_path):
    """``auto``: a dataset of floats gets shuffle + LZF when that stores its values in at most
    AUTO_STORED of their bytes, judged from a sample of them; integers and booleans (status
    bits, masks) always; a dataset made before its values are known, too. The datasets are
    chosen so that the whole array's own LZF share is far from the threshold on either side."""
    from velgain_cli.grid.axes import Axis
    from velgain_cli.outputs.h5 import AUTO_STORED, H5Grid

    rng = np.random.default_rng(3)
    nx, ny = 401, 257
    smooth = np.cumsum(rng.normal(size=(nx, ny, 3)), axis=1)  # a gain's float noise
    sparse = np.full((nx, ny), np.nan)  # mostly undefined
    sparse[::7, ::5] = rng.normal(size=sparse[::7, ::5].shape)
    steps = np.repeat(rng.normal(size=(nx, 1)), ny, axis=1)  # constant along each row
    cases = {"smooth": (smooth, None), "sparse": (sparse, "lzf"), "steps": (steps, "lzf"),
             "zeros": (np.zeros((nx, ny)), "lzf"),
             "status": (np.where(rng.random((nx, ny)) < 0.05, 4, 0).astype(np.uint8), "lzf")}
    assert _lzf_share(smooth) > AUTO_STORED + 0.1
    for name in ("sparse", "steps", "zeros", "status"):
        assert _lzf_share(cases[name][0]) < AUTO_STORED - 0.3, name
    axes = [Axis("a", np.arange(nx, dtype=float), "joint", "rad"),
            Axis("b", np.arange(ny, dtype=float), "joint", "rad")]
    with h5py.File(tmp_path / "auto.h5", "w") as f:
        out = H5Grid(f, axes, "auto")
        for name, (a, want) in cases.items():
            ds = out.dataset(f"gains/{name}/G", a.shape[2:], a.dtype, sample=a)
            ds[...] = a
            assert ds.compression == want, name
            np.testing.assert_array_equal(ds[()], a)
        unseen = out.dataset("gains/unseen/G", (3,))  # no sample: compressed, as lzf
        assert unseen.compression == "lzf"
        out.close()
        for c in ("lzf", "none"):  # the other choices are not affected by samples
            g = H5Grid(f.create_group(c), axes, c)
            assert g.dataset(f"{c}/gains/s/G", (3,), sample=smooth).compression == \
                {"lzf": "lzf", "none": None}[c]
            assert g.dataset(f"{c}/gains/z/G", (), sample=np.zeros((nx, ny))).compression == \
                {"lzf": "lzf", "none": None}[c]


@pytest.mark.slow  # (a few seconds: the whole suite runs it, make test-fast not)
def test_auto_streamed_map_equals_the_lzf_file(tmp_path, monkeypatch):
    """A map streamed in several blocks under ``auto``: the same values, names,
    attributes and scales as under ``lzf``; its float datasets made at the first block (whose
    values decide), the status bits compressed, this robot's smooth gains stored plain."""
    import velgain_cli.outputs.streamed as hs
    from velgain_cli.api_grid import map_to_h5

    writes = []
    real = hs.StreamedH5.write
    monkeypatch.setattr(hs.StreamedH5, "write",
                        lambda self, *a, **k: writes.append(a[:2]) or real(self, *a, **k))
    p = vg.load("spatial_double_pendulum")
    args = (p, "hx=-1:1:61", "hy=-1:1:53")
    for c in ("auto", "lzf"):
        map_to_h5(*args, tmp_path / f"{c}.h5", "test", gains="G_omega,G_v", compression=c,
                  memory=53 * 400 * 5)  # a few rows a block
    assert len(writes) > 4  # blocks, of both files
    a, b = _stored(tmp_path / "auto.h5"), _stored(tmp_path / "lzf.h5")
    assert a.keys() == b.keys()
    for k in a:
        assert a[k][0].tobytes() == b[k][0].tobytes(), k  # bit for bit
    with h5py.File(tmp_path / "auto.h5") as f, h5py.File(tmp_path / "lzf.h5") as g:
        assert f["status"].compression == "lzf"
        G = f["gains/hx/G_omega"]
        assert G.compression is None and _lzf_share(G[()]) > 0.75
        assert g["gains/hx/G_omega"].compression == "lzf"
        assert dict(G.attrs).keys() == dict(g["gains/hx/G_omega"].attrs).keys()
        assert all(np.array_equal(G.attrs[n], g["gains/hx/G_omega"].attrs[n]) for n in G.attrs
                   if n not in ("DIMENSION_LIST",))
        assert G.dims[0][0] == f["axes/hx"] and G.dims[1][0] == f["axes/hy"]


@pytest.mark.parametrize("shape", [(1500,), (2000,), (6000,), (9000,), (60, 60), (500, 3),
                                   (2000, 3), (20, 1000), (5, 3000), (301, 301, 3)])
def test_auto_judges_small_and_short_datasets_by_their_values(shape):
    """``auto`` at the sizes of sweeps, small maps and arrays of a few long rows: the values it
    judges are all of a small dataset or runs that do not overlap, so noise (whose own LZF share
    is ~0.9) is stored plain and a mostly-NaN copy of it compressed."""
    from velgain_cli.outputs.h5 import AUTO_STORED, H5Grid

    noise = np.random.default_rng(7).random(shape)
    holes = noise.copy()
    holes.reshape(-1)[np.arange(holes.size) % 8 != 0] = np.nan
    assert _lzf_share(noise) > AUTO_STORED + 0.1 and _lzf_share(holes) < AUTO_STORED - 0.3
    g = H5Grid.__new__(H5Grid)
    g._probe = None
    try:
        assert not g.pays(noise) and g.pays(holes)
    finally:
        g.close()



def _malloc_in_use() -> int:
    """Bytes glibc's malloc has handed out and not had back (mallinfo2: the C heap, where
    HDF5 keeps its chunk cache; numpy's and Python's blocks are there too)."""
    import ctypes

    class Info(ctypes.Structure):
        _fields_ = [(n, ctypes.c_size_t) for n in (
            "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks",
            "fordblks", "keepcost")]

    libc = ctypes.CDLL("libc.so.6")
    libc.mallinfo2.restype = Info
    info = libc.mallinfo2()
    return int(info.uordblks + info.hblkhd)


@pytest.mark.slow
def test_streamed_map_memory_does_not_grow_block_by_block(tmp_path, monkeypatch):
    """A streamed map in many blocks holds no more memory at its last block than at its
    second: Solo12 with every joint balancing (30 datasets), 401² at a 64 MiB budget, ~80 MB
    of results. With blocks that left a chunk of each dataset half written for the next,
    HDF5's chunk cache kept ~1 MiB a dataset and its LZF buffers, and the C heap grew by
    about a block's size every block (~90 MB over the map); the blocks now write whole
    chunks to a file without a chunk cache."""
    from velgain_cli.api_grid import map_to_h5
    from velgain_cli.outputs import streamed

    spec = tmp_path / "solo.yaml"
    spec.write_text("schema: 1\nfloating_base: true\ncontact: {type: point, body: FL_FOOT, "
                    "point: [0, 0, 0]}\n")
    p = vg.load("solo12", spec)
    seen: list[int] = []
    real = streamed.StreamedH5.write

    def write(self, start, stop, block, meanwhile=None):
        seen.append(_malloc_in_use())
        return real(self, start, stop, block, meanwhile)

    monkeypatch.setattr(streamed.StreamedH5, "write", write)
    out = tmp_path / "m.h5"
    map_to_h5(p, "FL_KFE=-2:0:401", "FL_HFE=-1:1:401", out, "cmd", gains="G_omega,G_v",
              memory="64M")
    with h5py.File(out) as f:
        size = sum(f[k].nbytes for k in _h5_items(out))
        assert all(f[k].chunks[0] == f["status"].chunks[0] for k in _h5_items(out)
                   if f[k].chunks and f[k].ndim >= 2)  # one chunk layout, whole rows
    assert size > 60e6 and len(seen) >= 6, (size, len(seen))
    assert max(seen[1:]) - seen[1] < size / 8, ([round(x / 1e6) for x in seen], size)
