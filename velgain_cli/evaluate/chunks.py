"""Evaluating a problem at many configurations, chunk by chunk within a memory budget:
:func:`evaluate` (every result kept, chunks collected into full-size arrays), :func:`plan_chunks`
(the chunk size of a run) and :func:`evaluate_fields` (only the wanted arrays, streamed; large
runs split with a forked worker, :mod:`velgain_cli.evaluate.parallel`)."""

from __future__ import annotations

import os
from collections.abc import Callable

import numpy as np

from velgain_cli import gainmath as gm
from velgain_cli.arguments import arg, using_options
from velgain_cli.dynamics import rows
from velgain_cli.errors import ArgumentError, BudgetError
from velgain_cli.evaluate.core import (
    CHUNK,
    METHODS,
    Evaluation,
    _chunk,
    _dynamics,
    _math,
    checked_qpos,
    fields,
)
from velgain_cli.evaluate.parallel import _claims, _fill, _shared
from velgain_cli.names import MEMORY_BUDGET, PER_DIRECTION, POINT_THRESHOLD
from velgain_cli.problem import Problem
from velgain_cli.runtime.heap import keep_heap
from velgain_cli.runtime.signals import checkpoint
from velgain_cli.runtime.workers import start_helper, usable_cpus
from velgain_cli.values import budget_words, format_size, memory_budget

#: the example of a memory size in messages
_4G = "4G"
#: points of the first chunk of :func:`evaluate_fields` (evaluated before the work is split)
_FIRST = 256
#: bytes per point the whole-grid passes after the evaluation need beside the results (zero
#: crossings' masks, the summary's norms)
_GRID_TRANSIENT = 32


