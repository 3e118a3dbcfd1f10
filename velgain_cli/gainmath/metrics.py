"""Metrics over the balancing joints (Sec. 4.1, Fig. 6): the dual norm, the best unit combination
of the balancing joints, and G_min, the smallest gain over all horizontal directions (∞-norm:
a zonotope; 2-norm: an ellipse; 1-norm: a polygon). Pure numpy.
"""

from __future__ import annotations

import numpy as np


def dual_norm(v: np.ndarray, norm: str, axis: int = -1) -> np.ndarray:
    """The dual of the ``norm`` (1 ↔ inf, 2 ↔ 2) of ``v`` along ``axis``."""
    if norm == "inf":
        return np.sum(np.abs(v), axis=axis)
    if norm == "2":
        return np.sqrt(np.sum(v * v, axis=axis))
    return np.max(np.abs(v), axis=axis)


def best_combination(
    g: np.ndarray, weights: np.ndarray, norm: str
) -> tuple[np.ndarray, np.ndarray]:
    """The unit combination of balancing joints with the largest |gain| (Sec. 4.1).

    Maximises ``|g·s|`` subject to ``||diag(w) s||_norm = 1``; the optimum is the dual norm of
    ``g/w``. The direction is signed so that the gain is negative (the usable sign of the
    paper's maps).

    Args:
        g: (N, na) scalar gain of each actuated joint (per unit joint velocity).
        weights: (na,) metric weights (> 0).
        norm: ``"1"``, ``"2"`` or ``"inf"``.

    Returns:
        best gain (N,) (≤ 0), combination s (N, na).
    """
    gw = g / weights
    if norm == "inf":
        u = np.sign(gw)
        u[u == 0] = 1.0
    elif norm == "2":
        nrm = np.linalg.norm(gw, axis=-1, keepdims=True)
        u = gw / np.where(nrm == 0, 1.0, nrm)
    else:
        i = np.argmax(np.abs(gw), axis=-1)
        u = np.zeros_like(gw)
        np.put_along_axis(u, i[:, None], np.sign(np.take_along_axis(gw, i[:, None], -1)), -1)
    s = u / weights
    val = np.einsum("ni,ni->n", g, s)
    flip = np.where(val > 0, -1.0, 1.0)
    return val * flip, s * flip[:, None]


def g_min(M: np.ndarray, weights: np.ndarray, norm: str) -> np.ndarray:
    """Smallest gain over all directions in a plane (Fig. 6).

    The unit combinations ``||diag(w) s|| = 1`` of the balancing joints map to the boundary of
    a convex set ``{M s}``: a zonotope (∞-norm), an ellipse (2-norm) or a polygon (1-norm).
    G_min is the distance from the origin to that boundary: ``min_|u|=1 ||(M/w)ᵀ u||_dual``.

    Args:
        M: (N, 2, na) planar gain vectors of the balancing joints (columns).
        weights: (na,).
    Returns:
        (N,) G_min (0 when the joints cannot move the CoM in some direction; NaN, under every
        norm, where a column of M is undefined).
    """
    Mw = M / weights
    if norm == "1":
        return _g_min_polygon(Mw)
    x, y = Mw[:, 0, :], Mw[:, 1, :]
    i, j = np.triu_indices(M.shape[2], 1)
    return g_min_parts(x * x + y * y, x[:, i] * y[:, j] - y[:, i] * x[:, j], (norm,))[norm]


