"""The passive response (Eqs. 18–19): the velocity steps of the passive freedoms for unit steps of
the balancing directions, Δθ̇_p = −H_pp⁻¹ H_pa Δθ̇_a, and the effective inertia each direction
sees; with the small symmetric positive definite solves and tests it needs. Pure numpy, batched
over a leading axis of ``N`` configurations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from velgain_cli.status import HPP_RCOND, REL_TOL


def passive_response(
    H: np.ndarray, passive: np.ndarray, actuated: np.ndarray, S: np.ndarray,
    with_inertia: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Velocity steps of all independent coordinates for unit steps along ``S`` (Eqs. 18–19).

    Args:
        H: (N, nθ, nθ) inertia matrix in the independent coordinates ``GᵀH′G`` [kg m²].
        passive, actuated: index arrays into nθ.
        S: (na, k) balancing directions: columns of actuated-velocity steps (Eq. 21).
        with_inertia: compute the effective inertia (else NaN and no zero-inertia mask).

    Returns:
        dtheta (N, nθ, k), effective inertia (N, k) ``sᵀ(H/H_pp)s`` (NaN where it is below
        :data:`REL_TOL` times ``sᵀ H_aa s``: the direction moves no mass), singular mask (N,),
        zero-inertia mask (N, k).
    """
    N, nth = H.shape[0], H.shape[-1]
    k = S.shape[1]
    if len(passive) <= 3 and np.count_nonzero(S) * len(passive) <= SMALL_TERMS:
        return _passive_small(H, passive, actuated, S, with_inertia)
    p, a = _as_index(passive), _as_index(actuated)
    diag = np.diagonal(H, axis1=1, axis2=2)
    scale = diag.max(axis=1)  # H is positive semi-definite: its diagonal is >= 0
    Hpa = H[:, p, a] if isinstance(p, slice) and isinstance(a, slice) else \
        H[:, passive[:, None], actuated[None, :]]
    Haa = H[:, a, a] if isinstance(a, slice) else H[:, actuated[:, None], actuated[None, :]]
    if len(passive) == 1:  # planar and line contact: scalar H_pp, no solver
        hpp = diag[:, passive[0]]
        bad = ~(hpp > HPP_RCOND * scale)
        X = Hpa / np.where(bad, 1.0, hpp)[:, None, None]
    else:
        Hpp = H[:, p, p] if isinstance(p, slice) else H[:, passive[:, None], passive[None, :]]
        bad = _singular_spd(Hpp, scale)
        X = _solve_spd(np.where(bad[:, None, None], np.eye(len(passive)), Hpp), Hpa)
    dth = np.empty((N, nth, k))
    dth[:, p, :] = -_rmul(X, S)  # Eq. 19
    dth[:, a, :] = S
    flat = np.zeros((N, k), bool)
    if not with_inertia:
        inertia = np.full((N, k), np.nan)
    else:
        if len(passive) == 1:
            schur = Haa - Hpa[:, 0, :, None] * X[:, 0, None, :]
        else:
            schur = Haa - np.swapaxes(Hpa, 1, 2) @ X
        inertia = np.einsum("nik,ik->nk", _rmul(schur, S), S)
        free = np.einsum("nik,ik->nk", _rmul(np.ascontiguousarray(Haa), S), S)  # no passive
        flat = ~(inertia > REL_TOL * free) & ~bad[:, None]
        inertia[flat] = np.nan
    if bad.any():
        dth[bad] = np.nan
        inertia[bad] = np.nan
    return dth, inertia, bad, flat


@dataclass(frozen=True, eq=False)
class PassiveRows:
    """Part of H_θ (N, nθ, nθ): ``rows`` (N, np, nθ) its passive rows H_θ[P, :] (the
    P × P block symmetric exactly) and ``diag`` (N, nθ) its diagonal."""

    rows: np.ndarray
    diag: np.ndarray

    @property
    def shape(self) -> tuple[int, int, int]:
        N, _, nth = self.rows.shape
        return (N, nth, nth)


