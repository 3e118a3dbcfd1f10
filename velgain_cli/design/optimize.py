"""``velgain optimize``: automated design over the spec's ``parameters:`` (differential evolution
of :mod:`velgain_cli.design.evolution`, or scipy's Nelder-Mead), maximising the score of
:class:`~velgain_cli.design.scoring.Design`."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from velgain_cli.arguments import arg
from velgain_cli.design.backend import Backend, ProblemKey, even_batches, remember
from velgain_cli.design.evolution import DifferentialEvolution
from velgain_cli.design.scoring import Design
from velgain_cli.errors import InputError, SpecError
from velgain_cli.problem import Problem
from velgain_cli.runtime.signals import checkpoint, test_pause


@dataclass(frozen=True)
class DesignResult:
    values: dict[str, float]
    score: float
    start_values: dict[str, float]
    start_score: float
    evaluations: int
    history: tuple[float, ...]



def optimize(problem: Problem, progress: Callable[[int, float], None] | None = None,
             workers: int = 1, scheduler: str | None = None) -> DesignResult:
    """Maximise the design score from the model's current parameter values.

    Differential evolution scores each generation's population as one map (``updating=
    'deferred'``) on a :class:`~velgain_cli.design.backend.Backend`: in-process (``workers=1``), on a
    ``workers`` processes forked from this one or on the Dask ``scheduler``; the result is the
    same on all. Nelder-Mead is sequential and runs in-process only.
    """
    backend = Backend(workers, scheduler)
    d = Design(problem)
    d.warn_limits()
    opt = d.opt
    if opt.method != "differential-evolution" and not backend.local:
        raise InputError(f"{arg('workers')}/{arg('scheduler')}: {problem.spec.path}: optimize.method is "
                         f"{opt.method}, which scores one design at a time; only "
                         "differential-evolution scores designs in parallel")
    x0 = d.start()
    s0 = d.score(x0)
    if not np.isfinite(s0):
        raise SpecError(f"{problem.spec.path}: optimize: the model's own parameter values are "
                        "outside the bounds (or the sums)")
    history = [s0]
    best_s, best_x = [s0], [x0]

    def record(x: np.ndarray, s: float) -> float:
        if s > best_s[0]:
            best_s[0], best_x[0] = s, np.array(x)
        history.append(best_s[0])
        checkpoint()
        if len(history) == 2:
            test_pause("optimize")
        if progress is not None:
            progress(len(history), best_s[0])
        return 1e6 if not np.isfinite(s) else -s

    def f(x: np.ndarray) -> float:
        return record(x, d.score(x))

    if opt.method == "differential-evolution":
        key = ProblemKey.of(problem)
        remember(key, d)
        names = tuple(d.names)

        def population(func: object, xs: Iterable[np.ndarray]) -> list[float]:
            """The solver's map-like ``workers``: a whole population's objective values (``f``'s,
            with the feasible designs scored on the backend)."""
            xs = [np.array(x, float) for x in xs]
            vals = [d.full(x) for x in xs]
            ok = [i for i, v in enumerate(vals) if d.feasible(v)]
            d.evaluations += len(ok)
            scores = np.full(len(xs), -np.inf)
            rows = np.array([[vals[i][n] for n in names] for i in ok]).reshape(len(ok), len(names))
            batches = [(b, rows[b:e]) for b, e in even_batches(len(ok), backend.nthreads())]
            for b, sc, _ in backend.run(key, names, batches):
                scores[ok[b:b + len(sc)]] = sc
            return [record(x, s) for x, s in zip(xs, scores)]

        # scipy's differential_evolution(f, d.bounds, seed=opt.seed, ...) with these options
        with backend, DifferentialEvolution(f, d.bounds, rng=opt.seed, maxiter=opt.maxiter,
                                            polish=False, tol=1e-8, init="sobol", x0=x0,
                                            updating="deferred", workers=population) as solver:
            backend.check_workers(key)
            solver.solve()
    else:
        from scipy import optimize as so

        span = d.bounds[:, 1] - d.bounds[:, 0]
        simplex = np.vstack([x0] + [x0 + 0.15 * span * np.eye(len(x0))[i]
                                    for i in range(len(x0))])
        simplex = np.clip(simplex, d.bounds[:, 0], d.bounds[:, 1])
        so.minimize(f, x0, method="Nelder-Mead",
                    options={"maxfev": opt.maxiter, "initial_simplex": simplex,
                             "xatol": 1e-5, "fatol": 1e-9})
    return DesignResult(d.full(best_x[0]), float(best_s[0]), d.full(x0), float(s0), d.evaluations,
                        tuple(history))

