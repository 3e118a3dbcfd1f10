"""Fault injection: the CLI run as a subprocess against signals, full disks, closed streams,
broken pipes, hostile inputs and output clashes.

Every case checks the documented exit code (0 success and broken pipe, 2 bad input or I/O
fault, 130/143 SIGINT/SIGTERM), exactly one line on stderr, no traceback, and the files on disk
afterwards: old outputs intact (byte for byte), no temporaries (``*.part*``), no orphan worker.
Signals are delivered at a known stage through the ``VELGAIN_TEST_PAUSE`` hook (the process
stops there and touches a marker file), never after a sleep.
"""

from __future__ import annotations

import contextlib
import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from builders import MODELS, OPT_SPEC, ROOT, no_temporaries, one_line

# velgain run as a subprocess: the fast suite (make test-fast) leaves them to make test, which runs them all
pytestmark = pytest.mark.slow

TRIPLE = MODELS / "triple_pendulum_initial.xml"
TRIPLE_SPEC = MODELS / "triple_pendulum_initial.yaml"
OLD = b"old contents\n"



def _env(**extra: str) -> dict[str, str]:
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=str(ROOT), COLUMNS="80")
    env.pop("VELGAIN_TEST_PAUSE", None)
    env.update(extra)
    return env


def velgain(args: list[str], cwd: Path, timeout: float = 120, **kw) -> subprocess.CompletedProcess:
    """Run ``python -m velgain_cli ARGS`` (``timeout`` only guards against a hang)."""
    kw.setdefault("env", _env())
    kw.setdefault("stdout", subprocess.PIPE)
    return subprocess.run([sys.executable, "-m", "velgain_cli", *args], cwd=cwd,
                          stderr=subprocess.PIPE, timeout=timeout, **kw)


def old_files(d: Path, *names: str) -> list[Path]:
    out = []
    for n in names:
        (d / n).write_bytes(OLD)
        out.append(d / n)
    return out


def children(pid: int) -> list[int]:
    kids: list[int] = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            with contextlib.suppress(OSError, IndexError, ValueError):
                if int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    kids.append(int(d.name))
    return kids


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


