"""One chunk of configurations, by any of the paper's three methods: the mapping, the dynamics,
Eq. 19 and the gains (:func:`_dynamics`, then the pure :func:`_math`), and the named result
arrays of an evaluation (:func:`fields`).

* ``"augmented"`` (default for many points): batched; H and the fictitious slides' rows
  ``H0 = m J`` from :class:`~velgain_cli.dynamics.BatchDynamics`, Δċ = H0 Δθ̇/m (Eqs. 9, 23–24).
* ``"jacobian"``: per point; ``mj_fullM`` and ``mj_jacSubtreeCom``, Δċ = J Δq̇ (Eq. 22).
* ``"direct"``: per point; ``mj_fullM``, then the CoM velocity of Δq̇ from MuJoCo's
  ``mj_subtreeVel`` — the paper's ``cmpv`` (Eq. 20).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from velgain_cli import gainmath as gm
from velgain_cli.arguments import qpos_array
from velgain_cli.dynamics import rows
from velgain_cli.dynamics.batch import ThetaParts
from velgain_cli.evaluate.spatial_min import g_min_spatial
from velgain_cli.mapping import MapResult
from velgain_cli.model import qpos_labels
from velgain_cli.names import PER_DIRECTION, field_key
from velgain_cli.problem import Problem

METHODS = ("augmented", "jacobian", "direct")
CHUNK = 16384  #: the largest chunk of points evaluated together


@dataclass(frozen=True, eq=False)
class Evaluation:
    """Gains of a problem at N configurations.

    Attributes:
        names: balancing directions (actuated joints, then virtual joints).
        qpos: (N, nq) configurations.
        com: (N, 3) world CoM [m].
        result: the :class:`~velgain_cli.gainmath.GainResult`.
        H_pp: (N, np, np) inertia of the passive freedoms (the locked robot about the contact).
        T_c: (N,) toppling time constant sqrt(H_pp/(m g h)) (planar/line) [s], else None; h is
            the CoM height above the contact (above the centre of curvature of a rolling foot),
            NaN where h ≤ 0.
        Y1, Y2: (N, k) Eq. 46 parameters h/(H_pp G_v), −1/(m g G_v) (planar/line), else None.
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


def _chunk(problem: Problem, qpos: np.ndarray, method: str, steps: bool = True) -> Evaluation:
    return _math(problem, method, *_dynamics(problem, qpos, method), steps=steps)


def _dynamics(problem: Problem, qpos: np.ndarray, method: str
              ) -> tuple[MapResult, np.ndarray | rows.Gathered | ThetaParts, np.ndarray,
                         np.ndarray]:
    """The MuJoCo part of a chunk: the mapping, then H_θ = GᵀHG, the CoM, and J_θ — the slides'
    rows H0 G = m J G (augmented) or the CoM Jacobian J G (per point).

    The augmented path with a velocity map G never forms the chunk's dense H: H G comes batch
    by batch from the multi-copy model
    (:meth:`~velgain_cli.dynamics.BatchDynamics.compute_theta`); a selection of dofs (no G)
    takes the dense blocks and picks from them.
    """
    mr = problem.mapping.apply(qpos)
    if method == "augmented":
        bd = problem.batch_dynamics
        if mr.G_given is not None or mr.dense is not None:
            mp = problem.mapping
            if rows.usable(bd, mr, mp.passive, problem.S):
                # the numpy part (rows.finish) is left to _math: a pipelined run does it in
                # the thread that is not waiting for MuJoCo
                return mr, rows.gather(bd, mr, mp.passive), np.empty((0, 3)), np.empty((0, 3, 0))
            assert mr.G is not None
            # the products (finish_theta) are _math's, as rows.finish
            return mr, bd.gather_theta(mr.qpos, mr.G), np.empty((0, 3)), np.empty((0, 3, 0))
        H, com, H0 = bd.compute(mr.qpos)
        Hth, com, Jth = _theta(problem, mr, H, com, H0)
        return mr, Hth, com, Jth
    pd = problem.point_dynamics
    N, nr = mr.qpos.shape[0], len(pd.dofs)
    H = np.empty((N, nr, nr))
    com = np.empty((N, 3))
    J = np.empty((N, 3, nr))
    pd.compute_many(mr.qpos, H, com, J)
    Hth, com, Jth = _theta(problem, mr, H, com, J)
    return mr, Hth, com, Jth


