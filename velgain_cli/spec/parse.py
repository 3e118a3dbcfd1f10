"""The spec: YAML → frozen typed objects (design document §4).

Parsing checks the shape of every value and rejects unknown keys (with a did-you-mean); names
are checked against the model when the spec is bound to it (:mod:`velgain_cli.problem`). This
module reads a spec file, parses the top level and the metric, parameter, check, optimize and
stance sections; the contact and its foot are parsed in :mod:`velgain_cli.spec.parse_contact`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from velgain_cli.errors import SpecError, suggest
from velgain_cli.runtime.textio import read_bounded
from velgain_cli.spec.context import _Ctx, _short, _t
from velgain_cli.spec.parse_contact import _contact
from velgain_cli.spec.types import (
    NORMS,
    SCHEMA,
    STANCE_FEET,
    CheckRule,
    Metric,
    Optimize,
    Parameter,
    Region,
    Spec,
    Stance,
)
from velgain_cli.spec.yaml import _load_yaml_cached

#: Allowed metric weights (relative to the default weight 1).
WEIGHT_RANGE = (1e-12, 1e12)
PARAM_FIELDS = ("pos", "mass", "inertia", "ipos", "quat", "length")


TOP_KEYS = (
    "schema", "model", "up", "floating_base", "g", "contact", "actuated", "virtual_joints",
    "metric", "spinning", "parameters", "check", "optimize", "stance", "strict_inertia", "level",
    "balanced",
)


def load_spec(path: str | Path) -> Spec:
    """Read and parse a spec file.

    Raises:
        SpecError: unreadable file, YAML syntax error, unknown keys or ill-shaped values.
    """
    text = read_bounded(path, "spec", error=SpecError)
    if str(path) == "-":
        return parse_spec(text, None, "<stdin>")
    return parse_spec(text, Path(path))

def parse_spec(text: str, path: Path | None = None, source: str | None = None) -> Spec:
    source = source or (str(path) if path else "<spec>")
    ctx = _Ctx(source)
    try:
        raw = _load_yaml_cached(text, source)
    except RecursionError:
        raise SpecError(f"{source}: nested too deeply") from None
    except SpecError:
        raise
    except Exception as e:
        import yaml  # imported already: the error came from parsing

        if not isinstance(e, yaml.YAMLError):
            raise
        mark = getattr(e, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark else "YAML"
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise SpecError(f"{source}: {where}: YAML syntax error: {problem}") from None
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise SpecError(f"{source}: the spec must be a mapping of keys ({', '.join(TOP_KEYS)}), "
                        "not " + ("a list" if isinstance(raw, list)
                                  else f"a single value ({_short(raw)})"))
    raw = ctx.mapping(raw, "", TOP_KEYS)
    schema = raw.get("schema", SCHEMA)
    if schema != SCHEMA:
        raise ctx.err("schema", f"{_short(schema)} is not a supported schema version "
                      f"(valid: {SCHEMA})")
    model = raw.get("model")
    if model is not None:
        model = ctx.name(model, "model")
    up = ctx.vector(raw.get("up", [0, 0, 1]), "up", 3)
    nrm = math.sqrt(sum(x * x for x in up))
    if nrm < 1e-12:
        raise ctx.err("up", "must not be the zero vector")
    up = tuple(x / nrm for x in up)
    fb = raw.get("floating_base", False)
    if not isinstance(fb, bool):
        raise ctx.err("floating_base", f"expected true or false, got {_t(fb)}")
    strict = raw.get("strict_inertia", False)
    if not isinstance(strict, bool):
        raise ctx.err("strict_inertia", f"expected true or false, got {_t(strict)}")
    level, balanced = raw.get("level", False), raw.get("balanced", False)
    for key, val in (("level", level), ("balanced", balanced)):
        if not isinstance(val, bool):
            raise ctx.err(key, f"expected true or false, got {_t(val)}")
    g = ctx.number(raw.get("g", 9.81), "g", positive=True)
    contact = _contact(ctx, raw["contact"]) if "contact" in raw else None
    actuated = ctx.names(raw["actuated"], "actuated") if "actuated" in raw else None
    vj = {}
    for name, coeffs in ctx.free_mapping(raw.get("virtual_joints"), "virtual_joints").items():
        where = f"virtual_joints.{name}"
        if not isinstance(coeffs, dict) or not coeffs:
            raise ctx.err(where, f"expected a mapping joint: coefficient, got {_t(coeffs)}")
        vj[name] = {ctx.name(j, where): ctx.number(c, f"{where}.{j}") for j, c in coeffs.items()}
        if all(c == 0 for c in vj[name].values()):
            raise ctx.err(where, "all coefficients are zero: the virtual joint does not move")
    metric = _metric(ctx, raw.get("metric", {}) or {})
    spinning = {}
    for j, w in ctx.free_mapping(raw.get("spinning"), "spinning").items():
        spinning[ctx.name(j, "spinning")] = ctx.number(w, f"spinning.{j}")
    params = {}
    for name, p in ctx.free_mapping(raw.get("parameters"), "parameters").items():
        params[name] = _parameter(ctx, name, p)
    rules = raw.get("check", []) or []
    if not isinstance(rules, list):
        raise ctx.err("check", f"expected a list of rules, got {_t(rules)}")
    check = tuple(_rule(ctx, i, r) for i, r in enumerate(rules))
    opt = _optimize(ctx, raw["optimize"], params) if "optimize" in raw else None
    stance = _stance(ctx, raw["stance"]) if "stance" in raw else None
    return Spec(path, text, schema, model, up, fb, g, contact, actuated, vj, metric, spinning,
                params, check, opt, stance, strict_inertia=strict, level=level or balanced,
                balanced=balanced)


def _stance(ctx: _Ctx, raw: Any) -> Stance:
    raw = ctx.mapping(raw, "stance", ("configs", "describe", "seed", "heights", "feet"))
    configs = {}
    for name, vals in ctx.free_mapping(raw.get("configs"), "stance.configs").items():
        w = f"stance.configs.{name}"
        vals = ctx.free_mapping(vals, w)
        configs[str(name)] = {ctx.name(j, w): ctx.number(v, f"{w}.{j}") for j, v in vals.items()}
    describe = {str(k): str(v) for k, v in ctx.free_mapping(raw.get("describe"),
                                                             "stance.describe").items()}
    seed = {ctx.name(j, "stance.seed"): ctx.number(v, f"stance.seed.{j}")
            for j, v in ctx.free_mapping(raw.get("seed"), "stance.seed").items()}
    heights = str(raw["heights"]) if "heights" in raw else None
    feet = raw.get("feet")
    if feet is not None and feet not in STANCE_FEET:
        raise ctx.err("stance.feet", f"{_short(feet)} is not a way to hold a foot"
                      f"{suggest(str(feet)[:100], STANCE_FEET)} (valid: {', '.join(STANCE_FEET)})")
    return Stance(configs, describe, seed, heights, feet)


def _optimize(ctx: _Ctx, raw: Any, params: dict) -> Optimize:
    keys = ("joints", "regions", "objective", "cap", "sign_penalty", "sums", "method", "seed",
            "maxiter")
    raw = ctx.mapping(raw, "optimize", keys)
    joints = ctx.names(raw.get("joints"), "optimize.joints")
    regs = raw.get("regions")
    if not isinstance(regs, list) or not regs:
        raise ctx.err("optimize.regions", "expected a list of {over: {NAME: 'START:STOP:N'}, "
                      "weight: w}")
    regions = []
    for i, r in enumerate(regs):
        w = f"optimize.regions[{i}]"
        r = ctx.mapping(r, w, ("over", "weight"))
        over = r.get("over")
        if not isinstance(over, dict) or not over:
            raise ctx.err(f"{w}.over", "expected a mapping NAME: 'START:STOP:N'")
        regions.append(Region(tuple((ctx.name(k, f"{w}.over"), str(v)) for k, v in over.items()),
                              ctx.number(r.get("weight", 1.0), f"{w}.weight", positive=True)))
    objective = raw.get("objective", "mean")
    if objective not in ("mean", "worst"):
        raise ctx.err("optimize.objective", f"{_short(objective)} is not an objective (valid: mean, "
                      "worst)")
    sums = []
    for i, sm in enumerate(raw.get("sums", []) or []):
        w = f"optimize.sums[{i}]"
        sm = ctx.mapping(sm, w, ("of", "equals"))
        of = ctx.names(sm.get("of"), f"{w}.of")
        for n in of:
            if n not in params:
                raise ctx.err(f"{w}.of", f"'{n}' is not a parameter{suggest(n, params)}")
        sums.append((of, ctx.number(sm.get("equals"), f"{w}.equals")))
    for n, p in params.items():
        if p.bounds is None:
            raise ctx.err(f"parameters.{n}.bounds", "optimize: needs bounds: [lo, hi] on every "
                          "parameter")
    method = raw.get("method", "nelder-mead")
    if method not in ("nelder-mead", "differential-evolution"):
        raise ctx.err("optimize.method", f"{_short(method)} (valid: nelder-mead, "
                      "differential-evolution)")
    seed = raw.get("seed", 0)
    maxiter = raw.get("maxiter", 200)
    for k, v in (("seed", seed), ("maxiter", maxiter)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ctx.err(f"optimize.{k}", f"expected a whole number >= 0, got {_t(v)}")
    return Optimize(joints, tuple(regions), objective,
                    ctx.number(raw.get("cap", 0.5), "optimize.cap", positive=True),
                    ctx.number(raw.get("sign_penalty", 1.0), "optimize.sign_penalty", nonneg=True),
                    tuple(sums), method, seed, maxiter)


def _metric(ctx: _Ctx, raw: Any) -> Metric:
    raw = ctx.mapping(raw, "metric", ("norm", "weights"))
    norm = str(raw.get("norm", "inf")).lower()
    if norm not in NORMS:
        raise ctx.err("metric.norm", f"{_short(raw.get('norm'))} is not a norm (valid: 1, 2, inf)")
    w = raw.get("weights", {}) or {}
    if not isinstance(w, dict):
        raise ctx.err("metric.weights", f"expected a mapping joint: weight, got {_t(w)}")
    weights = {ctx.name(j, "metric.weights"): ctx.number(x, f"metric.weights.{j}", positive=True)
               for j, x in w.items()}
    for j, x in weights.items():
        if not WEIGHT_RANGE[0] <= x <= WEIGHT_RANGE[1]:
            raise ctx.err(f"metric.weights.{j}", f"{x:g} is outside [{WEIGHT_RANGE[0]:g}, "
                          f"{WEIGHT_RANGE[1]:g}]: weights are relative to the default 1, and "
                          "one this far from it makes the combination's arithmetic meaningless")
    return Metric(norm, weights)


def _parameter(ctx: _Ctx, name: str, raw: Any) -> Parameter:
    where = f"parameters.{name}"
    raw = ctx.mapping(raw, where, ("body", "joint", "geom", "field", "index", "bounds", "also"))
    elems = [k for k in ("body", "joint", "geom") if k in raw]
    if len(elems) != 1:
        raise ctx.err(where, "name exactly one of body:, joint:, geom:")
    el = elems[0]
    fld = raw.get("field")
    if fld not in PARAM_FIELDS:
        raise ctx.err(f"{where}.field", f"{_short(fld)} is not a parameter field"
                      f"{suggest(str(fld)[:100], PARAM_FIELDS)}"
                      f" (valid: {', '.join(PARAM_FIELDS)})")
    index = raw.get("index")
    if index is not None and (isinstance(index, bool) or not isinstance(index, int) or index < 0):
        raise ctx.err(f"{where}.index", f"expected a whole number >= 0, got {_t(index)}")
    bounds = None
    if "bounds" in raw:
        bounds = ctx.vector(raw["bounds"], f"{where}.bounds", 2)
        if bounds[0] >= bounds[1]:
            raise ctx.err(f"{where}.bounds", f"lower {bounds[0]:g} must be below upper {bounds[1]:g}")
    also = []
    for i, a in enumerate(raw.get("also", []) or []):
        w = f"{where}.also[{i}]"
        a = ctx.mapping(a, w, ("body", "joint", "geom", "field", "index"))
        els = [k for k in ("body", "joint", "geom") if k in a]
        if len(els) != 1 or a.get("field") not in PARAM_FIELDS:
            raise ctx.err(w, "name one of body:, joint:, geom: and a field: "
                          f"({', '.join(PARAM_FIELDS)})")
        also.append((els[0], ctx.name(a[els[0]], w), a["field"], a.get("index")))
    return Parameter(name, el, ctx.name(raw[el], f"{where}.{el}"), fld, index, bounds, tuple(also))


def _rule(ctx: _Ctx, i: int, raw: Any) -> CheckRule:
    where = f"check[{i}]"
    raw = ctx.mapping(raw, where, ("joint", "gain", "over", "max", "min", "min_abs",
                                   "no_sign_change", "name", "norm"))
    gain = ctx.name(raw.get("gain", "G_omega"), f"{where}.gain")
    joint = ctx.name(raw.get("joint", "-" if gain == "G_min" else None), f"{where}.joint")
    norm = str(raw.get("norm", "inf"))
    if norm not in NORMS:
        raise ctx.err(f"{where}.norm", f"{_short(norm)} is not a norm (valid: 1, 2, inf)")
    over = raw.get("over", {}) or {}
    if not isinstance(over, dict):
        raise ctx.err(f"{where}.over", f"expected a mapping NAME: 'START:STOP:N', got {_t(over)}")
    over_t = tuple((ctx.name(k, f"{where}.over"), str(v)) for k, v in over.items())
    lim = {k: ctx.number(raw[k], f"{where}.{k}") for k in ("max", "min", "min_abs") if k in raw}
    nsc = raw.get("no_sign_change", False)
    if not isinstance(nsc, bool):
        raise ctx.err(f"{where}.no_sign_change", f"expected true or false, got {_t(nsc)}")
    if not lim and not nsc:
        raise ctx.err(where, "a rule needs max:, min:, min_abs: or no_sign_change: true")
    name = str(raw["name"]) if "name" in raw else None
    return CheckRule(joint, gain, over_t, lim.get("max"), lim.get("min"), lim.get("min_abs"), nsc,
                     name, norm)