def paused(args: list[str], stage: str, cwd: Path) -> subprocess.Popen:
    """Start velgain stopped at ``stage`` (returns once it is there)."""
    marker = cwd / "paused.marker"
    env = _env(VELGAIN_TEST_PAUSE=stage, VELGAIN_TEST_PAUSE_FILE=str(marker))
    p = subprocess.Popen([sys.executable, "-m", "velgain_cli", *args], cwd=cwd, env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120  # a guard against a hang, not a timed assertion
    while not marker.exists():
        if p.poll() is not None or time.monotonic() > deadline:
            out, err = p.communicate(timeout=10) if p.poll() is not None else (b"", b"")
            p.kill()
            pytest.fail(f"never reached stage {stage}: {err.decode()}")
        time.sleep(0.01)
    marker.unlink()
    return p


MAP_ARGS = ["map", str(TRIPLE), "-s", str(TRIPLE_SPEC), "--x", "q2=0:2:300", "--y", "q3=-1:1:300",
            "-o", "out.h5", "--plot", "out.png"]


def _interrupt(args: list[str], stage: str, sig: int, tmp_path: Path, outputs: tuple[str, ...],
               expect_worker: bool = False) -> None:
    old = old_files(tmp_path, *outputs)
    p = paused(args, stage, tmp_path)
    kids = children(p.pid)
    if expect_worker:
        assert kids, "the map should have forked a worker"
    os.kill(p.pid, sig)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 128 + sig
    one_line(err, "interrupted by", signal.Signals(sig).name)
    for f in old:
        assert f.read_bytes() == OLD
    no_temporaries(tmp_path)
    for k in kids:
        assert not alive(k), f"worker {k} outlived its parent"


@pytest.mark.parametrize("sig", [signal.SIGINT, pytest.param(signal.SIGTERM,
                                                              marks=pytest.mark.slow)],
                         ids=["INT", "TERM"])
def test_map_interrupted_in_hdf5_write(tmp_path, sig):
    args = [*MAP_ARGS[:4], "--x", "q2=0:2:30", "--y", "q3=-1:1:30", "-o", "out.h5",
            "--plot", "out.png"]
    _interrupt(args, "h5", sig, tmp_path, ("out.h5", "out.png"))


def test_a_signal_after_the_work_is_no_traceback(tmp_path):
    """A SIGINT that arrives once the command's work is done (its outputs written) but before
    the process exits is taken by velgain's handler, which stays installed to the end (Python's
    own, put back, raised KeyboardInterrupt with a traceback): on the way out of the command,
    exit 130 and one line saying every output was written; after it, only noted."""
    on_the_way_out = _late_sigint(tmp_path, "c._main = late(c._main)")
    assert on_the_way_out.returncode == 130, on_the_way_out.stderr
    one_line(on_the_way_out.stderr.encode(), "interrupted by SIGINT",
             "every output was written first")
    assert json.loads(on_the_way_out.stdout)
    after = _late_sigint(tmp_path, "import velgain_cli.runtime.signals as s\n"
                                   "s.hold_to_exit = late(s.hold_to_exit)")
    assert after.returncode == 0 and after.stderr == "", after.stderr
    assert json.loads(after.stdout)


def _late_sigint(tmp_path: Path, patch: str) -> subprocess.CompletedProcess:
    """``velgain gains`` run by the console entry point with ``patch`` applied: ``late(f)`` is
    ``f`` that sends this process a SIGINT once it has returned."""
    code = ("import os, signal, sys, time\n"
            "import velgain_cli.cli.core as c\n"
            "def late(f):\n"
            "    def g(*a):\n"
            "        rv = f(*a)\n"
            "        os.kill(os.getpid(), signal.SIGINT)\n"
            "        time.sleep(0.2)\n"
            "        return rv\n"
            "    return g\n"
            f"{patch}\n"
            "sys.argv = ['velgain', 'gains', 'double_pendulum', '-f', 'json']\n"
            "c.run()\n")
    return subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=_env(),
                          capture_output=True, text=True, timeout=120)


def test_map_interrupted_while_a_helper_compresses_its_file(tmp_path):
    """map -o with --plot writes its file in memory, part of it compressed by a forked helper
    when it is large (outputs/compress.py): interrupted there, the helper does not outlive the
    map and no file is left."""
    two = len(os.sched_getaffinity(0)) >= 2 if hasattr(os, "sched_getaffinity") else True
    _interrupt(MAP_ARGS, "h5", signal.SIGINT, tmp_path, ("out.h5", "out.png"), expect_worker=two)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["INT", "TERM"])
@pytest.mark.parametrize("stage", ["compute", "plot"])
def test_map_interrupted(tmp_path, stage, sig):
    args = MAP_ARGS if stage == "compute" else \
        [*MAP_ARGS[:4], "--x", "q2=0:2:30", "--y", "q3=-1:1:30", "-o", "out.h5", "--plot", "out.png"]
    _interrupt(args, stage, sig, tmp_path, ("out.h5", "out.png"), expect_worker=stage == "compute")


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["INT", "TERM"])
@pytest.mark.parametrize("stage", ["optimize", "plot"])
def test_optimize_interrupted(tmp_path, stage, sig):
    (tmp_path / "opt.yaml").write_text(OPT_SPEC)
    args = ["optimize", "-s", "opt.yaml", "--output-model", "best.xml", "--plot", "ba.png"]
    _interrupt(args, stage, sig, tmp_path, ("best.xml", "ba.png"))


TABLE_ARGS = ["sweep", str(TRIPLE), "--param", "q2=0:3:70000", "-f", "csv"]  # 3 blocks of rows


def test_table_interrupted_while_a_helper_formats(tmp_path):
    """SIGTERM while a forked helper formats every other block of a streamed table: exit 143,
    one line, the helper gone."""
    _interrupt(TABLE_ARGS, "table", signal.SIGTERM, tmp_path, (), expect_worker=True)


