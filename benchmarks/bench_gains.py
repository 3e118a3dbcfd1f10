"""velgain benchmarks: whole-process and per-point figures against a plain per-point loop over
the same MuJoCo calls (mj_kinematics, mj_comPos, mj_crb, mj_fullM, mj_jacSubtreeCom), measured
in the same run.

    python benchmarks/bench_gains.py [--n 1001] [--repeat 3] [--grid 301] [--quick]

Whole-process figures are the best wall time of ``--repeat`` runs, with the peak RSS of each
run (its own, from wait4) and its CPU time (user + system: less sensitive to a busy machine).
The Talos and Solo12 maps need the example-robot-data package.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from velgain_cli.cli.core import one_blas_thread  # imports neither numpy nor mujoco

# this process's in-process figures (per point in one process, and on one core) run as a
# velgain process does: one BLAS thread unless the user set a count
one_blas_thread(os.environ)

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
VELGAIN = [sys.executable, "-m", "velgain_cli"]


#: an RL-suite style planar hopper (two slides and a hinge at the root)
HOPPER_XML = """<mujoco model="hopper"><worldbody>
  <body name="torso" pos="0 0 1.25">
    <joint name="rootx" type="slide" axis="1 0 0"/><joint name="rootz" type="slide" axis="0 0 1"/>
    <joint name="rooty" type="hinge" axis="0 1 0"/>
    <geom type="capsule" fromto="0 0 0.2 0 0 -0.2" size="0.05"/>
    <body name="thigh" pos="0 0 -0.2"><joint name="thigh_joint" axis="0 -1 0"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.45" size="0.05"/>
      <body name="leg" pos="0 0 -0.45"><joint name="leg_joint" axis="0 -1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.5" size="0.04"/>
        <body name="foot" pos="0 0 -0.5"><joint name="foot_joint" axis="0 -1 0"/>
          <geom type="capsule" fromto="-0.13 0 0 0.26 0 0" size="0.06"/></body></body></body>
  </body></worldbody></mujoco>"""


def best_of(fn, repeat):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts)


LAST: dict = {}
LAUNCH = """import resource, subprocess, sys, time
t = time.perf_counter()
code = subprocess.run(sys.argv[2:]).returncode
t = time.perf_counter() - t
r = resource.getrusage(resource.RUSAGE_CHILDREN)
open(sys.argv[1], "w").write(f"{r.ru_utime + r.ru_stime} {r.ru_maxrss} {t}")
sys.exit(code)
"""


def proc(args, repeat=3):
    """Best wall time [s] and the largest peak RSS [MB] of a whole velgain process (each run's
    own, from wait4); its CPU time (user + system, of the best run) goes to ``LAST["cpu"]``
    and its standard output to ``LAST["out"]``."""
    best, peak = float("inf"), 0.0
    for _ in range(repeat):
        with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err, \
                tempfile.NamedTemporaryFile("r") as ru:
            # through a small launcher: a child forked from this (large) process would report
            # this process's RSS as its peak (Linux counts the pre-exec image)
            code = subprocess.run([sys.executable, "-c", LAUNCH, ru.name, *VELGAIN, *args],
                                  stdout=out, stderr=err, env=os.environ).returncode
            out.seek(0)
            err.seek(0)
            if code != 0:
                raise SystemExit(f"velgain {' '.join(args)} failed: {err.read()}")
            # the wall time of velgain's own process, timed by the launcher (not its start-up)
            cpu, rss, dt = (float(v) for v in ru.read().split())
            if dt < best:
                best = dt
                LAST["cpu"] = cpu
                LAST["out"] = out.read(10 << 20)  # a streamed sweep's rows need not be kept
        peak = max(peak, rss / 1024)
    return best, peak


def startup_rows(env: dict, floor_cmd: list[str], repeat: int) -> list[tuple[str, str]]:
    """``velgain --help`` and ``velgain gains`` on shipped models against the start-up floor
    (``python -c "import numpy, mujoco"`` as velgain runs it), measured interleaved, best of
    ``repeat`` (at least 5) each, wall and CPU time (issue 27, target 3: ``--help`` <= the
    floor, ``gains`` <= the floor + 0.08 s)."""
    runs = {"floor": floor_cmd, "--help": [*VELGAIN, "--help"]}
    for name in ("triple_pendulum_initial", "spatial_double_pendulum", "wheel_pendulum",
                 "sphere_balancer"):
        runs[f"gains {name} -f json"] = [*VELGAIN, "gains", name, "-f", "json"]
    best = {k: (float("inf"), float("inf")) for k in runs}
    for _ in range(max(5, repeat)):
        for k, argv in runs.items():
            with tempfile.NamedTemporaryFile("r") as ru:
                t = time.perf_counter()
                subprocess.run([sys.executable, "-c", LAUNCH, ru.name, *argv], env=env,
                               stdout=subprocess.DEVNULL, check=True)
                wall = time.perf_counter() - t
                cpu, _, dt = (float(v) for v in ru.read().split())
            del wall
            best[k] = (min(best[k][0], dt), min(best[k][1], cpu))
    fw, fc = best.pop("floor")
    rows = [(f"start-up floor, interleaved with the rows below (best of {max(5, repeat)})",
             f"{fw * 1e3:.0f} ms (CPU {fc * 1e3:.0f} ms)")]
    for k, (w, c) in best.items():
        target = "target <= floor" if k == "--help" else "target <= floor + 80 ms"
        rows.append((f"velgain {k} (whole process; floor {fw * 1e3:.0f} ms)",
                     f"{w * 1e3:.0f} ms = floor {(w - fw) * 1e3:+.0f} ms (CPU {c * 1e3:.0f} ms = "
                     f"floor {(c - fc) * 1e3:+.0f} ms; {target})"))
    return rows


def _wall(argv: list[str], env: dict | None = None) -> float:
    t = time.perf_counter()
    subprocess.run(argv, check=True, env=os.environ if env is None else env)
    return time.perf_counter() - t


def machine() -> str:
    model = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (f"machine: {os.cpu_count()} cores ({model}), load average {load:.1f} at start; "
            f"mujoco {mujoco.__version__}, numpy {np.__version__}")


def robot_data(rel: str) -> Path | None:
    """A file of the example-robot-data package (Talos, Solo12), or None."""
    from importlib import metadata

    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        return None
    p = Path(str(dist.locate_file(f"cmeel.prefix/share/example-robot-data/robots/{rel}")))
    return p if p.is_file() else None


def grid_axes(problem, x: str, y: str) -> list:
    """The two axes of a map's grid (``NAME=a:b:n``)."""
    from velgain_cli.grid import make_axis
    from velgain_cli.values import parse_range, split_assignment

    axes = []
    for a, where in ((x, "--x"), (y, "--y")):
        name, rng = split_assignment(a, where)
        axes.append(make_axis(problem, name, parse_range(rng, name).values(), where))
    return axes