def g_min_parts(sq: np.ndarray, cross: np.ndarray,
                norms: tuple[str, ...] = ("inf", "2")) -> dict[str, np.ndarray]:
    """:func:`g_min` under the ∞- and 2-norms (``norms``) from the columns' squared lengths
    ``sq`` (N, na) and their cross products ``cross`` (N, na (na − 1)/2), ``m_i × m_j`` for
    the pairs i < j in ``np.triu_indices`` order (the weights already divided out): the set
    depends on nothing else, so any orthonormal basis of the plane gives them. NaN where a
    length is NaN (an undefined column).

    ∞-norm: the zonotope Σ s_i m_i (|s_i| ≤ 1) has its sides along the m_i; the side along m_i
    lies at ``Σ_j |m_i × m_j| / |m_i|`` from the origin, and G_min is the nearest. 2-norm: the
    smallest singular value of M, from ``tr MMᵀ = Σ |m_i|²`` and ``det MMᵀ = Σ_{i<j}
    (m_i × m_j)²`` (Cauchy–Binet; no cancellation as the columns turn parallel)."""
    N, na = sq.shape
    if na > 4:
        undefined = np.isnan(sq).any(axis=1)
    else:  # column by column (a reduction along a short axis is slow)
        undefined = np.isnan(sq[:, 0])
        for col in range(1, na):
            undefined |= np.isnan(sq[:, col])
    out: dict[str, np.ndarray] = {}
    for norm in norms:
        if norm == "2":
            if na < 2:
                out[norm] = np.where(undefined, np.nan, 0.0)
                continue
            tr = sq[:, 0] + sq[:, 1] if na == 2 else sq.sum(axis=1)
            det = cross[:, 0] * cross[:, 0] if na == 2 else np.einsum("nk,nk->n", cross, cross)
            disc = np.sqrt(np.maximum(tr * tr / 4 - det, 0.0))
            lo = det / np.maximum(tr / 2 + disc, 1e-300)  # stable form of tr/2 - disc
            out[norm] = np.where(undefined, np.nan, np.sqrt(np.maximum(lo, 0.0)))
        elif norm == "inf":
            nrm = np.sqrt(sq)
            valid = nrm > 1e-300
            ac = np.abs(cross)
            if na == 2:  # one pair: the same |m_1 × m_2| for both sides
                with np.errstate(invalid="ignore"):
                    h0 = np.where(valid[:, 0], ac[:, 0] / np.where(valid[:, 0], nrm[:, 0], 1.0),
                                  np.inf)
                    h1 = np.where(valid[:, 1], ac[:, 0] / np.where(valid[:, 1], nrm[:, 1], 1.0),
                                  np.inf)
                g = np.minimum(h0, h1)
                out[norm] = np.where(undefined, np.nan, np.where(np.isfinite(g), g, 0.0))
                continue
            # Σ_j |m_i × m_j|: each pair counts for both of its columns
            i, j = np.triu_indices(na, 1)
            E = np.zeros((len(i), na))
            E[np.arange(len(i)), i] = E[np.arange(len(i)), j] = 1.0
            side = ac @ E
            with np.errstate(invalid="ignore"):
                h = np.where(valid, side / np.where(valid, nrm, 1.0), np.inf)
            g = h.min(axis=1)
            out[norm] = np.where(undefined, np.nan, np.where(np.isfinite(g), g, 0.0))
        else:
            raise ValueError(f"g_min_parts: norm '{norm}' (the 1-norm needs the columns)")
    return out


def _g_min_polygon(Mw: np.ndarray) -> np.ndarray:
    """:func:`g_min` under the 1-norm: the polygon conv{±m_i}, its possible sides along the
    columns and every pair's chords."""
    N, _, na = Mw.shape
    undefined = np.isnan(Mw).any(axis=(1, 2))
    cands = [np.stack([-Mw[:, 1, i], Mw[:, 0, i]], axis=-1) for i in range(na)]
    for i in range(na):
        for j in range(i + 1, na):
            for sgn in (1.0, -1.0):
                d = Mw[:, :, i] - sgn * Mw[:, :, j]
                cands.append(np.stack([-d[:, 1], d[:, 0]], axis=-1))
    U = np.stack(cands, axis=1)  # (N, nc, 2)
    nrm = np.linalg.norm(U, axis=-1, keepdims=True)
    valid = nrm[..., 0] > 1e-300
    U = U / np.where(nrm == 0, 1.0, nrm)
    h = dual_norm(np.einsum("nci,nij->ncj", U, Mw), "1")  # (N, nc)
    h = np.where(valid, h, np.inf)
    out = h.min(axis=1)  # inf: every column is zero, the set is the origin
    return np.where(undefined, np.nan, np.where(np.isfinite(out), out, 0.0))



