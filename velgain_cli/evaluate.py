"""Evaluating a problem at many configurations, by any of the paper's three methods.

* ``"augmented"`` (default for many points): batched; H and the fictitious slides' rows
  ``H0 = m J`` from :class:`~velgain_cli.dynamics.BatchDynamics`, Δċ = H0 Δθ̇/m (Eqs. 9, 23–24).
* ``"jacobian"``: per point; ``mj_fullM`` and ``mj_jacSubtreeCom``, Δċ = J Δq̇ (Eq. 22).
* ``"direct"``: per point; ``mj_fullM``, then the CoM velocity of Δq̇ from MuJoCo's
  ``mj_subtreeVel`` — the paper's ``cmpv`` (Eq. 20).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import gains as gm
from .problem import Problem

METHODS = ("augmented", "jacobian", "direct")
CHUNK = 65536


@dataclass(frozen=True)
class Evaluation:
    """Gains of a problem at N configurations.

    Attributes:
        names: balancing directions (actuated joints, then virtual joints).
        qpos: (N, nq) configurations.
        com: (N, 3) world CoM [m].
        result: the :class:`~velgain_cli.gains.GainResult`.
        H_pp: (N, np, np) inertia of the passive freedoms (the locked robot about the contact).
        T_c: (N,) toppling time constant (planar/line) [s], else None.
        Y1, Y2: (N, k) Eq. 46 parameters (planar/line), else None.
        best: (N,) best-combination G_ω under the metric (planar/line, ≥ 2 actuated joints).
        best_s: (N, na) that combination; best_G_v: (N,) its G_v.
        G_min: {"inf": (N,), "2": (N,)} smallest G_v over horizontal directions (spatial).
        G_min_omega: same for G_ω in the plane perpendicular to c (spatial).
    """

    names: tuple[str, ...]
    qpos: np.ndarray
    com: np.ndarray
    result: gm.GainResult
    H_pp: np.ndarray
    T_c: np.ndarray | None
    Y1: np.ndarray | None
    Y2: np.ndarray | None
    best: np.ndarray | None
    best_s: np.ndarray | None
    best_G_v: np.ndarray | None
    G_min: dict[str, np.ndarray] | None
    G_min_omega: dict[str, np.ndarray] | None

    @property
    def status(self) -> np.ndarray:
        return self.result.status

    def __len__(self) -> int:
        return self.qpos.shape[0]


def evaluate(
    problem: Problem,
    qpos: np.ndarray,
    method: str = "auto",
    progress: Callable[[int], None] | None = None,
) -> Evaluation:
    """Gains at each row of ``qpos`` (N, nq).

    Args:
        method: one of :data:`METHODS`, or ``"auto"`` (per-point Jacobian for up to 16 points,
            batched augmented otherwise).
        progress: called with the number of points finished after each chunk.
    """
    qpos = np.atleast_2d(np.asarray(qpos, float))
    N = qpos.shape[0]
    if method == "auto":
        method = "jacobian" if N <= 16 else "augmented"
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}")
    parts = []
    for s in range(0, N, CHUNK):
        parts.append(_chunk(problem, qpos[s:s + CHUNK], method))
        if progress is not None:
            progress(min(N, s + CHUNK))
    return _concat(parts) if len(parts) != 1 else parts[0]


def _theta(problem: Problem, mr, H, J):
    """H_θ = GᵀHG, J_θ = JG (selection or matrix)."""
    if mr.G is None:
        sel = problem.mapping.dofs
        return H[:, sel[:, None], sel[None, :]], J[:, :, sel]
    G = mr.G
    return np.swapaxes(G, 1, 2) @ H @ G, J @ G


def _chunk(problem: Problem, qpos: np.ndarray, method: str) -> Evaluation:
    mp, frame, mass = problem.mapping, problem.frame, problem.mass
    mr = mp.apply(qpos)
    q = mr.qpos
    N = q.shape[0]
    if method == "augmented":
        H, com, H0 = problem.batch_dynamics.compute(q)
        Hth, H0th = _theta(problem, mr, H, H0)
        dth, inertia, bad = gm.passive_response(Hth, mp.passive, mp.actuated, problem.S)
        dc = gm.augmented_com_step(H0th, dth, mass)
    else:
        pd = problem.point_dynamics
        nr = len(pd.dofs)
        H = np.empty((N, nr, nr))
        com = np.empty((N, 3))
        J = np.empty((N, 3, nr))
        for i in range(N):
            H[i], com[i], J[i] = pd.compute(q[i])
        Hth, Jth = _theta(problem, mr, H, J)
        dth, inertia, bad = gm.passive_response(Hth, mp.passive, mp.actuated, problem.S)
        if method == "jacobian":
            dc = Jth @ dth
        else:
            dc = np.empty((N, 3, dth.shape[2]))
            full = np.zeros(problem.model.nv)
            for i in range(N):
                Gi = None if mr.G is None else mr.G[i]
                for k in range(dth.shape[2]):
                    full[:] = 0
                    if Gi is None:
                        full[pd.dofs[mp.dofs]] = np.nan_to_num(dth[i, :, k])
                    else:
                        full[pd.dofs] = Gi @ np.nan_to_num(dth[i, :, k])
                    dc[i, :, k] = pd.com_velocity(q[i], full)
            dc[bad] = np.nan
    if mr.contact_rate is not None:
        dc = dc - mr.contact_rate @ dth
    c = com - mr.contact
    res = gm.finish(dth, dc, c, inertia, bad, frame, mass)
    Hpp = Hth[:, mp.passive[:, None], mp.passive[None, :]]
    return _extras(problem, q, com, res, Hpp)


def _extras(problem: Problem, q, com, res: gm.GainResult, Hpp) -> Evaluation:
    frame = problem.frame
    na = len(problem.actuated_names)
    norm, w = problem.spec.metric.norm, problem.weights
    T_c = Y1 = Y2 = best = best_s = best_gv = gmin = gmin_w = None
    if frame.scalar:
        cn = np.linalg.norm(res.c, axis=1)
        T_c = gm.toppling_time(Hpp[:, 0, 0], problem.mass, problem.g, cn)
        Y1, Y2 = gm.balance_parameters(res.G_v, T_c, problem.mass, problem.g)
        if na >= 2:
            best, best_s = gm.best_combination(res.G_omega[:, :na], w, norm)
            best_gv = np.einsum("ni,ni->n", res.G_v[:, :na], best_s)
    else:
        Mv = np.swapaxes(res.G_v[:, :na, :], 1, 2)  # (N, 2, na)
        gmin = {nm: gm.g_min(Mv, w, nm) for nm in ("inf", "2")}
        # G_ω lies in the plane perpendicular to c: express it in a basis of that plane
        chat = res.c / np.linalg.norm(res.c, axis=1, keepdims=True)
        t1 = np.cross(frame.up, chat)
        t1n = np.linalg.norm(t1, axis=1, keepdims=True)
        t1 = np.where(t1n > 1e-9, t1 / np.where(t1n > 1e-9, t1n, 1), frame.xhat)
        t2 = np.cross(chat, t1)
        Mw = np.stack([np.einsum("nki,ni->nk", res.G_omega[:, :na, :], t) for t in (t1, t2)], 1)
        gmin_w = {nm: gm.g_min(Mw, w, nm) for nm in ("inf", "2")}
        for v in gmin.values():
            v[np.isnan(res.G_v[:, :na]).any(axis=(1, 2))] = np.nan
    return Evaluation(problem.direction_names, q, com, res, Hpp, T_c, Y1, Y2, best, best_s,
                      best_gv, gmin, gmin_w)


def _concat(parts: list[Evaluation]) -> Evaluation:
    def cat(get):
        vals = [get(p) for p in parts]
        return None if vals[0] is None else np.concatenate(vals)

    def catd(get):
        vals = [get(p) for p in parts]
        return None if vals[0] is None else {k: np.concatenate([v[k] for v in vals])
                                             for k in vals[0]}

    r = [p.result for p in parts]
    res = gm.GainResult(*(np.concatenate([getattr(x, f) for x in r])
                          for f in gm.GainResult.__dataclass_fields__))
    return Evaluation(parts[0].names, cat(lambda p: p.qpos), cat(lambda p: p.com), res,
                      cat(lambda p: p.H_pp), cat(lambda p: p.T_c), cat(lambda p: p.Y1),
                      cat(lambda p: p.Y2), cat(lambda p: p.best), cat(lambda p: p.best_s),
                      cat(lambda p: p.best_G_v), catd(lambda p: p.G_min),
                      catd(lambda p: p.G_min_omega))
