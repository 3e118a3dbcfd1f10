"""The passive rows of the projected inertia, H_θ[P, :] = G_Pᵀ H G, and its diagonal, without
the rest of H_θ (:func:`passive_rows`): what Eq. 19 and the effective inertias need when every
balancing direction is one joint. With n_a balancing joints the full H_θ costs O(n_a²) per
point (Talos with every joint balancing: 35 × 35 entries from a 38 × 38 block); these rows cost
O(n_a).

The velocity map G has *unit rows* (:attr:`~velgain_cli.mapping.MapResult.unit_rows`): robot
rows that are one in one θ column and zero elsewhere (a joint that is itself a coordinate), the
other rows D being dense (a floating base's six). Then H G over the rows D and the slides is
H[·, D] G_D plus the columns H[·, u] put into the unit rows' columns, and the passive columns
touch only the rows D.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from velgain_cli.dynamics.copies import _span
from velgain_cli.gainmath.passive import PassiveRows
from velgain_cli.mapping import DenseRows

if TYPE_CHECKING:
    from velgain_cli.dynamics.batch import BatchDynamics
    from velgain_cli.mapping import MapResult


def usable(bd: BatchDynamics, mr: MapResult, passive: np.ndarray, S: np.ndarray) -> bool:
    """Whether :func:`passive_rows` serves this chunk: :func:`fits` and armature only on the
    dofs."""
    return not (len(bd.armature._fixed_a) or len(bd.armature._ten_spatial)) \
        and fits(mr, passive, S)


def fits(mr: MapResult, passive: np.ndarray, S: np.ndarray) -> bool:
    """Whether the mapping's result and the directions suit :func:`passive_rows`: a map with
    unit rows (more than four) none of which is passive, directions of one joint each (one
    nonzero per column of S)."""
    unit = mr.unit_rows
    if unit is None or len(unit[0]) <= 4 or np.any(np.isin(unit[1], passive)):
        return False
    return bool(np.all(np.count_nonzero(S, axis=0) <= 1))


def work_floats(mr: MapResult, S: np.ndarray) -> int:
    """Floats of :func:`passive_rows`'s and the gains' working arrays for one point: the
    gathered block (the rows D, the slides, the diagonal; D's columns and θ's), the passive
    rows, J_θ and a few (3, k) arrays of Δċ and the gains — no nθ × nθ or nθ × k array."""
    dn = parts_of(mr)
    nd, nth = len(dn.rows), dn.shape[1]
    return (nd + 4) * (nd + nth) + nd * len(dn.cols) + 8 * nth + 30 * S.shape[1]


def parts_of(mr: MapResult) -> DenseRows:
    """G's rows that are not unit rows and the columns they fill (:class:`DenseRows`): the
    mapping's own, else every column of the dense G's other rows."""
    if mr.dense is not None:
        return mr.dense
    G, unit = mr.G, mr.unit_rows
    assert G is not None and unit is not None
    N, nr, nth = G.shape
    D = np.setdiff1d(np.arange(nr), unit[0])
    one = N > 0 and G.strides[0] == 0
    v = np.broadcast_to(G[0, D], (N, len(D), nth)) if one else G[:, D]
    return DenseRows(D, np.arange(nth), v, (nr, nth))


def passive_rows(bd: BatchDynamics, mr: MapResult, passive: np.ndarray
                 ) -> tuple[PassiveRows, np.ndarray, np.ndarray]:
    """H_θ's passive rows and diagonal (:class:`PassiveRows`), the CoM (N, 3) and J_θ = H0 G
    (N, 3, nθ) of the mapping's result ``mr`` (:func:`usable`), batch by batch from the
    multi-copy model as :meth:`~velgain_cli.dynamics.BatchDynamics.compute_theta` (equal to
    it to round-off).

    G by its parts (:func:`parts_of`): unit rows U (θ columns c_u) and rows D filled only in
    the columns C. Each batch's entries of H are gathered in one take straight into the
    chunk's array ``blk`` (N, m + 1, nd + nθ) (:func:`_layout`): its rows ``need`` (D, then
    the slides) hold H[need, D] and then, in θ's column order, H[need, u] in the unit columns
    (zero in the others); its last row holds H[u, u] there. Then for the chunk at once: H G
    over the rows ``need`` is that plus H[need, D] G_DC in the columns C; H_θ[P, :] =
    G_DPᵀ (H G)_D; the diagonal is H[u, u] in the unit columns, plus g_tᵀ (H_DD g_t +
    2 H[D, u]) in a column t of C that is also a unit column.

    Args:
        passive: the passive θ columns (zero on the unit rows, among C).
    """
    return finish(gather(bd, mr, passive))


@dataclass(frozen=True, eq=False)
class Gathered:
    """What :func:`gather` read from MuJoCo for :func:`finish` (the MuJoCo part of
    :func:`passive_rows` and the numpy part, which a pipelined run does in different
    threads)."""

    bd: BatchDynamics
    mr: MapResult
    dense: DenseRows
    blk: np.ndarray
    com: np.ndarray
    need: np.ndarray
    at_slides: slice | np.ndarray
    passive: np.ndarray


def gather(bd: BatchDynamics, mr: MapResult, passive: np.ndarray) -> Gathered:
    """The MuJoCo passes of :func:`passive_rows` and each batch's entries of H (one take per
    batch into the chunk's ``blk``, :func:`_layout`) and CoMs."""
    dn, unit = parts_of(mr), mr.unit_rows
    assert unit is not None
    qpos = mr.qpos
    N = qpos.shape[0]
    D = np.asarray(dn.rows, np.intp)
    need, at_slides, idx = _layout(bd, D, np.asarray(unit[0], np.intp),
                                   np.asarray(unit[1], np.intp), dn.shape[1])
    blk = np.empty((N, len(need) + 1, len(D) + dn.shape[1]))
    com = np.empty((N, 3))
    bd._batches(bd._run_take, N, qpos[:, _span(bd.qidx)], blk, com, idx)
    return Gathered(bd, mr, dn, blk, com, need, at_slides, np.asarray(passive, np.intp))