def grid_qpos(problem, x: str, y: str) -> np.ndarray:
    """The configurations of a map's grid (mapping applied), C order as the map."""
    m = problem.model
    axes = grid_axes(problem, x, y)
    g = np.meshgrid(axes[0].values, axes[1].values, indexing="ij")
    q = np.tile(problem.configuration({}), (g[0].size, 1))
    for ax, vals in zip(axes, g):
        q[:, m.jnt_qposadr[m.joint(ax.name).id]] = vals.ravel()
    return problem.mapping.apply(q).qpos


def map_vs_bare(rows, label, model, spec, x, y, repeat, extra=(), gains=None, variants=()):
    """One whole-process map (HDF5 written) against the bare loop over its grid, and the same
    grid evaluated in this process (per point, against the bare loop's: with the pipeline's two
    threads free to use two cores, and held on one); ``gains`` the map's ``--gains`` (both
    runs); ``variants`` ``(label, arguments)`` more whole-process maps with those arguments
    added (interleaved, a row each). Returns the per-point times [s] in one process and on one
    core."""
    import velgain_cli as vg
    from velgain_cli.grid import run_grid

    with __import__("warnings").catch_warnings():
        __import__("warnings").simplefilter("ignore")
        p = vg.load(model, spec)
        q = grid_qpos(p, x, y)
        axes = grid_axes(p, x, y)
        base = p.configuration({})
        wanted = tuple(gains.split(",")) if gains else ("G_omega", "G_v", "G_m", "G_o", "Y1", "Y2")
        if gains:
            extra = (*extra, "--gains", gains)
        run_grid(p, axes[:1], base, wanted, workers=1)  # the batched model built (start-up)
    bare = bare_cpu = t = t_in = t_one = float("inf")
    peak, cpu = 0.0, 0.0
    more = {v: float("inf") for v, _ in variants}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "map.h5"
        args = ["map", str(model), *(["-s", str(spec)] if spec else []), "--x", x, "--y", y,
                "-o", str(out), *extra]
        for _ in range(repeat):  # interleaved, so that all see the same machine
            bare = min(bare, bare_loop(p.model, q, p.root))
            bare_cpu = min(bare_cpu, bare_loop(p.model, q, p.root, cpu=True))
            with __import__("warnings").catch_warnings():
                __import__("warnings").simplefilter("ignore")
                t_in = min(t_in, best_of(lambda: run_grid(p, axes, base, wanted, workers=1), 1))
                with one_core():  # the pipeline's two threads on one core
                    t_one = min(t_one, best_of(lambda: run_grid(p, axes, base, wanted, workers=1), 1))
            t1, pk = proc(args, 1)
            if t1 < t:
                t, cpu = t1, LAST["cpu"]
            peak = max(peak, pk)
            for v, va in variants:
                more[v] = min(more[v], proc([*args, *va], 1)[0])
    LAST["cpu"] = cpu
    n = len(q)
    rows.append((f"{label}: map {n} points, whole process (bare loop {bare:.2f} s, "
                 f"{bare / n * 1e6:.1f} us/point; CPU {bare_cpu:.2f} s)",
                 f"{t:.2f} s = {t / bare:.2f} x bare (CPU {LAST['cpu']:.2f} s = "
                 f"{LAST['cpu'] / bare_cpu:.2f} x bare CPU), peak RSS {peak:.0f} MB; "
                 f"per point in one process {t_in / n * 1e6:.1f} us = {t_in / bare:.2f} x bare, "
                 f"on one core {t_one / n * 1e6:.1f} us = {t_one / bare:.2f} x bare"))
    for v, tv in more.items():
        rows.append((f"{label}: the same map with {v}, whole process",
                     f"{tv:.2f} s = {tv / bare:.2f} x bare"))
    return t_in / n, t_one / n


