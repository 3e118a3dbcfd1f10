"""The design score of ``optimize`` and ``study``: the one :class:`Design` (free parameters →
full parameter set → score).

The objective rewards balance velocity gains of the right sign over weighted regions of
configurations: for each region, the mean (or the worst) over its grid and over the balancing
joints of ``clip(-G_omega, 0, cap)``, minus ``sign_penalty`` times the share of points where
G_omega > 0 (balancing impossible there); regions are combined by their weights. ``cap`` keeps
the near-singular configurations (|c| → 0, where |G_omega| → ∞) from dominating. Sums of
parameters (total mass, total length) are held fixed by solving for the last parameter of each
sum; a design outside the bounds scores -inf.
"""

from __future__ import annotations

import numpy as np

from velgain_cli.errors import SpecError, UnknownName
from velgain_cli.evaluate import evaluate
from velgain_cli.grid import check_size, make_axis
from velgain_cli.grid.limits import warn_limits
from velgain_cli.names import ZERO_TOL
from velgain_cli.parameters import current_value, with_values
from velgain_cli.problem import Problem
from velgain_cli.values import parse_range


class Design:
    """The optimisation problem: free parameters → full parameter set → score."""

    def __init__(self, problem: Problem) -> None:
        opt = problem.spec.optimize
        where = f"{problem.spec.path}: optimize"
        if opt is None:
            raise SpecError(f"{problem.spec.path or 'spec'}: optimize: the spec has no optimize: "
                            "section")
        if not problem.frame.scalar:
            raise SpecError(f"{where}: the objective uses scalar G_omega (planar or line contact)")
        self.problem, self.opt = problem, opt
        for j in opt.joints:
            if j not in problem.direction_names:
                raise UnknownName("balancing joint", j, list(problem.direction_names),
                                  f"{where}.joints")
        self.cols = [problem.direction_names.index(j) for j in opt.joints]
        self.params = dict(problem.spec.parameters)
        self._solve_sums(opt.sums, where)
        #: every parameter in :meth:`full`'s order: the free ones, then those solved for by sums
        self.names = self.free + list(self.dependent)
        self.bounds = np.array([self.params[n].bounds for n in self.free])
        self.regions = []
        #: (where, axes) of each region, for :meth:`warn_limits`
        self.region_axes: list[tuple[str, list]] = []
        for i, r in enumerate(opt.regions):
            ranges = [(n, parse_range(t, f"{where}.regions[{i}].over.{n}")) for n, t in r.over]
            check_size(problem, None, ("G_omega",), where=f"{where}.regions[{i}]",
                       sizes=[g.n for _, g in ranges])
            axes = [make_axis(problem, n, g.values(), f"{where}.regions[{i}].over")
                    for n, g in ranges]
            for a in axes:
                if a.kind != "joint":
                    raise SpecError(f"{where}.regions[{i}].over.{a.name}: regions span joints")
            self.region_axes.append((f"{where}.regions[{i}].over", axes))
            grids = np.meshgrid(*[a.values for a in axes], indexing="ij")
            self.regions.append(([a.name for a in axes], [g.ravel() for g in grids], r.weight))
        self.evaluations = 0

    def warn_limits(self) -> None:
        """Warn of the regions whose joints pass the model's limits (once, where the run
        starts: a worker process builds its own Design without warning)."""
        for where, axes in self.region_axes:
            warn_limits(self.problem.model, None, axes, where, stacklevel=4)

    def _solve_sums(self, sums: tuple, where: str) -> None:
        """Sums are linear equalities: pick one parameter per sum to solve for (the last one
        named where possible, else another whose choice keeps the sums independent), then order
        the sums so that each is solved from values already known. Sums that repeat or
        contradict each other, sums that solve for each other's parameter in a circle, and sums
        that leave nothing free are refused naming the parameters."""
        names = list(self.params)
        A = np.zeros((len(sums), len(names)))
        for i, (of, _) in enumerate(sums):
            for n in of:
                A[i, names.index(n)] += 1.0
        dep: list[int] = []
        for i, (of, _) in enumerate(sums):
            order = [names.index(n) for n in reversed(of)]
            for j in order:
                if j not in dep and \
                        np.linalg.matrix_rank(A[: i + 1][:, dep + [j]]) == len(dep) + 1:
                    dep.append(j)
                    break
            else:
                raise SpecError(f"{where}.sums[{i}]: the sum of {', '.join(of)} repeats or "
                                "contradicts the sums before it (no parameter left to solve for)")
        solved = {names[j]: i for i, j in enumerate(dep)}
        ordered: dict[str, tuple[tuple[str, ...], float]] = {}
        pending = list(range(len(sums)))
        while pending:  # each sum once every other parameter of it is known
            ready = [i for i in pending if all(n not in solved or n == names[dep[i]] or
                                               n in ordered for n in sums[i][0])]
            if not ready:
                circle = ", ".join(names[dep[i]] for i in pending)
                raise SpecError(f"{where}.sums: the sums solve for each other's parameters "
                                f"({circle}) in a circle; list each parameter solved for last "
                                "in its sum and in no later sum")
            for i in ready:
                ordered[names[dep[i]]] = (tuple(sums[i][0]), float(sums[i][1]))
                pending.remove(i)
        self.dependent = ordered
        self.free = [n for n in names if n not in ordered]
        if not self.free:
            raise SpecError(f"{where}.sums: every parameter ({', '.join(names)}) is fixed by the "
                            "sums; nothing is left to optimise")

    def full(self, x: np.ndarray) -> dict[str, float]:
        vals = dict(zip(self.free, map(float, x)))
        for name, (of, total) in self.dependent.items():  # in solving order
            vals[name] = total - sum(vals[n] for n in of if n != name)
        return vals

    def start(self) -> np.ndarray:
        return np.array([current_value(self.problem.loaded, self.params[n], "optimize")
                         for n in self.free])

    def feasible(self, vals: dict[str, float]) -> bool:
        """Every parameter (free and solved for by a sum) inside its bounds."""
        for n, v in vals.items():
            lo, hi = self.params[n].bounds or (-np.inf, np.inf)  # the spec requires bounds
            if not lo <= v <= hi:
                return False
        return True

    def score_and_regions(self, vals: dict[str, float]) -> tuple[float, np.ndarray]:
        """The score of a full parameter set and its per-region scores (R,): the one scoring
        path of ``optimize`` and ``study``. No bounds check (see :meth:`score_of`)."""
        p = with_values(self.problem, vals, "optimize")
        total_w = sum(w for *_, w in self.regions)
        s = 0.0
        per_region = np.empty(len(self.regions))
        for k, (names, values, w) in enumerate(self.regions):
            q = np.tile(p.model.qpos0, (len(values[0]), 1))
            for n, v in zip(names, values):
                q[:, p.model.jnt_qposadr[p.model.joint(n).id]] = v
            g = evaluate(p, q, method="jacobian").result.G_omega[:, self.cols]
            g = np.where(np.isfinite(g), g, 0.0)
            good = np.clip(-g, 0.0, self.opt.cap)
            reward = good.mean() if self.opt.objective == "mean" else good.min(axis=0).mean()
            per_region[k] = reward - self.opt.sign_penalty * np.mean(g > ZERO_TOL)
            s += w * per_region[k]
        return s / total_w, per_region

    def score_of(self, vals: dict[str, float]) -> float:
        """The score of a full parameter set; -inf outside the bounds."""
        if not self.feasible(vals):
            return -np.inf
        self.evaluations += 1
        return self.score_and_regions(vals)[0]

    def score(self, x: np.ndarray) -> float:
        return self.score_of(self.full(x))
