"""optimize's differential evolution without scipy.optimize (design.evolution): scipy's own
``differential_evolution`` run for run, bit for bit, for the options optimize uses."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from builders import child_env, small_spec

from velgain_cli.bind import build_problem
from velgain_cli.design import optimize as optimize_module
from velgain_cli.design.evolution import DifferentialEvolution

#: optimize's options (design.optimize.optimize), scipy's defaults for the rest
OPTIONS = dict(polish=False, tol=1e-8, init="sobol", updating="deferred")


def _members(d: int) -> int:
    return int(2 ** np.ceil(np.log2(15 * d)))


def _bounds(d: int) -> list[tuple[float, float]]:
    return [(-1.0 - 0.5 * i, 0.5 + i) for i in range(d)]


def _bowl(d):
    """Converges by ``tol`` well before maxiter (its minimum 1, so |mean| > 0)."""
    c = np.linspace(-0.4, 0.3, d)
    return lambda x: float(np.sum((x - c) ** 2) + 1.0)


def _rugged(d):
    """Rastrigin's: many minima, runs to maxiter."""
    return lambda x: float(10 * len(x) + np.sum(x ** 2 - 10 * np.cos(2 * np.pi * x)))


def _walled(d):
    """1e6 (what optimize's record() returns for a non-finite score) over part of the box."""
    r = _rugged(d)
    return lambda x: 1e6 if x[0] > 0.1 else r(x)


def _inf_region(d):
    """inf over part of the box: the tolerance test waits while any member is inf."""
    b = _bowl(d)
    return lambda x: np.inf if np.sum(x) > 0.2 else b(x)


def _inf_at_first(d):
    """inf for the first 2.5 populations' calls: the first population all inf, scored again at
    the first generation (scipy does so while every energy is inf)."""
    calls, b = [0], _bowl(d)

    def f(x):
        calls[0] += 1
        return np.inf if calls[0] <= 5 * _members(d) // 2 else b(x)
    return f


#: objective (made fresh for each run), maxiter
OBJECTIVES = {"bowl": (_bowl, 400), "rugged": (_rugged, 12), "walled": (_walled, 12),
              "inf_region": (_inf_region, 60), "inf_at_first": (_inf_at_first, 40)}


def _recording(calls: list):
    """A map-like ``workers`` that keeps what it is given and what it returns."""
    def workers(func, xs):
        given = (type(xs), np.array(xs, copy=True))
        values = list(map(func, xs))
        calls.append((*given, values))
        return values
    return workers


def _both(objective, bounds, seed, maxiter, x0):
    """(ours, scipy's): results and the designs each handed its workers."""
    from scipy.optimize import differential_evolution

    d = len(bounds)
    mine_calls, their_calls = [], []
    with DifferentialEvolution(objective(d), bounds, rng=seed, maxiter=maxiter, x0=x0,
                               workers=_recording(mine_calls), **OPTIONS) as solver:
        mine = solver.solve()
    # seed=: a RandomState(seed), as DifferentialEvolutionSolver(rng=seed) (optimize's before);
    # differential_evolution's rng= keyword would make it default_rng(seed), another stream
    theirs = differential_evolution(objective(d), bounds, seed=seed, maxiter=maxiter, x0=x0,
                                    workers=_recording(their_calls), **OPTIONS)
    return mine, theirs, mine_calls, their_calls


def _assert_same(mine, theirs, mine_calls=None, their_calls=None):
    assert np.array_equal(mine.x, theirs.x) and mine.x.dtype == theirs.x.dtype
    assert mine.fun == theirs.fun
    assert (mine.nfev, mine.nit) == (theirs.nfev, theirs.nit)
    assert (mine.success, mine.message) == (theirs.success, theirs.message)
    assert np.array_equal(mine.population, theirs.population)
    assert np.array_equal(mine.population_energies, theirs.population_energies)
    if mine_calls is None:
        return
    assert len(mine_calls) == len(their_calls)
    for (t1, a, va), (t2, b, vb) in zip(mine_calls, their_calls):
        assert t1 is t2 is np.ndarray and a.shape == b.shape and np.array_equal(a, b)
        assert va == vb
    assert sum(len(a) for _, a, _ in mine_calls) == mine.nfev


@pytest.mark.parametrize("name", list(OBJECTIVES))
@pytest.mark.parametrize("d", [1, 2, 3, 5])
@pytest.mark.parametrize("seed", [0, 1, 12345])
def test_the_run_of_scipys_differential_evolution_bit_for_bit(name, d, seed):
    objective, maxiter = OBJECTIVES[name]
    bounds = _bounds(d)
    x0 = np.array([lo + 0.3 * (hi - lo) for lo, hi in bounds])
    mine, theirs, mine_calls, their_calls = _both(objective, bounds, seed, maxiter, x0)
    _assert_same(mine, theirs, mine_calls, their_calls)
    S = _members(d)
    assert all(len(a) == S for _, a, _ in mine_calls)  # one call a population, all of it
    values = [v for _, _, vs in mine_calls for v in vs]
    assert mine.population.shape == (S, d)
    if name == "bowl":  # the tolerance's way out
        assert mine.success and mine.nit < maxiter
        assert np.std(mine.population_energies) <= 1e-8 * abs(np.mean(mine.population_energies))
    elif name in ("rugged", "walled"):  # maxiter's
        assert not mine.success and mine.nit == maxiter
    if name == "walled":  # the wall met (by the trials too), never kept as the best
        assert values.count(1e6) > S and mine.fun < 1e6
    if name.startswith("inf"):
        assert np.inf in values and np.isfinite(mine.fun)
    if name == "inf_at_first":  # the first population scored twice
        assert len(mine_calls) == mine.nit + 2
    else:
        assert len(mine_calls) == mine.nit + 1


