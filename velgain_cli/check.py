"""``velgain check``: the spec's ``check:`` rules as a CI gate.

A rule evaluates one gain of one balancing direction (a joint, a virtual joint, ``best``, or
``G_min`` for spatial robots) over a region of configurations — a grid over the rule's ``over:``
axes, other joints at their reference values — and compares the worst point with a limit:

* ``max: v``      every value ≤ v (worst = largest value)
* ``min: v``      every value ≥ v (worst = smallest value)
* ``min_abs: v``  every |value| ≥ v (worst = smallest magnitude)
* ``no_sign_change: true``  the gain keeps one sign over the region (no zero crossing)

A point where the gain is undefined fails the rule (balance cannot be guaranteed there).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from velgain_cli.errors import SpecError, UnknownName
from velgain_cli.evaluate import checked_qpos
from velgain_cli.grid.axes import make_axis
from velgain_cli.grid.crossings import zero_crossings_1d
from velgain_cli.grid.limits import warn_limits
from velgain_cli.grid.run import check_size, run_grid
from velgain_cli.names import ZERO_TOL
from velgain_cli.problem import Problem
from velgain_cli.spec import CheckRule
from velgain_cli.values import parse_range

GAINS = ("G_omega", "G_v", "G_m", "G_o", "Y1", "Y2", "G_min")


@dataclass(frozen=True)
class RuleResult:
    """The outcome of one rule."""

    name: str
    passed: bool
    limit: str
    worst_value: float | None
    worst_point: dict[str, float]
    points: int
    message: str


def rule_name(i: int, rule: CheckRule) -> str:
    if rule.name:
        return rule.name
    what = f"G_min[{rule.norm}]" if rule.gain == "G_min" else f"{rule.joint}.{rule.gain}"
    return f"rule {i}: {what}"


def rule_axes(problem: Problem, i: int, rule: CheckRule) -> tuple[str, tuple[str, ...], list]:
    """Rule ``i`` checked against the bound problem before anything is computed: its gain, its
    joint, its ranges (parsed, within the memory budget, over joints or parameters the problem
    has). Returns (where, the gains to compute, the axes)."""
    where = f"{problem.spec.path}: check[{i}]"
    if rule.gain not in GAINS:
        raise UnknownName("gain", rule.gain, list(GAINS), f"{where}.gain")
    groups = list(problem.direction_names) + (["best"] if len(problem.actuated_names) > 1 else [])
    if rule.gain == "G_min":
        if problem.frame.scalar:
            raise SpecError(f"{where}.gain: G_min is defined for spatial robots only")
        if rule.norm not in ("inf", "2"):
            raise SpecError(f"{where}.norm: G_min is computed with the inf-norm or the 2-norm "
                            f"(norm: inf or norm: 2), not the {rule.norm}-norm")
    elif rule.joint == "best" and "best" not in groups:
        raise SpecError(f"{where}.joint: 'best' (the best combination of the balancing joints) "
                        "needs two or more balancing joints, and this robot has "
                        f"{len(problem.actuated_names)} ({', '.join(problem.actuated_names)}); "
                        "name a direction instead (valid: " + ", ".join(problem.direction_names)
                        + ")")
    elif rule.joint not in groups:
        raise UnknownName("balancing joint", rule.joint, groups, f"{where}.joint")
    if rule.joint == "best" and "best" not in problem.direction_names and \
            rule.gain not in ("G_omega", "G_v"):
        raise SpecError(f"{where}.gain: the best combination has G_omega and G_v only, not "
                        f"{rule.gain}")
    if problem.frame.kind == "spatial" and rule.gain != "G_min":
        raise SpecError(f"{where}.gain: a spatial robot's {rule.gain} is a vector; check G_min")
    ranges = [(name, parse_range(text, f"{where}.over.{name}")) for name, text in rule.over]
    gains = ("G_omega", "G_v") if rule.gain == "G_min" else (rule.gain,)
    check_size(problem, None, gains, where=where, sizes=[r.n for _, r in ranges])
    axes = [make_axis(problem, name, r.values(), f"{where}.over") for name, r in ranges]
    return where, gains, axes


def check_rules(problem: Problem) -> None:
    """Every check rule of the spec passes :func:`rule_axes` (``velgain spec FILE -m MODEL``)."""
    for i, rule in enumerate(problem.spec.check):
        rule_axes(problem, i, rule)


def run_rule(problem: Problem, i: int, rule: CheckRule, base_qpos: np.ndarray) -> RuleResult:
    where, gains, axes = rule_axes(problem, i, rule)
    if not axes:
        from velgain_cli.grid import Axis

        axes = [Axis("(reference)", np.array([0.0]), "parameter", "-")]
        qs = base_qpos[None, :]
        from velgain_cli.evaluate import evaluate, fields

        f = fields(problem, evaluate(problem, qs), gains)
        vals = f[("G_min", rule.norm) if rule.gain == "G_min" else (_key(problem, rule), rule.gain)]
        def coords(i: int) -> dict[str, float]:
            return {}
    else:
        warn_limits(problem.model, None, axes, f"{where}.over")
        grid = run_grid(problem, axes, base_qpos, gains)
        key = ("G_min", rule.norm) if rule.gain == "G_min" else (_key(problem, rule), rule.gain)
        vals = grid.fields[key]
        shape = grid.shape

        def coords(i: int) -> dict[str, float]:  # only the reported point (not one dict each)
            return {a.name: float(a.values[j]) for a, j in zip(axes, np.unravel_index(i, shape))}
    N = len(vals)
    undefined = ~np.isfinite(vals)
    good = vals[~undefined]
    checks, conds, worst = [], [], []
    if good.size:
        if rule.max is not None:
            checks.append(f"<= {rule.max:g}")
            conds.append(good.max() <= rule.max)
            worst.append(int(np.nanargmax(vals)))
        if rule.min is not None:
            checks.append(f">= {rule.min:g}")
            conds.append(good.min() >= rule.min)
            worst.append(int(np.nanargmin(vals)))
        if rule.min_abs is not None:
            checks.append(f"|.| >= {rule.min_abs:g}")
            conds.append(np.abs(good).min() >= rule.min_abs)
            worst.append(int(np.nanargmin(np.abs(vals))))
        if rule.no_sign_change:
            checks.append("no sign change")
            conds.append(not (np.any(good > ZERO_TOL) and np.any(good < -ZERO_TOL)))
            worst.append(int(np.nanargmin(np.abs(vals))))
    ok = bool(conds) and all(conds) and not undefined.any()
    failing = [w for w, c in zip(worst, conds) if not c]
    worst_i = failing[0] if failing else (worst[0] if worst else 0)
    if undefined.any():
        worst_i = int(np.argmax(undefined))
    v = float(vals[worst_i]) if np.isfinite(vals[worst_i]) else None
    pt = coords(worst_i)
    at = ", ".join(f"{k}={x:.6g}" for k, x in pt.items()) or "the reference configuration"
    if undefined.any():
        msg = f"undefined at {int(undefined.sum())} of {N} points (first at {at})"
    elif ok:
        msg = f"worst {v:.6g} at {at}"
    else:
        msg = f"violated: worst {v:.6g} at {at}"
        if rule.no_sign_change and len(axes) == 1:
            zc = zero_crossings_1d(axes[0].values, vals)
            if len(zc):
                msg += f"; sign changes at {axes[0].name} = " + ", ".join(f"{z:.4g}" for z in zc)
    return RuleResult(rule_name(i, rule), bool(ok), " and ".join(checks), v, pt, N, msg)


def _key(problem: Problem, rule: CheckRule) -> str:
    """The result key of the rule's joint (a balancing direction named like a reserved group
    is keyed ``%NAME``; ``best`` is the best combination unless a direction has that name)."""
    from velgain_cli.names import field_key

    return field_key(rule.joint) if rule.joint in problem.direction_names else rule.joint


def run_checks(problem: Problem, base_qpos: np.ndarray) -> list[RuleResult]:
    if not problem.spec.check:
        raise SpecError(f"{problem.spec.path or 'spec'}: check: the spec has no rules to check")
    base_qpos = checked_qpos(problem, base_qpos, "base_qpos", many=False)
    # the base's joints past their limits, those every rule varies aside (warned per rule)
    varied = set.intersection(*({n for n, _ in r.over} for r in problem.spec.check))
    warn_limits(problem.model, base_qpos, skip=varied)
    return [run_rule(problem, i, r, base_qpos) for i, r in enumerate(problem.spec.check)]


def _xml_text(s: str) -> str:
    """``s`` with the characters XML 1.0 cannot hold (control characters, lone surrogates)
    written as ``\\xNN`` / ``\\uNNNN`` escapes."""
    out = []
    for ch in s:
        c = ord(ch)
        ok = c in (0x9, 0xA, 0xD) or 0x20 <= c <= 0xD7FF or 0xE000 <= c <= 0xFFFD or c >= 0x10000
        out.append(ch if ok else (f"\\x{c:02x}" if c < 0x100 else f"\\u{c:04x}"))
    return "".join(out)


def junit_xml(results: list[RuleResult], suite: str) -> str:
    """A JUnit XML report: one test case per rule (names and messages made valid XML)."""
    from xml.sax.saxutils import quoteattr as _qa

    def quoteattr(s: str) -> str:
        return _qa(_xml_text(s), {"\n": "&#10;", "\r": "&#13;", "\t": "&#9;"})

    fails = sum(not r.passed for r in results)
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           f'<testsuites><testsuite name={quoteattr(suite)} tests="{len(results)}" '
           f'failures="{fails}" errors="0">']
    for r in results:
        out.append(f'<testcase classname={quoteattr(suite)} name={quoteattr(r.name)}>')
        if not r.passed:
            out.append(f'<failure message={quoteattr(r.message)} type="velgain.check">'
                       f'{_esc(r.limit)}: {_esc(r.message)}</failure>')
        else:
            out.append(f"<system-out>{_esc(r.message)}</system-out>")
        out.append("</testcase>")
    out.append("</testsuite></testsuites>")
    return "\n".join(out) + "\n"


def _esc(s: str) -> str:
    from xml.sax.saxutils import escape

    return escape(_xml_text(s))
