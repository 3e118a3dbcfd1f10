"""Model loading: URDF or MJCF → a compiled MuJoCo model we can trust.

URDF is translated and cleaned (:mod:`velgain_cli.model.urdf`), degenerate dummy inertias are
repaired (:mod:`velgain_cli.model.inertia`), and the model is compiled through
:class:`mujoco.MjSpec` with ``fusestatic`` off, so that links joined by fixed joints stay bodies of
their own instead of being welded into the world. The compiled total mass is checked against the
sum of the file's link masses.
"""

from __future__ import annotations

import hashlib
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from velgain_cli.errors import ModelError
from velgain_cli.model.couplings import (
    JointCoupling,
    _refuse_equalities,
    joint_couplings,
    refuse_cycles,
)
from velgain_cli.model.finite import refuse_non_finite
from velgain_cli.model.inertia import InertiaRepair, _compile_repaired, _finite_inertias
from velgain_cli.model.messages import ModelWarning, _first_line_mujoco, _mujoco_warning
from velgain_cli.model.mjcf import _range_notes, _tendon_notes
from velgain_cli.model.shipped import resolve_model
from velgain_cli.model.urdf import _urdf_spec


@dataclass(frozen=True, eq=False)
class LoadedModel:
    """A compiled model and where it came from.

    Attributes:
        path: the model file.
        kind: ``"mjcf"`` or ``"urdf"``.
        spec: the :class:`mujoco.MjSpec` it was compiled from (edited by parameter sweeps).
        model: the compiled :class:`mujoco.MjModel`.
        sha256: hash of the file's bytes.
        file_mass: total mass stated by the file [kg] (URDF: sum of link masses), or None.
        notes: warnings raised while loading (also issued as :class:`ModelWarning`).
        repairs: the links whose inertia was repaired (see :func:`load_model`).
        couplings: joints tied to others (URDF mimic, MJCF joint and fixed-tendon equalities).
    """

    path: Path
    kind: str
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    sha256: str
    file_mass: float | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)
    repairs: tuple[InertiaRepair, ...] = field(default_factory=tuple)
    couplings: tuple[JointCoupling, ...] = field(default_factory=tuple)
    #: MJCF geoms dropped as visual only (no contact; a mass they gave their body is kept in
    #: the body's inertia), with the meshes, materials and textures only they used.
    visual_geoms: tuple[str, ...] = field(default_factory=tuple)

    @property
    def name(self) -> str:
        return self.path.stem


