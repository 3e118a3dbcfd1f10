"""The gains (IJRR 2016): G_v and G_ω from the CoM's velocity step (Eq. 7/17, Eq. 32), the
momentum gains (Eqs. 11–13), and the whole chain from the inertia in the independent coordinates
(Eq. 19, Eq. 22). No I/O, no MuJoCo: arrays in, frozen dataclasses of arrays out.

Every function is batched over a leading axis of ``N`` configurations. Shapes use ``nθ`` for the
number of independent velocity coordinates (passive + actuated), ``k`` for the number of balancing
directions (actuated joints and virtual joints, Eq. 21) and ``na`` for the number of actuated
coordinates.

Conventions (design document §2): planar and line contact give scalar gains with
``G_v = x̂·Δċ`` and ``G_ω = n·(c × Δċ)/|c|²`` (Eq. 7/17); spatial point contact gives
``G_v = [e1·Δċ, e2·Δċ]`` (horizontal world components) and ``G_ω = c × Δċ/|c|²`` (Eq. 32).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from velgain_cli.gainmath.frame import Frame, _along
from velgain_cli.gainmath.passive import passive_response
from velgain_cli.status import OK, REL_TOL, SINGULAR_HPP, ZERO_C, ZERO_INERTIA


@dataclass(frozen=True, eq=False)
class GainResult:
    """Gains at N configurations for k balancing directions.

    Attributes:
        dtheta: (N, nθ, k) velocity step of every independent coordinate per unit step of each
            balancing direction (Eq. 19 for the passive part).
        dc: (N, 3, k) step of the CoM velocity relative to the contact point [m/rad].
        c: (N, 3) CoM relative to the contact point [m].
        G_v: (N, k) planar/line [m]; (N, k, 2) spatial.
        G_omega: (N, k) planar/line [-]; (N, k, 3) spatial.
        inertia: (N, k) effective inertia ``sᵀ(H_aa − H_ap H_pp⁻¹ H_pa)s`` seen by each
            direction: the impulse per unit velocity step (generalises Eq. 13).
        G_m: like G_v: linear momentum gain ``m G_v / inertia`` (Eq. 11).
        G_o: like G_omega: angular momentum gain ``m |c|² G_ω / inertia`` (Eq. 12).
        status: (N,) reason bits (:mod:`velgain_cli.status`); NaN where undefined.
    """

    dtheta: np.ndarray
    dc: np.ndarray
    c: np.ndarray
    G_v: np.ndarray
    G_omega: np.ndarray
    inertia: np.ndarray
    G_m: np.ndarray
    G_o: np.ndarray
    status: np.ndarray


def com_step(J: np.ndarray, dtheta: np.ndarray) -> np.ndarray:
    """Δċ = J Δθ̇ (Eq. 22) for (N, 3, nθ) J: one stacked product (Δθ̇'s actuated rows hold S).
    From the augmented inertia matrix (Eqs. 9–10, 23–24), J is the fictitious slides' rows H0
    divided by the mass: ι0 = H0 Δθ̇ = m Δċ_o."""
    return J @ dtheta


#: c is a difference of positions, rounded to about this many units in the last place of the
#: positions it is formed from (:func:`unresolved_c`)
C_ROUNDING = 2.0 * float(np.finfo(float).eps)
#: G_ω is reported where c's rounding moves it by at most this share of itself, or this much
G_OMEGA_REL, G_OMEGA_ABS = 1e-6, 1e-9
#: only points with |c| below this share of the length scale can fail that (module docstring
#: of :func:`unresolved_c`)
C_SCREEN = 0.1


def velocity_gains(
    c: np.ndarray, dc: np.ndarray, frame: Frame, length: np.ndarray | None = None,
    place: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """G_v and G_ω from c and Δċ (Eq. 7/17, Eq. 32).

    Args:
        c: (N, 3) CoM relative to the contact point [m] (already relative, see Frame.relative).
        dc: (N, 3, k) CoM velocity steps [m/rad].
        length: (N,) the robot's length scale [m] (:func:`length_scale`): |c| at or below
            :data:`REL_TOL` times it counts as zero; None: only |c| = 0 does.
        place: (N,) the size of the world positions c was formed from [m] (the CoM's and the
            contact's), for :func:`unresolved_c`; None: 0.

    Returns:
        G_v, G_omega (NaN where |c| = 0, or too small for G_ω to be formed:
        :func:`unresolved_c`), zero-|c| mask (N,).
    """
    tol = 0.0 if length is None else REL_TOL * np.asarray(length)
    if frame.scalar:  # in-plane coordinates: (x̂, up, n) is right-handed
        cx, cy = c @ frame.xhat, c @ frame.up
        c2 = cx * cx + cy * cy
        zero = ~(np.sqrt(c2) > tol)
        inv = np.where(zero, np.nan, 1.0 / np.where(zero, 1.0, c2))
        G_v = _along(frame.xhat, dc)
        dy = _along(frame.up, dc)
        G_w = (cx[:, None] * dy - cy[:, None] * G_v) * inv[:, None]
        return G_v, G_w, _unresolved(c2, dc, G_w, zero, length, place)
    c0, c1, c2_ = c[:, 0], c[:, 1], c[:, 2]
    c2 = c0 * c0 + c1 * c1 + c2_ * c2_
    zero = ~(np.sqrt(c2) > tol)
    inv = np.where(zero, np.nan, 1.0 / np.where(zero, 1.0, c2))
    N, k = dc.shape[0], dc.shape[2]
    if k > 8:
        G_v = np.stack([_along(frame.xhat, dc), _along(frame.e2, dc)], axis=-1)
        d0, d1, d2 = dc[:, 0, :], dc[:, 1, :], dc[:, 2, :]
        x, y, z = (c[:, i, None] * inv[:, None] for i in range(3))
        G_w = np.stack([y * d2 - z * d1, z * d0 - x * d2, x * d1 - y * d0], axis=-1)  # c × Δċ/|c|²
        return G_v, G_w, _unresolved(c2, dc, G_w, zero, length, place)
    # direction by direction on (N,) columns (no 2- and 3-long inner loops)
    G_v, G_w = np.empty((N, k, 2)), np.empty((N, k, 3))
    x, y, z = c0 * inv, c1 * inv, c2_ * inv
    for j in range(k):
        d = dc[:, :, j]
        G_v[:, j, 0] = _along(frame.xhat, d)
        G_v[:, j, 1] = _along(frame.e2, d)
        d0, d1, d2 = d[:, 0], d[:, 1], d[:, 2]
        G_w[:, j, 0] = y * d2 - z * d1  # c × Δċ/|c|²
        G_w[:, j, 1] = z * d0 - x * d2
        G_w[:, j, 2] = x * d1 - y * d0
    return G_v, G_w, _unresolved(c2, dc, G_w, zero, length, place)


def unresolved_c(c2: np.ndarray, dc: np.ndarray, G_w: np.ndarray, scale: np.ndarray
                 ) -> np.ndarray:
    """(n,) True where the CoM lies too close to the contact for G_ω = c × Δċ/|c|² to be formed
    from the rounded c: c, a difference of positions of size about ``scale`` (n,) [m], is off
    by up to δ = :data:`C_ROUNDING` · (scale + |c|), which moves G_ω by up to δ |Δċ_j|/|c|²
    — more than :data:`G_OMEGA_REL` of |G_ω| (or :data:`G_OMEGA_ABS`) in some direction j.
    Near |c| = 0 with Δċ along c, c's smallest component decides G_ω and is lost first: a
    pendulum whose CoM passes through the contact had G_ω 70 % off at |c| = 7.5e-9 m while
    the 1e-10 rule still passed it. Beyond |c| = :data:`C_SCREEN` times the length scale
    the bound is below 1e-12 |Δċ|/ℓ, so only nearer points are tested (:func:`_unresolved`).

    Args:
        c2: (n,) |c|² [m²]; dc: (n, 3, k) the CoM velocity steps [m/rad]; G_w: (n, k) or
            (n, k, 3) G_ω.
    """
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        delta = C_ROUNDING * (scale + np.sqrt(c2))
        err = (delta / c2)[:, None] * np.sqrt(np.einsum("nik,nik->nk", dc, dc))
        size = np.abs(G_w) if G_w.ndim == 2 else np.sqrt(np.einsum("nkj,nkj->nk", G_w, G_w))
        ok = err <= np.maximum(G_OMEGA_REL * size, G_OMEGA_ABS)
    return ~ok.all(axis=1)


def _unresolved(c2, dc, G_w, zero, length, place) -> np.ndarray:
    """``zero`` or'd with :func:`unresolved_c` at the points with |c| below :data:`C_SCREEN`
    times the length scale (the others cannot fail it), G_ω made NaN there."""
    scale = np.zeros_like(c2) if length is None else np.broadcast_to(length, c2.shape)
    if place is not None:
        scale = scale + place
    near = np.flatnonzero(~zero & (c2 < (C_SCREEN * scale) ** 2))
    if len(near) == 0:
        return zero
    bad = near[unresolved_c(c2[near], dc[near], G_w[near], scale[near])]
    if len(bad) == 0:
        return zero
    G_w[bad] = np.nan
    zero = zero.copy()
    zero[bad] = True
    return zero


def gains(
    H: np.ndarray,
    Jrel: np.ndarray,
    c: np.ndarray,
    passive: np.ndarray,
    actuated: np.ndarray,
    S: np.ndarray,
    frame: Frame,
    mass: float,
) -> GainResult:
    """All velocity and momentum gains by the CoM-Jacobian route (Eq. 19, Eq. 22, Eq. 17/32).

    Args:
        H: (N, nθ, nθ) inertia in the independent coordinates [kg m²].
        Jrel: (N, 3, nθ) velocity of the CoM relative to the contact point per unit θ̇
            (``J G`` minus the contact point's rate) [m].
        c: (N, 3) CoM relative to the contact point [m].
        passive, actuated: index arrays into nθ.
        S: (na, k) balancing directions.
        frame: analysis frame.
        mass: total mass [kg].
    """
    dth, inertia, bad, flat = passive_response(H, passive, actuated, S)
    dc = Jrel @ dth
    Hpp = H[:, passive[:, None], passive[None, :]]
    return finish(dth, dc, c, inertia, bad, frame, mass, length=length_scale(Hpp, mass),
                  flat=flat)


def length_scale(H_pp: np.ndarray, mass: float) -> np.ndarray:
    """ℓ = sqrt(tr H_pp / m) [m] (N,): the frozen robot's radius of gyration about the contact,
    the scale that |c| and the CoM height are compared with (≥ |c| for a planar contact).

    Args:
        H_pp: (N, np, np) inertia of the passive freedoms [kg m²].
    """
    tr = np.trace(H_pp, axis1=1, axis2=2)
    return np.sqrt(np.maximum(tr, 0.0) / mass)


def finish(dth, dc, c, inertia, bad, frame: Frame, mass: float,
           momentum: bool = True, length: np.ndarray | None = None,
           flat: np.ndarray | None = None, place: np.ndarray | None = None) -> GainResult:
    """Gains from already computed velocity steps (shared by the three calculation methods).

    ``momentum=False`` skips G_m and G_o (left as empty arrays) when nobody asked for them.
    ``length`` (N,) is the scale |c| is compared with (:func:`length_scale`); ``flat`` (N, k)
    marks directions without effective inertia (:func:`passive_response`): their G_m, G_o are
    NaN and the point's status gets :data:`ZERO_INERTIA`. ``place`` (N,) the size of the world
    positions c was formed from [m] (:func:`velocity_gains`).
    """
    c = frame.relative(c)
    G_v, G_w, zero = velocity_gains(c, dc, frame, length, place)
    c2 = np.einsum("ni,ni->n", c, c)
    if not momentum:
        G_m = G_o = np.empty((0,))
    elif frame.scalar:
        G_m = mass * G_v / inertia
        G_o = mass * c2[:, None] * G_w / inertia
    else:
        f = mass / inertia
        G_m = G_v * f[..., None]
        G_o = G_w * (f * c2[:, None])[..., None]
    status = np.where(zero, ZERO_C, OK) | np.where(bad, SINGULAR_HPP, OK)
    if flat is not None:
        status |= np.where(flat.any(axis=1), ZERO_INERTIA, OK)
    return GainResult(dth, dc, c, G_v, G_w, inertia, G_m, G_o, status.astype(np.uint8))

