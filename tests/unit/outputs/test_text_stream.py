"""Streamed text output (outputs/text, outputs/formatting): CSV/JSON rows of a sweep written block by
block, in one process or by a helper, equal the in-memory table; values read back exactly."""

from __future__ import annotations

import numpy as np
import pytest
from builders import MODELS

import velgain_cli as vg


def _reference_rows(grid, fmt):
    """The table as the former in-memory writer made it: the whole matrix, then each value
    formatted on its own (repr; nan / null where undefined). Compare with :func:`_same_rows`:
    the fast writer's text may spell a float differently (1e-7 for 1e-07), never its value."""
    import json

    axes = [a.name for a in grid.axes]
    idx = np.indices(grid.shape).reshape(len(axes), -1).T
    parts = [np.column_stack([a.values[idx[:, i]] for i, a in enumerate(grid.axes)])]
    cols = []
    for (g, n), arr in grid.fields.items():
        if g == "status":
            continue
        name = f"{g}.{n}" if n else g
        flat = arr.reshape(arr.shape[0], -1)
        cols += [name] if arr.ndim == 1 else [f"{name}[{j}]" for j in range(flat.shape[1])]
        parts.append(flat)
    parts.append(grid.fields[("status", "")].astype(float)[:, None])
    M = np.hstack(parts)
    names = axes + cols + ["status"]
    if fmt == "csv":  # each value on its own with repr (an independent formatter)
        return [",".join(names)] + [",".join([*(repr(float(v)) if np.isfinite(v) else "nan"
                                                 for v in row[:-1]), str(int(row[-1]))])
                                    for row in M]
    out = []
    for row in M:
        rec = {n: (float(v) if np.isfinite(v) else None) for n, v in zip(names, row)}
        rec["status"] = int(row[-1])
        out.append(json.dumps(rec))
    return out


def _same_rows(got: list[str], ref: list[str], fmt: str) -> None:
    """The same rows cell by cell: the same header and the same floats exactly (NaN where
    undefined), the text of each value reading back to the reference's value."""
    import json
    import math

    assert len(got) == len(ref)
    if fmt == "json":
        for a, b in zip(got, ref):
            da, db = json.loads(a), json.loads(b)
            assert list(da) == list(db)
            assert all(x == y or (x is None and y is None) for x, y in zip(da.values(), db.values()))
            assert isinstance(da["status"], int)
        return
    assert got[0] == ref[0]
    for a, b in zip(got[1:], ref[1:]):
        ca, cb = a.split(","), b.split(",")
        assert len(ca) == len(cb)
        assert ca[-1] == cb[-1]  # the status bits, an integer
        for x, y in zip(ca[:-1], cb[:-1]):
            fx, fy = float(x), float(y)
            assert fx == fy or (math.isnan(fx) and math.isnan(fy) and x == "nan")
            assert math.copysign(1, fx) == math.copysign(1, fy)  # -0.0 stays -0.0


@pytest.mark.parametrize("workers", [1, 2], ids=["one process", "with a helper"])
@pytest.mark.parametrize("fmt", ["csv", "json"])
@pytest.mark.parametrize("name,param,series", [
    ("triple_pendulum_initial", "q2=0:3.2:157", "q3=-3:3:3"),  # with a series
    ("spatial_double_pendulum", "hx=-1:1:101", None),  # vector gains, component columns
    ("square_foot", "roll=-0.5:0.5:101", None),  # undefined points (curvature steps): NaN
])
def test_streamed_sweep_rows_equal_the_in_memory_table(name, param, series, fmt, workers,
                                                       tmp_path):
    import io

    from velgain_cli.outputs.text import stream_grid

    if name == "square_foot":
        (tmp_path / "sq.yaml").write_text(
            "contact:\n  type: rolling\n  joints: [x, z, roll]\n  foot: {body: leg, shape: "
            "profile, points: [[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]], rounding: "
            "0.02, center: [0.0, 0, 0.0]}\nactuated: [hip]\n")
        p = vg.load(MODELS / "ellipse_foot.xml", tmp_path / "sq.yaml")
    else:
        p = vg.load(name)
    ser = None
    if series is not None:
        sname, vals = series.split("=")
        lo, hi, n = vals.split(":")
        ser = (sname, np.linspace(float(lo), float(hi), int(n)))
    run = vg.sweep(p, param, ser)
    buf = io.StringIO()
    # many small blocks, runs of NaN rows among them; with a helper, every other block is its
    stream_grid(buf, run.grid, fmt, rows=64, workers=workers)
    got = buf.getvalue().splitlines()
    if name == "square_foot":
        assert np.isnan(run.gain("hip", "G_omega")).any()
    _same_rows(got, _reference_rows(run.grid, fmt), fmt)