@contextlib.contextmanager
def one_core():
    """This process's threads (and those it starts meanwhile) on one CPU: the in-process
    pipeline (MuJoCo in one thread, numpy in the other) then costs what it would on one core.
    Where the affinity cannot be set, nothing changes."""
    get = getattr(os, "sched_getaffinity", None)
    before = get(0) if get is not None else None
    if before is None or len(before) < 2:
        yield
        return
    os.sched_setaffinity(0, {min(before)})
    try:
        yield
    finally:
        os.sched_setaffinity(0, before)


def bare_loop(model: mujoco.MjModel, qpos: np.ndarray, root: int, cpu: bool = False) -> float:
    """The lean per-point loop: the five MuJoCo calls for each configuration [s] (wall time,
    or this process's CPU time with ``cpu``)."""
    clock = time.process_time if cpu else time.perf_counter
    d = mujoco.MjData(model)
    H = np.zeros((model.nv, model.nv))
    J = np.zeros((3, model.nv))
    t = clock()
    for q in qpos:
        d.qpos[:] = q
        mujoco.mj_kinematics(model, d)
        mujoco.mj_comPos(model, d)
        mujoco.mj_crb(model, d)
        mujoco.mj_fullM(model, d, H)
        mujoco.mj_jacSubtreeCom(model, d, J, root)
    return clock() - t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=1001, help="map points per axis")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--grid", type=int, default=301, help="points per axis of the robot maps")
    ap.add_argument("--quick", action="store_true", help="only the robot maps, gains and optimize")
    a = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from velgain_cli.bind import build_problem
    from velgain_cli.evaluate import evaluate
    from velgain_cli.grid import make_axis, run_grid

    print(machine())
    rows: list[tuple[str, str]] = []
    # velgain sets MUJOCO_GL=disable (it never renders with MuJoCo), which spares mujoco's import
    # the OpenGL backend's; the floor is measured the same way, and also as a bare import
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "disable")
    imp = [sys.executable, "-c", "import numpy, mujoco"]
    floor = min(_wall(imp, env) for _ in range(a.repeat))
    bare_imp = min(_wall(imp, {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"})
                   for _ in range(a.repeat))
    rows.append(("python -c 'import numpy, mujoco', MUJOCO_GL=disable and one BLAS thread as "
                 "velgain sets them (what any velgain process pays first)",
                 f"{floor * 1e3:.0f} ms (with MuJoCo's OpenGL backend: {bare_imp * 1e3:.0f} ms)"))
    rows += startup_rows(env, imp, a.repeat)
    tmpdir = Path(tempfile.mkdtemp())
    talos = robot_data("talos_data/robots/talos_reduced.urdf")
    solo = robot_data("solo_description/robots/solo12.urdf")
    specs = {}
    if talos is not None:
        specs["talos"] = tmpdir / "talos.yaml"
        specs["talos"].write_text(
            "schema: 1\nfloating_base: true\ncontact: {type: point, body: leg_left_6_link, "
            "point: [0, 0, -0.107]}\nactuated: [leg_left_4_joint, leg_left_3_joint]\n")
        for cache in ("", "1"):
            env = dict(os.environ, VELGAIN_NO_CACHE=cache)
            old = os.environ.copy()
            os.environ.clear()
            os.environ.update(env)
            try:
                t, peak = proc(["gains", str(talos), "-s", str(specs["talos"]), "-f", "json"],
                               a.repeat)
            finally:
                os.environ.clear()
                os.environ.update(old)
            rows.append((f"velgain gains Talos (38 dofs, floating base, "
                         f"{'model cache off' if cache else 'model cached'}; whole process)",
                         f"{t * 1e3:.0f} ms (CPU {LAST['cpu'] * 1e3:.0f} ms), peak RSS {peak:.0f} MB"))
    if solo is not None:
        specs["solo"] = tmpdir / "solo.yaml"
        specs["solo"].write_text("schema: 1\nfloating_base: true\ncontact: {type: point, body: "
                                 "FL_FOOT, point: [0, 0, 0]}\nactuated: [FL_KFE, FL_HFE]\n")
    G = a.grid
    if talos is not None:
        map_vs_bare(rows, "Talos standing on its sole point (38 dofs)", talos, specs["talos"],
                    f"leg_left_4_joint=0:2:{G}", f"leg_left_3_joint=-1:1:{G}", a.repeat)
    if solo is not None:
        map_vs_bare(rows, "Solo12 standing on a foot (18 dofs)", solo, specs["solo"],
                    f"FL_KFE=-2:0:{G}", f"FL_HFE=-1:1:{G}", a.repeat)
    # issue 27, target 1: the default spec of a floating robot (every joint balancing) against
    # the same map with actuated: cut to the two mapped joints, --gains G_omega for both
    for name, model, body, point, x, y in (
            ("Talos on its sole point", talos, "leg_left_6_link", "[0, 0, -0.107]",
             f"leg_left_4_joint=0:2:{G}", f"leg_left_3_joint=-1:1:{G}"),
            ("Solo12 on a foot", solo, "FL_FOOT", "[0, 0, 0]", f"FL_KFE=-2:0:{G}",
             f"FL_HFE=-1:1:{G}")):
        if model is None:
            continue
        per = {}
        for which, act in (("two", f"actuated: [{x.split('=')[0]}, {y.split('=')[0]}]\n"),
                           ("all", "")):
            sp = tmpdir / f"{name.split()[0]}_{which}.yaml"
            sp.write_text("schema: 1\nfloating_base: true\ncontact: {type: point, body: "
                          f"{body}, point: {point}}}\n{act}")
            label = f"{name}, {'every joint' if which == 'all' else 'two joints'} balancing, G_omega"
            per[which] = map_vs_bare(rows, label, model, sp, x, y, a.repeat, gains="G_omega",
                                     variants=(("--compression auto", ("--compression", "auto")),)
                                     if which == "all" else ())
        rows.append((f"{name}: per point with every joint balancing / with two (target <= 1.3)",
                     f"{per['all'][0] / per['two'][0]:.2f} in one process, "
                     f"{per['all'][1] / per['two'][1]:.2f} on one core"))
    map_vs_bare(rows, "wheel_pendulum (planar rolling)", "wheel_pendulum", None,
                f"roll=-1:1:{G}", f"tilt=-1.5:1.5:{G}", a.repeat)
    map_vs_bare(rows, "ellipse_foot (planar rolling, ellipse)", "ellipse_foot", None,
                f"roll=-1:1:{G}", f"hip=-1.5:1.5:{G}", a.repeat)
    map_vs_bare(rows, "sphere_balancer (spatial rolling)", "sphere_balancer", None,
                f"bx=-1:1:{G}", f"by=-1:1:{G}", a.repeat)
    # the other contact kinds: line (a model joint), area (flat sole), a planar floating base
    # (RL-suite hopper, point on its toe), two feet (a line between them, base levelled) and a
    # stance (inverse kinematics of the supporting legs at every point)
    models = ROOT / "models"
    hopper = tmpdir / "hopper.xml"
    hopper.write_text(HOPPER_XML)
    (tmpdir / "hopper.yaml").write_text("schema: 1\ncontact: {type: point, body: foot, "
                                        "point: [0.26, 0, 0]}\nactuated: [thigh_joint, leg_joint]\n")
    kinds = [("knife_edge (3D line contact)", "knife_edge", None, "hip", "shoulder", (-1, 1), (-1, 1)),
             ("flat_foot (area contact, sole)", "ellipse_foot", models / "flat_foot.yaml", "hip",
              "roll", (-1, 1), (-0.2, 0.2)),
             ("hopper (planar floating base, point)", hopper, tmpdir / "hopper.yaml", "thigh_joint",
              "leg_joint", (-1, 0), (-1, 0))]
    if solo is not None:
        kinds += [("Solo12 on two diagonal feet (line, levelled)", "solo12",
                   models / "solo12_diagonal.yaml", "FR_HFE", "FR_KFE", (-1, 1), (-2, 0)),
                  ("Go1 stance (inverse kinematics per point)", "go1", models / "stance" / "go1.yaml",
                   "FL_thigh_joint", "FL_calf_joint", (0, 1.5), (-2.5, -1))]
    for label, model, spec, jx, jy, (x0, x1), (y0, y1) in kinds:
        map_vs_bare(rows, label, model, spec, f"{jx}={x0}:{x1}:{G}", f"{jy}={y0}:{y1}:{G}", a.repeat)

    # optimize: design evaluations per second
    t, peak = proc(["optimize", "-s", str(ROOT / "models" / "triple_pendulum_design.yaml"),
                    "-f", "json"], 1)
    import json

    ev = json.loads(LAST["out"])["evaluations"]
    rows.append(("velgain optimize triple_pendulum_design (whole process)",
                 f"{ev} designs in {t:.1f} s = {ev / t:.1f} designs/s, peak RSS {peak:.0f} MB"))
    # sweeps streamed as text: rows per second (issue target: >= 1 million rows per 5 s)
    n_rows = 1_000_000
    table: dict[tuple[str, str], tuple[float, float]] = {}
    runs = (("csv", "G_omega", "G_omega, 7 columns"), ("json", "G_omega", "G_omega, 7 keys"),
            ("csv", "", "every gain, 31 columns"), ("json", "", "every gain, 31 keys"))
    for _ in range(2):  # interleaved: the JSON rows beside the CSV rows of the same moment
        for fmt, gains, _what in runs:
            t, peak = proc(["sweep", "triple_pendulum_initial", "--param", f"q2=0:3:{n_rows}",
                            "-f", fmt, *(["--gains", gains] if gains else [])], 1)
            old = table.get((fmt, gains), (float("inf"), 0.0))
            table[fmt, gains] = (min(old[0], t), max(old[1], peak))
    for fmt, gains, what in runs:
        t, peak = table[fmt, gains]
        beside = ""
        if fmt == "json":
            c = table["csv", gains][0]
            beside = f"; CSV {c:.2f} s: {t / c:.2f} x" + (" (target <= 2 x)" if not gains else "")
        rows.append((f"velgain sweep -f {fmt}, {n_rows:,} rows ({what}), whole process",
                     f"{t:.2f} s = {n_rows / t / 1e6:.2f} million rows/s, peak RSS "
                     f"{peak:.0f} MB{beside}"))
    if a.quick:
        return _print(rows + mesh_rows(a.repeat))

    # the same maps at 1001 x 1001 (10^6 points: start-up no longer dominates)
    if solo is not None:
        map_vs_bare(rows, "Solo12 standing on a foot, 1001^2", solo, specs["solo"],
                    "FL_KFE=-2:0:1001", "FL_HFE=-1:1:1001", min(2, a.repeat))
    for label, model, x, y in (("wheel_pendulum", "wheel_pendulum", "roll=-1:1:1001", "tilt=-1.5:1.5:1001"),
                               ("ellipse_foot", "ellipse_foot", "roll=-1:1:1001", "hip=-1.5:1.5:1001"),
                               ("sphere_balancer", "sphere_balancer", "bx=-1:1:1001", "by=-1:1:1001")):
        map_vs_bare(rows, f"{label}, 1001^2", model, None, x, y, min(2, a.repeat))

    # per-point core costs, batched (any model) vs the bare loop, same configurations
    rng = np.random.default_rng(0)
    for name in ("triple_pendulum_initial", "spatial_double_pendulum", "knife_edge"):
        p = build_problem(name, None)
        n = 20000 if p.model.nv < 10 else 5000
        q = np.tile(p.model.qpos0, (n, 1))
        for j in range(p.model.njnt):
            if p.model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
                q[:, p.model.jnt_qposadr[j]] = rng.uniform(-1, 1, n)
        bare = min(bare_loop(p.model, q, p.root) for _ in range(a.repeat))
        _ = p.batch_dynamics  # build once (start-up cost reported separately)
        batched = best_of(lambda p=p, q=q: evaluate(p, q, method="augmented", steps=False),
                          a.repeat)
        point = best_of(lambda p=p, q=q: evaluate(p, q[:2000], method="jacobian"), 1) * n / 2000
        rows.append((f"{name}: bare MuJoCo loop, per point", f"{bare / n * 1e6:.2f} us"))
        rows.append((f"{name}: all gains, batched (augmented), per point",
                     f"{batched / n * 1e6:.2f} us  ({batched / bare:.2f} x bare)"))
        rows.append((f"{name}: all gains, per-point path (jacobian), per point",
                     f"{point / n * 1e6:.2f} us  ({point / bare:.2f} x bare)"))

    # 18-dof dynamics (HyQ URDF, free base): batched H, CoM, m J vs the bare loop
    import warnings

    from velgain_cli.dynamics import BatchDynamics, robot_root
    from velgain_cli.model import hyq_urdf, load_model

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = load_model(hyq_urdf(), floating_base=True).model
    n = 5000
    q = np.tile(m.qpos0, (n, 1))
    q[:, 7:] = rng.uniform(-1, 1, (n, 12))
    root = robot_root(m, 1)
    bare = min(bare_loop(m, q, root) for _ in range(a.repeat))
    t0 = time.perf_counter()
    bd = BatchDynamics(m, root)
    build = time.perf_counter() - t0
    batched = best_of(lambda: bd.compute(q), a.repeat)
    rows.append(("hyq (18 dof): bare MuJoCo loop, per point", f"{bare / n * 1e6:.2f} us"))
    rows.append(("hyq (18 dof): batched H, CoM, m J, per point",
                 f"{batched / n * 1e6:.2f} us  ({batched / bare:.2f} x bare; build {build:.2f} s)"))

    # the 1001 x 1001 triple-pendulum map, whole process with HDF5 written
    p = build_problem("triple_pendulum_initial", None)
    N = a.n
    axes = [make_axis(p, "q2", np.linspace(0, np.pi, N), "x"),
            make_axis(p, "q3", np.linspace(-np.pi, np.pi, N), "y")]
    qq = np.tile(p.model.qpos0, (N * N, 1))
    g2, g3 = np.meshgrid(axes[0].values, axes[1].values, indexing="ij")
    qq[:, 1], qq[:, 2] = g2.ravel(), g3.ravel()
    bare = min(bare_loop(p.model, qq, p.root) for _ in range(a.repeat))
    del qq
    rows.append((f"bare MuJoCo loop over the {N}x{N} grid", f"{bare:.2f} s"))
    grid = [f"q2=0:3.141592653589793:{N}", f"q3=-3.141592653589793:3.141592653589793:{N}"]
    two = str(ROOT / "benchmarks" / "triple_two_joints.yaml")
    for label, extra in (
        ("joints 2 and 3, G_omega (Fig. 8)", ["-s", two, "--gains", "G_omega"]),
        ("joints 2 and 3, G_omega and G_v", ["-s", two]),
        ("shipped spec: 2 joints + 2 virtual + best, G_omega and G_v",
         ["triple_pendulum_initial"]),
    ):
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "map.h5"
            t, peak = proc(["map", *extra[:1], *extra[1:], "--x", grid[0], "--y", grid[1],
                            "-o", str(out)], a.repeat)
            size = out.stat().st_size / 1e6
        rows.append((f"velgain map {N}x{N}, {label}, HDF5 {size:.0f} MB, whole process",
                     f"{t:.2f} s  ({t / bare:.2f} x bare), peak RSS {peak:.0f} MB"))
    t_in = best_of(lambda: run_grid(p, axes, p.model.qpos0, ("G_omega",)), a.repeat)
    rows.append(("  in-process grid evaluation only (shipped spec, G_omega)",
                 f"{t_in:.2f} s ({t_in / (N * N) * 1e6:.2f} us per point)"))
    # a 200-link chain within the default memory budget
    sys.path.insert(0, str(ROOT / "tests"))
    from builders import chain_xml

    xml = tmpdir / "chain200.xml"
    xml.write_text(chain_xml(200))
    (tmpdir / "chain200.yaml").write_text("schema: 1\ncontact: {type: point, joint: q0}\n"
                                          "actuated: [q1, q2]\n")
    with tempfile.TemporaryDirectory() as tmp:
        t, peak = proc(["map", str(xml), "-s", str(tmpdir / "chain200.yaml"), "--x", "q1=-1:1:101",
                        "--y", "q2=-1:1:101", "-o", str(Path(tmp) / "c.h5")], 1)
    rows.append(("200-link chain, map 101x101, default budget (512 MB), whole process",
                 f"{t:.1f} s, peak RSS {peak:.0f} MB"))
    rows += mesh_rows(a.repeat)
    rows += stance_rows(a.repeat)
    _print(rows)


def _print(rows) -> None:
    w = max(len(r[0]) for r in rows)
    for k, v in rows:
        print(f"{k:<{w}}  {v}")


def mesh_rows(repeat: int) -> list[tuple[str, str]]:
    """An MJCF humanoid with visual STL meshes against its mesh-free twin (issue 25.9; a
    G1-like stand-in, benchmarks/mesh_humanoid.py): ``gains`` and a 48-value sweep of the torso's
    mass, whole process, time and peak RSS; target: the meshes within 1.3x, the sweep within
    its memory budget."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import mesh_humanoid

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        figures = {}
        for meshes in (True, False):
            model, spec = mesh_humanoid.write(Path(tmp), meshes)
            g = proc(["gains", str(model), "-s", str(spec), "-f", "json"], repeat)
            s = proc(["sweep", str(model), "-s", str(spec), "--param", "torso_mass=4:12:48",
                      "--memory", "128M", "-f", "csv"], repeat)
            figures[meshes] = (g, s)
        for k, what in ((0, "gains"), (1, "sweep torso_mass, 48 values, --memory 128M")):
            (tm, pm), (tt, pt) = figures[True][k], figures[False][k]
            rows.append((f"humanoid MJCF (29 joints, 30 STL meshes) {what}: with meshes / "
                         "without (whole process)",
                         f"{tm:.2f} s ({tm / tt:.2f}x) / {tt:.2f} s, peak RSS {pm:.0f} / "
                         f"{pt:.0f} MB"))
    return rows


def stance_rows(repeat: int) -> list[tuple[str, str]]:
    """``velgain stance`` / ``compare`` (issue 11.4): HyQ's three Table 1 configurations over 61
    torso heights and the comparison of every shipped preset, whole process (target <= 1 s and
    <= 20 s), and the in-process parts: model load and the study itself."""
    import warnings

    from velgain_cli import stance as S

    rows = []
    t, _ = proc(["stance", "hyq", "--height", "0.35:0.75:61", "-f", "csv"], repeat)
    rows.append(("velgain stance hyq, 3 configurations x 61 heights (whole process)",
                 f"{t:.2f} s"))
    names = list(S.presets())
    t, _ = proc(["compare", "-f", "csv"], 1)
    rows.append((f"velgain compare, {len(names)} robots x 3 configurations x 31 heights "
                 "(whole process)", f"{t:.2f} s"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        p = S.load("hyq")
        load = time.perf_counter() - t0
        cf = S.configurations(p)
        heights = np.linspace(0.35, 0.75, 61)
        study = best_of(lambda: S.study(p, cf, heights), repeat)
    rows.append(("  in-process: hyq model load / stance study (3 x 61)",
                 f"{load:.2f} s / {study * 1e3:.0f} ms"))
    return rows


if __name__ == "__main__":
    main()