def evaluate(
    problem: Problem,
    qpos: np.ndarray,
    method: str = "auto",
    progress: Callable[[int], None] | None = None,
    steps: bool = True,
) -> Evaluation:
    """Gains at each row of ``qpos`` (N, nq), or at one configuration (nq,) as N = 1.

    Args:
        method: one of :data:`METHODS`, or ``"auto"`` (per-point Jacobian for up to 16 points,
            batched augmented otherwise).
        progress: called with the number of points finished after each chunk.
        steps: keep the velocity steps Δθ̇ and Δċ (N, ·, k) in the result; maps drop them.

    Raises:
        ArgumentError: ``qpos`` of another shape (the model's nq wide), not real numbers, or
            holding NaN or infinity; an unknown ``method``.
    """
    qpos = checked_qpos(problem, qpos)
    N = qpos.shape[0]
    if method == "auto":
        method = "jacobian" if N <= POINT_THRESHOLD else "augmented"
    if method not in METHODS:
        raise ArgumentError(f"{arg('method', value=method)}: not a method (one of "
                            f"{', '.join(METHODS)} or auto)")
    if method == "augmented":
        keep_heap()
        problem.batch_for(N)
    out = None
    step = min(CHUNK, max(1, MEMORY_BUDGET // 4 // work_bytes(problem)))
    for s in range(0, N, step):
        checkpoint()
        ev = _chunk(problem, qpos[s:s + step], method, steps)
        if out is None:
            if N <= step:
                return _report(progress, N, ev)
            out = _Collector(ev, N)
        out.put(s, ev)
        if progress is not None:
            progress(min(N, s + step))
    assert out is not None  # N > one chunk: the collector exists
    return out.result()


def plan_chunks(problem: Problem, n_points: int, wanted=PER_DIRECTION,
                budget: int | None = None, what: str = "the grid",
                given: bool | None = None) -> int:
    """The chunk size of a run of ``n_points`` keeping the results of ``wanted`` within a
    memory ``budget`` [bytes] (default :func:`~velgain_cli.values.memory_budget`).

    The results kept for every point (measured on one evaluated point) and the whole-grid
    passes after the evaluation must fit; what is left is working memory for two chunks in
    flight (the pipeline, or two worker processes), each point of a chunk costing about the
    robot's inertia blocks and velocity maps (n², n·nθ) — so a long chain gets small chunks.

    Raises:
        BudgetError: the results alone (or one point's working memory) exceed the budget;
            the message gives both sizes.
    """
    env = budget_words(budget is not None if given is None else given)
    budget = memory_budget() if budget is None else int(budget)
    mr, H, com, J = _dynamics(problem, problem.model.qpos0[None, :], "jacobian")
    one = fields(problem, _math(problem, "jacobian", mr, H, com, J, need=wanted, steps=False),
                 wanted)
    per_point = sum(v.nbytes for v in one.values()) + _GRID_TRANSIENT
    results = per_point * n_points
    work = work_bytes(problem)
    if results + 2 * work > budget:
        example = arg("memory", value=_4G if using_options() else repr(_4G))
        label, remedy = env or (arg("memory"), f"{arg('memory', value='SIZE')}, e.g. {example}")
        raise BudgetError(
            f"{label}: {what} ({n_points:,} points) needs {format_size(results)} for its "
            f"results ({format_size(per_point)} per point) plus {format_size(2 * work)} of working "
            f"memory, more than the memory budget of {format_size(budget)}; raise it "
            f"({remedy}) or compute fewer points")
    return int(min(CHUNK, max(1, (budget - results) // (2 * work))))


def work_bytes(problem: Problem) -> int:
    """Working memory of one point in a chunk [bytes]: the batch's inertia block, the velocity
    map and its products, the configurations (with a margin for numpy's temporaries)."""
    m = problem.model
    nr = len(problem.point_dynamics.dofs)
    n = nr + 3  # the batch's block: the robot's dofs and three slides
    k = len(problem.mapping.names)
    mr = problem.mapping.apply(m.qpos0[None, :])
    tendons = m.ntendon and bool(np.any(np.asarray(m.tendon_armature) > 0))
    if not tendons and rows.fits(mr, problem.mapping.passive, problem.S):
        # H_θ's passive rows (dynamics.rows): no n × n block, no nθ × nθ or nθ × k array
        floats = rows.work_floats(mr, problem.S) + 6 * m.nq + 12 * nr + 256
    else:
        floats = 2 * n * n + 4 * nr * k + 12 * k * k + 6 * m.nq + 12 * nr + 256
    return int(8 * floats * 1.5)


def _report(progress, n, ev):
    if progress is not None:
        progress(n)
    return ev


class _Collector:
    """Preallocated full-size arrays filled chunk by chunk (no concatenation at the end)."""

    def __init__(self, first: Evaluation, N: int) -> None:
        self.N = N
        self.first = first
        self.arrays: dict[str, np.ndarray] = {}
        for key, a in _flat(first).items():
            if a is not None and a.shape[:1] == (len(first),):
                self.arrays[key] = np.empty((N,) + a.shape[1:], a.dtype)

    def put(self, s: int, ev: Evaluation) -> None:
        n = len(ev)
        for key, a in _flat(ev).items():
            if key in self.arrays:
                self.arrays[key][s:s + n] = a

    def result(self) -> Evaluation:
        f, A = self.first, self.arrays
        fields = {k: A.get("result." + k, getattr(f.result, k))
                  for k in gm.GainResult.__dataclass_fields__}
        res = gm.GainResult(**fields)

        def d(name):
            v = getattr(f, name)
            return None if v is None else {k: A[f"{name}.{k}"] for k in v}

        def a(name):
            return None if getattr(f, name) is None else A[name]

        return Evaluation(f.names, A["qpos"], A["com"], res, A["H_pp"], a("T_c"), a("Y1"),
                          a("Y2"), a("best"), a("best_s"), a("best_G_v"), d("G_min"),
                          d("G_min_omega"))


def _flat(ev: Evaluation) -> dict[str, np.ndarray | None]:
    out: dict[str, np.ndarray | None] = {}
    for k in ("qpos", "com", "H_pp", "T_c", "Y1", "Y2", "best", "best_s", "best_G_v"):
        out[k] = getattr(ev, k)
    for k in ("G_min", "G_min_omega"):
        v = getattr(ev, k)
        if v is not None:
            out.update({f"{k}.{n}": x for n, x in v.items()})
    for k in gm.GainResult.__dataclass_fields__:
        out["result." + k] = getattr(ev.result, k)
    return out


def evaluate_fields(
    problem: Problem,
    qpos_of: Callable[[int, int], np.ndarray],
    N: int,
    gains_wanted=PER_DIRECTION,
    method: str = "auto",
    progress: Callable[[int], None] | None = None,
    workers: int | None = None,
    chunk: int = CHUNK,
    total: int | None = None,
    meanwhile: Callable[[], None] | None = None,
) -> dict:
    """Like :func:`fields` of :func:`evaluate`, streaming: only the wanted arrays are kept.

    Large runs are split between ``workers`` processes (default: the processors this process
    may use, at most 2; fork-based, so only where ``os.fork`` exists) writing into shared
    memory; a single process pipelines instead (MuJoCo, which releases the GIL, works on the
    next chunk while numpy does the current one).

    Args:
        qpos_of: ``qpos_of(start, stop)`` → (stop - start, nq) configurations of those points.
        N: number of points.
        chunk: points per chunk (:func:`plan_chunks`).
        total: points of the whole run when this call evaluates a part of it (a block of a
            streamed map): sizes the batched dynamics (default ``N``).
        meanwhile: called once before this process evaluates the rest of the points (after
            the worker is forked, which meanwhile takes the pieces: the caller's own start-up,
            e.g. opening its output file, overlaps the evaluation).
    """
    chunk = max(1, int(chunk))
    if method == "auto":
        method = "jacobian" if N <= POINT_THRESHOLD else "augmented"
    if N == 0:
        return {}
    if method == "augmented":
        keep_heap()
        problem.batch_for(max(N, total or 0))
    # a small first chunk tells the shapes of the outputs (and builds the batched model before
    # a worker is forked); the rest is shared, piece by piece (see _claims)
    e0 = min(N, chunk, _FIRST)
    first = fields(problem, _math(problem, method, *_dynamics(
        problem, qpos_of(0, e0), method), need=gains_wanted, steps=False), gains_wanted)
    workers = workers or min(2, usable_cpus())
    split = N - e0 >= 4 * max(chunk, 1024) and workers > 1 and hasattr(os, "fork")
    make = _shared if split else np.empty
    out = {k: make((N,) + v.shape[1:], v.dtype) for k, v in first.items()}
    for k, v in first.items():
        out[k][:e0] = v
    if progress is not None:
        progress(e0)
    if not split:
        if meanwhile is not None:
            meanwhile()
        _fill(problem, qpos_of, e0, N, gains_wanted, method, out, progress, pipeline=True,
              chunk=chunk)
        return out
    claims = _claims(e0, N, chunk)
    # the worker: pieces claimed from the pipe, straight into the shared arrays
    worker = start_helper(lambda _w: _fill(problem, qpos_of, e0, N, gains_wanted, method, out,
                                           None, pipeline=False, chunk=chunk, claims=claims),
                          pipe=False)
    try:
        if meanwhile is not None:
            meanwhile()
        _fill(problem, qpos_of, e0, N, gains_wanted, method, out, progress, pipeline=False,
              watch=worker, chunk=chunk, claims=claims)
        worker.finish()
    except BaseException:
        worker.stop()
        raise
    finally:
        os.close(claims)
    if progress is not None:
        progress(N)
    return out
