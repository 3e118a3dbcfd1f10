"""Mappings: independent coordinates θ → the model's q, the velocity map G = ∂q̇/∂θ̇ and the
contact point's motion. Every contact kind is one module here, holding its mapping and its
binder (spec → problem), registered in :mod:`.registry`; the gain code stays one.

Adding a contact kind: one module, one import line below, and its spec keys (spec.py).
"""

from . import (  # noqa: F401  (each registers itself)
    area,
    floating,
    planar,
    point,
    rolling,
    rolling3d,
    sole3d,
    stance,
    welded,
)
from .base import Mapping, MapResult, SimConstraints
from .point import PointContact
from .registry import REGISTRY, binder_for, contact_types

__all__ = ["Mapping", "MapResult", "SimConstraints", "PointContact", "REGISTRY", "binder_for",
           "contact_types"]
