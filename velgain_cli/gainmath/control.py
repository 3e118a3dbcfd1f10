"""Balance-control parameters (Eq. 46, Fig. 12) and the gyroscopic acceleration gains (Sec. 8,
Eq. 47): the frozen robot's linearisation ``L̈ = L/T_c² − m g G_v q̇_a``, the toppling time T_c,
Y1 and Y2. Pure numpy.
"""

from __future__ import annotations

import numpy as np

from velgain_cli.gainmath.core import velocity_gains
from velgain_cli.gainmath.frame import Frame, _along
from velgain_cli.status import REL_TOL


def frozen_linearisation(
    c: np.ndarray, dc: np.ndarray, dphi: np.ndarray, H_pp: np.ndarray, frame: Frame,
    mass: float, rate: np.ndarray | None = None, dvp: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The frozen robot's first-order model ``L̈ = (m g h/H_pp) L − m g G q̇`` (Eq. 46).

    L is the angular momentum about the (current) contact point, q̇ a balancing direction's
    velocity with every other joint frozen. The passive coordinate φ turns the frozen robot
    about the contact (a sharp point, the edge, or a rolling foot's material contact point), so
    relative to the contact point the CoM moves at ``n × c − rate`` per unit φ̇, whose horizontal
    component is ``−(c_z + r)`` with ``r = x̂·rate``. With ``L̇ = −m g c_x`` (exact for a
    fixed contact) this gives ``h = c_z`` and ``G = G_v``, exactly, at any configuration.

    A rolling foot's contact moves (``r = −ρ``, the radius of curvature, combined with the
    ground's): ``L̇ = −m g c_x − m (v_P × v_c)·n``, and with ``φ̈ = −m g c_x/H_pp`` off
    balance the second term is first order too. With ``κ = m r c_x / H_pp``::

        h = c_z + r + 2 κ c_x,      G = G_v − κ Δċ_z − (m c_x²/H_pp) Δv_P

    where Δv_P is the contact point's (horizontal) velocity step: ``r Δφ̇_f``, Δφ̇_f the foot's
    own rotation step. Where the passive coordinate is the foot's rotation (a foot-rooted
    model) Δφ̇_f = Δφ̇ and ``G = G_v − κ (Δċ_z + c_x Δφ̇)``; where a balancing joint lies between
    the passive coordinate and the foot (a base-rooted model: the hip of a hopper on a rolling
    foot) it also turns the foot, and Δv_P counts that. At balance (c_x = 0) this is
    ``h = c_z − ρ``, the CoM height above the centre of curvature, and ``G = G_v``: Eq. 46 as
    printed.

    Args:
        c: (N, 3) CoM relative to the contact point [m].
        dc: (N, 3, k) CoM velocity steps relative to the contact point [m/rad].
        dphi: (N, k) the passive velocity step Δφ̇ per unit balancing velocity (Eq. 19).
        H_pp: (N,) the frozen robot's inertia about the contact [kg m²].
        rate: (N, 3) the contact point's velocity per unit φ̇ [m], or None (fixed contact).
        dvp: (N, k) x̂·Δv_P, the contact point's velocity step per unit balancing velocity [m]
            (the passive step's and the direction's own); None: ``r Δφ̇`` (only the passive
            coordinate moves the contact).

    Returns:
        h (N,) [m], G (N, k) [m].
    """
    h = toppling_height(c, H_pp, frame, mass, rate)
    G_v = _along(frame.xhat, dc)
    if rate is None:
        return h, G_v
    r = rate @ frame.xhat
    cx = c @ frame.xhat
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = mass * r * cx / H_pp
    if dvp is None:
        return h, G_v - kappa[:, None] * (_along(frame.up, dc) + cx[:, None] * dphi)
    with np.errstate(divide="ignore", invalid="ignore"):
        lever = mass * cx * cx / H_pp
    return h, G_v - kappa[:, None] * _along(frame.up, dc) - lever[:, None] * dvp


def toppling_height(c: np.ndarray, H_pp: np.ndarray, frame: Frame, mass: float,
                    rate: np.ndarray | None = None) -> np.ndarray:
    """h (N,) [m] of :func:`frozen_linearisation` alone (the CoM's height above the centre
    of rotation, first order off balance): what decides whether the frozen robot topples,
    where the Eq. 46 gains are not asked for."""
    cz = c @ frame.up
    if rate is None:
        return cz
    r = rate @ frame.xhat
    cx = c @ frame.xhat
    with np.errstate(divide="ignore", invalid="ignore"):
        return cz + r + 2.0 * (mass * r * cx / H_pp) * cx


def toppling_time(H_pp: np.ndarray, mass: float, g: float, h: np.ndarray,
                  length: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """T_c = sqrt(H_pp / (m g h)) [s]: the robot frozen into one rigid body (Eq. 46).

    ``L̈ = L/T_c² − m g G_v q̇_a`` (:func:`frozen_linearisation`). Only a CoM above the centre of
    rotation topples: where ``h ≤ REL_TOL·ℓ`` T_c is NaN (status :data:`LOW_COM`).

    Args:
        H_pp: (N,) inertia of the whole (locked) robot about the contact [kg m²].
        h: (N,) CoM height above the centre of rotation (:func:`frozen_linearisation`) [m].
        length: (N,) the length scale ℓ (:func:`length_scale`) [m].

    Returns:
        T_c (N,), the mask (N,) where it is undefined.
    """
    low = ~(h > REL_TOL * length)
    with np.errstate(divide="ignore", invalid="ignore"):
        T_c = np.sqrt(H_pp / (mass * g * np.where(low, 1.0, h)))
    return np.where(low, np.nan, T_c), low


def balance_parameters(
    G_v: np.ndarray, H_pp: np.ndarray, h: np.ndarray, inertia: np.ndarray, mass: float, g: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Y1 = h/(H_pp G_v) [1/(N m s²)·…], Y2 = −1/(m g G_v) [1/(N m)] (Eq. 46).

    From ``L̈ = (m g h/H_pp) L − m g G_v q̇_a`` (frozen joints, :func:`frozen_linearisation`):
    q̇_a = Y1 L + Y2 L̈. Where T_c is defined ``Y1 = 1/(m g T_c² G_v)``, the paper's form; Y1
    stays defined where the CoM is not above the contact (h ≤ 0). Undefined (NaN) where
    ``|G_v|`` is at most ``REL_TOL·sqrt(inertia/m)`` or the direction has no inertia (status
    :data:`ZERO_GV`).

    Args:
        G_v: (N, k) linear velocity gains, or G of :func:`frozen_linearisation` [m].
        H_pp: (N,) inertia of the locked robot about the contact [kg m²].
        h: (N,) CoM height above the centre of rotation [m].
        inertia: (N, k) effective inertia of each direction (NaN: none).

    Returns:
        Y1 (N, k), Y2 (N, k), the mask (N, k) where G_v counts as zero.
    """
    with np.errstate(invalid="ignore"):
        zero = ~(np.abs(G_v) > REL_TOL * np.sqrt(np.abs(inertia) / mass)) & np.isfinite(G_v)
    zero |= np.isnan(inertia) & np.isfinite(G_v)
    gv = np.where(zero, np.nan, G_v)
    Y1 = h[:, None] / (H_pp[:, None] * gv)
    Y2 = -1.0 / (mass * g * gv)
    return Y1, Y2, zero


def acceleration_gains(
    H: np.ndarray, dC: np.ndarray, J: np.ndarray, c: np.ndarray, frame: Frame,
    length: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gyroscopic acceleration gains (Sec. 8, Eq. 47, steps 3–4).

    Args:
        H: (N, n, n) inertia over the free coordinates.
        dC: (N, n, k) ``C(q̇) − C(q̇ + Δq̇)`` for each balancing direction's velocity step:
            the change of the velocity-dependent forces with every joint torque unchanged.
        J: (N, 3, n) CoM Jacobian (relative to the contact point).
        c: (N, 3) CoM relative to the contact point.
        length: (N,) the length scale |c| is compared with (:func:`length_scale`).

    Returns:
        Δq̈ (N, n, k), G_gv, G_gω (shaped like :func:`velocity_gains`' outputs) [1/s].
    """
    ddq = np.linalg.solve(H, dC)  # step 3: H Δq̈ = C(q̇) − C(q̇ + Δq̇)
    ddc = J @ ddq  # step 4: Δc̈ = J Δq̈
    G_gv, G_gw, _ = velocity_gains(frame.relative(c), ddc, frame, length)
    return ddq, G_gv, G_gw
