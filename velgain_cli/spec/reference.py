"""The spec reference: every key of a velgain spec with its type, default, unit and meaning.

:data:`KEYS` is the single description from which ``velgain spec --schema`` (a JSON Schema) and
``velgain spec --reference`` (the Markdown page docs/spec.md) are generated. A test parses
specs that touch every section and checks that the keys the parser accepts are exactly the
keys described here, so the reference cannot drift from the parser.

Key paths: ``a.b`` for nested mappings, ``a[]`` for the items of a list, ``a.*`` for the
entries of a free mapping (names chosen by the user: virtual joints, parameters).
"""

from __future__ import annotations

import json
from dataclasses import dataclass


@dataclass(frozen=True)
class Key:
    """One spec key.

    Attributes:
        type: ``number``, ``integer``, ``boolean``, ``string``, ``names`` (a name or a list of
            names), ``vector3``, ``list``, ``number-or-pair`` (a number or two), ``mapping``
            (fixed keys), ``map-of-numbers`` (free
            names → numbers), ``map-of-ranges`` (names → ``START:STOP:N``), ``map`` (free names
            → a described mapping).
        default: the value used when the key is absent (None: no default / optional).
        unit: unit of the value, or ``""``.
        meaning: what it does.
        choices: allowed values, where the value is one of a few words.
    """

    type: str
    meaning: str
    default: object = None
    unit: str = ""
    choices: tuple[str, ...] = ()