def finish(ga: Gathered) -> tuple[PassiveRows, np.ndarray, np.ndarray]:
    """:func:`passive_rows` from what :func:`gather` read."""
    bd, mr, dn, blk, com, at_slides = ga.bd, ga.mr, ga.dense, ga.blk, ga.com, ga.at_slides
    unit = mr.unit_rows
    assert unit is not None
    qpos = mr.qpos
    N = qpos.shape[0]
    cu = np.asarray(unit[1], np.intp)
    D, C = np.asarray(dn.rows, np.intp), np.asarray(dn.cols, np.intp)
    nd, m = len(D), len(ga.need)
    one = N > 0 and dn.values.strides[0] == 0
    g = np.ascontiguousarray(dn.values[:1] if one else dn.values)  # (N or 1, nd, nc)
    HG = blk[:, :m, nd:]  # H[need, u] in the unit columns so far
    X = np.matmul(blk[:, :m, :nd], g)  # H[need, D] G_DC (N, m, nc)
    arm = bd.armature
    diag = blk[:, m, nd:]  # H[u, u] in the unit columns
    if arm._arm_any:
        diag[:, _span(cu)] += arm._arm[np.asarray(unit[0], np.intp)]
    # a column t of C that is a unit column (row u): g_tᵀ (H_DD g_t + 2 H[D, u]) (with the
    # dofs' armature on D: g_tᵀ diag(a_D) g_t)
    col_u = {int(c) for c in cu}
    jj = [j for j, t in enumerate(C.tolist()) if t in col_u]
    if jj:
        Cu = _span(C[jj])  # (slices where the columns are consecutive: views, not copies)
        at = _span(np.asarray(jj, np.intp))
        Gt = g[:, :, at]  # (N or 1, nd, nch)
        x = HG[:, :nd, Cu] * 2.0
        x += X[:, :nd, at]
        if arm._arm_any:
            x += arm._arm[D, None] * Gt
        diag[:, Cu] += np.einsum("...dj,...dj->...j", x, Gt)
    for (a, b), (c, e) in _runs(C):  # H G = H[·, u] + H[·, D] G_DC: run by run of C
        HG[:, :, a:b] += X[:, :, c:e]
    slide_rows = HG[:, at_slides, :]
    # (a free root's translations are rows of G, which the armature changes: then a copy)
    com, Jth = bd._place(qpos, com, slide_rows.copy() if bd.free_root and arm._arm_any
                         else slide_rows)
    if arm._arm_any:  # H's dof armature, diagonal: in (H G)_D, G_D times it
        ad = arm._arm[D, None] * g
        for (a, b), (c, e) in _runs(C):
            HG[:, :nd, a:b] += ad[:, :, c:e]
    P = ga.passive
    iP = np.array([int(np.flatnonzero(C == x)[0]) for x in P], np.intp)
    gP = g[:, :, iP]  # (N or 1, nd, np)
    rows = np.matmul(np.swapaxes(gP, 1, 2), HG[:, :nd, :])  # H_θ[P, :] (N, np, nθ)
    pp = rows[:, :, P]  # symmetric exactly (H is)
    for i in range(len(P)):
        for j in range(i + 1, len(P)):
            s = 0.5 * (pp[:, i, j] + pp[:, j, i])
            rows[:, i, P[j]] = s
            rows[:, j, P[i]] = s
    for i in range(len(P)):
        diag[:, P[i]] = rows[:, i, P[i]]
    return PassiveRows(rows, diag), com, Jth