def _theta(problem: Problem, mr: MapResult, H, com, J) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    Hth, Jth = problem.mapping.theta(mr, H, J)
    return Hth, com, Jth


def _math(problem: Problem, method: str, mr, Hth, com, Jth, need=PER_DIRECTION,
          steps: bool = True) -> Evaluation:
    """The pure part of a chunk: Eq. 19, the CoM step by the chosen method, the gains.

    ``Hth``, ``Jth``: H_θ and J_θ of :func:`_dynamics`. ``need`` names the per-direction gains
    wanted; G_m/G_o and T_c/Y1/Y2 are skipped otherwise, and so are G_min where neither G_v
    nor G_min is wanted and G_min_omega where neither G_omega nor G_min is. ``steps=False``
    leaves the result's Δθ̇ and Δċ empty (what a map or table keeps), which spares H_θ's passive
    rows (one joint per direction) the (N, nθ, k) array of Δθ̇: with every joint of a
    humanoid balancing, Δċ = J_a S + J_p Δθ̇_p from the passive rows alone.
    """
    mp, frame, mass = problem.mapping, problem.frame, problem.mass
    momentum = "G_m" in need or "G_o" in need
    params = frame.scalar and ("Y1" in need or "Y2" in need)
    if isinstance(Hth, rows.Gathered):
        Hth, com, Jth = rows.finish(Hth)
    elif isinstance(Hth, ThetaParts):
        Hth, com, Jth = problem.batch_dynamics.finish_theta(Hth)
    reduced = isinstance(Hth, gm.PassiveRows)  # H_θ's passive rows only (dynamics.rows)
    if reduced and method == "augmented":
        return _math_rows(problem, mr, Hth, com, Jth, need, steps)
    respond = gm.passive_response_rows if reduced else gm.passive_response
    dth, inertia, bad, flat = respond(Hth, mp.passive, mp.actuated, problem.S,
                                      momentum or params)
    if reduced:
        dth = gm.steps_from_passive(dth, Hth.shape[1], mp.passive, mp.actuated, problem.S)
    if method in ("augmented", "jacobian"):
        # Δċ relative to the contact point: (J − P) Δθ̇ in one product, J = H0/m where Jth holds
        # the slides' rows H0 = m J (augmented, Eq. 24), P the contact point's own rate
        J = Jth / mass if method == "augmented" else Jth
        if mr.contact_rate is not None:
            J = J - mr.contact_rate
        dc = _com_step(J, dth, mp.passive, mp.actuated, problem.S)
    else:
        dc = _direct_com_step(problem, mr, dth)
        dc[bad] = np.nan
        if mr.contact_rate is not None:
            dc = dc - mr.contact_rate @ dth
    c = com - mr.contact
    Hpp = Hth.rows[:, :, mp.passive] if reduced else \
        Hth[:, mp.passive[:, None], mp.passive[None, :]]
    length = gm.length_scale(Hpp, mass)
    res = gm.finish(dth, dc, c, inertia, bad, frame, mass, momentum=momentum, length=length,
                    flat=flat, place=_place(com, mr.contact))
    return _finish_math(problem, mr, com, res, dc, dth[:, mp.passive[0], :], Hpp, length,
                        params, need, steps)


