"""The HyQ analysis of IJRR 2016 Sec. 7.2: G_omega and G_v of the virtual double pendulum
(:mod:`velgain_cli.mappings.hyq`) per raised-leg configuration and torso height."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from .errors import InputError, UnknownName
from .evaluate import evaluate
from .gainmath import Frame
from .mappings.hyq import JOINTS, LEGS, TABLE1, HyQ
from .model import ModelWarning, hyq_urdf, limit_warnings, load_model
from .problem import Problem
from .spec import Spec

DIAGONALS = {("rf", "lh"): ("lf", "rh"), ("lf", "rh"): ("rf", "lh")}


def parse_support(text: str) -> tuple[str, str]:
    legs = tuple(x.strip().lower() for x in text.split(","))
    for pair in DIAGONALS:
        if set(legs) == set(pair) and len(legs) == 2:
            return legs  # type: ignore[return-value]
    raise InputError(f"--support {text}: a diagonal pair of legs: rf,lh or lf,rh")


def parse_raised(text: str, raised_legs: tuple[str, str]) -> dict[str, tuple[float, float, float]]:
    """``lf=HAA,HFE,KFE;rh=HAA,HFE,KFE`` (degrees unless suffixed ``rad``)."""
    from .values import parse_number

    out = {}
    for part in text.split(";"):
        if not part.strip():
            continue
        leg, _, vals = part.partition("=")
        leg = leg.strip().lower()
        if leg not in raised_legs:
            raise UnknownName("raised leg", leg, list(raised_legs), "--raised")
        v = [x.strip() for x in vals.split(",")]
        if len(v) != 3:
            raise InputError(f"--raised {leg}: three angles HAA,HFE,KFE [deg], got '{vals}'")
        out[leg] = tuple(parse_number(x[:-3], "--raised") if x.endswith("rad")
                         else math.radians(parse_number(x, "--raised")) for x in v)
    missing = [leg for leg in raised_legs if leg not in out]
    if missing:
        raise InputError(f"--raised: give both raised legs ({', '.join(raised_legs)}); "
                         f"missing {', '.join(missing)}")
    return out


def table1(config: str, raised_legs: tuple[str, str]) -> dict[str, tuple[float, float, float]]:
    """A Table 1 configuration in radians; for raised legs rf,lh the mirror image (HAA same,
    HFE and KFE mirrored front/hind) of the paper's lf,rh angles."""
    if config not in TABLE1:
        raise UnknownName("configuration", config, list(TABLE1), "--config")
    t = TABLE1[config]
    if raised_legs == ("lf", "rh"):
        src = t
    else:  # rf takes lf's angles, lh takes rh's
        src = {"rf": t["lf"], "lh": t["rh"]}
    return {leg: tuple(math.radians(a) for a in src[leg]) for leg in raised_legs}


_MODEL = None


def hyq_model():
    """The HyQ model, loaded once per process (full mass, free base)."""
    global _MODEL
    if _MODEL is None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ModelWarning)
            _MODEL = load_model(hyq_urdf(), floating_base=True)
    return _MODEL


def hyq_problem(support=("rf", "lh"), raised=None) -> Problem:
    loaded = hyq_model()
    mp = HyQ(loaded.model, support, raised)
    frame = Frame.planar((0.0, 0.0, 1.0), mp.foot_axis(), kind="line")
    root = mp.base
    mass = float(loaded.model.body_subtreemass[root])
    return Problem(loaded, Spec(), mp, frame, root, mass, ("theta2",), ("theta2",),
                   np.array([[1.0]]), np.array([1.0]), (f"{support[0]}_foot", f"{support[1]}_foot"))


@dataclass(frozen=True)
class HyQRow:
    config: str
    height: float
    G_omega: float
    G_v: float
    T_c: float
    qpos: np.ndarray


def reachable_heights(problem: Problem, lo: float = 0.2, hi: float = 0.78, step: float = 0.01):
    """The torso heights [m] at which the supporting legs reach their feet within limits."""
    mp: HyQ = problem.mapping  # type: ignore[assignment]
    ok = []
    for h in np.arange(lo, hi + 1e-9, step):
        try:
            q = mp.configuration(float(h))
        except InputError:
            continue
        legs = [f"{leg}_{j}_joint" for leg in mp.support for j in JOINTS]
        if not any(any(n in w for n in legs) for w in limit_warnings(problem.model, q)):
            ok.append(float(h))
    return ok


def sweep(problem: Problem, config: str, heights: np.ndarray) -> list[HyQRow]:
    mp: HyQ = problem.mapping  # type: ignore[assignment]
    qs = np.array([mp.configuration(float(h)) for h in heights])
    ev = evaluate(problem, qs, method="jacobian")
    return [HyQRow(config, float(h), float(ev.result.G_omega[i, 0]), float(ev.result.G_v[i, 0]),
                   float(ev.T_c[i]), qs[i]) for i, h in enumerate(heights)]


