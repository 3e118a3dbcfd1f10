"""The HyQ analysis of IJRR 2016 Sec. 7.2: G_omega and G_v of the virtual double pendulum
(:mod:`velgain_cli.mappings.hyq`) per raised-leg configuration and torso height."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from .errors import InputError, UnknownName
from .evaluate import evaluate
from .gains import Frame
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


__all__ = ["LEGS", "TABLE1", "hyq_problem", "sweep", "table1", "parse_raised", "parse_support",
           "reachable_heights", "legs_of"]