def _kill_workers(args: list[str], stage: str, tmp_path: Path) -> bytes:
    """Stop velgain at ``stage``, SIGKILL its forked workers; it must end with exit 2. Its
    stderr."""
    p = paused(args, stage, tmp_path)
    kids = children(p.pid)
    assert kids
    for k in kids:
        os.kill(k, signal.SIGKILL)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 2
    return err


@pytest.mark.slow
def test_table_stops_when_its_helper_dies(tmp_path):
    err = _kill_workers(TABLE_ARGS, "table", tmp_path)
    one_line(err, "worker process formatting the table", "SIGKILL", "incomplete")


@pytest.mark.slow
def test_parent_stops_when_worker_dies(tmp_path):
    old = old_files(tmp_path, "out.h5", "out.png")
    err = _kill_workers(MAP_ARGS, "compute", tmp_path)
    one_line(err, "worker process", "SIGKILL")
    for f in old:
        assert f.read_bytes() == OLD
    no_temporaries(tmp_path)


# ---- full disks and size limits -----------------------------------------------------------


@pytest.fixture
def small_disk(tmp_path):
    """(directory, preexec_fn, cause): a 64 kB tmpfs where this machine lets us mount one
    (ENOSPC once :func:`fill` has filled it), else a 512-byte file-size limit on the child
    (EFBIG)."""
    d = tmp_path / "small"
    d.mkdir()
    ok = os.geteuid() == 0 and subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(d)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode == 0
    if ok:
        yield d, None, "No space left on device"
        subprocess.run(["umount", str(d)], check=False)
    else:
        def limit() -> None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (512, 512))
        yield d, limit, "File too large"


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["-o", "--plot", "--junit", "--output-model", "stdout"])
def test_full_disk(tmp_path, small_disk, kind):
    d, pre, cause = small_disk
    (tmp_path / "opt.yaml").write_text(OPT_SPEC)
    check_spec = tmp_path / "check.yaml"
    check_spec.write_text("contact: {type: point, joint: q1}\nactuated: [q2, q3]\ncheck:\n"
                          "  - {joint: q2, gain: G_omega, over: {q2: '0:1:3'}, max: 10}\n")
    target = d / {"-o": "o.h5", "--plot": "o.png", "--junit": "j.xml",
                  "--output-model": "m.xml", "stdout": "o.csv"}[kind]
    if kind != "stdout":
        target.write_bytes(OLD)
    if pre is None:  # fill the tmpfs: every later write fails with ENOSPC
        with contextlib.suppress(OSError), open(d / "ballast", "wb") as fh:
            while True:
                fh.write(b"x" * 4096)
                fh.flush()
    grid = ["--x", "q2=0:2:80", "--y", "q3=-1:1:80"]
    args = {"-o": [str(TRIPLE), *grid, "-o", str(target)],
            "--plot": [str(TRIPLE), *grid, "--plot", str(target)],
            "--junit": ["check", str(TRIPLE), "-s", str(check_spec), "--junit", str(target)],
            "--output-model": ["optimize", "-s", "opt.yaml", "--output-model", str(target)],
            "stdout": [str(TRIPLE), *grid, "-f", "csv"]}[kind]
    if args[0] == str(TRIPLE):
        args = ["map", *args]
    if kind == "stdout":
        with open(target, "wb") as fh:
            r = velgain(args, tmp_path, stdout=fh, preexec_fn=pre)
        line = one_line(r.stderr, "standard output", cause)
    else:
        r = velgain(args, tmp_path, preexec_fn=pre)
        line = one_line(r.stderr, kind, str(target), cause)
        assert target.read_bytes() == OLD
    assert r.returncode == 2, line
    no_temporaries(d)


