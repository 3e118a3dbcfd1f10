"""Where designs are scored: in this process, in forked local processes, or on a running Dask
scheduler.

``optimize`` (its differential-evolution population) and ``study`` send batches of designs —
rows of parameter values, never MuJoCo objects — through a :class:`Backend`. ``workers=K`` (no
scheduler) forks K processes from this one once the problem is built
(:mod:`velgain_cli.design.forked`): they inherit it, and nothing starts or is pickled but the
scores. On a Dask scheduler a worker receives the model's path and SHA-256 and the spec's text
(a :class:`ProblemKey`), rebuilds the problem once (cached per process). Everywhere each row
is scored with :meth:`velgain_cli.design.scoring.Design.score_and_regions`, the one scoring
path. Each design's score depends on its row alone, so results are bit-identical however the
designs are batched and wherever they run (on machines of one kind: different CPUs or library
builds may round differently).

Only ``scheduler`` imports Dask.
"""

from __future__ import annotations

import collections
import contextlib
import os
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from velgain_cli.arguments import arg
from velgain_cli.bind import bind
from velgain_cli.design.forked import ForkedWorkers
from velgain_cli.design.scheduler import SchedulerLost, lost, scheduler_address
from velgain_cli.design.scoring import Design
from velgain_cli.errors import InputError, ModelError, VelgainError
from velgain_cli.model import load_model
from velgain_cli.problem import Problem
from velgain_cli.runtime.signals import test_mark
from velgain_cli.spec import parse_spec
from velgain_cli.version import __version__

#: A worker waits this long [s] for the scheduler to answer, and the parent for a first worker.
CONNECT_TIMEOUT = 10.0
WORKER_TIMEOUT = 60.0


@dataclass(frozen=True)
class ProblemKey:
    """What a worker needs to rebuild a problem: files by path and hash, the spec by text."""

    model_path: str
    model_sha256: str
    spec_text: str
    spec_path: str | None
    version: str

    @classmethod
    def of(cls, problem: Problem) -> ProblemKey:
        sp = problem.spec.path
        return cls(str(Path(problem.loaded.path).resolve()), problem.loaded.sha256, problem.spec.text,
                   None if sp is None else str(Path(sp).resolve()), __version__)


#: Designs rebuilt in this process, most recently used last (a long-lived worker serves many).
_DESIGNS: collections.OrderedDict[ProblemKey, Design] = collections.OrderedDict()
_CACHE_SIZE = 4


def remember(key: ProblemKey, design: Design) -> None:
    """Use ``design`` for ``key`` in this process (the parent's own, for in-process runs)."""
    _DESIGNS[key] = design
    _DESIGNS.move_to_end(key)
    while len(_DESIGNS) > _CACHE_SIZE:
        _DESIGNS.popitem(last=False)


#: Problems rebuilt (or remembered) in this process, for tasks that are not design scoring
#: (balance grids): most recently used last.
_PROBLEMS: collections.OrderedDict[ProblemKey, Problem] = collections.OrderedDict()


def remember_problem(key: ProblemKey, problem: Problem) -> None:
    """Use ``problem`` for ``key`` in this process (the parent's own: forked workers inherit it)."""
    _PROBLEMS[key] = problem
    _PROBLEMS.move_to_end(key)
    while len(_PROBLEMS) > _CACHE_SIZE:
        _PROBLEMS.popitem(last=False)


def problem_for(key: ProblemKey) -> Problem:
    """The bound :class:`~velgain_cli.problem.Problem` of ``key``, built once per process (the
    checks of :func:`design_for`)."""
    p = _PROBLEMS.get(key)
    if p is None:
        d = _DESIGNS.get(key)
        p = d.problem if d is not None else _rebuild(key)
        remember_problem(key, p)
    _PROBLEMS.move_to_end(key)
    return p


def design_for(key: ProblemKey) -> Design:
    """The :class:`Design` of ``key``, built once per process.

    Raises:
        ModelError: the model file is missing here or differs from the parent's (SHA-256).
        InputError: this process runs another velgain version than the parent.
    """
    d = _DESIGNS.get(key)
    if d is not None:
        _DESIGNS.move_to_end(key)
        return d
    d = Design(_PROBLEMS[key] if key in _PROBLEMS else _rebuild(key))
    remember(key, d)
    return d


