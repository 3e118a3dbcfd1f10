"""velgain study throughput: designs per second in-process, in forked local workers, and on a
``dask scheduler`` with ``dask worker`` processes (started here on 127.0.0.1).

    python benchmarks/bench_study.py [--samples 1000] [--workers 1 2] [--scheduler-workers 2]

The design spec is the shipped triple pendulum (models/triple_pendulum_design.yaml: 325
configurations per design). Designs go through the backend exactly as ``velgain study`` sends
them (its batches; the file writes, ~0.02 s each, left out). Printed per backend: wall-clock
designs per second (after the cluster started), and designs per CPU-second of the processes
that score (this process, or the workers): on a machine shared with other work the wall rate
drops, the CPU rate much less.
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

from velgain_cli.cli.core import one_blas_thread  # imports neither numpy nor mujoco

# scored as a velgain process scores: one BLAS thread unless the user set a count (forked
# workers inherit it)
one_blas_thread(os.environ)

ROOT = Path(__file__).resolve().parent.parent
SPEC = ROOT / "models" / "triple_pendulum_design.yaml"


def _cpu() -> float:
    """CPU time [s] of this process and of its reaped children (the forked workers)."""
    import resource

    return sum(r.ru_utime + r.ru_stime for r in (resource.getrusage(resource.RUSAGE_SELF),
                                                 resource.getrusage(resource.RUSAGE_CHILDREN)))


def measure(label: str, problem, n: int, **backend) -> float:
    from velgain_cli.design.backend import Backend, ProblemKey, batch_size, remember
    from velgain_cli.design.scoring import Design
    from velgain_cli.design.study import sample

    d = Design(problem)
    smp = sample(d, n)
    key = ProblemKey.of(problem)
    remember(key, d)
    t = time.perf_counter()
    with Backend(**backend) as b:
        b.check_workers(key)
        start = time.perf_counter() - t

        def cpu() -> float:
            return _cpu() if b.client is None else sum(b.client.run(_cpu).values())

        size = batch_size(n, b.nthreads())
        batches = [(i, smp.designs[i:i + size]) for i in range(0, n, size)]
        c0, t0 = cpu(), time.perf_counter()
        done = sum(len(sc) for _, sc, _ in b.run(key, smp.names, batches))
        wall = time.perf_counter() - t0
        dask = b.client is not None
        used = cpu() - c0 if dask else 0.0
    if not dask:  # the forked workers' CPU counts once they are reaped, as the backend ends
        used = _cpu() - c0
    print(f"{label:<26} {done:6d} designs in {wall:6.2f} s = {done / wall:6.1f} designs/s;"
          f" {done / used:6.1f} per CPU-second; start-up {start:.2f} s", flush=True)
    return done / wall


def with_scheduler(n_workers: int, fn) -> None:
    """``fn(address)`` with a local Dask scheduler and ``n_workers`` one-thread workers
    (the tests' cluster, tests/builders.py)."""
    sys.path.insert(0, str(ROOT / "tests"))
    from builders import scheduler_and_two_workers

    with tempfile.TemporaryDirectory() as tmp, \
            scheduler_and_two_workers(Path(tmp), n_workers) as (_, address):
        fn(address)


def whole_process(args: list[str]) -> tuple[float, str]:
    """Wall time [s] and standard output of ``velgain ARGS`` (its own process)."""
    t = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "velgain_cli", *args], check=True,
                         capture_output=True, text=True).stdout
    return time.perf_counter() - t, out


def cli_rows(samples: int, repeat: int) -> None:
    """``velgain study`` and ``velgain optimize`` as whole processes on 1 and 2 local workers,
    interleaved (best of ``repeat``): designs per second, and the ratio of 2 workers to 1
    (issue 27, target 4: >= 1.6)."""
    with tempfile.TemporaryDirectory() as tmp:
        # the shipped spec with differential evolution (its population is what workers share)
        # (5 generations: ~180 designs, as much start-up as work; 40: ~1400 designs)
        text = SPEC.read_text().replace("model: triple_pendulum_initial.xml",
                                        f"model: {SPEC.parent / 'triple_pendulum_initial.xml'}")
        de = {}
        for gens in (5, 40):
            de[gens] = Path(tmp) / f"design_de{gens}.yaml"
            de[gens].write_text(text.replace("method: nelder-mead", "method: differential-evolution")
                                .replace("maxiter: 300", f"maxiter: {gens}"))
        rate: dict[tuple[str, int], float] = {}
        for _ in range(repeat):
            for w in (1, 2):
                out = Path(tmp) / f"s{w}.h5"
                t, _ = whole_process(["study", "-s", str(SPEC), "--samples", str(samples),
                                      "--workers", str(w), "-o", str(out), "-f", "json"])
                out.unlink()
                rate["study", w] = max(rate.get(("study", w), 0.0), samples / t)
                for gens, spec in de.items():
                    t, text = whole_process(["optimize", "-s", str(spec), "--workers", str(w),
                                             "-f", "json"])
                    ev = json.loads(text)["evaluations"]
                    rate[f"optimize {gens}", w] = max(rate.get((f"optimize {gens}", w), 0.0), ev / t)
        for what in ("study", *(f"optimize {gens}" for gens in de)):
            one, two = rate[what, 1], rate[what, 2]
            n = f"{samples} designs" if what == "study" else \
                f"differential evolution, {what.split()[1]} generations"
            print(f"velgain {what.split()[0]} ({n}), whole process: --workers 1 {one:6.1f} "
                  f"designs/s, --workers 2 {two:6.1f} designs/s = {two / one:.2f} x one worker",
                  flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--scheduler-workers", type=int, default=2,
                    help="workers behind a dask scheduler (0: skip)")
    a = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from velgain_cli.bind import build_problem

    p = build_problem(None, SPEC)
    print(f"{SPEC.name}: {a.samples} Sobol designs; {os.cpu_count()} CPUs; load average "
          f"{os.getloadavg()[0]:.2f} before", flush=True)
    best = {1: 0.0, 2: 0.0}
    for _ in range(a.repeat):  # interleaved, so that both see the same machine
        for w in (1, 2):
            best[w] = max(best[w], measure(f"--workers {w}", p, a.samples, workers=w))
    print(f"backend only, best of {a.repeat}: 2 forked workers = {best[2] / best[1]:.2f} x the "
          "designs per second of one", flush=True)
    cli_rows(min(a.samples, 400), a.repeat)
    if a.scheduler_workers:
        with_scheduler(a.scheduler_workers, lambda addr: measure(
            f"--scheduler ({a.scheduler_workers} workers)", p, a.samples, scheduler=addr))
    print(f"load average {os.getloadavg()[0]:.2f} after")


if __name__ == "__main__":
    main()
