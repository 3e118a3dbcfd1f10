"""Model loading: URDF or MJCF → a compiled MuJoCo model we can trust.

URDF goes through yourdfpy (which reads it without touching meshes), is cleaned (visual and
collision geometry dropped, degenerate dummy inertias repaired) and compiled through
:class:`mujoco.MjSpec` with ``fusestatic`` off, so that links joined by fixed joints stay bodies of
their own instead of being welded into the world. The compiled total mass is checked against the
sum of the file's link masses.
"""

from __future__ import annotations

import hashlib
import warnings
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from .errors import ModelError, UnknownName

#: Links at or below this mass [kg] with a non-positive-definite inertia are repaired.
DUMMY_MASS = 1e-5


def _models_dir() -> Path:
    """Where the shipped models are.

    An installed wheel carries them as the package data ``velgain_cli/models/`` (found with
    :mod:`importlib.resources`); a source checkout (editable install, or the tree on ``PYTHONPATH``)
    has no such directory and reads its own top-level ``models/``.
    """
    packaged = resources.files("velgain_cli") / "models"
    if isinstance(packaged, Path) and packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parent.parent / "models"


#: The directory of the shipped models (``*.xml``/``*.urdf`` with their ``*.yaml`` specs).
MODELS_DIR = _models_dir()


class ModelWarning(UserWarning):
    """Something about the model the user should know, that does not stop the analysis."""


@dataclass(frozen=True)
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
    """

    path: Path
    kind: str
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    sha256: str
    file_mass: float | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def name(self) -> str:
        return self.path.stem


def shipped_models() -> dict[str, Path]:
    """The shipped models (:data:`MODELS_DIR`): name → path (MJCF ``*.xml`` and ``*.urdf``)."""
    if not MODELS_DIR.is_dir():
        return {}
    return {p.stem: p for p in sorted(MODELS_DIR.iterdir()) if p.suffix in (".xml", ".urdf")}


def hyq_urdf() -> Path:
    """The HyQ URDF shipped by the ``example-robot-data`` package (Apache-2.0)."""
    from importlib import metadata

    rel = "share/example-robot-data/robots/hyq_description/robots/hyq_no_sensors.urdf"
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        raise ModelError("hyq: the example-robot-data package is not installed") from None
    for f in dist.files or []:
        if str(f).endswith(rel):
            return Path(str(dist.locate_file(f)))
    raise ModelError(f"hyq: example-robot-data has no {rel}")


def resolve_model(name_or_path: str | Path) -> Path:
    """A model file path from a path or the name of a shipped model (``hyq`` included)."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    if str(name_or_path) == "hyq":
        return hyq_urdf()
    shipped = shipped_models()
    if str(name_or_path) in shipped:
        return shipped[str(name_or_path)]
    if p.exists():
        raise ModelError(f"{p}: is not a file")
    if p.suffix or "/" in str(name_or_path):
        raise ModelError(f"{p}: no such model file")
    raise UnknownName("model", str(name_or_path), [*shipped, "hyq"], where="MODEL")


def _first_line_mujoco(e: Exception) -> str:
    return "; ".join(s.strip() for s in str(e).replace("Error: ", "").splitlines() if s.strip())