@pytest.mark.parametrize("fmt", ["csv", "json"])
def test_sweep_streamed_from_the_evaluation_equals_the_in_memory_table(fmt, tmp_path):
    """``sweep -f`` computes and writes block by block (tiny blocks under a small budget):
    the same rows as the in-memory sweep's table; and the CLI takes that path."""
    import io

    from velgain_cli.api_grid import sweep_to_text
    from velgain_cli.outputs.text import stream_grid

    p = vg.load("triple_pendulum_initial")
    ser = ("q3", np.array([-3.0, 0.5, 2.0]))
    run = vg.sweep(p, "q2=0:3.2:157", ser, gains="G_omega,G_v,Y1")
    ref = io.StringIO()
    stream_grid(ref, run.grid, fmt)
    got = io.StringIO()
    n = sweep_to_text(p, "q2=0:3.2:157", got, fmt, ser, gains="G_omega,G_v,Y1", memory=40_000)
    assert n == 157 * 3
    assert got.getvalue() == ref.getvalue()


@pytest.mark.parametrize("fmt", ["csv", "json"])
def test_table_by_two_processes_is_the_same_text(fmt, monkeypatch):
    """The blocks a forked helper formats come back in order, piece by piece: the same text as
    one process writes, through a text stream and through the binary file under one, and as
    the whole table formatted at once."""
    import io

    from velgain_cli.outputs import text as tables
    from velgain_cli.outputs.text import stream_grid

    run = vg.sweep(vg.load("spatial_double_pendulum"), "hx=-1:1:301")
    whole = io.StringIO()
    stream_grid(whole, run.grid, fmt, rows=1000, workers=1)
    monkeypatch.setattr(tables, "PIECE_ROWS", 7)  # blocks of 40 rows: pieces of 7, ..., 5
    one, two = io.StringIO(), io.StringIO()
    stream_grid(one, run.grid, fmt, rows=40, workers=1)
    stream_grid(two, run.grid, fmt, rows=40, workers=2)
    raw = io.BytesIO()
    text = io.TextIOWrapper(raw, encoding="utf-8", newline="")
    stream_grid(text, run.grid, fmt, rows=40, workers=2)
    text.flush()
    assert len(one.getvalue().splitlines()) == 301 + (fmt == "csv")
    assert two.getvalue() == one.getvalue() == raw.getvalue().decode() == whole.getvalue()


def test_table_helper_failure_is_one_error():
    """A helper that fails stops the table with WorkerFailed naming what it was doing; what was
    written before stays (a stream cannot be taken back)."""
    import io
    import os

    from velgain_cli.outputs.text import table_writer
    from velgain_cli.runtime.workers import WorkerFailed

    parent = os.getpid()

    def block(i: int) -> np.ndarray:
        if os.getpid() != parent:
            raise RuntimeError("the helper's block fails")
        return np.array([[0.5 + i, 0.0]])

    out = io.StringIO()
    with pytest.raises(WorkerFailed, match=r"formatting the table failed \(exit status 1\); "
                                           "the table written is incomplete"):
        table_writer(out, ["a", "status"], "csv").blocks(4, block, workers=2)
    assert out.getvalue() == "a,status\n0.5,0\n"


