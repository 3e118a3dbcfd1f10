"""Mappings: independent coordinates θ → the model's q, the velocity map G = ∂q̇/∂θ̇ and the
contact point's motion. Every contact kind is one of these; the gain code stays one.
"""

from .base import Mapping, MapResult
from .point import PointContact

__all__ = ["Mapping", "MapResult", "PointContact"]