def g_min_columns(x: np.ndarray, y: np.ndarray) -> dict[str, np.ndarray]:
    """:func:`g_min_parts` under the ∞- and 2-norms from the columns' components ``x``, ``y``
    (N, na) in any orthonormal basis of the plane (the weights already divided out), in
    O(na log na) per point instead of over the na (na − 1)/2 pairs: the same quantities in
    another order of operations (equal to round-off, tested against the pairwise sums).

    ∞-norm: each column is turned into the upper half plane (the zonotope is symmetric) and
    the columns sorted by angle; then every m_j after m_i in that order has m_i × m_j ≥ 0 and
    every one before it ≤ 0, so ``Σ_j |m_i × m_j| = m_i × (Σ_{j>i} m_j − Σ_{j<i} m_j)``, from
    running sums. 2-norm: the columns in the principal axes of M Mᵀ (turned by the angle of
    its eigenvectors), where the cross term Σ u v vanishes and det M Mᵀ = Σu² Σv² − (Σuv)²
    has no cancellation as the columns turn parallel.

    Many points go in blocks of :data:`BLOCK` (the dozens of passes over (N, na) arrays then
    stay in cache: twice as fast for 32 columns)."""
    N = x.shape[0]
    if N > BLOCK:
        parts = [_g_min_columns(x[s:s + BLOCK], y[s:s + BLOCK]) for s in range(0, N, BLOCK)]
        return {n: np.concatenate([p[n] for p in parts]) for n in ("2", "inf")}
    return _g_min_columns(x, y)


#: points per block of :func:`g_min_columns`
BLOCK = 1024
_TRIANGLES: dict[int, np.ndarray] = {}


def _ones_triangle(k: int) -> np.ndarray:
    """(k, k) ones on and above the diagonal: ``x @ T`` is the running sum of x's rows."""
    t = _TRIANGLES.get(k)
    if t is None:
        t = _TRIANGLES[k] = np.triu(np.ones((k, k)))
    return t


def _g_min_columns(x: np.ndarray, y: np.ndarray) -> dict[str, np.ndarray]:
    sq = x * x + y * y
    undefined = np.isnan(sq).any(axis=1)
    out: dict[str, np.ndarray] = {}
    # 2-norm
    a, b, d = np.einsum("nk,nk->n", x, x), np.einsum("nk,nk->n", x, y), \
        np.einsum("nk,nk->n", y, y)
    psi = 0.5 * np.arctan2(2.0 * b, a - d)
    cs, sn = np.cos(psi)[:, None], np.sin(psi)[:, None]
    u, v = x * cs + y * sn, y * cs - x * sn
    A, D, B = np.einsum("nk,nk->n", u, u), np.einsum("nk,nk->n", v, v), \
        np.einsum("nk,nk->n", u, v)
    tr, det = A + D, A * D - B * B
    disc = np.sqrt(np.maximum(tr * tr / 4 - det, 0.0))
    lo = det / np.maximum(tr / 2 + disc, 1e-300)
    out["2"] = np.where(undefined, np.nan, np.sqrt(np.maximum(lo, 0.0)))
    # ∞-norm
    # turned into the upper half plane (angles in [0, π]; the ends are one line), sorted by
    # a pseudo-angle (−cos-like, monotone in the angle; NaN for a zero column, sorted last)
    sgn = np.copysign(1.0, y)
    xs, ys = x * sgn, np.abs(y)
    key = np.abs(xs)
    key += ys
    with np.errstate(invalid="ignore", divide="ignore"):
        np.divide(xs, key, out=key)
    np.negative(key, out=key)
    N, k = x.shape
    flat = (np.argsort(key, axis=1) + (k * np.arange(N))[:, None]).reshape(-1)
    xs, ys = np.take(xs, flat).reshape(N, k), np.take(ys, flat).reshape(N, k)
    nrm = np.sqrt(np.take(sq, flat).reshape(N, k))
    # Σ_{j>i} − Σ_{j<i} = (T − running sum) − (running sum − m_i) = T − 2 running sum + m_i;
    # the running sums as one product with a triangle of ones (numpy's cumsum along short
    # rows is four times slower)
    tri = _ones_triangle(k)
    wx, wy = xs @ tri, ys @ tri
    tx, ty = wx[:, -1:].copy(), wy[:, -1:].copy()
    for w, t, m in ((wx, tx, xs), (wy, ty, ys)):
        w *= -2.0
        w += m
        w += t
    side = xs * wy
    wx *= ys
    side -= wx
    np.abs(side, out=side)
    valid = nrm > 1e-300
    with np.errstate(invalid="ignore", divide="ignore"):
        side /= nrm
    h = np.where(valid, side, np.inf)
    g = h.min(axis=1)
    out["inf"] = np.where(undefined, np.nan, np.where(np.isfinite(g), g, 0.0))
    return out