@pytest.mark.parametrize("memory", [[], ["--memory", "1M"]], ids=["one block", "blocks"])
def test_file_size_limit_while_the_map_file_is_written(tmp_path, memory):
    """The HDF5 library reports a write that fails late (chunks flushed when the file closes)
    as a RuntimeError carrying the errno: still one line naming -o and the cause, exit 2, no
    temporary left."""
    def limit() -> None:  # above the file's first writes, below the whole map
        resource.setrlimit(resource.RLIMIT_FSIZE, (64 << 10, 64 << 10))

    target = tmp_path / "m.h5"
    r = velgain(["map", str(TRIPLE), "--x", "q2=0:2:40", "--y", "q3=-1:1:40", "-o", str(target),
                 *memory], tmp_path, preexec_fn=limit)
    err = b"\n".join(ln for ln in r.stderr.splitlines() if not ln.startswith(b"velgain: warning"))
    line = one_line(err, "-o", str(target), "File too large")
    assert r.returncode == 2, line
    assert not target.exists()
    no_temporaries(tmp_path)


def test_dev_full_stdout(tmp_path):
    with open("/dev/full", "wb") as fh:
        r = velgain(["gains", str(TRIPLE), "-f", "json"], tmp_path, stdout=fh)
    assert r.returncode == 2
    one_line(r.stderr, "standard output", "No space left on device")


# ---- closed streams, broken pipes --------------------------------------------------------


def test_closed_stdin(tmp_path):
    r = velgain(["gains", str(TRIPLE), "-q", "-"], tmp_path, preexec_fn=lambda: os.close(0))
    assert r.returncode == 2
    one_line(r.stderr, "standard input is closed")


def test_closed_stdout_leaves_outputs_complete(tmp_path):
    r = velgain(["sweep", str(TRIPLE), "--param", "q2=0:1:5", "-o", "s.h5"], tmp_path,
                stdout=None, preexec_fn=lambda: os.close(1))
    assert r.returncode == 2
    one_line(r.stderr, "standard output is closed")
    import h5py

    with h5py.File(tmp_path / "s.h5") as f:  # the file is complete; only the summary was lost
        assert f["gains/q2/G_omega"].shape == (5,)
    no_temporaries(tmp_path)


