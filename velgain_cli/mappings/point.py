"""Sharp-point and knife-edge contact: the contact is a joint of the model.

θ is a selection of the robot's own dofs (passive contact joint, then the actuated joints), so
G is a selection matrix and the contact point — on the contact joint's axis — does not move.
"""

from __future__ import annotations

import numpy as np

from .base import Mapping, MapResult


class PointContact(Mapping):
    """Contact joint(s) at a fixed world point.

    Args:
        names: θ names (one per dof).
        passive, actuated: indices into θ.
        dofs: robot-dof index of each θ.
        anchor: (3,) the contact point in the world [m].
    """

    def __init__(self, names, passive, actuated, dofs, anchor) -> None:
        self.names = tuple(names)
        self.passive = np.asarray(passive, int)
        self.actuated = np.asarray(actuated, int)
        self.dofs = np.asarray(dofs, int)
        self.anchor = np.asarray(anchor, float)

    def apply(self, qpos: np.ndarray) -> MapResult:
        contact = np.broadcast_to(self.anchor, (qpos.shape[0], 3))
        return MapResult(qpos, None, contact, None)
