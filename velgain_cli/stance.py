"""The stance analysis of IJRR 2016 Sec. 7.2 on any legged robot: G_ω and G_v of the virtual
double pendulum (:mod:`velgain_cli.mappings.stance`) per configuration and torso height, the
best and worst configurations, the IMU-noise argument, and robots compared side by side.

Shipped presets (``models/stance/<robot>.yaml``) hold each example-robot-data quadruped's
supporting diagonal, IK seeds and raised-leg configurations.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from velgain_cli.arguments import arg, values_array
from velgain_cli.bind import bind, build_problem
from velgain_cli.errors import InputError, UnknownName, Unreachable
from velgain_cli.evaluate import evaluate
from velgain_cli.grid import Axis, GridArrays
from velgain_cli.mappings.stance import check_support
from velgain_cli.model import MODELS_DIR, joint_id, limit_warnings, load_model, resolve_model
from velgain_cli.outputs.h5 import write_h5 as write
from velgain_cli.problem import Problem, joint_value
from velgain_cli.spec import Contact, Spec
from velgain_cli.status import UNREACHABLE
from velgain_cli.values import parse_range

#: Default number of heights over the reachable range.
DEFAULT_HEIGHTS = 31
#: Torso tilt limit of the IMU-noise argument (Sec. 7.2) [deg].
TORSO_LIMIT_DEG = 30.0


def presets() -> dict[str, Path]:
    """Shipped stance presets: robot name → spec file."""

    d = Path(MODELS_DIR) / "stance"
    return {p.stem: p for p in sorted(d.glob("*.yaml"))} if d.is_dir() else {}


def row_configuration(problem: Problem, height: float | None,
                      values: Mapping[str, float] | None = None) -> np.ndarray:
    """qpos (nq,) of a stance row: the torso at ``height`` [m] (None: the free joint's height
    of the model's reference, else the seeds' standing height, as ``Problem.configuration``),
    the other joints at ``values`` on the model's reference (``{}``: the reference; the default
    configuration is ``problem.mapping.defaults()``) — solved as :func:`study` solves a row."""
    mp = problem.mapping
    if problem.spec.contact is None or problem.spec.contact.type != "stance":
        raise InputError(f"{arg('height')}/{arg('config')}: the spec's contact is not a stance "
                         "(type: stance, support: [FOOT_A, FOOT_B])")
    if height is None:  # the default configuration's joints back at the model's reference
        m = problem.model  # first, so that a named configuration stands as its rows do
        reset = {j: float(m.qpos0[int(m.jnt_qposadr[joint_id(m, j)])])
                 for j in problem.mapping.defaults()}
        return problem.configuration({**reset, **(values or {})})
    if not height > 0:
        raise InputError(f"{arg('height', value=f'{height:g}')}: must be > 0 m")
    return mp.configuration(float(height), values)  # type: ignore[attr-defined]


def load(model: str | Path | None, spec: str | Path | None = None,
         support: Sequence[str] | None = None, torso: str | None = None) -> Problem:
    """A stance problem: the model and spec (a shipped preset when MODEL names one and no spec
    is given), with the supporting feet and torso optionally overridden."""

    pre = presets()
    if spec is None and model is not None and str(model) in pre:
        spec, model = pre[str(model)], None
    if spec is None and support is None:
        raise InputError(f"{arg('support')}: name the two supporting feet (FOOT,FOOT), or give a spec "
                         f"with a stance contact (presets: {', '.join(pre) or 'none'})")
    if spec is None:

        assert support is not None and model is not None
        loaded = load_model(resolve_model(model), floating_base=True)
        check_support(loaded.model, support, arg("support", value=",".join(support)), False)
        s = Spec(floating_base=True, contact=Contact("stance", support=(support[0], support[1]),
                                                     torso=torso))
        return bind(loaded, s)
    p = build_problem(model, spec)
    if support is None and torso is None:
        if p.spec.contact is None or p.spec.contact.type != "stance":
            raise InputError(f"{spec}: contact: the spec's contact is not a stance (type: stance,"
                             f" support: [FOOT_A, FOOT_B]); give {arg('support')}")
        return p
    c = p.spec.contact if p.spec.contact is not None and p.spec.contact.type == "stance" \
        else Contact("stance")
    if support is not None:
        check_support(p.model, support, arg("support", value=",".join(support)), False)
        c = dataclasses.replace(c, support=(support[0], support[1]), hips=None)
    if torso is not None:
        c = dataclasses.replace(c, torso=torso)
    return bind(p.loaded, dataclasses.replace(p.spec, contact=c))


@dataclass(frozen=True)
class Row:
    """One configuration at one torso height. A height the supporting legs cannot reach is a
    row of NaN (``qpos`` too) with the :data:`~velgain_cli.status.UNREACHABLE` bit in
    ``status`` and the miss in ``reason``."""

    config: str
    height: float
    G_omega: float
    G_v: float
    T_c: float
    qpos: np.ndarray = field(repr=False)
    status: int = 0
    reason: str | None = None


@dataclass(frozen=True)
class StanceStudy:
    """Rows per configuration and height, and the Sec. 7.2 summary."""

    problem: Problem
    configs: dict[str, dict[str, float]]
    heights: np.ndarray
    rows: list[Row]
    summary: dict
    warnings: list[str]
    #: (config, height) of rows with a raised foot below the ground: computed, not feasible
    below_ground: frozenset = frozenset()

    def by_config(self) -> dict[str, np.ndarray]:
        """config → G_ω over the heights (NaN where out of reach)."""
        return {c: np.array([r.G_omega for r in self.rows if r.config == c]) for c in self.configs}

    def feasible(self, r: Row) -> bool:
        """Within reach and no raised foot below the ground (the rows a summary uses)."""
        return not r.status and (r.config, r.height) not in self.below_ground

    def feasible_by_config(self) -> dict[str, np.ndarray]:
        """config → G_ω over the heights, NaN where the row is not :meth:`feasible`."""
        return {c: np.array([r.G_omega if self.feasible(r) else math.nan for r in self.rows
                             if r.config == c]) for c in self.configs}

    def column(self, name: str) -> np.ndarray:
        return np.array([getattr(r, name) for r in self.rows])


def configurations(problem: Problem, config: str | None = None,
                   q: Mapping[str, str] | None = None) -> dict[str, dict[str, float]]:
    """The configurations to run: the spec's ``stance.configs`` (those in ``config``, comma
    separated), or one configuration ``q`` of joint values."""
    m = problem.model
    dependent = set(problem.mapping.dependent)
    if q:

        vals = {}
        for name, text in q.items():
            if name in dependent:
                raise InputError(f"{arg('q', name)}: a supporting leg's joint is solved by "
                                 "inverse kinematics, not given")
            vals[name] = float(joint_value(m, joint_id(m, name, arg("q")), text,
                                           arg("q", name))[0])
        return {"q": vals}
    have = dict(problem.spec.stance.configs) if problem.spec.stance else {}
    if not have:
        return {"default": {}}
    if config:
        out = {}
        for n in (x.strip() for x in config.split(",") if x.strip()):
            if n not in have:
                raise UnknownName("stance configuration", n, list(have), arg("config"))
            out[n] = have[n]
        if not out:
            raise InputError(f"{arg('config')}: name at least one of {', '.join(have)}")
        have = out
    for c, vals in have.items():
        for j in vals:
            joint_id(m, j, f"{problem.spec.path or 'spec'}: stance.configs.{c}")
            if j in dependent:
                raise InputError(f"stance.configs.{c}.{j}: a supporting leg's joint is solved by "
                                 "inverse kinematics, not given")
    return have


def scan_step(leg_length: float) -> float:
    """The height step of the reachable-range scan: a round number near 1/50 of the leg
    length [m] (1 cm for HyQ's 0.78 m legs)."""
    return float(10.0 ** math.floor(math.log10(leg_length / 50.0)))


def reachable_heights(problem: Problem, values: Mapping[str, float] | None = None) -> list[float]:
    """Torso heights [m] at which the supporting legs reach their feet within their joint
    limits and on the seeds' IK branch (``Stance.off_branch``), scanned in steps of
    :func:`scan_step` from the hip points at the ground to the legs stretched."""

    mp = problem.mapping
    L = mp.leg_length()  # type: ignore[attr-defined]
    q0, feet, hips = mp.reference(0.0, values)  # type: ignore[attr-defined]
    offset = -float(hips[0][2])  # torso origin above the hip point
    legs = {problem.model.joint(j).name for leg in mp.leg_joints for j in leg}  # type: ignore
    step = scan_step(L)
    ok: list[float] = []
    prev = None
    for k in range(int(math.ceil(max(offset, step) / step)), int((L + offset) / step) + 1):
        h = round(k * step, 12)
        try:
            q = mp.configuration(h, values, start=prev)  # type: ignore[attr-defined]
        except InputError:
            if ok:
                break  # the range is an interval: past its top
            continue
        if not any(any(f"'{n}'" in w for n in legs) for w in limit_warnings(problem.model, q)) \
                and not mp.off_branch(q):  # type: ignore[attr-defined]
            ok.append(h)
            prev = q  # warm starts only from a solution within the limits (the right branch)
        elif ok:
            break
    return ok


def study(problem: Problem, configs: dict[str, dict[str, float]],
          heights: np.ndarray | None = None, imu_noise: float | None = None,
          relative: bool = False) -> StanceStudy:
    """θ2's G_ω and G_v for each configuration over the torso heights.

    The supporting legs' inverse kinematics does not depend on the other joints, so it is
    solved once per height (warm-started from the previous height) and every configuration is
    evaluated in one batch.

    Args:
        heights: torso heights [m] (or fractions of the leg length with ``relative``); default:
            the spec's ``stance.heights``, else the reachable range (31 heights).
        imu_noise: IMU noise [rad]: adds the minimum correction noise/|G_ω| at the worst point
            and the 2–3× wobble against the 30° torso limit (Sec. 7.2).
    """

    mp = problem.mapping
    L = mp.leg_length()  # type: ignore[attr-defined]
    first = next(iter(configs.values()))
    if heights is None and problem.spec.stance and problem.spec.stance.heights:
        heights = parse_range(problem.spec.stance.heights, "stance.heights",
                              allow_single=True).values()
        relative = False
    reach: list[float] | None = None
    if heights is None:
        hs = reachable_heights(problem, first)
        if not hs:
            raise InputError(f"{arg('heights')}: no torso height is reachable by the supporting legs")
        reach = [hs[0], hs[-1]]
        # one reachable height is one row, not DEFAULT_HEIGHTS copies of it
        heights = np.linspace(hs[0], hs[-1], DEFAULT_HEIGHTS) if len(hs) > 1 else np.array(hs)
    elif relative:
        heights = values_array(heights, arg("heights")) * L
    heights = values_array(heights, arg("heights"))
    if np.any(heights <= 0):
        raise InputError(f"{arg('heights')}: heights must be > 0 m")
    m = problem.model
    legs = np.concatenate(mp.leg_q)  # type: ignore[attr-defined]
    solved: list[np.ndarray | None] = []
    missed: dict[float, str] = {}
    prev = None
    for h in heights:
        try:
            q = mp.configuration(float(h), first, start=prev)  # type: ignore[attr-defined]
        except Unreachable as e:
            solved.append(None)
            missed[float(h)] = f"out of reach: the supporting leg of '{e.foot}' {e.miss}"
            continue
        solved.append(q)
        prev = q
    if not missed.keys() < {float(h) for h in heights}:
        lowest = min(missed)
        raise InputError(f"{arg('heights')}: the supporting legs cannot reach their feet at any height "
                         f"given ({_reach_text(problem, first)}; at {lowest:.4g} m "
                         f"{missed[lowest].removeprefix('out of reach: ')})")
    qs, labels = [], []
    for c, vals in configs.items():
        for h, qsol in zip(heights, solved):
            if qsol is None:
                continue
            q, _, _ = mp.reference(float(h), vals)  # type: ignore[attr-defined]
            q[legs] = qsol[legs]
            qs.append(q)
            labels.append((c, float(h)))
    Q = np.array(qs)
    ev = evaluate(problem, Q, method="jacobian")
    got = {lab: Row(lab[0], lab[1], float(ev.result.G_omega[i, 0]), float(ev.result.G_v[i, 0]),
                    float(ev.T_c[i]) if ev.T_c is not None else math.nan, Q[i])
           for i, lab in enumerate(labels)}
    nan_q = np.full(m.nq, np.nan)
    rows = [got.get((c, float(h))) or Row(c, float(h), math.nan, math.nan, math.nan, nan_q,
                                          UNREACHABLE, missed[float(h)])
            for c in configs for h in heights]
    notes: list[str] = []
    below: set[tuple[str, float]] = set()
    if missed:
        out = sorted(missed)
        at = f"{out[0]:.4g} m" if len(out) == 1 else \
            f"{len(out)} of {len(heights)} heights ({out[0]:.4g} to {out[-1]:.4g} m)"
        notes.append(f"torso height {at} out of reach: NaN rows ({_reach_text(problem, first)}; "
                     f"at {out[0]:.4g} m {missed[out[0]].removeprefix('out of reach: ')})")
    for c in configs:
        part = [r for r in rows if r.config == c and not r.status]
        for w in dict.fromkeys(limit_warnings(m, part[-1].qpos)):
            notes.append(f"config {c}: {w}")
        off = {r.height: mp.off_branch(r.qpos) for r in part}  # type: ignore[attr-defined]
        rev = [h for h, names in off.items() if names]
        if rev:
            names = ", ".join(dict.fromkeys(n for h in rev for n in off[h]))
            notes.append(f"config {c}: supporting-leg joint {names} off the seeds' IK branch "
                         f"(flipped, or a knee reversed or folded flat) at {len(rev)} of "
                         f"{len(part)} heights ({min(rev):.3g} to {max(rev):.3g} m)")
        low = {r.height: mp.raised_feet_below_ground(r.qpos) for r in part}  # type: ignore
        hit = [h for h, feet in low.items() if feet]
        below |= {(c, h) for h in hit}
        if hit:
            feet = ", ".join(dict.fromkeys(f for h in hit for f in low[h]))
            at = f"height {hit[0]:.3g} m" if len(hit) == 1 else \
                f"{len(hit)} of {len(part)} heights ({min(hit):.3g} to {max(hit):.3g} m)"
            notes.append(f"config {c}: raised foot {feet} below the ground at {at}")
    summary: dict = _summary(rows, configs, below)
    summary.update({
        "leg_length": L, "feet": ["flat" if f else "point" for f in mp.flat],  # type: ignore
        "reachable_heights": reach,
        "height_definition": f"{m.body(mp.torso).name} origin above the supporting foot "  # type: ignore
                             "points"})
    if imu_noise is not None and summary["worst_abs_G_omega"] is not None:
        summary.update(imu_consequence(imu_noise, summary["worst_abs_G_omega"]))
    if missed and reach is None:
        summary["reachable_heights"] = _reach(problem, first)
    return StanceStudy(problem, configs, heights, rows, summary, notes, frozenset(below))


def _summary(rows: list[Row], configs, below: set) -> dict:
    """Sec. 7.2's summary from the feasible rows only (within reach, no raised foot below the
    ground): the best and worst configuration by mean |G_ω| over their feasible heights, and
    the smallest and largest |G_ω| of any feasible row with the configuration and height that
    give it. None where no row is feasible."""
    ok = [r for r in rows if not r.status and (r.config, r.height) not in below]
    by = {c: [abs(r.G_omega) for r in ok if r.config == c] for c in configs}
    means = {c: float(np.mean(v)) for c, v in by.items() if v}
    lo = min(ok, key=lambda r: abs(r.G_omega), default=None)
    hi = max(ok, key=lambda r: abs(r.G_omega), default=None)
    return {
        "best_config": max(means, key=means.__getitem__) if means else None,
        "worst_config": min(means, key=means.__getitem__) if means else None,
        "mean_abs_G_omega": means,
        "worst_abs_G_omega": None if lo is None else abs(lo.G_omega),
        "worst_abs_at": None if lo is None else {"config": lo.config, "height": lo.height},
        "best_abs_G_omega": None if hi is None else abs(hi.G_omega),
        "best_abs_at": None if hi is None else {"config": hi.config, "height": hi.height},
        "excluded_rows": {"out_of_reach": sum(1 for r in rows if r.status),
                          "raised_foot_below_ground": len(below)},
    }


def _reach(problem: Problem, values: Mapping[str, float]) -> list[float] | None:
    """[lowest, highest] reachable torso height [m] (:func:`reachable_heights`), or None."""
    hs = reachable_heights(problem, values)
    return [hs[0], hs[-1]] if hs else None


def _reach_text(problem: Problem, values: Mapping[str, float]) -> str:
    r = _reach(problem, values)
    if r is None:
        return "no height is within reach"
    return f"within their joint limits the supporting legs reach {r[0]:.4g} to {r[1]:.4g} m " \
        f"(steps of {scan_step(problem.mapping.leg_length()):.3g} m)"  # type: ignore[attr-defined]


#: Largest IMU noise [deg]: an angle error beyond a half turn has no meaning.
MAX_IMU_NOISE_DEG = 180.0


def imu_noise_check(noise: float, text: str = "") -> float:
    """An IMU noise [rad] that is a positive angle of at most :data:`MAX_IMU_NOISE_DEG` and a
    normal float (``5e-324deg`` is a positive number whose radians round to zero or lose their
    digits). ``text`` is what the user wrote, for the message."""
    shown = arg("imu_noise", value=text or f"{math.degrees(noise):g}deg")
    if not noise > 0:
        if noise == 0 and text and any(c in "123456789" for c in text.split("e")[0]):
            raise InputError(f"{shown}: too small: it rounds to 0 rad (the smallest noise "
                             f"velgain computes with is {math.degrees(sys.float_info.min):.3g} deg)")
        raise InputError(f"{shown}: must be a positive angle (e.g. 0.5deg)")
    if noise < sys.float_info.min:
        raise InputError(f"{shown}: too small: below the smallest normal float in radians "
                         f"(the smallest noise velgain computes with is "
                         f"{math.degrees(sys.float_info.min):.3g} deg)")
    if math.degrees(noise) > MAX_IMU_NOISE_DEG:
        raise InputError(f"{shown}: an IMU noise of more than {MAX_IMU_NOISE_DEG:g} deg (a half "
                         "turn) has no meaning; give the noise in degrees, e.g. 0.5deg")
    return noise


def imu_consequence(noise: float, worst_abs: float) -> dict:
    """Sec. 7.2: an IMU noise [rad] at the worst |G_ω| needs corrections of at least
    noise/|G_ω|; the typical wobble is 2–3 times that, against the 30° torso limit."""
    imu_noise_check(noise)
    corr = noise / worst_abs
    return {"imu_noise_deg": math.degrees(noise), "min_correction_deg": math.degrees(corr),
            "wobble_deg": [2 * math.degrees(corr), 3 * math.degrees(corr)],
            "torso_limit_deg": TORSO_LIMIT_DEG}


def write_h5(target: str | Path, res: StanceStudy, command: str) -> None:
    """The study in the HDF5 layout: ``/gains/theta2/*`` over (config, height)."""

    names = list(res.configs)
    axes = (Axis("config", np.arange(len(names), dtype=float), "config", "-"),
            Axis("height", res.heights, "parameter", "m"))
    f = {("theta2", "G_omega"): res.column("G_omega"), ("theta2", "G_v"): res.column("G_v"),
         ("T_c", ""): res.column("T_c"),
         ("status", ""): np.array([r.status for r in res.rows], np.uint8)}
    write(target, res.problem, GridArrays(axes, f, ("theta2",)), command,
          axis_labels={"config": names})


@dataclass(frozen=True)
class Comparison:
    """Robots side by side: per robot the best and worst configuration's |G_ω| over height.

    Attributes:
        relative: heights read as fractions of each robot's leg length (the figure's axis).
    """

    robots: dict[str, StanceStudy]
    relative: bool

    def rows(self) -> list[dict]:
        out = []
        for name, s in self.robots.items():
            b, w = s.summary["best_config"], s.summary["worst_config"]
            means = s.summary["mean_abs_G_omega"]
            row = {"robot": name, "mass": s.problem.mass, "leg_length": s.summary["leg_length"],
                   "heights": [float(s.heights[0]), float(s.heights[-1])],
                   "best_config": b, "worst_config": w,
                   "best_mean_abs_G_omega": means.get(b),
                   "worst_mean_abs_G_omega": means.get(w),
                   "worst_abs_G_omega": s.summary["worst_abs_G_omega"],
                   "worst_abs_at": s.summary["worst_abs_at"]}
            for k in ("min_correction_deg", "wobble_deg"):
                if k in s.summary:
                    row[k] = s.summary[k]
            out.append(row)
        return out


def compare_problems(robots: Sequence[str]) -> dict[str, Problem]:
    """Each argument bound to its stance problem, all before any is computed: a shipped
    preset's name, a spec file (``.yaml``/``.yml``/``.json``, its ``model:`` the robot) with a
    stance contact, or a model (a path or a shipped model's name) with a stance spec beside it.
    Named by the preset, else the file's stem (``#2``… where names repeat)."""

    pre = presets()
    out: dict[str, Problem] = {}
    for r in robots:
        if r in pre:
            p, name = load(r), r
        else:
            path = Path(r)
            if not path.exists() and not path.suffix:
                raise UnknownName("stance preset", r, list(pre), "compare (or give a spec file "
                                  "with a stance contact, or a model with one beside it)")
            is_spec = path.suffix.lower() in (".yaml", ".yml", ".json")
            p = build_problem(None, path) if is_spec else build_problem(path, None)
            name = path.stem
            if p.spec.contact is None or p.spec.contact.type != "stance":
                what = "spec" if is_spec else "model's spec beside it"
                raise InputError(f"compare {r}: the {what} has no stance contact (contact: "
                                 "{type: stance, support: [FOOT_A, FOOT_B]})")
        k, base = 2, name
        while name in out:
            name, k = f"{base}#{k}", k + 1
        out[name] = p
    return out


def compare(robots: Sequence[str], heights: np.ndarray | None = None, relative: bool = True,
            imu_noise: float | None = None, progress: Callable[[int], None] | None = None
            ) -> Comparison:
    """Each robot's stance study (its preset's or spec's configurations) over the same heights
    — as fractions of each robot's leg length when ``relative`` (so robots of different size
    compare), else in metres; default: each robot's reachable range. Every argument is
    checked (:func:`compare_problems`) before any study runs."""
    problems = compare_problems(robots)
    out = {}
    for r, p in problems.items():
        out[r] = study(p, configurations(p), heights, imu_noise, relative=relative)
        if progress is not None:
            progress(len(out))
    return Comparison(out, relative)
