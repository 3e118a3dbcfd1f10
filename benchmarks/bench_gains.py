"""velgain benchmarks: whole-process and per-point figures against a plain per-point loop over
the same MuJoCo calls (mj_kinematics, mj_comPos, mj_crb, mj_fullM, mj_jacSubtreeCom), measured
in the same run.

    python benchmarks/bench_gains.py [--n 1001] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
VELGAIN = [sys.executable, "-m", "velgain_cli"]


def best_of(fn, repeat):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts)


def proc(args, repeat=3):
    """Best wall time [s] and peak RSS [MB] of a whole velgain process."""
    best, peak = float("inf"), 0.0
    for _ in range(repeat):
        t = time.perf_counter()
        r = subprocess.run(VELGAIN + args, capture_output=True, text=True, env=os.environ)
        dt = time.perf_counter() - t
        if r.returncode != 0:
            raise SystemExit(f"velgain {' '.join(args)} failed: {r.stderr}")
        best = min(best, dt)
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    return best, peak


def bare_loop(model: mujoco.MjModel, qpos: np.ndarray, root: int) -> float:
    """The lean per-point loop: the five MuJoCo calls for each configuration [s]."""
    d = mujoco.MjData(model)
    H = np.zeros((model.nv, model.nv))
    J = np.zeros((3, model.nv))
    t = time.perf_counter()
    for q in qpos:
        d.qpos[:] = q
        mujoco.mj_kinematics(model, d)
        mujoco.mj_comPos(model, d)
        mujoco.mj_crb(model, d)
        mujoco.mj_fullM(model, d, H)
        mujoco.mj_jacSubtreeCom(model, d, J, root)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=1001, help="map points per axis")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from velgain_cli.evaluate import evaluate
    from velgain_cli.grid import make_axis, run_grid
    from velgain_cli.problem import build_problem

    print(f"machine: {os.cpu_count()} cores, mujoco {mujoco.__version__}, numpy {np.__version__}")
    rows = []
    t, _ = proc(["--help"], a.repeat)
    rows.append(("velgain --help (whole process)", f"{t * 1e3:.0f} ms"))
    t, _ = proc(["gains", "triple_pendulum_initial", "-f", "json"], a.repeat)
    rows.append(("velgain gains triple_pendulum_initial (whole process)", f"{t * 1e3:.0f} ms"))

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
    rows += stance_rows(a.repeat)
    w = max(len(r[0]) for r in rows)
    for k, v in rows:
        print(f"{k:<{w}}  {v}")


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