def _finish_math(problem: Problem, mr, com, res: gm.GainResult, dc, dphi, Hpp, length,
                 params: bool, need, steps: bool) -> Evaluation:
    """The end of :func:`_math` and :func:`_math_rows`: Eq. 46's frozen model (``dphi`` the
    passive step Δφ̇, (N, k)), the mapping's status bits, the steps dropped unless ``steps``,
    then :func:`_extras`."""
    h = G = None
    if params:  # the frozen robot's first-order model (Eq. 46)
        mp = problem.mapping
        rate = dvp = None
        if mr.contact_rate is not None:
            rate = mr.contact_rate[:, :, mp.passive[0]]
            # the contact point's step: the passive coordinate's and the directions' own (a
            # balancing joint between the passive coordinate and a rolling foot turns the foot)
            rx = np.einsum("i,nij->nj", problem.frame.xhat, mr.contact_rate)  # (N, nθ)
            dvp = rx[:, mp.passive[0], None] * dphi + rx[:, mp.actuated] @ problem.S
        h, G = gm.frozen_linearisation(res.c, dc, dphi, Hpp[:, 0, 0], problem.frame,
                                       problem.mass, rate, dvp)
    elif problem.frame.scalar:  # the height alone: whether the frozen robot topples (LOW_COM)
        rate = None if mr.contact_rate is None else mr.contact_rate[:, :, problem.mapping.passive[0]]
        h = gm.toppling_height(res.c, Hpp[:, 0, 0], problem.frame, problem.mass, rate)
    res, h, G = _mapping_status(mr, res, h, G)
    if not steps:
        res = dataclasses.replace(res, dtheta=np.empty((0,)), dc=np.empty((0,)))
    return _extras(problem, mr.qpos, com, res, Hpp, params=params, h=h, G=G, length=length,
                   need=need)


def _math_rows(problem: Problem, mr, Hr: gm.PassiveRows, com, Jth, need, steps: bool
               ) -> Evaluation:
    """:func:`_math` of the augmented method from H_θ's passive rows (:mod:`dynamics.rows`):
    Δθ̇'s passive rows from Eq. 19 and Δċ = (J_a S + J_p Δθ̇_p)/m − P Δθ̇ (Eq. 24), the whole
    Δθ̇ formed only for ``steps``."""
    mp, frame, mass, S = problem.mapping, problem.frame, problem.mass, problem.S
    momentum = "G_m" in need or "G_o" in need
    params = frame.scalar and ("Y1" in need or "Y2" in need)
    J = np.divide(Jth, mass)  # a new array (Jth may be a view of the gathered block)
    if mr.contact_rate is not None:
        J -= mr.contact_rate
    c = com - mr.contact
    Hpp = Hr.rows[:, :, mp.passive]
    length = gm.length_scale(Hpp, mass)
    if not (steps or momentum or params):  # Δċ alone: no Δθ̇, no inertias
        dc, bad = gm.com_step_rows(Hr, J, mp.passive, mp.actuated, S)
        N, k = dc.shape[0], dc.shape[2]
        res = gm.finish(np.empty((0,)), dc, c, np.full((N, k), np.nan), bad, frame, mass,
                        momentum=False, length=length, place=_place(com, mr.contact))
        return _finish_math(problem, mr, com, res, dc, None, Hpp, length, False, need, False)
    dth_p, inertia, bad, flat = gm.passive_response_rows(Hr, mp.passive, mp.actuated, S,
                                                         momentum or params)
    N, k = J.shape[0], S.shape[1]
    Ja = np.ascontiguousarray(J[:, :, mp.actuated])
    dc = (Ja.reshape(N * 3, -1) @ S).reshape(N, 3, k)
    for i, p in enumerate(mp.passive):
        dc += J[:, :, p, None] * dth_p[:, None, i, :]
    dth = gm.steps_from_passive(dth_p, Hr.shape[1], mp.passive, mp.actuated, S) if steps \
        else np.empty((0,))
    res = gm.finish(dth, dc, c, inertia, bad, frame, mass, momentum=momentum, length=length,
                    flat=flat, place=_place(com, mr.contact))
    return _finish_math(problem, mr, com, res, dc, dth_p[:, 0, :], Hpp, length, params, need,
                        steps)


def _place(com: np.ndarray, contact: np.ndarray) -> np.ndarray:
    """(N,) the size of the world positions c = com − contact is formed from [m] (the scale of
    its rounding: :func:`~velgain_cli.gainmath.unresolved_c`)."""
    return np.maximum(np.abs(com).max(axis=1), np.abs(np.broadcast_to(contact, com.shape)).max(axis=1))


def _mapping_status(mr, res: gm.GainResult, h, G):
    """The mapping's own status bits (e.g. a curvature step at the contact) added to the
    result's, the gains NaN where they are set."""
    if mr.status is None or not mr.status.any():
        return res, h, G
    st = res.status | mr.status
    undefined = mr.status != 0
    for f in ("G_v", "G_omega", "G_m", "G_o"):
        a = getattr(res, f)
        if a.size:
            a[undefined] = np.nan
    if h is not None and G is not None:
        h[undefined] = np.nan
        G[undefined] = np.nan
    return dataclasses.replace(res, status=st.astype(np.uint8)), h, G


