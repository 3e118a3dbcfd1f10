"""``velgain study``: a sampled design study over the spec's ``parameters:``, in forked local
processes or on Dask.

The designs are drawn in this process (scrambled Sobol, Latin hypercube or a full grid over the
free parameters, seeded), each completed by the spec's ``sums:`` exactly as ``optimize`` does
(the last parameter of a sum is solved for) and kept only where every parameter lies inside its
bounds. Each design is scored by :meth:`velgain_cli.design.scoring.Design.score_and_regions` — the
score ``optimize`` maximises — in batches on a :class:`~velgain_cli.design.backend.Backend`.
The results are written as batches finish to the resumable file of
:mod:`velgain_cli.design.study_file`; :func:`sensitivity` summarises them per parameter.
"""

from __future__ import annotations

import contextlib
import dataclasses
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from velgain_cli.arguments import arg
from velgain_cli.design.backend import Backend, ProblemKey, batch_size, remember
from velgain_cli.design.scheduler import SchedulerLost
from velgain_cli.design.scoring import Design
from velgain_cli.design.study_file import StudyResult, _Writer
from velgain_cli.errors import InputError, SpecError
from velgain_cli.problem import Problem
from velgain_cli.values import budget_name, format_size, memory_budget

__all__ = ["METHODS", "Sample", "Sensitivity", "StudyResult", "complete", "run_study", "sample",
           "sensitivity"]

METHODS = ("sobol", "lhs", "grid")


@dataclass(frozen=True)
class Sample:
    """Designs to score: ``designs`` (N, P) in the column order ``names`` (free parameters,
    then those solved for by sums), all inside the bounds; the last of them was the
    ``candidates``-th point drawn (so ``N / candidates`` is the feasible share)."""

    names: tuple[str, ...]
    designs: np.ndarray
    candidates: int


def complete(d: Design, free: np.ndarray) -> np.ndarray:
    """Full designs (m, P) in ``d.names`` order from free values (m, len(d.free)).

    The same arithmetic as :meth:`Design.full` (a sum's last parameter = total − the others,
    added in the sum's order), on whole columns.
    """
    cols = {n: free[:, i].astype(float) for i, n in enumerate(d.free)}
    for name, (of, total) in d.dependent.items():
        acc: Any = 0  # int 0 + a column: as sum() starts
        for n in of:
            if n != name:
                acc = acc + cols[n]
        cols[name] = total - acc
    return np.column_stack([cols[n] for n in d.names]) if d.names else np.empty((len(free), 0))


def _feasible(d: Design, full: np.ndarray) -> np.ndarray:
    b = np.array([d.params[n].bounds for n in d.names], float).reshape(-1, 2)
    return np.all((full >= b[:, 0]) & (full <= b[:, 1]), axis=1)


def sample(d: Design, n: int, method: str = "sobol", seed: int = 0) -> Sample:
    """``n`` designs inside the bounds (``grid``: at most ``n``), deterministic in ``seed``.

    ``sobol``: the first ``n`` feasible points of one scrambled Sobol sequence (so a larger ``n``
    extends a smaller one); ``lhs``: Latin hypercubes of ``n`` points, drawn until ``n`` are
    feasible; ``grid``: k points per free parameter (k^P ≤ n, bounds included), the feasible
    ones.

    Raises:
        InputError: ``n`` < 1, an unknown method, or too few samples for a grid.
        SpecError: no free parameter, or the sums and bounds leave (almost) no feasible design.
    """
    check_samples(n, seed, method)
    P = len(d.free)
    if P == 0:
        raise SpecError(f"{d.problem.spec.path}: parameters: no free parameter to sample (the sums "
                        "fix them all)")
    lo, hi = d.bounds[:, 0], d.bounds[:, 1]
    names = tuple(d.names)

    def scaled(u: np.ndarray) -> np.ndarray:  # as qmc.scale: u (upper - lower) + lower
        return np.clip(u * (hi - lo) + lo, lo, hi)

    if method == "grid":
        k = max(1, int(round(n ** (1.0 / P))))
        while k ** P > n:
            k -= 1
        while (k + 1) ** P <= n:
            k += 1
        if k < 2:
            raise InputError(f"{arg('samples', value=n)}: a grid over {P} free parameters needs at least "
                             f"2^{P} = {2 ** P} samples")
        axes = [np.linspace(a, b, k) for a, b in zip(lo, hi)]
        free = np.column_stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")])
        full = complete(d, free)
        full = full[_feasible(d, full)]
        if len(full) == 0:
            raise SpecError(f"{d.problem.spec.path}: optimize.sums: no point of a {k}^{P} grid "
                            "satisfies the sums within the bounds")
        return Sample(names, full, k ** P)
    engine: Any
    if method == "sobol":  # qmc.Sobol's points without scipy.stats's import (design.sobol)
        from velgain_cli.design.sobol import Sobol

        engine = Sobol(P, seed)
    else:
        from scipy.stats import qmc

        engine = qmc.LatinHypercube(P, rng=seed)
    cap = max(1 << 20, 1024 * n)
    kept: list[np.ndarray] = []
    found = drawn = 0
    while True:
        if drawn >= cap:
            raise SpecError(f"{d.problem.spec.path}: optimize.sums: only {found} of {drawn} sampled "
                            "designs satisfy the sums within the bounds; widen the bounds")
        if method == "sobol":  # totals stay powers of two (Sobol's balance)
            m = drawn if drawn else 1 << max(0, (n - 1).bit_length())
        else:
            m = n
        full = complete(d, scaled(engine.random(m)))
        ok = np.flatnonzero(_feasible(d, full))
        if found + len(ok) >= n:
            last = ok[n - found - 1]
            kept.append(full[ok[:n - found]])
            return Sample(names, np.concatenate(kept), drawn + int(last) + 1)
        kept.append(full[ok])
        found += len(ok)
        drawn += m


