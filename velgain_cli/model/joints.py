"""Joint and body lookups of a compiled model: names, ids (unknown names refused with the
closest valid ones), joint kinds, their dof and qpos indices, and joint values outside their
ranges (warned about, not refused)."""

from __future__ import annotations

from collections.abc import Collection

import mujoco
import numpy as np

from velgain_cli.errors import UnknownName
from velgain_cli.names import JOINT_NQ, JOINT_NV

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


def qpos_labels(model: mujoco.MjModel) -> list[str]:
    """A label per qpos column: its joint's name (``name[i]`` for ball and free joints)."""
    cols = [""] * model.nq
    for j in range(model.njnt):
        idx = joint_qpos(model, j)
        for i, c in enumerate(idx):
            cols[c] = model.joint(j).name if len(idx) == 1 else f"{model.joint(j).name}[{i}]"
    return cols


def joint_kind(model: mujoco.MjModel, jid: int) -> str:
    return JOINT_KIND[int(model.jnt_type[jid])]


def joint_dofs(model: mujoco.MjModel, jid: int) -> np.ndarray:
    """The velocity (dof) indices of joint ``jid``."""
    n = JOINT_NV[joint_kind(model, jid)]
    a = int(model.jnt_dofadr[jid])
    return np.arange(a, a + n)


def joint_qpos(model: mujoco.MjModel, jid: int) -> np.ndarray:
    """The position (qpos) indices of joint ``jid``."""
    n = JOINT_NQ[joint_kind(model, jid)]
    a = int(model.jnt_qposadr[jid])
    return np.arange(a, a + n)


def limit_warnings(model: mujoco.MjModel, qpos: np.ndarray,
                   skip: Collection[str] = ()) -> list[str]:
    """Joints of 1-DoF type whose value in ``qpos`` lies outside their range (warn, don't refuse);
    ``skip``: names of joints not to report (the axes of a run, whose values replace qpos's)."""
    out = []
    for j in range(model.njnt):
        if not model.jnt_limited[j] or joint_kind(model, j) not in ("hinge", "slide") \
                or model.joint(j).name in skip:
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