def test_broken_pipe_ends_quietly(tmp_path):
    p = subprocess.Popen([sys.executable, "-m", "velgain_cli", "map", str(TRIPLE), "--x",
                          "q2=0:2:200", "--y", "q3=-1:1:200", "-f", "csv"], cwd=tmp_path,
                         env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert p.stdout is not None
    assert p.stdout.readline().startswith(b"q2,q3,")
    p.stdout.close()  # like `| head -1`
    err = p.stderr.read() if p.stderr else b""
    assert p.wait(timeout=120) == 0
    assert err == b""


# ---- hostile inputs -----------------------------------------------------------------------


BOMB = "\n".join([f"{chr(97 + i)}: &{chr(97 + i)} [" + ",".join(
    [f"*{chr(96 + i)}"] * 9 if i else ['"x"'] * 9) + "]" for i in range(9)]) + "\n"


@pytest.mark.parametrize("case", ["fifo", "bomb", *(pytest.param(c, marks=pytest.mark.slow)
                                                   for c in ("dev_zero", "duplicate key", "big"))])
def test_hostile_spec(tmp_path, case):
    if case == "fifo":
        spec = tmp_path / "spec.fifo"
        os.mkfifo(spec)  # nobody writes: reading it would block forever
        expect = "is a FIFO"
    elif case == "dev_zero":
        spec, expect = Path("/dev/zero"), "is a device"
    elif case == "bomb":
        spec = tmp_path / "bomb.yaml"
        spec.write_text(BOMB)
        expect = "alias"
    elif case == "duplicate key":
        spec = tmp_path / "dup.yaml"
        spec.write_text("contact: {type: point, joint: q1}\nactuated: [q2]\nactuated: [q3]\n")
        expect = "line 3: duplicate key 'actuated'"
    else:
        spec = tmp_path / "big.yaml"
        with open(spec, "wb") as fh:
            fh.truncate(17 * 1024 * 1024)
        expect = "byte limit"
    r = velgain(["gains", str(TRIPLE), "-s", str(spec)], tmp_path, timeout=60)
    assert r.returncode == 2
    one_line(r.stderr, expect)


@pytest.mark.slow
def test_fifo_and_dev_zero_as_path_and_stdin(tmp_path):
    fifo = tmp_path / "path.fifo"
    os.mkfifo(fifo)
    for path, expect in ((fifo, "is a FIFO"), (Path("/dev/zero"), "is a device")):
        r = velgain(["sweep", str(TRIPLE), "--path", str(path)], tmp_path, timeout=60)
        assert r.returncode == 2
        one_line(r.stderr, "--path", expect)
    with open("/dev/zero", "rb") as zero:
        r = velgain(["gains", str(TRIPLE), "-q", "-"], tmp_path, stdin=zero, timeout=60)
    assert r.returncode == 2
    one_line(r.stderr, "stdin line 1", "longer than")


@pytest.mark.slow
def test_csv_bom_crlf_quotes(tmp_path):
    r = velgain(["gains", str(TRIPLE), "-q", "-", "-f", "json"], tmp_path,
                input=b'\xef\xbb\xbf"q2",q3\r\n"0.1",0.2\r\n')
    assert r.returncode == 0, r.stderr
    rec = json.loads(r.stdout)
    assert rec["q"]["q2"] == 0.1 and rec["q"]["q3"] == 0.2


# ---- output clashes ------------------------------------------------------------------------


def _clash_cases(tmp: Path) -> list[tuple[list[str], Path, str]]:
    model = tmp / "m.xml"
    model.write_text(TRIPLE.read_text())
    spec = tmp / "m.yaml"
    spec.write_text(TRIPLE_SPEC.read_text() + "check:\n  - {joint: q2, gain: G_omega, max: 10}\n")
    path = tmp / "path.csv"
    path.write_text("q2,q3\n0.1,0.2\n0.2,0.3\n")
    (tmp / "opt.yaml").write_text(OPT_SPEC)
    link = tmp / "link.h5"
    link.symlink_to(model)
    grid = ["--x", "q2=0:1:3", "--y", "q3=0:1:3"]
    return [
        (["map", str(model), *grid, "-o", str(model)], model, "is the MODEL input"),
        (["map", str(model), *grid, "-o", str(spec)], spec, "is the spec input"),  # found beside
        (["map", str(model), "-s", str(spec), *grid, "--plot", str(spec) + ""], spec,
         "unknown figure format"),
        (["map", str(model), *grid, "-o", str(link)], model, "is the MODEL input"),  # via a link
        (["check", str(model), "-s", str(spec), "--junit", str(spec)], spec, "is the -s input"),
        (["sweep", str(model), "--path", str(path), "-o", str(path)], path, "is the --path input"),
        (["optimize", "-s", "opt.yaml", "--output-model", "x.png", "--plot", "x.png"], tmp / "x.png",
         "name the same file"),
        (["optimize", "-s", "opt.yaml", "--output-model", "opt.yaml"], tmp / "opt.yaml",
         "is the -s input"),
        (["hyq", "--plot", "y.png", "--render", "y.png"], tmp / "y.png", "name the same file"),
        (["map", str(model), *grid, "-o", "z.png", "--plot", "./z.png"], tmp / "z.png",
         "name the same file"),
    ]


@pytest.mark.slow
def test_output_clashes(tmp_path):
    for args, victim, expect in _clash_cases(tmp_path):
        before = victim.read_bytes() if victim.exists() else None
        r = velgain(args, tmp_path)
        assert r.returncode == 2, (args, r.stderr)
        one_line(r.stderr, expect)
        assert (victim.read_bytes() if victim.exists() else None) == before, args
    no_temporaries(tmp_path)


@pytest.mark.slow
def test_read_only_output_and_force(tmp_path):
    ro = tmp_path / "ro.h5"
    ro.write_bytes(OLD)
    ro.chmod(0o444)
    args = ["sweep", str(TRIPLE), "--param", "q2=0:1:3", "-o", str(ro)]
    r = velgain(args, tmp_path)
    assert r.returncode == 2
    one_line(r.stderr, "read-only", "--force")
    assert ro.read_bytes() == OLD
    r = velgain([*args, "--force"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert ro.read_bytes()[:4] == b"\x89HDF"


# ---- pipelines ------------------------------------------------------------------------------


def chain_xml(n: int) -> str:
    body = ""
    for i in range(n, 0, -1):
        body = (f'<body name="leg_left_link_{i}" pos="0 0 0.05"><joint name="leg_left_joint_{i}" '
                f'axis="0 -1 0"/><inertial pos="0.001 0 0.03" mass="{0.1 + i / 100!r}" '
                f'diaginertia="1e-4 1e-4 1e-4"/>{body}</body>')
    return f'<mujoco><compiler angle="radian"/><worldbody>{body}</worldbody></mujoco>'


@pytest.mark.slow
def test_piped_table_of_40_joints_is_not_cut(tmp_path):
    model = tmp_path / "chain.xml"
    model.write_text(chain_xml(40))
    q = ["-q", "leg_left_joint_2=0.3", "-q", "leg_left_joint_7=-0.2"]
    table = velgain(["gains", str(model), *q], tmp_path)
    js = velgain(["gains", str(model), *q, "-f", "json"], tmp_path)
    assert table.returncode == js.returncode == 0
    text = table.stdout.decode()
    assert "…" not in text
    rec = json.loads(js.stdout)
    # the table's rows: rank, joint, then the gains (ranked by |G_omega|)
    rows = {ln.split("│")[2].strip(): ln for ln in text.splitlines() if ln.startswith("│")}
    assert len(rec["gains"]) == 39
    for name, g in rec["gains"].items():
        cells = [c.strip() for c in rows[name].split("│")[3:-1]]
        assert float(cells[0]) == pytest.approx(g["G_omega"], rel=1e-5, abs=1e-300)
        assert float(cells[1]) == pytest.approx(g["G_v"], rel=1e-5, abs=1e-300)
    summary = velgain(["sweep", str(model), "--param", "leg_left_joint_2=0:1:3"], tmp_path)
    assert summary.returncode == 0
    assert "…" not in summary.stdout.decode()
    assert "leg_left_joint_40" in summary.stdout.decode()


def test_stdin_rows_answered_as_they_arrive(tmp_path):
    p = subprocess.Popen([sys.executable, "-m", "velgain_cli", "gains", str(TRIPLE), "-q", "-",
                          "-f", "csv"], cwd=tmp_path, env=_env(), stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert p.stdin is not None and p.stdout is not None
    import threading

    guard = threading.Timer(120, p.kill)  # a hang fails the test instead of blocking it
    guard.start()
    p.stdin.write(b"q2,q3\n0.1,0.2\n")
    p.stdin.flush()
    header = p.stdout.readline().decode()  # answered while the input is still open
    first = p.stdout.readline().decode()
    assert header.startswith("q2,q3,") and first.startswith("0.1,0.2,")
    rest, err = p.communicate(b"0.2,0.3\n0.3,oops\n0.4,0.5\n", timeout=120)
    guard.cancel()
    assert p.returncode == 2
    one_line(err, "stdin line 4", "'oops' is not a number")
    assert rest.decode().splitlines()[0].startswith("0.2,0.3,")  # rows before it written
    assert len(rest.decode().splitlines()) == 1


@pytest.mark.slow
def test_stdin_table_format(tmp_path):
    r = velgain(["gains", str(TRIPLE), "-q", "-"], tmp_path, input=b"q2,q3\n0.1,0.2\n")
    assert r.returncode == 0
    lines = r.stdout.decode().splitlines()
    assert lines[0].split()[:3] == ["q2", "q3", "q2.G_v"]
    assert lines[1].split()[:2] == ["0.1", "0.2"]


@pytest.mark.slow
def test_mujoco_writes_no_log_file(tmp_path):
    xml = tmp_path / "slide.xml"
    xml.write_text('<mujoco><worldbody><body><joint name="s" type="slide"/><geom size="0.1"/>'
                   "</body></worldbody></mujoco>")
    code = ("import numpy as np, mujoco, velgain_cli.model as vm\n"
            f"m = mujoco.MjModel.from_xml_path({str(xml)!r}); d = mujoco.MjData(m)\n"
            "d.qpos[0] = np.nan\nmujoco.mj_step(m, d)\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=_env(), timeout=60,
                       stderr=subprocess.PIPE)
    assert r.returncode == 0
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert "MujocoWarning: MuJoCo: Nan, Inf or huge value in QPOS" in r.stderr.decode()


# ---- names that could collide (issue 12 item 5) ---------------------------------------------

NAMES = ["best", "status", "T_c", "left/knee", "a,b"]


def colliding_xml() -> str:
    body = ""
    for i, n in reversed(list(enumerate(NAMES))):
        body = (f'<body name="l{i}" pos="0 0 0.2"><joint name="{n}" axis="0 -1 0"/>'
                f'<inertial pos="0.01 0 0.1" mass="{0.5 + i / 10!r}" diaginertia="1e-3 1e-3 1e-3"/>'
                f"{body}</body>")
    return ('<mujoco><compiler angle="radian"/><worldbody><body name="base"><joint name="q1" '
            'axis="0 -1 0"/><inertial pos="0 0 0.1" mass="1" diaginertia="1e-3 1e-3 1e-3"/>'
            f"{body}</body></worldbody></mujoco>")


@pytest.mark.slow
def test_joint_names_that_collide_with_outputs(tmp_path):
    import csv
    import io

    import h5py
    import numpy as np

    model = tmp_path / "names.xml"
    model.write_text(colliding_xml())
    grid = ["--x", "q1=0:0.2:3", "--y", "best=0:0.5:4", "--gains", "G_omega,G_v"]
    r = velgain(["map", str(model), *grid, "-o", "m.h5", "-f", "csv"], tmp_path)
    assert r.returncode == 0, r.stderr
    rows = list(csv.reader(io.StringIO(r.stdout.decode())))
    header = rows[0]
    assert len(header) == len(set(header)) and all(len(row) == len(header) for row in rows)
    for n in NAMES:  # every joint has its own columns; the reserved ones are escaped
        key = "%" + n if n in ("best", "status", "T_c") else n
        assert f"{key}.G_omega" in header and f"{key}.G_v" in header
    assert "best.G_omega" in header and "status" in header
    with h5py.File(tmp_path / "m.h5") as f:
        groups = {f["gains"][g].attrs["name"]: g for g in f["gains"]
                  if f["gains"][g].attrs["kind"] == "joint"}
        assert set(groups) == set(NAMES)
        assert groups["left/knee"] == "left%2Fknee" and groups["a,b"] == "a,b"
        assert f["gains/%25best"].attrs["kind"] == "joint"
        assert f["gains/best"].attrs["kind"] == "best combination"
        assert f["status"].dtype.kind == "u" and "G_omega" in f["gains/%25status"]
        assert f["axes"]["best"].attrs["name"] == "best"
        # the joint 'best' at one grid point equals a single-point evaluation of it
        q1, qb = float(f["axes/q1"][1]), float(f["axes/best"][2])
        got = {f["gains"][g].attrs["name"]: f["gains"][g]["G_omega"][1, 2] for g in f["gains"]
               if f["gains"][g].attrs["kind"] == "joint"}
        combination = f["gains/best/G_omega"][1, 2]
    one = velgain(["gains", str(model), "-q", f"q1={q1!r}", "-q", f"best={qb!r}", "-f", "json"],
                  tmp_path)
    rec = json.loads(one.stdout)
    for n in NAMES:
        assert np.isclose(got[n], rec["gains"][n]["G_omega"], rtol=1e-10, atol=1e-14)
    assert np.isclose(combination, rec["best"]["G_omega"], rtol=1e-10)


@pytest.mark.slow
def test_worker_dies_with_a_killed_parent(tmp_path):
    old = old_files(tmp_path, "out.h5", "out.png")
    p = paused(MAP_ARGS, "compute", tmp_path)
    kids = children(p.pid)
    assert kids
    p.kill()  # SIGKILL: no handler runs; the worker must still stop (PR_SET_PDEATHSIG)
    p.wait(timeout=60)
    deadline = time.monotonic() + 60  # a guard against a hang, not a timed assertion
    while any(alive(k) for k in kids) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not any(alive(k) for k in kids)
    for f in old:
        assert f.read_bytes() == OLD
    no_temporaries(tmp_path)