def _runs(idx: np.ndarray) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """The runs of consecutive values in ``idx``: ((first value, end), (first position, end))
    each, so that ``A[..., idx] += B`` is a few sliced additions."""
    out, start = [], 0
    for i in range(1, len(idx) + 1):
        if i == len(idx) or idx[i] != idx[i - 1] + 1:
            out.append(((int(idx[start]), int(idx[i - 1]) + 1), (start, i)))
            start = i
    return out


def _layout(bd: BatchDynamics, D: np.ndarray, U: np.ndarray, cu: np.ndarray, nth: int
            ) -> tuple[np.ndarray, slice | np.ndarray, np.ndarray]:
    """The copy rows wanted (``need``: D, then the slides not among them), where the slides
    are among them, and the index map (K·(m + 1)·(nd + nθ),) of :func:`passive_rows`'s
    ``blk`` into [0, d.M...] (0: a zero), kept on ``bd`` for the last few layouts."""
    off, K, n = bd.off, bd.K, bd.nv_c
    slides = [0, 1, 2]
    wanted = (off + D).tolist()
    need = np.array(wanted + [s for s in slides if s not in wanted], np.intp)
    pos = {int(v): i for i, v in enumerate(need)}
    at_slides = _span(np.array([pos[s] for s in slides]))
    key = (b"rows", need.tobytes(), U.tobytes(), cu.tobytes(), nth)
    cache = bd._idx_blocks
    idx = cache.get(key)
    if idx is None:
        full = bd._gather_map().reshape(K, n, n)
        m, nd = len(need), len(D)
        lay = np.zeros((K, m + 1, nd + nth), full.dtype)
        lay[:, :m, :nd] = full[:, need[:, None], (off + D)[None, :]]
        lay[:, :m, nd + cu] = full[:, need[:, None], (off + U)[None, :]]
        lay[:, m, nd + cu] = full[:, off + U, off + U]
        idx = lay.reshape(-1)
        if len(cache) > 8:
            cache.clear()
        cache[key] = idx
    return need, at_slides, idx