def test_json_rows_of_awkward_blocks():
    """JSON lines of a block equal json.dumps of each row (an independent formatter): NaN and
    ±inf null, signed zeros, set status bits, a status-only table, no rows."""
    import json

    from velgain_cli.outputs.formatting import json_rows

    rng = np.random.default_rng(11)
    M = rng.normal(size=(30, 4)) * 10.0 ** rng.integers(-300, 300, size=(30, 4))
    M[0, :3] = [np.nan, np.inf, -0.0]
    M[:, -1] = rng.integers(0, 9, size=30)
    names = ["a", "b.G_omega[0]", "q%1", "status"]
    pieces = ["{" + json.dumps(names[0]) + ": "] + [f", {json.dumps(n)}: " for n in names[1:]]
    got = [json.loads(line) for line in json_rows(M, pieces).splitlines()]
    ref = [{n: (float(v) if np.isfinite(v) else None) for n, v in zip(names, row)}
           | {"status": int(row[-1])} for row in M]
    assert got == ref and [list(g) for g in got] == [names] * len(M)
    assert all(isinstance(g["status"], int) for g in got)
    assert str(got[0]["q%1"]) == "-0.0"
    assert json_rows(M[:, -1:], ['{"status": ']).splitlines() == \
        [json.dumps({"status": int(s)}) for s in M[:, -1]]
    assert json_rows(M[:0], pieces) == ""


def test_sweep_format_on_the_command_line_streams(capsys, monkeypatch):
    import velgain_cli.api_grid as hs
    from velgain_cli.cli import main

    calls = []
    real = hs.sweep_to_text
    monkeypatch.setattr(hs, "sweep_to_text", lambda *a, **k: calls.append(1) or real(*a, **k))
    code = main(["sweep", "triple_pendulum_initial", "--param", "q2=0:3:11", "--series",
                 "q3=0,1", "-f", "csv"])
    out = capsys.readouterr().out.splitlines()
    assert code == 0 and calls == [1] and len(out) == 1 + 22
    assert out[0].startswith("q2,q3,")


def test_value_rows_read_back_exactly():
    """The fast formatter's text of awkward floats reads back to the same value (sign of zero
    included); NaN and ±inf are undefined; empty blocks and status-only rows work."""
    import math

    from velgain_cli.outputs.formatting import format_rows, value_rows

    rng = np.random.default_rng(3)
    M = rng.normal(size=(400, 5)) * 10.0 ** rng.integers(-300, 300, size=(400, 5))
    M[0] = [0.0, -0.0, 5e-324, 1.7976931348623157e308, 1e16]
    M[1] = [np.nan, np.inf, -np.inf, 0.1 + 0.2, -1e-7]
    rows = value_rows(M)
    for row, ref in zip(rows, M):
        vals = row.split(",")
        assert len(vals) == M.shape[1]
        for text, v in zip(vals, ref):
            if not math.isfinite(v):
                assert text == "nan"
                continue
            assert float(text) == v and math.copysign(1, float(text)) == math.copysign(1, v)
    assert value_rows(M, "null")[1].split(",")[:3] == ["null"] * 3
    assert value_rows(M[:0]) == [] and value_rows(M[:, :0]) == [""] * len(M)
    status = np.array([[0.0], [5.0]])
    assert list(format_rows(status)) == ["0", "5"]
    assert list(format_rows(np.array([[0.5, 3.0]]))) == ["0.5,3"]


def test_csv_text_of_a_block_equals_its_rows():
    """The one-pass CSV text of a block (all status bits zero) equals the row-by-row lines, and
    blocks with set bits, NaN or one row take the general path to the same text."""
    from velgain_cli.outputs.formatting import csv_text, format_rows

    rng = np.random.default_rng(5)
    M = np.column_stack([rng.normal(size=(50, 4)), np.zeros(50)])
    for block in (M, M[:1], np.where(rng.random(M.shape) < 0.1, np.nan, M)):
        block = block.copy()
        block[:, -1] = 0
        assert csv_text(block) == "".join(f"{line}\n" for line in format_rows(block))
        block[3 % len(block), -1] = 4
        assert csv_text(block) == "".join(f"{line}\n" for line in format_rows(block))
    assert csv_text(M[:0]) == ""


