"""The scrambled Sobol' sequence of a study, as ``scipy.stats.qmc.Sobol(d, scramble=True,
rng=seed)`` draws it, without importing ``scipy.stats``.

Importing ``scipy.stats`` costs 0.7–0.9 s (its distributions are built, and their docstrings
parsed, at import): more than a whole 400-design study of the triple pendulum takes to score on
two workers. The sequence itself is scipy's compiled ``scipy.stats._sobol`` (direction numbers,
LMS scramble, Gray-code draws), loaded on its own; the few lines of ``qmc.Sobol`` around it
(seeding, the random shift and scramble matrices, the first point) are repeated here. Where
that module cannot be loaded so, the public ``qmc.Sobol`` is used: the points are the same
either way (tested bit for bit against ``qmc.Sobol``).
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import os
import sys
from collections.abc import Callable
from types import ModuleType
from typing import Any

import numpy as np

#: bits of each coordinate (``qmc.Sobol``'s default)
BITS = 30


def _compiled() -> ModuleType | None:
    """scipy's ``scipy.stats._sobol`` extension, loaded without its package's ``__init__``
    (None where it is not found or does not load)."""
    name = "scipy.stats._sobol"
    if name in sys.modules:
        return sys.modules[name]
    try:
        import scipy

        where = os.path.join(os.path.dirname(scipy.__file__), "stats")
        for suffix in importlib.machinery.EXTENSION_SUFFIXES:
            path = os.path.join(where, "_sobol" + suffix)
            if os.path.exists(path):
                spec = importlib.util.spec_from_file_location(name, path)
                if spec is None or spec.loader is None:
                    return None
                mod = importlib.util.module_from_spec(spec)
                spec.loader.exec_module(mod)
                return mod
    except Exception:  # any failure: the public route
        return None
    return None


def direction_numbers(d: int, bits: int = BITS) -> np.ndarray:
    """The (d, bits) direction numbers of the unscrambled sequence, as ``_sobol._initialize_v``
    makes them (its own call loads them through ``scipy.stats``): Joe and Kuo's primitive
    polynomials and initial numbers (scipy's ``_sobol_direction_numbers.npz``), extended by
    Bratley and Fox's recurrence (ACM TOMS 14, 1988, p. 90), column j scaled by 2^(bits-1-j)."""
    import scipy

    with np.load(os.path.join(os.path.dirname(scipy.__file__), "stats",
                              "_sobol_direction_numbers.npz")) as z:
        poly, vinit = z["poly"][:d], z["vinit"][:d]
    v = [[0] * bits for _ in range(d)]
    if d:
        v[0] = [1] * bits
    for i in range(1, d):
        p = int(poly[i])
        m = p.bit_length() - 1
        v[i][:m] = [int(x) for x in vinit[i, :m]]
        for j in range(m, bits):
            new = v[i][j - m]
            for k in range(m):
                if (p >> (m - 1 - k)) & 1:
                    new ^= v[i][j - k - 1] << (k + 1)
            v[i][j] = new
    out = np.array(v, dtype=np.uint64).reshape(d, bits) << np.arange(bits - 1, -1, -1,
                                                                     dtype=np.uint64)
    return out.astype(np.uint32)


class Sobol:
    """``qmc.Sobol(d, scramble=True, rng=seed)``'s ``random(n)``: the next ``n`` points in
    [0, 1)^d of one scrambled sequence (calls continue it)."""

    def __init__(self, d: int, seed: int | np.random.RandomState) -> None:
        """``seed``: an integer, as ``qmc.Sobol(d, rng=seed)``; or a RandomState, as
        ``qmc.Sobol(d, seed=state)`` (differential evolution's start), whose draws the scramble
        then takes."""
        self.d = int(d)
        self._public: Any = None
        sob = _compiled()
        try:
            if sob is None:
                raise LookupError("scipy.stats._sobol")
            sv = direction_numbers(self.d)
        except Exception:  # the compiled module or scipy's data file is not where expected
            from scipy.stats import qmc

            self._public = (qmc.Sobol(self.d, scramble=True, seed=seed)
                            if isinstance(seed, np.random.RandomState)
                            else qmc.Sobol(self.d, scramble=True, rng=seed))
            return
        if isinstance(seed, np.random.RandomState):
            def bits(size: tuple[int, ...]) -> np.ndarray:  # scipy's rng_integers(state, 2, …)
                assert isinstance(seed, np.random.RandomState)
                return seed.randint(2, size=size, dtype=np.uint32)
        else:
            # qmc.Sobol: rng=seed is np.random.default_rng(seed), of which the engine spawns
            # one child; the shift and the scramble matrices come from that child
            parent = np.random.default_rng(seed)
            seq = parent.bit_generator.seed_seq
            assert isinstance(seq, np.random.SeedSequence)  # default_rng's
            rng = np.random.Generator(type(parent.bit_generator)(seq.spawn(1)[0]))

            def bits(size: tuple[int, ...]) -> np.ndarray:
                return rng.integers(2, size=size, dtype=np.uint32)

        self._start(sob, sv, bits)

    def _start(self, sob: ModuleType, sv: np.ndarray, bits: Callable) -> None:
        """``qmc.Sobol.__init__`` with scramble: the random shift and the lower-triangular
        LMS scramble matrices (drawn by ``bits``, in that order), the first point."""
        self._sob = sob
        shift = np.dot(bits((self.d, BITS)), 2 ** np.arange(BITS, dtype=np.uint32))
        ltm = np.tril(bits((self.d, BITS, BITS)))
        sob._cscramble(dim=self.d, bits=BITS, ltm=ltm, sv=sv)
        self._sv, self._quasi = sv, shift.copy()
        self._scale = 1.0 / 2 ** BITS
        self._first = (self._quasi * self._scale).reshape(1, -1).astype(np.float64)
        self.generated = 0

    def random(self, n: int) -> np.ndarray:
        """The next ``n`` points (n, d)."""
        if self._public is not None:
            out: np.ndarray = self._public.random(n)
            return out
        if self.generated + n > 2 ** BITS:
            raise ValueError(f"at most 2**{BITS} Sobol' points")
        sample = np.empty((n, self.d), dtype=np.float64)
        if n == 0:
            return sample
        if self.generated == 0:
            if n == 1:
                sample = self._first.copy()
            else:
                self._sob._draw(n=n - 1, num_gen=0, dim=self.d, scale=self._scale, sv=self._sv,
                                quasi=self._quasi, sample=sample)
                sample = np.concatenate([self._first, sample])[:n]
        else:
            self._sob._draw(n=n, num_gen=self.generated - 1, dim=self.d, scale=self._scale,
                            sv=self._sv, quasi=self._quasi, sample=sample)
        self.generated += n
        return sample


__all__ = ["Sobol"]