def check_samples(n: int, seed: int, method: str) -> None:
    """``--samples``, ``--seed`` and ``--method`` as :func:`sample` takes them.

    Raises:
        InputError: ``n`` not a whole number >= 1, ``seed`` not one >= 0, an unknown method.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InputError(f"{arg('samples', value=n)}: expected a whole number >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"{arg('seed', value=seed)}: expected a whole number >= 0")
    if method not in METHODS:
        raise InputError(f"{arg('method', value=method)}: unknown sampling method "
                         f"(valid: {', '.join(METHODS)})")


def study_bytes(n: int, method: str, P: int, R: int) -> int:
    """Memory a study of ``n`` designs of ``P`` parameters and ``R`` regions needs at its peak
    [bytes]: a draw of candidates (Sobol: the next power of two, each drawn, scaled and
    completed: ~4 arrays of P columns), the kept designs, their scores and region scores, and
    the file's image in memory (as much again)."""
    m = 1 << max(0, (n - 1).bit_length()) if method == "sobol" else n
    return 8 * m * 4 * max(1, P) + 2 * 8 * n * (P + R + 2)


def check_memory(n: int, method: str, P: int, R: int, budget: int | None = None) -> None:
    """Refuse, before anything is allocated, a study whose :func:`study_bytes` exceed the memory
    budget (``VELGAIN_MEMORY``, else the default).

    Raises:
        InputError: both sizes, and how to raise the budget.
    """

    need = study_bytes(n, method, P, R)
    have = memory_budget() if budget is None else budget
    if need > have:
        raise InputError(f"{arg('samples', value=n)}: {n:.4g} designs need about "
                         f"{format_size(need)}, more "
                         f"than {budget_name()} of {format_size(have)} (fewer samples, or "
                         "VELGAIN_MEMORY=SIZE)")


class _Stop:
    """Set by SIGINT/SIGTERM (or a caller's predicate); asked between batches."""

    def __init__(self, extra: Callable[[], bool] | None) -> None:
        self.signal: int | None = None
        self.extra = extra

    def __call__(self) -> bool:
        return self.signal is not None or (self.extra is not None and bool(self.extra()))


