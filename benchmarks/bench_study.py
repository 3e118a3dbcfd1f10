"""velgain study throughput: designs per second in-process, on a local Dask cluster, and on a
``dask scheduler`` with ``dask worker`` processes (started here on 127.0.0.1).

    python benchmarks/bench_study.py [--samples 1000] [--workers 1 2] [--scheduler-workers 2]

The design spec is the shipped triple pendulum (models/triple_pendulum_design.yaml: 325
configurations per design). Scoring time excludes starting the cluster; both are printed.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "models" / "triple_pendulum_design.yaml"


def line(label: str, res) -> None:
    rate = res.computed / res.seconds
    print(f"{label:<28} {res.computed:6d} designs in {res.seconds:7.2f} s = {rate:7.1f} designs/s"
          f"   (start-up {res.startup_seconds:.2f} s)", flush=True)


def with_scheduler(n_workers: int, fn) -> None:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    with tempfile.TemporaryDirectory() as tmp:
        sf = Path(tmp) / "scheduler.json"
        dask = [sys.executable, "-m", "dask"]
        procs = [subprocess.Popen(dask + ["scheduler", "--host", "127.0.0.1", "--port", "0",
                                          "--no-dashboard", "--scheduler-file", str(sf),
                                          "--idle-timeout", "600"],
                                  env=env, stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL)]
        try:
            deadline = time.monotonic() + 60
            while not sf.exists() or not sf.read_text().strip():
                if time.monotonic() > deadline:
                    raise SystemExit("the scheduler did not start")
                time.sleep(0.1)
            procs.append(subprocess.Popen(
                dask + ["worker", "--scheduler-file", str(sf), "--nworkers", str(n_workers),
                        "--nthreads", "1", "--no-dashboard", "--death-timeout", "60"],
                env=env, stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL))
            import distributed

            with distributed.Client(scheduler_file=str(sf), timeout=30) as c:
                c.wait_for_workers(n_workers, timeout=60)
            fn(json.loads(sf.read_text())["address"])
        finally:
            for p in reversed(procs):
                p.terminate()
            for p in reversed(procs):
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    p.kill()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--workers", type=int, nargs="*", default=[1, 2])
    ap.add_argument("--scheduler-workers", type=int, default=2,
                    help="workers behind a dask scheduler (0: skip)")
    a = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from velgain_cli.problem import build_problem
    from velgain_cli.study import run_study

    p = build_problem(None, SPEC)
    print(f"{SPEC.name}: {a.samples} Sobol designs; {os.cpu_count()} CPUs; load average "
          f"{os.getloadavg()[0]:.2f}", flush=True)
    for w in a.workers:
        line(f"--workers {w}", run_study(p, a.samples, workers=w))
    if a.scheduler_workers:
        with_scheduler(a.scheduler_workers, lambda addr: line(
            f"--scheduler ({a.scheduler_workers} workers)", run_study(p, a.samples, scheduler=addr)))


if __name__ == "__main__":
    main()