def test_json_rows_with_a_percent_in_a_name():
    """A column named with '%' (a joint 'q%1') is text in the JSON template, not a format."""
    import io
    import json

    from velgain_cli.outputs.text import table_writer

    out = io.StringIO()
    write = table_writer(out, ["q%1.G_omega", "status"], "json")
    write(np.array([[0.25, 0.0], [np.nan, 4.0]]))
    rows = [json.loads(line) for line in out.getvalue().splitlines()]
    assert rows == [{"q%1.G_omega": 0.25, "status": 0}, {"q%1.G_omega": None, "status": 4}]


@pytest.mark.parametrize("fmt", ["csv", "json"])
def test_table_on_a_raw_or_non_utf8_stream_loses_nothing(fmt):
    """Under an unbuffered stdout (python -u: a text stream straight over a raw file that may
    take part of each write) every byte arrives; a stream in another encoding gets the rows
    in its own encoding, like the header (not UTF-8 bytes under UTF-16 text)."""
    import io

    from velgain_cli.outputs.text import stream_grid

    class Trickle(io.RawIOBase):  # takes at most 4096 bytes a call, as a pipe may
        def __init__(self) -> None:
            self.data = bytearray()

        def writable(self) -> bool:
            return True

        def write(self, b) -> int:
            b = bytes(b)[:4096]
            self.data += b
            return len(b)

    run = vg.sweep(vg.load("spatial_double_pendulum"), "hx=-1:1:3001")
    ref = io.StringIO()
    stream_grid(ref, run.grid, fmt, rows=700, workers=1)
    raw = Trickle()
    text = io.TextIOWrapper(raw, encoding="utf-8", write_through=True)
    stream_grid(text, run.grid, fmt, rows=700, workers=2)
    text.flush()
    assert raw.data.decode() == ref.getvalue()
    assert len(ref.getvalue()) > 10 * 4096
    wide = io.BytesIO()
    text16 = io.TextIOWrapper(wide, encoding="utf-16", newline="")
    stream_grid(text16, run.grid, fmt, rows=700, workers=1)
    text16.flush()
    assert wide.getvalue().decode("utf-16") == ref.getvalue()


@pytest.mark.parametrize("workers", [1, 2])
def test_path_index_is_an_integer_column(tmp_path, workers):
    """A path's ``index`` is the row number: written as ``0, 1, ...`` (CSV and JSON), an integer
    dataset in HDF5; the other columns keep their float text."""
    import io
    import json

    import h5py

    from velgain_cli.outputs.h5 import write_h5
    from velgain_cli.outputs.text import STREAM_ROWS, stream_grid

    p = vg.load(MODELS / "triple_pendulum_initial.xml")
    n = STREAM_ROWS + 3  # two blocks: the helper's block too
    q = np.zeros((n, 3))
    q[:, 1] = np.linspace(0.0, 1.0, n)
    run = vg.sweep_path(p, q, gains="G_omega")
    assert run.grid.axes[0].values.dtype.kind == "i"
    out = io.StringIO()
    stream_grid(out, run.grid, "csv", workers=workers)
    lines = out.getvalue().splitlines()
    assert [ln.split(",")[0] for ln in lines] == ["index", *map(str, range(n))]
    assert lines[1].split(",")[1] == repr(float(run.gain("q2", "G_omega")[0]))
    out = io.StringIO()
    stream_grid(out, run.grid, "json", workers=workers)
    rows = [json.loads(ln) for ln in out.getvalue().splitlines()]
    assert [r["index"] for r in rows] == list(range(n))
    assert all(type(r["index"]) is int for r in rows)
    assert isinstance(rows[0]["q2.G_omega"], float)
    write_h5(tmp_path / "p.h5", p, run.grid, "test")
    with h5py.File(tmp_path / "p.h5") as f:
        assert f["axes/index"].dtype.kind == "i"
        assert list(f["axes/index"][:4]) == [0, 1, 2, 3]