KEYS: dict[str, Key] = {
    # ---- top level
    "schema": Key("integer", "Spec schema version.", 1, choices=("1",)),
    "model": Key("string", "Model file (URDF/MJCF), relative to the spec file; the MODEL argument "
                 "overrides it."),
    "up": Key("vector3", "World up direction (normalised).", [0, 0, 1]),
    "floating_base": Key("boolean", "URDF: give the root link a free joint (a robot that stands, "
                         "not a bolted arm). Required for floating-base contacts.", False),
    "strict_inertia": Key("boolean", "Refuse link inertias MuJoCo would refuse (triangle "
                          "inequality broken, zero or negative moments, massless moving links) "
                          "instead of repairing them to the nearest valid ones with a warning.",
                          False),
    "level": Key("boolean", "Floating base: at every configuration, turn the base so the contact "
                 "is level (a point or one-body line contact: the contact body turned back to its "
                 "orientation at the model's reference pose, i.e. a sole flat there stays flat; a "
                 "line through two bodies: the foot line turned horizontal, along its reference "
                 "direction, by the smallest rotation). The base pose used is reported "
                 "(`base_pose`). Also `--level`.", False),
    "balanced": Key("boolean", "Floating base: level (implies `level`), then turn the robot "
                    "about the contact (the line, or a horizontal axis through the point) until "
                    "the CoM is above it. Also `--balanced`.", False),
    "g": Key("number", "Gravity for Y1, Y2, T_c and the compliant-area radius.", 9.81, "m/s^2"),
    "contact": Key("mapping", "The passive contact with the ground. Default: the root body's "
                   "first joint (a hinge or ball) is a point contact."),
    "actuated": Key("names", "The balancing joints (hinges or slides). Default: every robot "
                    "joint that is neither the contact's nor spinning."),
    "virtual_joints": Key("map", "Virtual joints (Eq. 21): name → {joint: coefficient}, the "
                          "actuated-velocity step per unit virtual velocity.", {}),
    "virtual_joints.*": Key("map-of-numbers", "One virtual joint: actuated joint → coefficient."),
    "metric": Key("mapping", "How balancing joints combine (Sec. 4.1): ||diag(w) s||_norm."),
    "spinning": Key("map-of-numbers", "Joints held at a prescribed speed (gyroscopic gains, "
                    "Sec. 8): joint → speed.", {}, "rad/s"),
    "parameters": Key("map", "Model fields a sweep, optimize or study may vary: name → field.", {}),
    "check": Key("list", "Rules for `velgain check` (a CI gate).", []),
    "optimize": Key("mapping", "Automated design over the parameters (`velgain optimize`, "
                    "`velgain study`)."),
    "stance": Key("mapping", "A robot on two feet (`velgain stance`): configurations, IK seeds, "
                  "heights."),
    # ---- contact
    "contact.type": Key("string", "Kind of contact.",
                        choices=("point", "line", "rolling", "area", "stance")),
    "contact.joint": Key("names", "The model joint(s) that are the passive contact freedom(s): "
                         "planar point = one hinge; spatial point = one ball joint or three "
                         "hinges meeting in a point; line = one hinge (3D knife edge)."),
    "contact.joints": Key("names", "Same as joint (rolling/area: [x, z, roll] slides and hinge; "
                          "spatial rolling: [x, y, z, ball] or [free joint])."),
    "contact.foot": Key("mapping", "The rolling foot or the sole (rolling and area contacts); "
                        "a planar floating base's rolling foot needs no joints:."),
    "contact.body": Key("string", "Floating base (a free joint, or a planar root of two "
                        "slides and a hinge): the body standing on the ground."),
    "contact.point": Key("vector3", "Floating base: the contact point in contact.body's frame.",
                         unit="m"),
    "contact.site": Key("string", "Floating base: the contact point as a model site (instead of "
                        "body: + point:)."),
    "contact.points": Key("list", "Floating base, line contact: two [body, [x, y, z]] points "
                          "(each in its body's frame) spanning the edge; two different bodies "
                          "(two feet) hold the joints between them, the turn about the line is "
                          "the passive freedom.",
                          unit="m"),
    "contact.stiffness": Key("number-or-pair", "Area contact: the stiffness K of each of the four springs at "
                             "the corners of the l_x x l_y sole (total vertical stiffness 4K; IJRR "
                             "Sec. 4, Fig. 3); equivalent foot radius K l^2/(m g) (Sec. 3); on a "
                             "free base (3D sole) K or [K_x, K_y], one per sole axis. G_v is "
                             "relative to the travelling support point.", unit="N/m"),
    "contact.g": Key("number", "Area contact: gravity for the equivalent radius (default: g).",
                     unit="m/s^2"),
    "contact.ground_radius": Key("number", "Planar rolling: radius of a convex ground under the "
                                 "contact (curvatures add).", unit="m"),
    "contact.support": Key("list", "Stance: the two supporting feet, each a body or site name "
                           "(the body's origin, the site's position) or [body, [x, y, z]] (a "
                           "point in the body's frame), as contact.points; the foot line runs "
                           "from the first to the second.", unit="m"),
    "contact.torso": Key("string", "Stance: the torso body turned by theta2 (default: the "
                         "floating-base body; a body welded to it)."),
    "contact.hips": Key("list", "Stance: two [body, [x, y, z]] points of the hip line "
                        "(default: the origins of each supporting leg's first joint).", unit="m"),
    # ---- contact.foot
    "contact.foot.body": Key("string", "The body the foot shape is fixed in (the rolling joint's "
                             "body or one welded to it)."),
    "contact.foot.shape": Key("string", "Foot shape, in the body's x-z plane (2D) or body frame "
                              "(3D); `flat` is an area contact's sole.", "flat if size is given",
                              choices=("circle", "ellipse", "profile", "sphere", "ellipsoid",
                                       "flat")),
    "contact.foot.radius": Key("number", "circle / sphere radius.", unit="m"),
    "contact.foot.semi_axes": Key("list", "ellipse [a, b] along body x, z; ellipsoid [a, b, c] "
                                  "along body x, y, z.", unit="m"),
    "contact.foot.points": Key("list", "profile: [[x, z], ...] a closed convex curve (periodic "
                               "spline; with rounding: a rounded polygon).", unit="m"),
    "contact.foot.center": Key("vector3", "Shape centre (area: the sole centre) in the body "
                               "frame.", [0, 0, 0], "m"),
    "contact.foot.size": Key("list", "Area contact: sole size [l_x] or [l_x, l_y].", unit="m"),
    "contact.foot.rounding": Key("number", "profile: corner radius of a rounded polygon (its "
                                 "curvature steps are flagged).", unit="m"),
    # ---- metric
    "metric.norm": Key("string", "Norm of the joint combination.", "inf", choices=("1", "2", "inf")),
    "metric.weights": Key("map-of-numbers", "Per-joint weight (cost of moving the joint), > 0.",
                          {}, "1"),
    # ---- parameters
    "parameters.*": Key("mapping", "One parameter: exactly one of body/joint/geom, a field, and "
                        "optionally index, bounds and coupled fields."),
    "parameters.*.body": Key("string", "Body whose field varies."),
    "parameters.*.joint": Key("string", "Joint whose field varies."),
    "parameters.*.geom": Key("string", "Geom whose field varies."),
    "parameters.*.field": Key("string", "The model field (length = the geom's half-length).",
                              choices=("pos", "mass", "inertia", "ipos", "quat", "length")),
    "parameters.*.index": Key("integer", "Component of a vector field (0-based); none: the "
                              "scalar field."),
    "parameters.*.bounds": Key("list", "[lo, hi] (optimize and study need them)."),
    "parameters.*.also": Key("list", "Coupled fields set to the same value."),
    "parameters.*.also[].body": Key("string", "Coupled body."),
    "parameters.*.also[].joint": Key("string", "Coupled joint."),
    "parameters.*.also[].geom": Key("string", "Coupled geom."),
    "parameters.*.also[].field": Key("string", "Coupled field.",
                                     choices=("pos", "mass", "inertia", "ipos", "quat", "length")),
    "parameters.*.also[].index": Key("integer", "Coupled component."),
    # ---- check rules
    "check[].joint": Key("string", "Balancing direction (joint, virtual joint or `best`: the "
                         "best combination, on a robot with two or more balancing joints; its "
                         "G_omega and G_v only); `-` for G_min."),
    "check[].gain": Key("string", "The gain the rule tests (G_omega, G_v, G_m, G_o, G_min).",
                        "G_omega"),
    "check[].over": Key("map-of-ranges", "Region: joint or parameter → 'START:STOP:N'.", {}),
    "check[].max": Key("number", "Every value must be <= max."),
    "check[].min": Key("number", "Every value must be >= min."),
    "check[].min_abs": Key("number", "Every |value| must be >= min_abs."),
    "check[].no_sign_change": Key("boolean", "The gain must not change sign over the region.",
                                  False),
    "check[].name": Key("string", "Rule name in reports (default: derived from the rule)."),
    "check[].norm": Key("string", "G_min's norm.", "inf", choices=("1", "2", "inf")),
    # ---- stance
    "stance.configs": Key("map", "Named configurations: name → {joint: value} of the joints "
                          "not on a supporting leg (those are solved by inverse kinematics).", {}),
    "stance.configs.*": Key("map-of-numbers", "One configuration: joint → value.", unit="rad, m"),
    "stance.describe": Key("map", "Configuration name → a description for reports.", {}),
    "stance.seed": Key("map-of-numbers", "Supporting-leg joint → IK seed value (chooses the "
                       "knee branch).", {}, "rad, m"),
    "stance.heights": Key("string", "Default torso heights 'START:STOP:N'.", unit="m"),
    "stance.feet": Key("string", "How the supporting feet are held: flat (all six freedoms: "
                       "the sole stays level, as at the model's reference pose) or point (the "
                       "foot point only). Default: flat for legs of six or more joints, point "
                       "for shorter ones.", choices=("flat", "point")),
    # ---- optimize
    "optimize.joints": Key("names", "Balancing joints whose G_omega the score rewards."),
    "optimize.regions": Key("list", "Regions of configurations, each {over, weight}."),
    "optimize.regions[].over": Key("map-of-ranges", "Joint → 'START:STOP:N'."),
    "optimize.regions[].weight": Key("number", "Region weight in the score, > 0.", 1.0),
    "optimize.objective": Key("string", "Score over a region's points.", "mean",
                              choices=("mean", "worst")),
    "optimize.cap": Key("number", "|G_omega| counted up to this value (a good-enough level).",
                        0.5),
    "optimize.sign_penalty": Key("number", "Penalty per share of points with the reversed sign.",
                                 1.0),
    "optimize.sums": Key("list", "Fixed totals: [{of: [parameters], equals: value}].", []),
    "optimize.sums[].of": Key("names", "Parameters whose sum is fixed."),
    "optimize.sums[].equals": Key("number", "Their total."),
    "optimize.method": Key("string", "Optimiser.", "nelder-mead",
                           choices=("nelder-mead", "differential-evolution")),
    "optimize.seed": Key("integer", "Random seed (differential evolution).", 0),
    "optimize.maxiter": Key("integer", "Iteration limit.", 200),
}