def _com_step(J: np.ndarray, dth: np.ndarray, passive: np.ndarray, actuated: np.ndarray,
              S: np.ndarray) -> np.ndarray:
    """Δċ = J Δθ̇ (Eq. 22): for many directions as J_a S + Σ_p J_p Δθ̇_p (one 2-D product and
    a few (N, 3, k) terms; Δθ̇'s actuated rows are S), else one stacked product."""
    k = dth.shape[2]
    if k <= 8 or len(passive) > 3:
        return gm.com_step(J, dth)
    N = J.shape[0]
    Ja = np.ascontiguousarray(J[:, :, actuated])
    dc = (Ja.reshape(N * 3, -1) @ S).reshape(N, 3, k)
    for p in passive:
        dc += J[:, :, p, None] * dth[:, None, p, :]
    return dc


def _direct_com_step(problem: Problem, mr, dth: np.ndarray) -> np.ndarray:
    """Δċ from MuJoCo's CoM velocity of the joint-velocity step (``cmpv``, Eq. 20)."""
    pd, mp = problem.point_dynamics, problem.mapping
    N, k = dth.shape[0], dth.shape[2]
    dc = np.empty((N, 3, k))
    full = np.zeros(problem.model.nv)
    for i in range(N):
        for j in range(k):
            full[:] = 0
            full[pd.dofs] = mp.lift(mr, i, np.nan_to_num(dth[i, :, j]), len(pd.dofs))
            dc[i, :, j] = pd.com_velocity(mr.qpos[i], full)
    return dc


def _extras(problem: Problem, q, com, res: gm.GainResult, Hpp, params: bool = True,
            h: np.ndarray | None = None, G: np.ndarray | None = None,
            length: np.ndarray | None = None, need=PER_DIRECTION) -> Evaluation:
    frame = problem.frame
    na = len(problem.actuated_names)
    norm, w = problem.spec.metric.norm, problem.weights
    T_c = Y1 = Y2 = best = best_s = best_gv = gmin = gmin_w = None
    if frame.scalar:
        if params and h is not None and G is not None and length is not None:  # Eq. 46
            T_c, low = gm.toppling_time(Hpp[:, 0, 0], problem.mass, problem.g, h, length)
            Y1, Y2, zero = gm.balance_parameters(G, Hpp[:, 0, 0], h, res.inertia,
                                                 problem.mass, problem.g)
            T_c[(res.status & gm.SINGULAR_HPP) != 0] = np.nan
            st = res.status | np.where(low & np.isfinite(h), gm.LOW_COM, gm.OK) \
                | np.where(zero.any(axis=1), gm.ZERO_GV, gm.OK)
            res = dataclasses.replace(res, status=st.astype(np.uint8))
        elif h is not None and length is not None:  # a point's status whatever gains it asked
            low = ~(h > gm.REL_TOL * length) & np.isfinite(h)
            res = dataclasses.replace(res, status=(res.status | np.where(
                low, gm.LOW_COM, gm.OK)).astype(np.uint8))
        if na >= 2:
            best, best_s = gm.best_combination(res.G_omega[:, :na], w, norm)
            best_gv = np.einsum("ni,ni->n", res.G_v[:, :na], best_s)
    else:
        gmin, gmin_w = g_min_spatial(res, na, w, "G_v" in need or "G_min" in need,
                                      "G_omega" in need or "G_min" in need)
    return Evaluation(problem.direction_names, q, com, res, Hpp, T_c, Y1, Y2, best, best_s,
                      best_gv, gmin, gmin_w)


def point_fields(problem: Problem, qpos: np.ndarray, need: tuple[str, ...],
                 method: str = "jacobian") -> dict[str, np.ndarray]:
    """The named result arrays (:func:`fields`) of the configurations ``qpos`` (N, nq) evaluated
    in one chunk: what a writer needs to know the results' keys, shapes and types."""
    return fields(problem, _math(problem, method, *_dynamics(problem, qpos, method), need=need,
                                 steps=False), need)


