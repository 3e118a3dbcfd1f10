"""G_min and G_min_omega of a spatial contact (IJRR Sec. 6): the smallest G_v over the
horizontal directions and the smallest G_ω in the plane perpendicular to c that the balancing
joints can produce, from a result's per-direction gains (:func:`g_min_spatial`): few
directions by their pairwise cross products, many by the sorted running sums of
:func:`~velgain_cli.gainmath.g_min_columns`, block by block."""

from __future__ import annotations

import numpy as np

from velgain_cli import gainmath as gm


def g_min_spatial(res: gm.GainResult, na: int, w: np.ndarray, of_v: bool = True,
                   of_omega: bool = True
                   ) -> tuple[dict[str, np.ndarray] | None, dict[str, np.ndarray] | None]:
    """G_min of G_v (``of_v``) and of G_ω (``of_omega``, spatial) from the columns' lengths and
    pairwise cross products (:func:`~velgain_cli.gainmath.g_min_parts`), the weights ``w``
    divided out; None for the one not asked for. G_ω lies in the plane perpendicular to c: its
    cross products are taken along ĉ. Column by column on (N,) arrays (few balancing joints),
    else at once."""
    c = res.c
    gmin = gmin_w = None
    with np.errstate(invalid="ignore", divide="ignore"):  # |c| = 0: G_ω is NaN anyway
        inv = 1.0 / np.sqrt(c[:, 0] * c[:, 0] + c[:, 1] * c[:, 1] + c[:, 2] * c[:, 2])
    if na > 4:  # sorted running sums (gm.g_min_columns): O(na log na), not the pairs
        N = c.shape[0]
        parts = [_g_min_block(res, s, min(N, s + gm.BLOCK), na, w, inv, of_v, of_omega)
                 for s in range(0, N, gm.BLOCK)]
        if of_v:
            gmin = {n: np.concatenate([p[0][n] for p in parts if p[0] is not None])
                    for n in ("2", "inf")}
        if of_omega:
            gmin_w = {n: np.concatenate([p[1][n] for p in parts if p[1] is not None])
                      for n in ("2", "inf")}
        return gmin, gmin_w
    i, j = np.triu_indices(na, 1)
    N = c.shape[0]
    if of_v:
        v = [[res.G_v[:, k, e] / w[k] for e in range(2)] for k in range(na)]
        sq, cross = np.empty((N, na)), np.empty((N, len(i)))
        for k in range(na):
            sq[:, k] = v[k][0] * v[k][0] + v[k][1] * v[k][1]
        for n, (ka, kb) in enumerate(zip(i, j)):
            (x, y), (u, t) = v[ka], v[kb]
            cross[:, n] = x * t - y * u
        gmin = gm.g_min_parts(sq, cross)
    if of_omega:
        o = [[res.G_omega[:, k, e] / w[k] for e in range(3)] for k in range(na)]
        sq_w, cross_w = np.empty((N, na)), np.empty((N, len(i)))
        for k in range(na):
            sq_w[:, k] = o[k][0] * o[k][0] + o[k][1] * o[k][1] + o[k][2] * o[k][2]
        c0, c1, c2 = c[:, 0] * inv, c[:, 1] * inv, c[:, 2] * inv
        for n, (ka, kb) in enumerate(zip(i, j)):
            a, b = o[ka], o[kb]
            cross_w[:, n] = (c0 * (a[1] * b[2] - a[2] * b[1]) + c1 * (a[2] * b[0] - a[0] * b[2])
                             + c2 * (a[0] * b[1] - a[1] * b[0]))
        gmin_w = gm.g_min_parts(sq_w, cross_w)
    return gmin, gmin_w


def _g_min_block(res: gm.GainResult, s: int, e: int, na: int, w: np.ndarray, inv: np.ndarray,
                 of_v: bool, of_omega: bool) -> tuple[dict | None, dict | None]:
    """:func:`g_min_spatial` of many columns for the points [s, e) (a block that stays in
    cache, :data:`~velgain_cli.gainmath.BLOCK`)."""
    gmin = gmin_w = None
    unit = bool(np.all(w == 1.0))
    if of_v:
        gv = res.G_v[s:e, :na, :]  # (n, na, 2): horizontal components
        if not unit:
            gv = gv / w[:, None]
        gmin = gm.g_min_columns(gv[..., 0], gv[..., 1])
    if of_omega:
        # G_ω in an orthonormal basis (e1, e2) of the plane perpendicular to c, (e1, e2, ĉ)
        # right-handed: ĉ·(a × b) = a1 b2 − a2 b1
        ch = res.c[s:e] * inv[s:e, None]
        ax = np.zeros_like(ch)
        ax[:, 2] = 1.0
        ax[np.abs(ch[:, 2]) > 0.9] = (1.0, 0.0, 0.0)
        e1 = np.cross(ax, ch)
        with np.errstate(invalid="ignore", divide="ignore"):
            e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
        e2 = np.cross(ch, e1)
        gw = res.G_omega[s:e, :na, :]  # (n, na, 3)
        if not unit:
            gw = gw / w[:, None]
        # (stacked products: three times faster than einsum's loop over the short axis)
        gmin_w = gm.g_min_columns((gw @ e1[:, :, None])[:, :, 0], (gw @ e2[:, :, None])[:, :, 0])
    return gmin, gmin_w


__all__ = ["g_min_spatial"]