_JSON_TYPES: dict[str, dict] = {
    "number": {"type": "number"},
    "integer": {"type": "integer", "minimum": 0},
    "boolean": {"type": "boolean"},
    "string": {"type": "string"},
    "names": {"oneOf": [{"type": "string"}, {"type": "array", "items": {"type": "string"},
                                             "minItems": 1}]},
    "vector3": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
    "list": {"type": "array"},
    "number-or-pair": {"oneOf": [{"type": "number"},
                                 {"type": "array", "items": {"type": "number"}, "minItems": 2,
                                  "maxItems": 2}]},
    "mapping": {"type": "object"},
    "map": {"type": "object"},
    "map-of-numbers": {"type": "object", "additionalProperties": {"type": "number"}},
    "map-of-ranges": {"type": "object", "additionalProperties": {"type": "string"}},
}


def _children(prefix: str) -> dict[str, Key]:
    """Direct children of a key path (``prefix`` '' for the top level)."""
    out = {}
    for path, key in KEYS.items():
        head, _, last = path.rpartition(".")
        if head == prefix and not last.endswith("*"):
            out[last] = key
    return out


def _node(path: str) -> dict:
    key = KEYS.get(path)
    node: dict = {**_JSON_TYPES[key.type]} if key else {"type": "object"}  # a copy
    if key:
        node["description"] = key.meaning + (f" [{key.unit}]" if key.unit else "")
        if key.default is not None and not isinstance(key.default, str):
            node["default"] = key.default
        if key.choices and key.type == "string":
            node["enum"] = list(key.choices)
    kids = _children(path)
    if kids:
        node["type"] = "object"
        node["properties"] = {k: _node(f"{path}.{k}" if path else k) for k in kids}
        node["additionalProperties"] = False
    if f"{path}.*" in KEYS:
        node["additionalProperties"] = _node(f"{path}.*")
    items = [p for p in KEYS if p.rsplit(".", 1)[0] == f"{path}[]"]
    if items:
        node["items"] = {"type": "object", "additionalProperties": False,
                         "properties": {p.rsplit(".", 1)[1]: _node(p) for p in items}}
    return node


def json_schema() -> dict:
    """A JSON Schema (draft 2020-12) of the spec."""
    top = _node("")
    top.pop("description", None)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": "velgain spec", **top}


def json_schema_text() -> str:
    return json.dumps(json_schema(), indent=2)


def markdown() -> str:
    """The reference page (docs/spec.md)."""
    lines = ["# velgain spec reference", "",
             "Generated by `velgain spec --reference` from `velgain_cli/spec/reference.py`; a "
             "test keeps it equal to the keys the parser accepts. `velgain spec --schema` prints "
             "the same as a JSON Schema. Key paths: `a.b` nested, `a[]` list items, `a.*` "
             "entries whose names you choose.", "",
             "| key | type | default | unit | meaning |", "|---|---|---|---|---|"]
    for path, k in KEYS.items():
        typ = k.type + (f" ({' / '.join(k.choices)})" if k.choices else "")
        default = "" if k.default is None else f"`{json.dumps(k.default)}`" \
            if not isinstance(k.default, str) else k.default
        lines.append(f"| `{path}` | {typ} | {default} | {k.unit} | {k.meaning} |")
    return "\n".join(lines) + "\n"