@pytest.mark.parametrize("seed", [0, 7])
@pytest.mark.parametrize("case", ["no x0", "fixed parameter", "maxiter 0", "maxiter 1",
                                  "x0 on a bound"])
def test_the_edge_cases_as_scipy(seed, case):
    bounds, x0, maxiter = _bounds(3), np.array([-0.5, 0.0, 1.0]), 20
    if case == "no x0":
        x0 = None
    elif case == "fixed parameter":  # the population counts the free parameters only: 32
        bounds[1] = (0.25, 0.25)
        x0 = np.array([-0.5, 0.25, 1.0])
    elif case == "maxiter 0":
        maxiter = 0
    elif case == "maxiter 1":
        maxiter = 1
    else:
        x0 = np.array([bounds[0][0], bounds[1][1], 1.0])
    mine, theirs, mine_calls, their_calls = _both(_rugged, bounds, seed, maxiter, x0)
    _assert_same(mine, theirs, mine_calls, their_calls)
    if case == "fixed parameter":
        assert len(mine.population) == 32 and np.all(mine.population[:, 1] == 0.25)
    if case == "maxiter 0":
        assert mine.nit == 0 and not mine.success and mine.nfev == 64


def test_builtin_map_and_no_seed_as_scipy():
    """workers=map (the default), and rng=None: numpy's global RandomState, as scipy's
    check_random_state(None) (comparable when that state is set alike before each run)."""
    from scipy.optimize import differential_evolution

    bounds, x0, saved = _bounds(2), np.array([0.1, 0.2]), np.random.get_state()
    try:
        for seed in (3, None):
            np.random.seed(11)
            mine = DifferentialEvolution(_rugged(2), bounds, rng=seed, maxiter=8, x0=x0,
                                         **OPTIONS).solve()
            np.random.seed(11)
            theirs = differential_evolution(_rugged(2), bounds, seed=seed, maxiter=8, x0=x0,
                                            workers=map, **OPTIONS)
            _assert_same(mine, theirs)
    finally:
        np.random.set_state(saved)


def test_optimize_runs_as_it_did_on_scipys_solver(tmp_path, monkeypatch):
    """optimize (its every score, through record()) with this solver and with scipy's
    differential_evolution in its place: the same result and history."""
    from scipy.optimize import differential_evolution

    class Scipys:
        def __init__(self, func, bounds, *, rng, **kw):
            self.run = lambda: differential_evolution(func, bounds, seed=rng, **kw)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return None

        def solve(self):
            return self.run()

    spec = small_spec(tmp_path, "differential-evolution", 3)
    mine = optimize_module.optimize(build_problem(None, spec))
    monkeypatch.setattr(optimize_module, "DifferentialEvolution", Scipys)
    theirs = optimize_module.optimize(build_problem(None, spec))
    assert mine == theirs and len(mine.history) == 1 + 4 * 64


@pytest.mark.parametrize("kw, match", [
    ({"init": "latinhypercube"}, "init='latinhypercube' is not implemented"),
    ({"updating": "immediate"}, "updating='immediate' is not implemented"),
    ({"polish": True}, "polish=True is not implemented"),
    ({"rng": np.random.default_rng(0)}, "expected an integer or None"),
    ({"workers": 2}, "map-like"),
    ({"x0": np.array([2.0, 0.0])}, "x0 lay outside"),
    ({"bounds": [(0.0, np.inf), (0.0, 1.0)]}, "finite"),
])
def test_what_it_does_not_implement_is_refused(kw, match):
    kw = {"bounds": [(-1.0, 1.0)] * 2, **kw}
    with pytest.raises(ValueError, match=match):
        DifferentialEvolution(lambda x: 0.0, kw.pop("bounds"), **kw)


def test_workers_returning_too_few_values():
    de = DifferentialEvolution(lambda x: 0.0, [(-1.0, 1.0)], rng=0,
                               workers=lambda f, xs: [0.0])
    with pytest.raises(RuntimeError, match="1 values for 16 designs"):
        de.solve()


def test_the_differential_evolution_path_does_not_import_scipy_optimize(tmp_path):
    spec = small_spec(tmp_path, "differential-evolution", 1)
    code = ("import sys; import numpy as np; from velgain_cli.design.evolution import "
            "DifferentialEvolution; r = DifferentialEvolution(lambda x: float(np.sum(x ** 2)), "
            "[(-1, 1)] * 3, rng=0, maxiter=5, tol=1e-8).solve(); assert r.nit == 5; "
            "from velgain_cli.bind import build_problem; from velgain_cli.design.optimize "
            f"import optimize; res = optimize(build_problem(None, {str(spec)!r})); "
            "assert len(res.history) == 1 + 2 * 64; print('scipy.optimize' in sys.modules); "
            "import scipy.optimize; print('scipy.optimize' in sys.modules)")  # the check sees it
    env = child_env()
    env["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).resolve().parents[2]), env["PYTHONPATH"]])
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["False", "True"]