def checked_qpos(problem: Problem, qpos: object, keyword: str = "qpos",
                 many: bool = True) -> np.ndarray:
    """``qpos`` of an entry point checked against the model: (N, nq) (or (nq,) for one) when
    ``many``, else (nq,); real, finite numbers. One error names the argument and the expected
    shape (:func:`~velgain_cli.arguments.qpos_array`)."""
    m = problem.model
    return qpos_array(qpos, m.nq, keyword, many, labels=lambda: qpos_labels(m))


def one_sided(problem: Problem, qpos: np.ndarray) -> tuple[Evaluation, Evaluation]:
    """Gains from either side of a curvature step at the contact (Fig. 2): the contact at the
    left and at the right end of the step, each with its own curvature."""
    qpos = checked_qpos(problem, qpos)
    left, right = (_unstep(dataclasses.replace(problem, mapping=problem.mapping.with_side(s)),
                           np.atleast_2d(qpos)) for s in ("left", "right"))
    return left, right


def _unstep(problem: Problem, qpos: np.ndarray) -> Evaluation:
    """Evaluate ignoring the mapping's curvature-step flag (for the one-sided values)."""
    mr, H, com, J = _dynamics(problem, qpos, "jacobian")
    mr = dataclasses.replace(mr, status=None)
    return _math(problem, "jacobian", mr, H, com, J)


def undefined_gain(problem: Problem, gain: str) -> str:
    """Why a map of ``problem`` has no field of ``gain`` at all ("" when it has one): Y1 and Y2
    (Eq. 46) exist for a planar robot or a line contact only, the best combination for two or
    more balancing joints of one (see :func:`fields`)."""
    na = len(problem.actuated_names)
    if gain in ("Y1", "Y2") and not problem.frame.scalar:
        return (f"{gain} (IJRR Eq. 46) is defined for a planar robot or a line contact only; "
                "this robot is spatial")
    if gain == "combination" and not (problem.frame.scalar and na >= 2):
        why = "this robot is spatial" if not problem.frame.scalar else \
            f"this spec has {na} balancing joint ({', '.join(problem.actuated_names)})"
        return ("the best combination mixes two or more balancing joints of a planar robot or a "
                f"line contact; {why}")
    return ""


def fields(problem: Problem, ev: Evaluation, gains_wanted=PER_DIRECTION) -> dict:
    """Named result arrays: ``(direction, gain)`` per balancing direction (the gains of
    ``gains_wanted`` in :data:`PER_DIRECTION`), plus ``("best", G_omega)`` (with G_v and the
    ``combination`` when wanted),
    ``("G_min", norm)``, ``("G_min_omega", norm)``, ``("T_c", "")`` and ``("status", "")``."""
    r = ev.result
    out: dict[tuple[str, str], np.ndarray] = {}
    for k, name in enumerate(ev.names):
        key = field_key(name)  # a joint named 'best' or 'status' must not collide
        for g in (g for g in gains_wanted if g in PER_DIRECTION):
            if g in ("Y1", "Y2"):
                a = getattr(ev, g)
                if a is None:
                    continue
                out[(key, g)] = a[:, k]
            else:
                out[(key, g)] = getattr(r, g)[:, k]
    if ev.best is not None:  # the best combination: its G_omega, and on request its G_v and s
        out[("best", "G_omega")] = ev.best
        if "G_v" in gains_wanted and ev.best_G_v is not None:
            out[("best", "G_v")] = ev.best_G_v
        if "combination" in gains_wanted and ev.best_s is not None:
            out[("best", "combination")] = ev.best_s
    for grp, of in (("G_min", "G_v"), ("G_min_omega", "G_omega")):
        d = getattr(ev, grp)
        if d is not None and (of in gains_wanted or "G_min" in gains_wanted):  # as _math
            for k, v in d.items():
                out[(grp, k)] = v
    if ev.T_c is not None:
        out[("T_c", "")] = ev.T_c
    base = problem.mapping.base_qpos(ev.qpos)
    if base is not None:  # the base pose the mapping chose (level / balanced)
        out[("base_pose", "")] = np.ascontiguousarray(base)
    out[("status", "")] = r.status
    return out