def _rebuild(key: ProblemKey) -> Problem:
    """The problem of ``key`` bound from its files, checked against the parent's.

    Raises:
        ModelError: the model file is missing here or differs from the parent's (SHA-256).
        InputError: this process runs another velgain version than the parent.
    """
    import socket

    host = socket.gethostname()
    if key.version != __version__:
        raise InputError(f"worker on {host}: velgain {__version__}, the parent runs {key.version}: "
                         "install the same version on every worker")
    path = Path(key.model_path)
    if not path.is_file():
        raise ModelError(f"worker on {host}: model {path}: no such file (every worker needs the "
                         "model, and the files it includes, at the same path)")
    spec = parse_spec(key.spec_text, None if key.spec_path is None else Path(key.spec_path))
    loaded = load_model(path, floating_base=spec.floating_base)
    if loaded.sha256 != key.model_sha256:
        raise ModelError(f"worker on {host}: model {path} differs from the parent's (SHA-256 "
                         f"{loaded.sha256[:12]}…, expected {key.model_sha256[:12]}…)")
    return bind(loaded, spec)


def score_rows(key: ProblemKey, names: tuple[str, ...], rows: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """Scores (n,) and per-region scores (n, R) of the designs ``rows`` (n, P), columns ``names``.

    Values are passed to the design in :attr:`Design.names` order (as ``optimize`` does).
    """
    d = design_for(key)
    col = {n: i for i, n in enumerate(names)}
    if sorted(col) != sorted(d.names):
        raise InputError(f"design columns {list(names)} are not the spec's parameters {d.names}")
    rows = np.asarray(rows, float)
    score = np.empty(len(rows))
    regions = np.empty((len(rows), len(d.regions)))
    for i, r in enumerate(rows):
        score[i], regions[i] = d.score_and_regions({n: float(r[col[n]]) for n in d.names})
    return score, regions


def _worker_check(key: ProblemKey, build: Callable[[ProblemKey], object] = design_for) -> str:
    """Run on every worker before a study: builds (and caches) the problem there."""
    build(key)
    return __version__


#: One batch: (index, rows); its result: (index, scores, region scores).
Batch = tuple[int, np.ndarray]
BatchResult = tuple[int, np.ndarray, np.ndarray]
#: What a backend runs on a batch: ``task(key, names, rows)`` → two arrays of len(rows) rows
#: (:func:`score_rows`: the scores and region scores; ``names`` is whatever the task reads,
#: picklable); a module-level function, so that a Dask worker imports it by name.
Task = Callable[[ProblemKey, Any, np.ndarray], tuple[np.ndarray, np.ndarray]]


class Backend:
    """Scores batches of designs in-process (``workers=1``), in ``workers`` forked local
    processes, or on the running Dask scheduler at ``scheduler``.

    Use as a context manager: the connection to a scheduler, and the local workers, live inside
    the ``with`` block. Local workers are forked by the first :meth:`run` of a problem from this
    process as it is then (build the problem first, :func:`remember`, so that they inherit it)
    and score every later run of the same problem (optimize's generations) until the block ends.

    Args:
        workers: number of local worker processes (one thread each).
        words: (what a local worker does, what is lost when it dies), for its one-line error.
        scheduler: a Dask scheduler address (``tcp://host:port``) or its scheduler file (JSON),
            checked now (:func:`~velgain_cli.design.scheduler.scheduler_address`).
    """

    def __init__(self, workers: int = 1, scheduler: str | None = None,
                 words: tuple[str, str] | None = None) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise InputError(f"{arg('workers', value=workers)}: expected a whole number >= 1")
        if scheduler is not None and workers != 1:
            raise InputError(f"give either {arg('workers')} or {arg('scheduler')}, not both")
        if scheduler is None and workers > 1 and not hasattr(os, "fork"):
            raise InputError(f"{arg('workers', value=workers)}: local worker processes are forked, "
                             "which this platform cannot do; start a Dask scheduler and workers "
                             f"and give {arg('scheduler')}")
        self.workers, self.scheduler = workers, scheduler
        #: the scheduler's tcp:// address, checked now (before any work)
        self.address = None if scheduler is None else scheduler_address(scheduler)
        self.client: Any = None  # distributed.Client
        #: asked while connecting and waiting for a first worker: True gives up at once (a
        #: signal); the run then scores nothing and reports the signal
        self.stop: Callable[[], bool] = lambda: False
        self._quiet: dict[str, int] = {}
        #: local workers; ``words``: what a dead one was doing and what is lost (its error)
        self.forked = ForkedWorkers(workers, *(words or ())) if scheduler is None and \
            workers > 1 else None

    @property
    def local(self) -> bool:
        """True when designs are scored in this process (no other process)."""
        return self.scheduler is None and self.workers == 1

    @property
    def where(self) -> str:
        """The option that names the backend, for messages."""
        return arg("scheduler", value=self.scheduler) if self.scheduler is not None \
            else arg("workers", value=self.workers)

    def __enter__(self) -> Backend:
        if self.scheduler is None:
            return self
        import distributed

        self._silence()
        try:
            self.client = self._connect(distributed)
            if self.client is None:  # stopped while connecting
                return self
        except (OSError, TimeoutError, ValueError, TypeError, InputError) as e:
            self.close()
            if isinstance(e, InputError):
                raise
            raise InputError(f"{self.where}: cannot reach the Dask scheduler: "
                             f"{' '.join(str(e).split())[:200] or type(e).__name__}") from None
        deadline = time.monotonic() + WORKER_TIMEOUT
        while not self.stop():  # in short waits: a signal is acted on at once
            test_mark("workers")
            try:
                self.client.wait_for_workers(1, timeout=0.25)
                break
            except (OSError, TimeoutError) as e:
                if time.monotonic() > deadline:
                    self.close()
                    raise InputError(f"{self.where}: no worker joined within "
                                     f"{WORKER_TIMEOUT:g} s (start some: dask worker ADDRESS)"
                                     ) from e
        return self

    def _connect(self, distributed: Any) -> Any:
        """A client of the scheduler at :attr:`address`, tried in short attempts until
        :data:`CONNECT_TIMEOUT` (None if :attr:`stop` said so meanwhile)."""
        deadline = time.monotonic() + CONNECT_TIMEOUT
        while True:
            try:
                return distributed.Client(self.address, timeout=1.0)
            except (OSError, TimeoutError) as e:
                if self.stop():
                    return None
                if time.monotonic() > deadline:
                    why = " ".join(str(e).split()).split(" after ")[0][:160] or type(e).__name__
                    raise InputError(f"{self.where}: cannot reach the Dask scheduler at "
                                     f"{self.address} within {CONNECT_TIMEOUT:g} s ({why}); is "
                                     "it running?") from None

    def _silence(self) -> None:
        """distributed's own log (tracebacks of a lost connection, retries) kept off stderr:
        what matters reaches the user as one line of velgain's."""
        import logging

        names = ["distributed", "tornado", "asyncio"] + [
            n for n in logging.root.manager.loggerDict if n.startswith("distributed.")]
        for n in names:
            log = logging.getLogger(n)
            self._quiet.setdefault(n, log.level)
            log.setLevel(logging.CRITICAL + 1)

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        import logging

        if self.client is not None:
            with contextlib.suppress(Exception):
                self.client.close(timeout=2)
            self.client = None
        if self.forked is not None:
            self.forked.close()
        for n, level in self._quiet.items():
            logging.getLogger(n).setLevel(level)
        self._quiet.clear()

    def nthreads(self) -> int:
        """Threads across all workers now (1 in-process)."""
        if self.client is None:
            return self.workers if self.forked is not None else 1
        return max(1, sum(self.client.nthreads().values()))

    def check_workers(self, key: ProblemKey,
                      build: Callable[[ProblemKey], object] = design_for) -> None:
        """Build the problem on every connected worker (``build``: the design, or for another
        task :func:`problem_for`); a worker that cannot is named. Local workers: the problem is
        built here (and its first design scored, which builds what scoring builds once), for
        them to inherit."""
        if self.forked is not None:
            if build is not design_for:
                build(key)
                return
            d = design_for(key)
            with contextlib.suppress(VelgainError):  # not counted as an evaluation
                d.score_and_regions(d.full(d.start()))
            return
        if self.client is None:
            return
        try:
            out = self.client.run(_worker_check, key, build, on_error="return")
        except Exception as e:
            if lost(e):
                raise self.lost_error(e) from None
            raise
        for worker, v in sorted(out.items()):
            if isinstance(v, BaseException):
                raise _worker_error(worker, v) from None

    def run(self, key: ProblemKey, names: Any, batches: Iterable[Batch],
            stop: Callable[[], bool] | None = None, task: Task = score_rows
            ) -> Iterator[BatchResult]:
        """Run ``task`` on ``batches`` (default: score designs, ``names`` their columns); yield
        each result as it completes (in any order).

        ``stop()`` is asked between batches: when it returns True, no new batch starts, batches
        still running are cancelled and the iterator ends.
        """
        stop = stop or (lambda: False)
        if self.forked is not None:
            if task is score_rows:
                design_for(key)  # built before the fork
            else:
                problem_for(key)

            def score(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
                return task(key, names, rows)

            # the same helpers for every run of this problem (optimize's generations)
            yield from self.forked.run(score, list(batches), stop, pool=(key, names, task))
            return
        if self.client is None:
            for i, rows in batches:
                if stop():
                    return
                yield (i, *task(key, names, rows))
            return
        yield from self._run_dask(key, names, iter(batches), stop, task)

    def _run_dask(self, key: ProblemKey, names: Any, batches: Iterator[Batch],
                  stop: Callable[[], bool], task: Task = score_rows) -> Iterator[BatchResult]:
        import distributed

        client = self.client
        assert client is not None
        pending: dict = {}
        exhausted = False
        slots, slots_at = 2 * self.nthreads() + 1, time.monotonic()
        try:
            while True:
                if stop():
                    return
                if time.monotonic() - slots_at > 2.0:  # workers may join or leave
                    slots, slots_at = 2 * self.nthreads() + 1, time.monotonic()
                while not exhausted and len(pending) < slots:
                    nxt = next(batches, None)
                    if nxt is None:
                        exhausted = True
                        break
                    fut = client.submit(task, key, names, nxt[1], pure=False)
                    pending[fut] = nxt[0]
                if not pending:
                    return
                try:
                    done, _ = distributed.wait(list(pending), timeout=0.25,
                                               return_when="FIRST_COMPLETED")
                except TimeoutError:
                    if client.status in ("closed", "closing", "failed"):
                        raise self.lost_error(None) from None
                    continue
                except Exception as e:
                    if lost(e):
                        raise self.lost_error(e) from None
                    raise
                for fut in sorted(done, key=lambda f: pending[f]):
                    i = pending.pop(fut)
                    try:
                        score, regions = fut.result()
                    except Exception as e:
                        if lost(e) and not isinstance(e, VelgainError):
                            raise self.lost_error(e) from None
                        raise _worker_error(None, e) from None
                    yield i, score, regions
        finally:
            if pending:
                with contextlib.suppress(Exception):
                    client.cancel(list(pending))

    def lost_error(self, e: BaseException | None) -> SchedulerLost:
        """The scheduler (or the connection to it) gone in the middle of the run."""
        import concurrent.futures

        why = ("its connection closed" if isinstance(e, OSError) or e is None
               else "the client's futures were cancelled"
               if isinstance(e, concurrent.futures.CancelledError) else "it stopped answering")
        return SchedulerLost(f"{self.where}: lost the Dask scheduler ({why})")


def _worker_error(worker: str | None, e: BaseException) -> BaseException:
    """A worker's failure as the error to show: velgain's own errors as they are."""
    if isinstance(e, VelgainError):
        return e
    where = f"worker {worker}" if worker else "a Dask worker"
    if isinstance(e, ImportError) and "velgain" in str(e):
        return InputError(f"{where} cannot import velgain ({e}): install velgain, the same version, "
                          "on every worker")
    return e


def batch_size(n: int, threads: int) -> int:
    """Designs per batch: about four batches per worker thread, at most 64 designs (~0.3 s of
    work for the triple pendulum), so that scheduling costs little and a stop loses little."""
    return max(1, min(64, -(-n // (4 * max(1, threads)))))


def even_batches(n: int, threads: int) -> list[tuple[int, int]]:
    """(start, stop) of :func:`batch_size`'s batches of ``n`` designs made as even as they can
    be, their number a multiple of ``threads``: a generation of optimize (a few dozen designs,
    every worker waiting for the last) then ends with the workers' shares within one design of
    each other (fixed-size batches with a short last one left a worker one batch behind, ~12 ms
    of each ~90 ms generation on two workers)."""
    if n <= 0:
        return []
    t = max(1, threads)
    k = -(-n // batch_size(n, t))
    k = min(n, -(-k // t) * t)
    q, r = divmod(n, k)  # the r larger batches first: taken in turn, shares within one design
    edges = [0]
    for i in range(k):
        edges.append(edges[-1] + q + (1 if i < r else 0))
    return [(edges[i], edges[i + 1]) for i in range(k)]
