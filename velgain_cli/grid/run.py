"""Evaluation over grids (maps), sweeps and paths: gains at every point of the grid the axes
span, within the memory budget; position gains along a path. Joint-only grids go through one
batched evaluation; each value of a parameter axis rebuilds the model."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from velgain_cli.arguments import arg
from velgain_cli.errors import InputError
from velgain_cli.evaluate import CHUNK, evaluate_fields, plan_chunks
from velgain_cli.grid.axes import Axis
from velgain_cli.model import joint_id
from velgain_cli.names import PER_DIRECTION, POINT_THRESHOLD
from velgain_cli.parameters import with_values
from velgain_cli.problem import Problem
from velgain_cli.values import budget_of, budget_words, format_size, memory_budget


@dataclass(frozen=True)
class GridArrays:
    """Named result arrays (see :func:`~velgain_cli.evaluate.fields`) shaped by the axes."""

    axes: tuple[Axis, ...]
    fields: dict
    names: tuple[str, ...]

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(a.values) for a in self.axes)

    def get(self, group: str, gain: str) -> np.ndarray:
        """A result array shaped by the axes (plus any component dimension)."""
        a = self.fields[(group, gain)]
        return a.reshape(self.shape + a.shape[1:])


def check_size(problem: Problem, axes: list[Axis] | tuple[Axis, ...] | None,
               gains_wanted=PER_DIRECTION, budget: int | None = None, where: str = "",
               sizes: list[int] | None = None) -> int:
    """Refuse, before anything is allocated, a grid whose result arrays would not fit the
    memory budget. Returns the number of points (the product of the axes' lengths).

    The estimate: per point, 8 bytes for each scalar result (each wanted gain of each direction,
    times 2 or 3 components for spatial robots), the best combination, G_min, T_c and the status
    and point indices, plus one evaluation chunk.
    """
    sizes = [len(a.values) for a in axes or ()] if sizes is None else list(sizes)
    N = 1
    for n in sizes:
        N *= n  # Python integers: no overflow
    comps = 1 if problem.frame.scalar else 3
    per = sum(1 for g in gains_wanted if g in PER_DIRECTION) or 1
    scalars = len(problem.direction_names) * per * comps + len(problem.actuated_names) + 8
    need = N * (8 * scalars + 8 * len(sizes) + 8)
    env = budget_words(budget is not None)
    budget = memory_budget() if budget is None else budget
    if need > budget:
        dims = " x ".join(str(n) for n in sizes)
        by = " VELGAIN_MEMORY" if env else ""
        fix = env[1] if env else f"{arg('memory', value='SIZE')} or VELGAIN_MEMORY"
        raise InputError(f"{where + ': ' if where else ''}{dims} = {N:.4g} points need about "
                         f"{format_size(need)} for their results, more than the memory budget{by} of "
                         f"{format_size(budget)} (fewer points, fewer {arg('gains')}, {fix})")
    return N


def plan_grid(problem: Problem, axes: Sequence[Axis], wanted: tuple[str, ...],
              memory: int | str | None) -> tuple[int, int]:
    """(chunk size, budget [bytes]) within the memory budget; grids too large for it are refused
    here, before any point is computed."""
    budget = budget_of(memory)
    n = math.prod(len(a.values) for a in axes)
    shape = " x ".join(str(len(a.values)) for a in axes)
    return plan_chunks(problem, n, wanted, budget, what=f"the {shape} grid",
                       given=memory is not None), budget


def run_grid(
    problem: Problem,
    axes: list[Axis],
    base_qpos: np.ndarray,
    gains_wanted=PER_DIRECTION,
    method: str = "auto",
    progress: Callable[[int], None] | None = None,
    workers: int | None = 1,
    chunk: int = CHUNK,
    budget: int | None = None,
) -> GridArrays:
    """Gains at every point of the grid spanned by ``axes`` (C order: last axis fastest).

    Args:
        workers: processes to split a large joint grid between (None: up to 2 on a machine with
            ``os.fork``; 1: this process only).
        chunk: points evaluated together (:func:`~velgain_cli.evaluate.plan_chunks`).
        budget: the memory budget [bytes] that the caller planned ``chunk`` with (the API's
            maps and sweeps, :func:`~velgain_cli.evaluate.plan_chunks`, which refuses what does
            not fit); without one the grid is checked here against the default budget.
    """
    if budget is None:
        check_size(problem, axes, gains_wanted)
    shape = tuple(len(a.values) for a in axes)
    N = int(np.prod(shape))
    joint_axes = [i for i, a in enumerate(axes) if a.kind == "joint"]
    par_axes = [i for i, a in enumerate(axes) if a.kind == "parameter"]

    def filler(prob, points):
        m = prob.model
        cols = [(int(m.jnt_qposadr[joint_id(m, axes[i].name)]), i) for i in joint_axes]

        def qpos_of(s, e):
            idx = np.unravel_index(np.arange(s, e) if points is None else points[s:e], shape)
            q = np.tile(base_qpos, (e - s, 1))
            for adr, i in cols:
                q[:, adr] = axes[i].values[idx[i]]
            return q
        return qpos_of

    if not par_axes:
        f = evaluate_fields(problem, filler(problem, None), N, gains_wanted, method,
                            progress, workers=workers, chunk=chunk)
        return GridArrays(tuple(axes), f, problem.direction_names)
    idx = np.indices(shape).reshape(len(axes), -1).T
    out: dict | None = None
    done = 0
    for combo in itertools.product(*(range(shape[i]) for i in par_axes)):
        pts = np.nonzero(np.all(idx[:, par_axes] == np.array(combo), axis=1))[0]
        values = {axes[i].name: float(axes[i].values[c]) for i, c in zip(par_axes, combo)}
        sub = with_values(problem, values)
        f = evaluate_fields(sub, filler(sub, pts), len(pts), gains_wanted,
                            method if len(pts) > POINT_THRESHOLD else "jacobian", workers=workers,
                            chunk=chunk)
        if out is None:
            out = {k: np.empty((N,) + v.shape[1:], v.dtype) for k, v in f.items()}
        for k, v in f.items():
            out[k][pts] = v
        done += len(pts)
        if progress is not None:
            progress(done)
    assert out is not None  # a grid has at least one point
    return GridArrays(tuple(axes), out, problem.direction_names)

def position_gain(q: np.ndarray, G: np.ndarray) -> np.ndarray:
    """Cumulative integral of velocity gains along a path (IJRR Sec. 3, "Position Gain").

    ``P(s) = ∫ Σ_j G_j(q) dq_j`` by the trapezoid rule (the gains are linear in the joint
    velocity, Eq. 25, so a path's gain is the sum over the joints that move).

    Args:
        q: (N, na) actuated joint values along the path [rad or m].
        G: (N, na) scalar gains or (N, na, d) vector gains per actuated joint.
    Returns:
        (N,) or (N, d) cumulative position gain, starting at 0.
    """
    dq = np.diff(q, axis=0)
    mid = 0.5 * (G[1:] + G[:-1])
    inc = np.einsum("nj,nj...->n...", dq, mid)
    return np.concatenate([np.zeros((1,) + inc.shape[1:]), np.cumsum(inc, axis=0)])


__all__ = ["GridArrays", "check_size", "plan_grid", "position_gain", "run_grid"]
