"""A study's Sobol' points without scipy.stats's import (design.sobol): the same points as
scipy's public ``qmc.Sobol``, bit for bit, on either route."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from builders import MODELS, child_env
from scipy.stats import qmc

from velgain_cli.bind import build_problem
from velgain_cli.design import sobol
from velgain_cli.design.scoring import Design
from velgain_cli.design.study import _feasible, complete, sample

CALLS = [[8, 8, 16], [1, 3, 4, 1000], [1024], [1], [5, 7, 2]]


def _public(d: int, seed: int, calls: list[int]) -> list[np.ndarray]:
    eng = qmc.Sobol(d, scramble=True, rng=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "not a power of 2": the points are what is compared
        return [eng.random(n) for n in calls]


@pytest.mark.parametrize("d", [1, 2, 3, 6, 11, 40])
@pytest.mark.parametrize("seed", [0, 1, 987654321])
def test_the_points_of_qmc_sobol_bit_for_bit(d, seed):
    for calls in CALLS:
        eng = sobol.Sobol(d, seed)
        assert eng._public is None  # the compiled route, not the fallback
        for mine, theirs in zip((eng.random(n) for n in calls), _public(d, seed, calls)):
            assert mine.shape == theirs.shape and mine.dtype == theirs.dtype
            assert np.array_equal(mine, theirs)
            assert np.all((mine >= 0) & (mine < 1))


@pytest.mark.parametrize("d", [0, 1, 2, 5, 30, 200])
def test_direction_numbers_are_scipys(d):
    mod = sobol._compiled()
    assert mod is not None
    v = np.zeros((d, sobol.BITS), dtype=np.uint32)
    mod._initialize_v(v, dim=d, bits=sobol.BITS)
    assert np.array_equal(sobol.direction_numbers(d), v)
    if d:  # the first dimension is van der Corput's: 2^(bits-1-j) in column j
        assert list(v[0]) == [1 << (sobol.BITS - 1 - j) for j in range(sobol.BITS)]


def _no_data_file(d):
    raise FileNotFoundError("_sobol_direction_numbers.npz")


@pytest.mark.parametrize("missing", ["module", "data file"])
def test_without_the_compiled_module_the_public_engine(monkeypatch, missing):
    if missing == "module":
        monkeypatch.setattr(sobol, "_compiled", lambda: None)
    else:
        monkeypatch.setattr(sobol, "direction_numbers", _no_data_file)
    eng = sobol.Sobol(4, 7)
    assert eng._public is not None
    for mine, theirs in zip((eng.random(n) for n in CALLS[1]), _public(4, 7, CALLS[1])):
        assert np.array_equal(mine, theirs)


def test_a_study_sample_is_the_first_feasible_qmc_points():
    """sample(): the first n feasible points of qmc.Sobol scaled by qmc.scale, as before."""
    d = Design(build_problem(None, MODELS / "triple_pendulum_design.yaml"))
    lo, hi = d.bounds[:, 0], d.bounds[:, 1]
    u = _public(len(d.free), 5, [4096])[0]
    full = complete(d, np.clip(qmc.scale(u, lo, hi), lo, hi))
    want = full[_feasible(d, full)][:300]
    s = sample(d, 300, "sobol", seed=5)
    assert np.array_equal(s.designs, want)


def test_a_study_sample_does_not_import_scipy_stats():
    code = ("import sys; from builders import MODELS; from velgain_cli.bind import build_problem; "
            "from velgain_cli.design.scoring import Design; from velgain_cli.design.study import "
            "sample; d = Design(build_problem(None, MODELS / 'triple_pendulum_design.yaml')); "
            "assert len(sample(d, 64).designs) == 64; print('scipy.stats' in sys.modules); "
            # scipy.stats imported afterwards (its _sobol loaded a second time) still works
            "import numpy as np; from scipy.stats import qmc; from velgain_cli.design.sobol "
            "import Sobol; print(np.array_equal(Sobol(3, 2).random(64), "
            "qmc.Sobol(3, rng=2).random(64)))")
    env = child_env()
    env["PYTHONPATH"] = os.pathsep.join([str(Path(__file__).resolve().parents[2]), env["PYTHONPATH"]])
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["False", "True"]


@pytest.mark.parametrize("compiled", [True, False])
def test_a_random_state_seeds_it_as_qmc_sobols_seed_keyword(monkeypatch, compiled):
    if not compiled:
        monkeypatch.setattr(sobol, "_compiled", lambda: None)
    mine_rs, their_rs = np.random.RandomState(7), np.random.RandomState(7)
    eng = sobol.Sobol(4, mine_rs)
    assert (eng._public is None) == compiled
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        theirs = qmc.Sobol(4, seed=their_rs)
        for n in (1, 15, 32):
            assert np.array_equal(eng.random(n), theirs.random(n))
    assert np.array_equal(mine_rs.get_state()[1], their_rs.get_state()[1])
