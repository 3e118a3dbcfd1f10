"""Model loading: URDF or MJCF → a compiled MuJoCo model we can trust.

URDF goes through yourdfpy (which reads it without touching meshes), is cleaned (visual and
collision geometry dropped, degenerate dummy inertias repaired) and compiled through
:class:`mujoco.MjSpec` with ``fusestatic`` off, so that links joined by fixed joints stay bodies of
their own instead of being welded into the world. The compiled total mass is checked against the
sum of the file's link masses.

One job per module, bottom-up: :mod:`~velgain_cli.model.messages` (MuJoCo's warnings and errors
as velgain's), :mod:`~velgain_cli.model.shipped` (models by name),
:mod:`~velgain_cli.model.joints` (joint and body lookups), :mod:`~velgain_cli.model.couplings`
(mimic joints and joint equalities), :mod:`~velgain_cli.model.inertia` (inertia repair),
:mod:`~velgain_cli.model.mjcf` (MJCF notes),
:mod:`~velgain_cli.model.keyframes` (keyframes), :mod:`~velgain_cli.model.urdf` (URDF translation,
checks and cache), :mod:`~velgain_cli.model.load` (:func:`load_model`). The names below are the
package's face; ``cache_dir``, ``cache_read`` and ``cache_write`` live in :mod:`velgain_cli.runtime.cache`.
"""

from __future__ import annotations

from velgain_cli.model.couplings import JointCoupling, apply_couplings, joint_couplings
from velgain_cli.model.inertia import InertiaRepair
from velgain_cli.model.joints import (
    JOINT_KIND,
    body_id,
    body_names,
    joint_dofs,
    joint_id,
    joint_kind,
    joint_names,
    joint_qpos,
    limit_warnings,
    qpos_labels,
)
from velgain_cli.model.keyframes import KEY, keyframe_names, keyframe_qpos
from velgain_cli.model.load import LoadedModel, load_model
from velgain_cli.model.messages import ModelWarning, MujocoWarning, warn_model
from velgain_cli.model.shipped import MODELS_DIR, ROBOTS, hyq_urdf, resolve_model, robot_urdf, shipped_models
from velgain_cli.runtime.cache import cache_dir, cache_read, cache_write

__all__ = [
    "JOINT_KIND", "KEY", "MODELS_DIR", "ROBOTS", "InertiaRepair", "JointCoupling", "LoadedModel",
    "ModelWarning", "MujocoWarning", "apply_couplings", "body_id", "body_names", "cache_dir",
    "cache_read", "cache_write", "hyq_urdf", "joint_couplings", "joint_dofs", "joint_id",
    "joint_kind", "joint_names", "joint_qpos", "keyframe_names", "keyframe_qpos",
    "limit_warnings", "load_model", "qpos_labels", "resolve_model", "robot_urdf",
    "shipped_models", "warn_model",
]
