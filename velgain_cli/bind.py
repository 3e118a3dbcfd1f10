"""Binding a spec to a model: the registry dispatch above the contact kinds' binders.

:func:`build_problem` loads the model and spec; :func:`bind` hands the spec's contact to the
binder registered for it (:mod:`velgain_cli.mappings.registry`). The result, a
:class:`~velgain_cli.problem.Problem`, is everything the evaluator needs: the mapping
(θ → q, G), the frame, the balancing directions (actuated joints, then virtual joints, Eq. 21)
and the metric.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco

from velgain_cli import model as mdl
from velgain_cli.arguments import arg
from velgain_cli.errors import InputError, ModelError, SpecError
from velgain_cli.mappings import binder_for
from velgain_cli.mappings.coupled import honour
from velgain_cli.problem import Problem, joint_value
from velgain_cli.spec import Contact, Spec, load_spec

__all__ = ["Problem", "bind", "build_problem", "find_spec_for", "joint_value"]


# ---- building -------------------------------------------------------------------------------


#: Refuse inertias MuJoCo would refuse in every load of this process (``velgain
#: --strict-inertia``); a spec's ``strict_inertia: true`` does so for its model.
STRICT_INERTIA = False


def resolve_spec(spec_arg: str | Path) -> Path:
    """A spec file: a path, or the name of a shipped spec (``velgain models`` lists them, e.g.
    ``triple_pendulum_design``) when no such file exists here."""
    p = Path(spec_arg)
    if p.exists() or p.suffix or "/" in str(spec_arg):
        return p
    shipped = Path(mdl.MODELS_DIR) / f"{spec_arg}.yaml"
    return shipped if shipped.is_file() else p


def stance_preset(model_arg: str | Path | None) -> Path | None:
    """The shipped stance preset (``models/stance/<name>.yaml``) of a robot given by name (not
    a file): ``velgain gains go1`` stands Go1 on its preset's two feet."""
    if model_arg is None or Path(model_arg).exists() or Path(str(model_arg)).suffix:
        return None
    p = Path(mdl.MODELS_DIR) / "stance" / f"{model_arg}.yaml"
    return p if p.is_file() else None


def find_spec_for(model_path: Path) -> Path | None:
    """The spec shipped beside a model: same stem, ``.yaml``."""
    p = model_path.with_suffix(".yaml")
    return p if p.is_file() else None


def build_problem(model_arg: str | Path | None, spec_arg: str | Path | None,
                  strict_inertia: bool = False, level: bool = False,
                  balanced: bool = False) -> Problem:
    """Load the model and spec and bind them.

    The model comes from ``MODEL`` (a path or a shipped model's name), else from the spec's
    ``model:``. Without ``-s``, a robot named with a shipped stance preset stands on that preset
    (:func:`stance_preset`), a model with a spec beside it (same name, ``.yaml``) uses that,
    else the default: the root body's first joint is the contact and every other joint
    balances.
    ``strict_inertia`` (the CLI's ``--strict-inertia``; or the spec's ``strict_inertia: true``)
    refuses inertias MuJoCo would refuse instead of repairing them. ``level`` and ``balanced``
    (``--level``, ``--balanced``) switch on the spec keys of the same names.
    """
    strict_inertia = strict_inertia or STRICT_INERTIA
    if spec_arg is None:  # a robot named, with a shipped stance preset: that preset
        spec_arg = stance_preset(model_arg)
    spec = load_spec(resolve_spec(spec_arg)) if spec_arg is not None else None
    if model_arg is None:
        mp = spec.model_path() if spec is not None else None
        if spec is None or mp is None:
            raise InputError(f"{arg('model')}: no model given, and the spec names none (model: ...)")
        if not mp.is_file() and spec.model in mdl.ROBOTS:  # a robot named, not a file
            path = mdl.resolve_model(str(spec.model))
        elif not mp.is_file():
            raise ModelError(f"{spec.path}: model: {spec.model}: no such file ({mp})")
        else:
            path = mp
    else:
        path = mdl.resolve_model(model_arg)
    assert path is not None
    if spec is None:
        found = find_spec_for(path)
        spec = load_spec(found) if found else Spec()
    if level or balanced:
        spec = dataclasses.replace(spec, level=True, balanced=spec.balanced or balanced)
    loaded = mdl.load_model(path, floating_base=spec.floating_base,
                            strict_inertia=strict_inertia or spec.strict_inertia)
    return _base_options_apply(bind(loaded, spec), level, balanced)