def load_model(path: str | Path, floating_base: bool = False,
               strict_inertia: bool = False, visual: bool = False) -> LoadedModel:
    """Load an MJCF or URDF file.

    Inertias MuJoCo would refuse (principal moments breaking the triangle inequality, negative or
    zero moments of a full inertia, moving links without mass or inertia) are replaced by the
    nearest valid ones, with one :class:`ModelWarning` naming the links and the size of each
    change; ``strict_inertia`` refuses them instead. Joint couplings (URDF ``<mimic>``, MJCF joint
    and fixed-tendon equalities) are recorded in :attr:`LoadedModel.couplings` and noted: the
    binder eliminates each dependent joint (it follows the joints it is tied to). Other equality
    constraints (connect, weld, spatial tendons) and links a URDF does not connect to its tree
    are refused; inverted joint ranges are warned about.

    Args:
        path: model file (``.xml``/``.mjcf`` or ``.urdf``), or the name of a shipped model.
        floating_base: give the root body a free joint (a robot that stands, not a bolted arm).
        strict_inertia: refuse, rather than repair, inertias MuJoCo would refuse.
        visual: keep an MJCF's visual elements. By default mesh geoms that neither collide nor
            are referenced are dropped before compiling, with the meshes, materials and textures
            only they use (:attr:`LoadedModel.visual_geoms`): a body whose inertia MuJoCo infers
            from such a geom (a mesh's volume) keeps that inertia, read once here; the
            dynamics are the same and no sweep or design recompiles the meshes.

    Raises:
        ModelError: the file is missing, unreadable, does not compile, loses mass, or uses a
            feature velgain does not honour.
    """
    path = resolve_model(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise ModelError(f"{path}: cannot read: {e.strerror}") from e
    sha = hashlib.sha256(data).hexdigest()
    head = data[:4096].decode("utf-8", "replace")
    kind = "urdf" if path.suffix.lower() == ".urdf" or "<robot" in head else "mjcf"
    # MuJoCo's warnings while reading and compiling (e.g. "XML contains a 'NaN'") are held back
    # and shown only for a model that is accepted: a refused one says it in its one error line
    said: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(said.append)
    try:
        loaded = None
        if kind == "urdf":
            _refuse_xacro(path, data)
            try:
                loaded = _load(path, kind, sha, floating_base, strict_inertia, visual, cached=True)
            except ModelError as e:
                if not getattr(e, "cache_hit", False):
                    raise
                # a translation from the cache that does not build the file's robot: the
                # cache's fault, never the user's file: translated again (the entry rewritten)
                said.clear()
        if loaded is None:
            loaded = _load(path, kind, sha, floating_base, strict_inertia, visual, cached=False)
    finally:
        mujoco.set_mju_user_warning(previous)
    for w in said:
        _mujoco_warning(w)
    return loaded


def _load(path: Path, kind: str, sha: str, floating_base: bool, strict_inertia: bool,
          visual: bool, cached: bool) -> LoadedModel:
    """:func:`load_model` from the file's kind and hash (URDF: the cache asked if ``cached``);
    a ModelError of a model built from a cached translation carries ``cache_hit``."""
    notes: list[str] = []
    file_mass = None
    hit = False
    if kind == "urdf":
        spec, file_mass, hit = _urdf_spec(path, notes, sha, cached)
        if hit:
            try:
                return _built(path, kind, spec, sha, file_mass, notes, floating_base,
                              strict_inertia, visual)
            except ModelError as e:
                e.cache_hit = True  # type: ignore[attr-defined]
                raise
    else:
        try:
            spec = mujoco.MjSpec.from_file(str(path))
        except Exception as e:  # mujoco raises ValueError with the element and line
            raise ModelError(f"{path}: not a valid MJCF model: {_first_line_mujoco(e)}") from e
    return _built(path, kind, spec, sha, file_mass, notes, floating_base, strict_inertia, visual)


def _built(path: Path, kind: str, spec: mujoco.MjSpec, sha: str, file_mass: float | None,
           notes: list[str], floating_base: bool, strict_inertia: bool,
           visual: bool) -> LoadedModel:
    visual_geoms = () if visual or kind == "urdf" else _discard_visual(spec, path)
    _finite_inertias(spec, path)
    if floating_base:
        _add_free_joint(spec, path)
    repairs: list[InertiaRepair] = []
    model = _compile_repaired(spec, path, strict_inertia, repairs)
    refuse_non_finite(model, path)
    _refuse_equalities(model, path)
    couplings = joint_couplings(model)
    refuse_cycles(couplings, path)
    if couplings:
        notes.append(f"{path.name}: {len(couplings)} joint coupling(s): each dependent joint "
                     "follows the joints it is tied to (a coupling none of whose joints "
                     "balances is held): "
                     + "; ".join(c.describe() for c in couplings[:8])
                     + (f"; … and {len(couplings) - 8} more" if len(couplings) > 8 else ""))
    if kind == "mjcf":
        notes += _range_notes(model, path)
        notes += _tendon_notes(model, path)
    added = sum(r.mass_added for r in repairs)
    if file_mass is not None:
        got = float(model.body_subtreemass[0])
        if not np.isclose(got, file_mass + added, rtol=1e-9, atol=1e-12):
            raise ModelError(
                f"{path}: compiled total mass {got:.6g} kg differs from the file's "
                f"{file_mass:.6g} kg (a link was fused into the world or dropped)"
            )
    if repairs:
        total = float(model.body_subtreemass[0])
        shown = "; ".join(r.describe() for r in repairs[:10])
        if len(repairs) > 10:
            shown += f"; … and {len(repairs) - 10} more"
        mass = (f"mass added {added:.3g} kg ({added / total:.1e} of {total:.6g} kg)"
                if added > 0 else "no mass added")
        notes.append(
            f"{path.name}: repaired the inertia of {len(repairs)} link(s) that MuJoCo would refuse "
            f"(nearest valid inertia): {shown}; {mass}. Refuse instead with velgain "
            "--strict-inertia (or the spec's strict_inertia: true)."
        )
    for n in notes:
        warnings.warn(n, ModelWarning, stacklevel=2)
    return LoadedModel(path, kind, spec, model, sha, file_mass, tuple(notes), tuple(repairs),
                       tuple(couplings), visual_geoms)


def _discard_visual(spec: mujoco.MjSpec, path: Path) -> tuple[str, ...]:
    """Drop the mesh geoms that only draw the robot (neither colliding nor referenced) and the
    meshes, materials and textures then unused (MuJoCo's ``MjSpec.discard_visual``, which
    reads a mesh only where a body's inertia is inferred from it, and writes that inertia into
    the body); the names of the dropped geoms."""
    if not spec.geoms and not spec.meshes and not spec.textures:
        return ()
    before = {g.name for g in spec.geoms if g.name}
    # primitive shapes cost nothing and say where a body is (a contact point is checked against
    # them): kept, marked as colliding while MuJoCo discards the rest
    marked = [g for g in spec.geoms if not g.contype and not g.conaffinity
              and g.type not in (mujoco.mjtGeom.mjGEOM_MESH, mujoco.mjtGeom.mjGEOM_SDF)]
    for g in marked:
        g.contype = 1
    try:
        spec.discard_visual()
    except Exception as e:  # a mesh that a body's inertia needs cannot be read
        raise ModelError(f"{path}: not a valid MJCF model: {_first_line_mujoco(e)}") from e
    finally:
        for g in marked:
            g.contype = 0
    return tuple(sorted(before - {g.name for g in spec.geoms if g.name}))


def _refuse_xacro(path: Path, data: bytes) -> None:
    """An unexpanded xacro file (``xacro:`` elements, ``${…}`` expressions, a ``.xacro`` name)
    is refused saying so, instead of failing later on a macro's unresolved names."""
    import re

    # outside comments (expanded URDFs keep commented-out ${…}), and not the xmlns:xacro
    # declaration alone (expanded URDFs often keep it)
    text = re.sub(r"<!--.*?-->", "", data[:1_000_000].decode("utf-8", "replace"), flags=re.S)
    marks = [m for m, hit in (("xacro: elements", "<xacro:" in text),
                              ("${…} expressions", "${" in text),
                              ("$(…) substitutions", "$(find " in text or "$(arg " in text),
                              ("a .xacro name", path.name.lower().endswith(".xacro")))
             if hit]
    if marks:
        out = path.name[: -len(".xacro")] if path.name.lower().endswith(".xacro") else \
            f"{path.stem}_expanded.urdf"
        if not out.lower().endswith(".urdf"):
            out += ".urdf"
        raise ModelError(f"{path}: looks like an unexpanded xacro file ({', '.join(marks)}); "
                         f"expand it first (xacro {path.name} > {out}) and give velgain the .urdf")


def _add_free_joint(spec: mujoco.MjSpec, path: Path) -> None:
    root = spec.worldbody.first_body()
    if root is None:
        raise ModelError(f"{path}: floating_base: the model has no body")
    first = root.first_joint()
    if first is not None:
        J = mujoco.mjtJoint
        kinds = sorted(int(j.type) for j in root.joints)
        if first.type == J.mjJNT_FREE or kinds == sorted([int(J.mjJNT_SLIDE), int(J.mjJNT_SLIDE),
                                                          int(J.mjJNT_HINGE)]):
            return  # a free joint already, or a planar floating base (two slides and a hinge)
        raise ModelError(
            f"{path}: floating_base: root body '{root.name}' already has joint '{first.name}', "
            "which is neither a free joint nor part of a planar root (two slides and a hinge); "
            "remove the joint, or stand the robot on a contact joint (contact.joint) with "
            "floating_base: false"
        )
    root.add_freejoint(name="root")
    for key in spec.keys:  # the free joint's 7 numbers lead qpos now (the root body's pose)
        if len(key.qpos):
            key.qpos = np.concatenate([root.pos, root.quat, key.qpos])
        if len(key.qvel):
            key.qvel = np.concatenate([np.zeros(6), key.qvel])