def passive_response_rows(
    H: PassiveRows, passive: np.ndarray, actuated: np.ndarray, S: np.ndarray,
    with_inertia: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`passive_response` from H_θ's passive rows and diagonal alone, for directions of
    one joint each (at most one nonzero per column of S): then ``sᵀ H_aa s`` is S's entry
    squared times the diagonal entry, and the Schur complement's diagonal entry is
    ``H_aa[j, j] − H_pa[:, j]ᵀ X[:, j]`` — O(k) per point, not O(k²).

    Returns the passive rows of Δθ̇ only, (N, np, k) (its actuated rows are S at every point:
    :func:`steps_from_passive` stacks the whole), then as :func:`passive_response`."""
    R, diag = H.rows, H.diag
    N, nth = diag.shape
    k = S.shape[1]
    p, a = _as_index(passive), _as_index(actuated)
    scale = diag.max(axis=1)
    Hpa = R[:, :, a]
    if len(passive) == 1:
        hpp = R[:, 0, passive[0]]
        bad = ~(hpp > HPP_RCOND * scale)
        X = Hpa / np.where(bad, 1.0, hpp)[:, None, None]
    else:
        Hpp = R[:, :, p]
        bad = _singular_spd(Hpp, scale)
        X = _solve_spd(np.where(bad[:, None, None], np.eye(len(passive)), Hpp), Hpa)
    dth_p = -_rmul(X, S)  # Eq. 19
    flat = np.zeros((N, k), bool)
    if not with_inertia:
        inertia = np.full((N, k), np.nan)
    else:
        daa = diag[:, a]
        schur = daa - np.einsum("npj,npj->nj", Hpa, X)
        S2 = S * S  # one entry per column: sᵀ A s = S_jc² A_jj
        inertia = schur @ S2
        free = daa @ S2
        flat = ~(inertia > REL_TOL * free) & ~bad[:, None]
        inertia[flat] = np.nan
    if bad.any():
        dth_p[bad] = np.nan
        inertia[bad] = np.nan
    return dth_p, inertia, bad, flat


def com_step_rows(H: PassiveRows, J: np.ndarray, passive: np.ndarray, actuated: np.ndarray,
                  S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Δċ (N, 3, k) for unit steps along ``S`` from H_θ's passive rows and the CoM Jacobian
    J (N, 3, nθ) without Δθ̇ (for a map that wants neither the steps nor the inertias):
    Δċ = J_a S + J_p Δθ̇_p = (J_a − J_p H_pp⁻¹ H_pa) S (Eqs. 19, 22), the solve made for J_p's
    three rows (W = H_pp⁻¹ J_pᵀ) instead of for every column of H_pa. Directions of one joint
    each (at most one nonzero per column of S, as :func:`passive_response_rows`): S's product
    is a pick of columns times their entries. Returns Δċ (NaN where H_pp is singular) and
    the singular mask (N,), as :func:`passive_response_rows`'s."""
    R, diag = H.rows, H.diag
    p, a = _as_index(passive), _as_index(actuated)
    scale = diag.max(axis=1)
    Hpa = R[:, :, a]
    Jp, Ja = J[:, :, p], J[:, :, a]
    if len(passive) == 1:
        hpp = R[:, 0, passive[0]]
        bad = ~(hpp > HPP_RCOND * scale)
        Z = Ja - (Jp[:, :, 0] / np.where(bad, 1.0, hpp)[:, None])[:, :, None] * Hpa[:, 0, None, :]
    else:
        Hpp = R[:, :, p]
        bad = _singular_spd(Hpp, scale)
        W = _solve_spd(np.where(bad[:, None, None], np.eye(len(passive)), Hpp),
                       np.swapaxes(Jp, 1, 2))  # (N, np, 3)
        Z = Ja - np.swapaxes(W, 1, 2) @ Hpa
    na, k = S.shape
    if not (na == k and np.array_equal(S, np.eye(na))):
        j = np.argmax(np.abs(S), axis=0)
        if na == k and np.array_equal(j, np.arange(k)):  # S diagonal (axis signs): in place
            Z *= np.diagonal(S)
        else:
            Z = Z[:, :, j] * S[j, np.arange(k)]
    if bad.any():
        Z[bad] = np.nan
    return Z, bad


def steps_from_passive(dth_p: np.ndarray, nth: int, passive: np.ndarray, actuated: np.ndarray,
                       S: np.ndarray) -> np.ndarray:
    """Δθ̇ (N, nθ, k) from its passive rows (:func:`passive_response_rows`): the actuated rows
    are S (NaN where the passive rows are: a singular H_pp)."""
    N, _, k = dth_p.shape
    dth = np.empty((N, nth, k))
    dth[:, _as_index(passive), :] = dth_p
    dth[:, _as_index(actuated), :] = S
    bad = np.isnan(dth_p).any(axis=(1, 2))
    if bad.any():
        dth[bad] = np.nan
    return dth


#: :func:`passive_response` entry by entry (:func:`_passive_small`) while H_pa S has at most
#: this many terms (passive freedoms × nonzero entries of S) and H_pp is at most 3 × 3
SMALL_TERMS = 24


def _passive_small(H: np.ndarray, passive: np.ndarray, actuated: np.ndarray, S: np.ndarray,
                   with_inertia: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`passive_response` for a small H_pp (at most 3 × 3) and few directions, on the
    (N,) entries of H one at a time: no stacked products of tiny matrices and no 2- or 3-long
    inner loops (numpy's slow cases). With B = H_pa S and Y = H_pp⁻¹ B (an explicit LDLᵀ, as
    :func:`_solve_spd`), Δθ̇_p = −Y and the effective inertia is sᵀ H_aa s − bᵀ Y, which is
    sᵀ (H_aa − H_ap H_pp⁻¹ H_pa) s; the singular test is :func:`_singular_spd`'s (a scalar
    H_pp: the general path's)."""
    N, nth, k = H.shape[0], H.shape[-1], S.shape[1]
    P = [int(i) for i in passive]
    A = [int(i) for i in actuated]
    n = len(P)

    def h(i: int, j: int) -> np.ndarray:
        return H[:, i, j]

    scale = h(0, 0).copy()
    for i in range(1, nth):
        np.maximum(scale, h(i, i), out=scale)
    # B[c][i] = (H_pa S)[i, c], a view of H where the column of S is one unit entry
    B: list[list[np.ndarray]] = []
    for c in range(k):
        nz = np.flatnonzero(S[:, c])
        col = []
        for i in P:
            if len(nz) == 1 and S[nz[0], c] == 1.0:
                col.append(h(i, A[nz[0]]))
            elif len(nz) == 0:
                col.append(np.zeros(N))
            else:
                t = h(i, A[nz[0]]) * S[nz[0], c]
                for j in nz[1:]:
                    t += h(i, A[j]) * S[j, c]
                col.append(t)
        B.append(col)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # bad points: NaN below
        d1 = h(P[0], P[0])
        if n == 1:
            bad = ~(d1 > HPP_RCOND * scale)
            Y = [[b[0] / d1] for b in B]
        else:
            a10 = h(P[1], P[0])
            l21 = a10 / d1
            d2 = h(P[1], P[1]) - l21 * a10
            if n == 2:
                det = d1 * h(P[1], P[1]) - h(P[0], P[1]) * a10
                tr = d1 + h(P[1], P[1])
                dmin = np.minimum(d1, h(P[1], P[1]))
            else:
                a20, a21 = h(P[2], P[0]), h(P[2], P[1])
                l31 = a20 / d1
                l32 = (a21 - l31 * a10) / d2
                d3 = h(P[2], P[2]) - l31 * a20 - l32 * l32 * d2
                det = (d1 * (h(P[1], P[1]) * h(P[2], P[2]) - h(P[1], P[2]) * a21)
                       - h(P[0], P[1]) * (a10 * h(P[2], P[2]) - h(P[1], P[2]) * a20)
                       + h(P[0], P[2]) * (a10 * a21 - h(P[1], P[1]) * a20))
                tr = d1 + h(P[1], P[1]) + h(P[2], P[2])
                dmin = np.minimum(np.minimum(d1, h(P[1], P[1])), h(P[2], P[2]))
            sc = np.maximum(tr, scale)
            bad = ~((det > HPP_RCOND * sc ** n) & (dmin > 0))
            Y = []
            for b in B:
                y2 = b[1] - l21 * b[0]  # forward: L y = b
                if n == 2:
                    x2 = y2 / d2
                    Y.append([b[0] / d1 - l21 * x2, x2])
                else:
                    x3 = (b[2] - l31 * b[0] - l32 * y2) / d3  # back: D Lᵀ x = y
                    x2 = y2 / d2 - l32 * x3
                    Y.append([b[0] / d1 - l21 * x2 - l31 * x3, x2, x3])
    dth = np.empty((N, nth, k))
    for c in range(k):
        for i, p in enumerate(P):
            np.negative(Y[c][i], out=dth[:, p, c])  # Eq. 19
    dth[:, A, :] = S
    flat = np.zeros((N, k), bool)
    if not with_inertia:
        inertia = np.full((N, k), np.nan)
    else:
        inertia = np.empty((N, k))
        for c in range(k):
            nz = np.flatnonzero(S[:, c])
            free = np.zeros(N)  # sᵀ H_aa s: no passive freedom
            for j in nz:
                for m in nz:
                    free += (S[j, c] * S[m, c]) * h(A[j], A[m])
            e = free - B[c][0] * Y[c][0]
            for i in range(1, n):
                e -= B[c][i] * Y[c][i]
            inertia[:, c] = e
            flat[:, c] = ~(e > REL_TOL * free) & ~bad
        inertia[flat] = np.nan
    # a NaN entry spoils the whole point as in the general path's products: in H_pa every
    # passive step and the inertia, in H_aa the inertia (and every direction then counts as
    # without inertia)
    nan_pa = np.zeros(N)
    for i in P:
        for j in A:
            nan_pa += h(i, j)
    nan_pa = np.isnan(nan_pa) & ~bad
    nan_aa = np.zeros(N)
    for i in A:
        for j in A:
            nan_aa += h(i, j)
    spoilt = (np.isnan(nan_aa) & ~bad) | nan_pa
    if nan_pa.any():
        dth[np.flatnonzero(nan_pa)[:, None], P, :] = np.nan
    if spoilt.any():
        inertia[spoilt] = np.nan
        if with_inertia:
            flat[spoilt] = True
    if bad.any():
        dth[bad] = np.nan
        inertia[bad] = np.nan
    return dth, inertia, bad, flat


def _solve_spd(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A⁻¹ B for symmetric positive definite (N, n, n) A and (N, n, k) B: for n = 2, 3 an
    explicit LDLᵀ factorisation (stable without pivoting for a positive definite A, like
    Cholesky; no LAPACK call per tiny matrix), else ``np.linalg.solve``."""
    n = A.shape[-1]
    if n not in (2, 3):
        return np.linalg.solve(A, B)
    d1 = A[:, 0, 0]
    l21 = A[:, 1, 0] / d1
    d2 = A[:, 1, 1] - l21 * A[:, 1, 0]
    b1, b2 = B[:, 0, :], B[:, 1, :]
    y2 = b2 - l21[:, None] * b1  # forward: L y = b
    X = np.empty(B.shape)
    if n == 2:
        x2 = y2 / d2[:, None]
    else:
        l31 = A[:, 2, 0] / d1
        l32 = (A[:, 2, 1] - l31 * A[:, 1, 0]) / d2
        d3 = A[:, 2, 2] - l31 * A[:, 2, 0] - l32 * l32 * d2
        y3 = B[:, 2, :] - l31[:, None] * b1 - l32[:, None] * y2
        x3 = y3 / d3[:, None]  # back: D Lᵀ x = y
        X[:, 2, :] = x3
        x2 = y2 / d2[:, None] - l32[:, None] * x3
    X[:, 1, :] = x2
    x1 = b1 / d1[:, None] - l21[:, None] * x2
    if n == 3:
        x1 = x1 - l31[:, None] * X[:, 2, :]
    X[:, 0, :] = x1
    return X


def _rmul(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """(N, i, j) @ (j, k) as one 2-D product (BLAS) instead of N tiny ones."""
    N, i, j = A.shape
    return (np.ascontiguousarray(A).reshape(N * i, j) @ B).reshape(N, i, B.shape[1])



def _as_index(idx: np.ndarray):
    """A slice when the indices are contiguous (views instead of copies), else the array."""
    idx = np.asarray(idx)
    if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return slice(int(idx[0]), int(idx[0]) + len(idx))
    return idx


def _singular_spd(A: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """(N,) True where the symmetric (N, n, n) A is not safely positive definite.

    For n = 2, 3 the test is ``det(A) > rcond · s^n`` with ``s = max(tr A, scale)``, cheap
    closed forms (det ≤ λ_min λ_max^(n-1), so this bounds λ_min/λ_max from below); otherwise the
    eigenvalues.
    """
    n = A.shape[-1]
    if n == 2:
        det = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
    elif n == 3:
        det = (A[:, 0, 0] * (A[:, 1, 1] * A[:, 2, 2] - A[:, 1, 2] * A[:, 2, 1])
               - A[:, 0, 1] * (A[:, 1, 0] * A[:, 2, 2] - A[:, 1, 2] * A[:, 2, 0])
               + A[:, 0, 2] * (A[:, 1, 0] * A[:, 2, 1] - A[:, 1, 1] * A[:, 2, 0]))
    else:
        ev = np.linalg.eigvalsh(A)
        return ~(ev[:, 0] > HPP_RCOND * np.maximum(ev[:, -1], scale))
    s = np.maximum(np.trace(A, axis1=1, axis2=2), scale)
    return ~((det > HPP_RCOND * s ** n) & (np.diagonal(A, axis1=1, axis2=2).min(axis=1) > 0))