def legs_of(support) -> tuple[str, str]:
    return DIAGONALS[tuple(support)] if tuple(support) in DIAGONALS else \
        DIAGONALS[tuple(reversed(support))]




@dataclass(frozen=True)
class HyQStudy:
    """The result of :func:`study`: rows per configuration and height, and the summary of
    IJRR Sec. 7.2 (best configuration, worst |G_ω|, the IMU-noise consequence)."""

    support: tuple[str, str]
    problems: dict[str, Problem]
    heights: np.ndarray
    rows: list[HyQRow]
    summary: dict
    warnings: list[str]

    def G_omega(self, config: str) -> np.ndarray:
        return np.array([r.G_omega for r in self.rows if r.config == config])

    def by_config(self) -> dict[str, np.ndarray]:
        return {c: self.G_omega(c) for c in self.problems}


def parse_configs(config: str, raised: str | None, raised_legs: tuple[str, str]) -> dict:
    """``--config A,B,C`` (Table 1) or ``--raised`` (a custom configuration) → leg angles."""
    if raised is not None:
        return {"custom": parse_raised(raised, raised_legs)}
    configs = {c.strip().upper(): table1(c.strip().upper(), raised_legs)
               for c in config.split(",") if c.strip()}
    if not configs:
        raise InputError("--config: name at least one of A, B, C")
    return configs


def study(support: tuple[str, str], configs: dict, heights: np.ndarray | None = None,
          imu_noise: float | None = None) -> HyQStudy:
    """G_ω and G_v of θ2 for each configuration over the torso heights (default: the
    supporting legs' reachable range, 31 heights); ``imu_noise`` [rad] adds the minimum
    correction noise/|G_ω| at the worst point and the 2–3× wobble against the 30° torso limit."""
    problems = {c: hyq_problem(support, r) for c, r in configs.items()}
    if heights is None:
        hs = reachable_heights(next(iter(problems.values())))
        if not hs:
            raise InputError("--height: no torso height is reachable by the supporting legs")
        heights = np.linspace(hs[0], hs[-1], 31)
    heights = np.asarray(heights, float)
    if np.any(heights <= 0):
        raise InputError("--height: heights must be > 0 m")
    rows: list[HyQRow] = []
    notes: list[str] = []
    for c, p in problems.items():
        part = sweep(p, c, heights)
        rows += part
        for w in dict.fromkeys(limit_warnings(p.model, part[-1].qpos)):
            notes.append(f"config {c}: {w}")
        mp: HyQ = p.mapping  # type: ignore[assignment]
        for r in part:
            below = mp.raised_feet_below_ground(r.qpos)
            if below:
                notes.append(f"config {c} at height {r.height:.3g} m: raised foot "
                             f"{', '.join(below)} below the ground")
                break
    by = {c: np.array([r.G_omega for r in rows if r.config == c]) for c in configs}
    best = max(by, key=lambda c: float(np.mean(np.abs(by[c]))))
    worst_abs = min(float(np.min(np.abs(v))) for v in by.values())
    summary: dict = {"best_config": best, "worst_abs_G_omega": worst_abs,
                     "height_definition": "trunk frame origin above the supporting foot points [m]"}
    if imu_noise is not None:
        if not imu_noise > 0:
            raise InputError("--imu-noise: must be > 0")
        corr = imu_noise / worst_abs
        summary["imu_noise_deg"] = math.degrees(imu_noise)
        summary["min_correction_deg"] = math.degrees(corr)
        summary["wobble_deg"] = [2 * math.degrees(corr), 3 * math.degrees(corr)]
        summary["torso_limit_deg"] = 30.0
    return HyQStudy(tuple(support), problems, heights, rows, summary, notes)  # type: ignore[arg-type]


def write_h5(target, res: HyQStudy, command: str) -> None:  # type: ignore[no-untyped-def]
    """The study in the HDF5 layout: ``/gains/theta2/*`` over (config, height)."""
    from .grid import Axis, GridResult
    from .tables import write_h5 as write

    names = list(res.problems)
    axes = (Axis("config", np.arange(len(names), dtype=float), "config", "-"),
            Axis("height", res.heights, "parameter", "m"))
    rows = {c: [r for r in res.rows if r.config == c] for c in names}
    f = {("theta2", "G_omega"): np.array([r.G_omega for c in names for r in rows[c]]),
         ("theta2", "G_v"): np.array([r.G_v for c in names for r in rows[c]]),
         ("T_c", ""): np.array([r.T_c for c in names for r in rows[c]]),
         ("status", ""): np.zeros(len(names) * len(res.heights), np.uint8)}
    write(target, next(iter(res.problems.values())), GridResult(axes, f, ("theta2",)), command,
          axis_labels={"config": names})


__all__ = ["LEGS", "TABLE1", "HyQStudy", "hyq_problem", "legs_of", "parse_configs", "parse_raised",
           "parse_support", "reachable_heights", "study", "sweep", "table1", "write_h5"]