@contextlib.contextmanager
def _signals(stop: _Stop, enabled: bool) -> Iterator[None]:
    """SIGINT and SIGTERM set the stop flag; a second SIGINT interrupts at once."""
    if not enabled or threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        if stop.signal is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        stop.signal = signum

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def run_study(problem: Problem, samples: int, seed: int = 0, method: str = "sobol",
              workers: int = 1, scheduler: str | None = None, output: str | Path | None = None,
              command: str = "", batch: int | None = None,
              progress: Callable[[int, int], None] | None = None,
              should_stop: Callable[[], bool] | None = None,
              handle_signals: bool = False) -> StudyResult:
    """Sample ``samples`` designs and score each with the spec's ``optimize:`` score.

    Args:
        problem: the bound model and spec (with ``parameters:`` bounds and ``optimize:``).
        samples, seed, method: see :func:`sample`.
        workers: local worker processes, forked from this one (1: in this process).
        scheduler: a running Dask scheduler's address or scheduler file (instead of workers).
        output: the HDF5 file; if it holds this study already, only missing designs are
            computed. None: nothing is written.
        command: the command line recorded in the file.
        batch: designs per batch (default: :func:`~velgain_cli.design.backend.batch_size`).
        progress: called as ``progress(done, total)`` after each batch.
        should_stop: asked between batches; True stops the run, keeping finished batches.
        handle_signals: SIGINT/SIGTERM stop the run between batches (the CLI's Ctrl-C).

    A worker process starts with a fresh interpreter that imports the caller's main module:
    scripts that call this with ``workers`` > 1 need an ``if __name__ == "__main__":`` guard.
    """
    check_samples(samples, seed, method)
    backend = Backend(workers, scheduler)
    d = Design(problem)
    d.warn_limits()
    check_memory(samples, method, len(d.names), len(d.regions))
    smp = sample(d, samples, method, seed)
    N, P = smp.designs.shape
    R = len(d.regions)
    free = tuple(n in d.free for n in smp.names)
    res = StudyResult(smp.names, free, smp.designs, np.full(N, np.nan), np.full((N, R), np.nan),
                      np.zeros(N, bool), method, seed, samples, smp.candidates, 0, 0.0, 0.0,
                      workers, None if output is None else Path(output))
    writer = None
    if output is not None:
        writer = _Writer(Path(output), problem, d, res, command)
        writer.resume(res)
    todo = np.flatnonzero(~res.done)
    stop = _Stop(should_stop)
    if len(todo) == 0:
        return res
    key = ProblemKey.of(problem)
    remember(key, d)
    computed = 0
    t0 = time.perf_counter()
    backend.stop = stop
    with _signals(stop, handle_signals), backend:
        if not stop():
            backend.check_workers(key)
        t1 = time.perf_counter()
        size = batch or batch_size(len(todo), backend.nthreads())
        groups = [todo[i:i + size] for i in range(0, len(todo), size)]
        batches = ((b, smp.designs[g]) for b, g in enumerate(groups))
        try:
            for b, sc, reg in backend.run(key, smp.names, batches, stop):
                g = groups[b]
                res.score[g], res.region_score[g], res.done[g] = sc, reg, True
                computed += len(g)
                if writer is not None:
                    writer.maybe_write(res)
                if progress is not None:
                    progress(int(res.done.sum()), N)
        except SchedulerLost as e:
            done = int(res.done.sum())
            kept = f", kept in {output}: rerun to resume" if writer is not None and computed \
                and not writer.discard else ""
            raise SchedulerLost(f"{e}; {done} of {N} designs done{kept}") from None
        finally:
            if writer is not None and computed and not writer.failed:
                writer.write(res)
        t2 = time.perf_counter()
    return dataclasses.replace(res, computed=computed, seconds=t2 - t1, startup_seconds=t1 - t0,
                               interrupted=stop.signal, stopped=not res.done.all())


@dataclass(frozen=True)
class Sensitivity:
    """How the score varies with one parameter over the computed designs.

    Attributes:
        correlation: Pearson correlation of the parameter with the score (NaN if either is
            constant or fewer than 3 designs).
        effect: range (max − min) of the binned mean score: a partial-dependence estimate.
        centers: (B,) mean parameter value of each bin; ``means``: (B,) mean score of each bin.
    """

    correlation: float
    effect: float
    centers: np.ndarray
    means: np.ndarray


def quantiles(x: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``np.quantile(x, q)`` of a finite 1-D ``x`` (numpy's default linear method, its
    operations bit for bit) without ``np.unique``, whose first call imports ``numpy.ma``
    (~10 ms of every study's start)."""
    s = np.sort(x)
    n = s.size
    v = (n - 1) * q  # the virtual index
    lo = np.floor(v)
    hi = lo + 1
    top = v >= n - 1  # past the last value: the last value
    lo[top] = hi[top] = -1
    lo[v < 0] = hi[v < 0] = 0
    i, j = lo.astype(np.intp), hi.astype(np.intp)
    t = v - i
    a, b = s[i], s[j]
    d = b - a
    out = a + d * t
    np.subtract(b, d * (1 - t), out=out, where=t >= 0.5)
    return out


def sensitivity(designs: np.ndarray, score: np.ndarray, bins: int = 8) -> list[Sensitivity]:
    """Per column of ``designs`` (N, P): correlation and binned mean score.

    The designs are split into ``bins`` groups of about equal count at the parameter's
    quantiles (equal values in one group); a group's mean score estimates the partial
    dependence there. Parameters coupled by
    sums are confounded with each other: read the effects together.
    """
    ok = np.isfinite(score)
    X, y = designs[ok], score[ok]
    out = []
    for j in range(X.shape[1]):
        x = X[:, j]
        if len(y) >= 3 and np.ptp(x) > 0 and np.ptp(y) > 0:
            r = float(np.corrcoef(x, y)[0, 1])
        else:
            r = float("nan")
        if len(y) == 0:
            out.append(Sensitivity(r, float("nan"), np.empty(0), np.empty(0)))
            continue
        edges = quantiles(x, np.linspace(0.0, 1.0, bins + 1)[1:-1])
        idx = np.searchsorted(edges, x, side="right")  # equal values share a bin
        parts = [p for p in (np.flatnonzero(idx == k) for k in range(bins)) if len(p)]
        centers = np.array([x[p].mean() for p in parts])
        means = np.array([y[p].mean() for p in parts])
        out.append(Sensitivity(r, float(means.max() - means.min()), centers, means))
    return out