def load_model(path: str | Path, floating_base: bool = False) -> LoadedModel:
    """Load an MJCF or URDF file.

    Args:
        path: model file (``.xml``/``.mjcf`` or ``.urdf``), or the name of a shipped model.
        floating_base: give the root body a free joint (a robot that stands, not a bolted arm).

    Raises:
        ModelError: the file is missing, unreadable, does not compile, or loses mass.
    """
    path = resolve_model(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise ModelError(f"{path}: cannot read: {e.strerror}") from e
    sha = hashlib.sha256(data).hexdigest()
    head = data[:4096].decode("utf-8", "replace")
    kind = "urdf" if path.suffix.lower() == ".urdf" or "<robot" in head else "mjcf"
    notes: list[str] = []
    file_mass = None
    if kind == "urdf":
        spec, file_mass = _urdf_spec(path, notes)
    else:
        try:
            spec = mujoco.MjSpec.from_file(str(path))
        except Exception as e:  # mujoco raises ValueError with the element and line
            raise ModelError(f"{path}: not a valid MJCF model: {_first_line_mujoco(e)}") from e
    if floating_base:
        _add_free_joint(spec, path)
    try:
        model = spec.compile()
    except Exception as e:
        raise ModelError(f"{path}: MuJoCo cannot compile it: {_first_line_mujoco(e)}") from e
    if file_mass is not None:
        got = float(model.body_subtreemass[0])
        if not np.isclose(got, file_mass, rtol=1e-6, atol=1e-9):
            raise ModelError(
                f"{path}: compiled total mass {got:.6g} kg differs from the file's "
                f"{file_mass:.6g} kg (a link was fused into the world or dropped)"
            )
    for n in notes:
        warnings.warn(n, ModelWarning, stacklevel=2)
    return LoadedModel(path, kind, spec, model, sha, file_mass, tuple(notes))


def _add_free_joint(spec: mujoco.MjSpec, path: Path) -> None:
    root = spec.worldbody.first_body()
    if root is None:
        raise ModelError(f"{path}: floating_base: the model has no body")
    first = root.first_joint()
    if first is not None:
        if first.type == mujoco.mjtJoint.mjJNT_FREE:
            return
        raise ModelError(
            f"{path}: floating_base: root body '{root.name}' already has joint '{first.name}'; "
            "set floating_base: false or remove the joint"
        )
    root.add_freejoint(name="root")


def _urdf_spec(path: Path, notes: list[str]) -> tuple[mujoco.MjSpec, float]:
    import logging
    import xml.etree.ElementTree as ET

    import yourdfpy

    try:
        ET.fromstring(path.read_bytes())
    except ET.ParseError as e:
        raise ModelError(f"{path}: not a valid URDF file: XML error: {e}") from None
    logging.getLogger("yourdfpy").setLevel(logging.CRITICAL)
    try:
        urdf = yourdfpy.URDF.load(
            str(path),
            build_scene_graph=False,
            build_collision_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
        )
    except Exception as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise ModelError(f"{path}: not a valid URDF file: {msg}") from e
    if urdf.robot is None or not urdf.robot.links:
        raise ModelError(f"{path}: URDF has no links")
    repaired, total = [], 0.0
    for link in urdf.robot.links:
        link.visuals = []
        link.collisions = []
        inertial = link.inertial
        if inertial is None:
            continue
        mass = float(inertial.mass)
        if not np.isfinite(mass) or mass < 0:
            raise ModelError(f"{path}: link '{link.name}': mass {mass} is not a finite value >= 0")
        total += mass
        inertia = np.asarray(inertial.inertia, dtype=float)
        eig = np.linalg.eigvalsh(inertia)
        scale = max(abs(eig).max(), 1e-300)
        if mass <= DUMMY_MASS and (eig.min() <= 1e-9 * scale or not _triangle(eig)):
            inertial.inertia = np.eye(3) * max(mass * 1e-4, 1e-12)
            repaired.append(link.name)
        elif eig.min() < -1e-9 * scale or not _triangle(eig):
            raise ModelError(
                f"{path}: link '{link.name}': inertia is not physical (eigenvalues "
                f"{np.array2string(eig, precision=3)} kg m^2 must be >= 0 and satisfy the "
                f"triangle inequality) for mass {mass} kg"
            )
    if repaired:
        notes.append(
            f"{path.name}: repaired the rank-deficient inertia of {len(repaired)} dummy link(s) "
            f"(mass <= {DUMMY_MASS:g} kg): {', '.join(repaired)}"
        )
    xml = urdf.write_xml_string().decode()
    marker = "<mujoco><compiler fusestatic=\"false\" discardvisual=\"true\" " \
        "balanceinertia=\"false\" strippath=\"true\"/></mujoco>"
    i = xml.index(">", xml.index("<robot")) + 1
    xml = xml[:i] + marker + xml[i:]
    try:
        spec = mujoco.MjSpec.from_string(xml)
    except Exception as e:
        raise ModelError(f"{path}: MuJoCo cannot read the URDF: {_first_line_mujoco(e)}") from e
    return spec, total


def _triangle(eig: np.ndarray) -> bool:
    a, b, c = np.sort(eig)
    return a + b >= c * (1 - 1e-9)


# ---- names and coordinates ---------------------------------------------------------------

JOINT_KIND = {
    int(mujoco.mjtJoint.mjJNT_FREE): "free",
    int(mujoco.mjtJoint.mjJNT_BALL): "ball",
    int(mujoco.mjtJoint.mjJNT_SLIDE): "slide",
    int(mujoco.mjtJoint.mjJNT_HINGE): "hinge",
}


def joint_names(model: mujoco.MjModel) -> list[str]:
    return [model.joint(i).name for i in range(model.njnt)]


def body_names(model: mujoco.MjModel) -> list[str]:
    return [model.body(i).name for i in range(model.nbody)]


def joint_id(model: mujoco.MjModel, name: str, where: str = "") -> int:
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    if jid < 0:
        raise UnknownName("joint", name, [n for n in joint_names(model) if n], where)
    return jid


def body_id(model: mujoco.MjModel, name: str, where: str = "") -> int:
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    if bid < 0:
        raise UnknownName("body", name, [n for n in body_names(model) if n], where)
    return bid


def joint_kind(model: mujoco.MjModel, jid: int) -> str:
    return JOINT_KIND[int(model.jnt_type[jid])]


def joint_dofs(model: mujoco.MjModel, jid: int) -> np.ndarray:
    """The velocity (dof) indices of joint ``jid``."""
    n = {"free": 6, "ball": 3, "slide": 1, "hinge": 1}[joint_kind(model, jid)]
    a = int(model.jnt_dofadr[jid])
    return np.arange(a, a + n)


def joint_qpos(model: mujoco.MjModel, jid: int) -> np.ndarray:
    """The position (qpos) indices of joint ``jid``."""
    n = {"free": 7, "ball": 4, "slide": 1, "hinge": 1}[joint_kind(model, jid)]
    a = int(model.jnt_qposadr[jid])
    return np.arange(a, a + n)


def limit_warnings(model: mujoco.MjModel, qpos: np.ndarray) -> list[str]:
    """Joints of 1-DoF type whose value in ``qpos`` lies outside their range (warn, don't refuse)."""
    out = []
    for j in range(model.njnt):
        if not model.jnt_limited[j] or joint_kind(model, j) not in ("hinge", "slide"):
            continue
        lo, hi = model.jnt_range[j]
        v = float(qpos[model.jnt_qposadr[j]])
        if v < lo - 1e-9 or v > hi + 1e-9:
            unit = "rad" if joint_kind(model, j) == "hinge" else "m"
            out.append(
                f"joint '{model.joint(j).name}' = {v:.4g} {unit} is outside its range "
                f"[{lo:.4g}, {hi:.4g}]"
            )
    return out
