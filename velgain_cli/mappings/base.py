"""The mapping interface (design document §1)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MapResult:
    """A mapping evaluated at N configurations.

    Attributes:
        qpos: (N, nq) full model configurations (dependent joints filled in).
        G: (N, nr, nθ) velocity map from θ̇ to the robot's dofs, or None when the mapping is a
            plain selection of dofs (:attr:`Mapping.dofs`), which the evaluator then indexes.
        contact: (N, 3) contact point in the world [m].
        contact_rate: (N, 3, nθ) the contact point's velocity per unit θ̇ [m], or None (fixed).
    """

    qpos: np.ndarray
    G: np.ndarray | None
    contact: np.ndarray
    contact_rate: np.ndarray | None
    status: np.ndarray | None = None  # (N,) reason bits the mapping adds (curvature steps)


class Mapping:
    """Base class. Subclasses set the attributes below and implement :meth:`apply`.

    Attributes:
        names: (nθ,) names of the independent velocity coordinates.
        passive: indices into θ of the passive contact freedoms.
        actuated: indices into θ of the actuated coordinates.
        dofs: robot-dof index (into the robot's dofs) of each θ when G is a selection, else None.
        dependent: model joint names whose values the mapping computes (not user inputs).
    """

    names: tuple[str, ...]
    passive: np.ndarray
    actuated: np.ndarray
    dofs: np.ndarray | None = None
    dependent: tuple[str, ...] = ()

    def apply(self, qpos: np.ndarray) -> MapResult:  # pragma: no cover - interface
        raise NotImplementedError