def _base_options_apply(problem: Problem, level: bool, balanced: bool) -> Problem:
    """``problem``, or a refusal of ``level`` / ``balanced`` (option or spec key) where the
    contact places no free-floating base for them to turn (a fixed base: they would do
    nothing, the CoM left where the joints put it)."""
    spec = problem.spec
    if not (spec.level or spec.balanced) or \
            problem.mapping.base_pose(problem.model.qpos0.copy()) is not None:
        return problem
    key = "balanced" if balanced or (spec.balanced and not level) else "level"
    what = arg(key) if balanced or level else f"{spec.path or 'spec'}: {key}: true"
    does = ("turns a free-floating base about its contact until the CoM is above it"
            if key == "balanced" else "turns a free-floating base so that its contact is level")
    kind = spec.contact.type if spec.contact is not None else "point"
    joints = ", ".join(problem.contact_joints) or "none"
    raise InputError(f"{what}: {does}; {problem.loaded.path.name}'s {kind} contact places no "
                     f"such base (contact joints: {joints}), so it would do nothing: set the "
                     f"contact joint with {arg('q')} (velgain controller solves it for the CoM "
                     "above the contact), or give a spec with floating_base: true")


def bind(loaded: mdl.LoadedModel, spec: Spec) -> Problem:
    """Bind a parsed spec to a loaded model through the contact kind's registered binder."""
    m = loaded.model
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    contact = spec.contact if spec.contact is not None else _default_contact(m)
    where = f"{spec.path}: contact" if spec.path else "contact"
    if spec.contact is not None:
        return honour(binder_for(contact, m, where).bind(loaded, spec, contact, d))
    try:
        return honour(binder_for(contact, m, where).bind(loaded, spec, contact, d))
    except SpecError as e:
        j = m.joint(contact.joints[0])
        raise SpecError(
            f"{e} [no spec given: the default contact is joint '{j.name}', the first joint of "
            f"body '{m.body(int(m.jnt_bodyid[j.id])).name}', welded to the world; a robot standing on its "
            f"feet needs a spec ({arg('spec')}) with floating_base: true and contact: body + point or "
            "points (velgain spec --reference), or velgain stance]") from None


def _welded(m: mujoco.MjModel, b: int) -> bool:
    """Body ``b`` hangs from the world through bodies without joints (or directly)."""
    p = int(m.body_parentid[b])
    while p != 0:
        if m.body_jntnum[p] > 0:
            return False
        p = int(m.body_parentid[p])
    return True


def _default_contact(m: mujoco.MjModel) -> Contact:
    """The first joint of the first jointed body welded to the world (a URDF's fixed base link
    is ground), if it is a hinge or a ball joint."""
    if m.njnt == 0:
        raise SpecError("the model has no joints: nothing moves, so there is nothing to balance "
                        "with (a robot needs joints besides its contact)")
    why = "no jointed body hangs from the world"
    for b in range(1, m.nbody):
        if m.body_jntnum[b] > 0 and _welded(m, b):
            j = int(m.body_jntadr[b])
            kind = mdl.joint_kind(m, j)
            if kind in ("hinge", "ball"):
                return Contact("point", (m.joint(j).name,))
            what = "a floating base" if kind == "free" else "neither a hinge nor a ball joint"
            why = (f"the model's root body '{m.body(b).name}' moves on {kind} joint "
                   f"'{m.joint(j).name}' ({what}), not a joint to stand on")
            break
    raise SpecError(f"no spec given and {why}; give a spec ({arg('spec', value='SPEC')}) with "
                    "contact: — on a floating base, a body + point or points the robot stands "
                    "on (velgain spec --reference)")
