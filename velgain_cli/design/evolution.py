"""Differential evolution as ``velgain optimize`` runs it: scipy 1.17.1's
``differential_evolution`` for the one set of options optimize uses, without importing
``scipy.optimize``.

Importing ``scipy.optimize`` costs 0.3–0.45 s (its solvers, and ``scipy.sparse`` and
``scipy.linalg`` with them), a third of a short ``velgain optimize`` run. Of it optimize used
one solver, ``DifferentialEvolutionSolver`` with ``strategy='best1bin'``, ``popsize=15``,
``mutation=(0.5, 1)`` (dithered), ``recombination=0.7``, ``init='sobol'``, ``updating=
'deferred'``, a map-like ``workers``, no constraints, integrality or polishing: those few
lines are repeated here, with the same random draws in the same order from the same
``RandomState`` and the same arithmetic, so the population, the trial designs handed to
``workers`` and the result are scipy's bit for bit (tested against ``differential_evolution(
..., seed=seed)``). Other options are refused, not approximated.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from velgain_cli.design.sobol import Sobol

#: scipy's defaults that optimize keeps: population size per free parameter, the dithered
#: mutation constant's range, the crossover probability
POPSIZE = 15
MUTATION = (0.5, 1)
RECOMBINATION = 0.7

Objective = Callable[[np.ndarray], float]
MapLike = Callable[[Objective, np.ndarray], Iterable[float]]


@dataclass(frozen=True, eq=False)
class Result:
    """``differential_evolution``'s result (the fields of its ``OptimizeResult``).

    Attributes:
        x: the best design (parameter values).
        fun: its objective value.
        nfev: objective evaluations.
        nit: generations run.
        success: stopped by the tolerance (not by ``maxiter``).
        message: scipy's message for that.
        population: the last population (parameter values), the best first.
        population_energies: its objective values.
    """

    x: np.ndarray
    fun: float
    nfev: int
    nit: int
    success: bool
    message: str
    population: np.ndarray
    population_energies: np.ndarray


class DifferentialEvolution:
    """``scipy.optimize._differentialevolution.DifferentialEvolutionSolver(func, bounds, rng=rng,
    maxiter=maxiter, tol=tol, atol=atol, x0=x0, workers=workers, init="sobol",
    updating="deferred", polish=False)``, scipy's defaults otherwise; ``solve()`` runs it.

    The population lives in the unit cube; ``workers(func, designs)`` (default: ``map``) is
    called with the objective and an (S, N) array of designs (parameter values), once for the
    first population (twice where its energies are all inf, as scipy) and once a generation,
    and returns their S objective values.
    """

    def __init__(self, func: Objective, bounds: object, *, rng: int | None = None,
                 maxiter: int = 1000, tol: float = 0.01, atol: float = 0,
                 x0: np.ndarray | None = None, workers: MapLike = map,
                 init: str = "sobol", updating: str = "deferred", polish: bool = False) -> None:
        """``bounds``: (lo, hi) for each parameter; ``rng``: a seed (an integer: a new
        ``RandomState``; None: numpy's global one, as scipy's ``check_random_state``).

        Raises:
            ValueError: bounds not finite (lo, hi) pairs, ``x0`` outside them, ``rng`` not
                an integer or None, or an option this solver does not implement (``init``,
                ``updating``, ``polish``, a ``workers`` that is not map-like).
        """
        for name, given, only in (("init", init, "sobol"), ("updating", updating, "deferred"),
                                  ("polish", polish, False)):
            if given != only:
                raise ValueError(f"differential evolution: {name}={given!r} is not implemented "
                                 f"(only {name}={only!r})")
        if not callable(workers):
            raise ValueError("differential evolution: workers must be a map-like callable")
        self.func, self.workers = func, workers
        self.maxiter, self.tol, self.atol = int(maxiter), tol, atol
        self.limits = np.array(bounds, dtype=float).T
        if np.size(self.limits, 0) != 2 or not np.all(np.isfinite(self.limits)):
            raise ValueError("bounds should be a sequence containing finite real valued "
                             "(min, max) pairs for each value in x")
        self._mid = 0.5 * (self.limits[0] + self.limits[1])
        self._span = np.fabs(self.limits[0] - self.limits[1])
        with np.errstate(divide="ignore"):
            self._recip_span = 1 / self._span
        self._recip_span[~np.isfinite(self._recip_span)] = 0  # equal bounds
        self.parameter_count = N = int(np.size(self.limits, 1))
        if rng is None:
            self.random_number_generator: np.random.RandomState = np.random.mtrand._rand
        elif isinstance(rng, numbers.Integral):
            self.random_number_generator = np.random.RandomState(rng)
        else:
            raise ValueError(f"differential evolution: rng={rng!r}: expected an integer or None")
        fixed = int(np.count_nonzero(self.limits[0] == self.limits[1]))
        S = max(5, POPSIZE * max(1, N - fixed))
        self.num_population_members = S = int(2 ** np.ceil(np.log2(S)))  # Sobol': 2^m
        self.population = Sobol(N, self.random_number_generator).random(S)
        self.population_energies = np.full(S, np.inf)
        self.nfev = 0
        if x0 is not None:
            x0_unit = self._unscale(np.asarray(x0))
            if ((x0_unit > 1.0) | (x0_unit < 0.0)).any():
                raise ValueError("Some entries in x0 lay outside the specified bounds")
            self.population[0] = x0_unit
        self._index = np.arange(S)  # shuffled in place by every draw of a trial's donors
        self.scale: float = 0.0

    def __enter__(self) -> DifferentialEvolution:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    @property
    def x(self) -> np.ndarray:
        """The best design so far."""
        return self._scale(self.population[0])

    def _scale(self, unit: np.ndarray) -> np.ndarray:
        return self._mid + (unit - 0.5) * self._span

    def _unscale(self, values: np.ndarray) -> np.ndarray:
        return (values - self._mid) * self._recip_span + 0.5

    def _energies(self, unit: np.ndarray) -> np.ndarray:
        """The objective values of the designs of ``unit`` (S, N), in one ``workers`` call."""
        S = len(unit)
        got = np.squeeze(list(self.workers(self.func, self._scale(unit))))
        if got.size != S:
            raise RuntimeError(f"differential evolution: workers returned {got.size} values for "
                               f"{S} designs")
        energies = np.full(S, np.inf)
        energies[0:S] = got
        self.nfev += S
        return energies

    def _promote_lowest_energy(self) -> None:
        """Swap the best member into position 0."""
        best = int(np.argmin(self.population_energies))
        self.population_energies[[0, best]] = self.population_energies[[best, 0]]
        self.population[[0, best], :] = self.population[[best, 0], :]

    def converged(self) -> bool:
        """The population's energies within ``atol + tol * |mean|`` of each other (std)."""
        e = self.population_energies
        if np.any(np.isinf(e)):
            return False
        return bool(np.std(e) <= self.atol + self.tol * np.abs(np.mean(e)))

    def _first_energies(self) -> None:
        """The first population's energies (again while they are all inf, as scipy does)."""
        if np.all(np.isinf(self.population_energies)):
            self.population_energies[:] = self._energies(self.population)
            self._promote_lowest_energy()

    def _trials(self) -> np.ndarray:
        """best1bin: each member's trial, best + F (r0 - r1) crossed with the member, in the
        unit cube (scipy's ``_mutate_many``, then ``_ensure_constraint``)."""
        rs, S, N = self.random_number_generator, self.num_population_members, \
            self.parameter_count
        candidates = np.arange(S)
        trial = np.copy(self.population[candidates])
        samples = np.array([self._donors(c) for c in candidates])
        r0, r1 = samples[..., :2].T
        bprime = self.population[0] + self.scale * (self.population[r0] - self.population[r1])
        fill_point = rs.randint(N, size=S, dtype="int64")
        crossovers = rs.uniform(size=(S, N)) < RECOMBINATION
        crossovers[candidates, fill_point] = True
        trial = np.where(crossovers, bprime, trial)
        outside = np.bitwise_or(trial > 1, trial < 0)  # redrawn uniformly in [0, 1)
        if oob := np.count_nonzero(outside):
            trial[outside] = rs.uniform(size=oob)
        return trial

    def _donors(self, candidate: int | np.integer) -> np.ndarray:
        """Five distinct members other than ``candidate`` (scipy's ``_select_samples``)."""
        self.random_number_generator.shuffle(self._index)
        idxs = self._index[:6]
        out: np.ndarray = idxs[idxs != candidate][:5]
        return out

    def __next__(self) -> tuple[np.ndarray, float]:
        """One generation (``updating='deferred'``): all trials scored at once, each kept where
        it is no worse than its member; the best and its energy."""
        self._first_energies()
        self.scale = self.random_number_generator.uniform(MUTATION[0], MUTATION[1])
        trial = self._trials()
        trial_energies = self._energies(trial)
        keep = trial_energies <= self.population_energies
        self.population = np.where(keep[:, np.newaxis], trial, self.population)
        self.population_energies = np.where(keep, trial_energies, self.population_energies)
        self._promote_lowest_energy()
        return self.x, self.population_energies[0]

    def solve(self) -> Result:
        """Evolve until converged (``success``) or for ``maxiter`` generations."""
        nit, success = 0, True
        message = "Optimization terminated successfully."
        self._first_energies()
        while nit < self.maxiter:
            nit += 1
            next(self)
            if self.converged():
                break
        else:
            message, success = "Maximum number of iterations has been exceeded.", False
        return Result(self.x, self.population_energies[0], self.nfev, nit, success, message,
                      self._scale(self.population), self.population_energies)


__all__ = ["DifferentialEvolution", "Result"]
