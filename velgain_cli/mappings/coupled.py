"""Couplings honoured in the velocity map: joints tied to others (URDF ``<mimic>``, MJCF joint
and fixed-tendon equalities) are eliminated from θ.

The contact kind's binder builds its mapping with a coordinate for every coupled joint that
follows a balancing joint (:func:`velgain_cli.problem.actuated_joints`), as if it were free;
:func:`honour` wraps that mapping so that each dependent joint's coordinate follows the others,
θ̇_full = T θ̇ with T = ∂θ_full/∂θ (the identity on the independent coordinates, the
coupling's derivative ∂q_dep/∂q_j on the dependent's row), so G = G_full T, the contact point's
rate likewise, and H_θ = GᵀHG is the coupled robot's inertia. The wrapper recomputes the
dependent joints at every configuration it is given.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import mujoco
import numpy as np

from velgain_cli import model as mdl
from velgain_cli.dynamics import subtree_joints
from velgain_cli.errors import SpecError
from velgain_cli.mapping import (
    ContactGeometry,
    Mapping,
    MapResult,
    PrincipalRadius,
    SimConstraints,
)
from velgain_cli.problem import Problem, key_path

#: Step of the central difference of a coupling polynomial's derivative (exact for the linear
#: couplings fixed tendons and mimics are; a quartic's error ~1e-12).
STEP = 1e-6


class CoupledMapping(Mapping):
    """``inner`` with the dependent joints' coordinates eliminated (see module docstring)."""

    def __init__(self, inner: Mapping, model: mujoco.MjModel,
                 couplings: tuple[mdl.JointCoupling, ...], nr: int) -> None:
        self.inner, self.model, self.nr = inner, model, nr
        self.couplings = couplings
        deps = {c.dependent for c in couplings}
        self.full_index = [i for i, n in enumerate(inner.names) if n not in deps]
        pos = {n: i for i, n in enumerate(inner.names)}
        self._pos = pos
        red = {old: new for new, old in enumerate(self.full_index)}
        super().__init__([inner.names[i] for i in self.full_index],
                         [red[i] for i in inner.passive.tolist()],
                         [red[i] for i in inner.actuated.tolist() if i in red],
                         None, (*inner.dependent, *(c.dependent for c in couplings)))

    def __getattr__(self, name: str) -> Any:  # a contact kind's own attributes
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    @property
    def linear(self) -> bool:
        """Every coupling linear in the joints (mimics, fixed tendons): T is constant."""
        return not any(any(c.polycoef[2:]) for c in self.couplings if c.terms)

    def _fill(self, qpos: np.ndarray) -> np.ndarray:
        if not self.linear:
            return np.stack([mdl.apply_couplings(self.model, self.couplings, q) for q in qpos])
        m, q = self.model, qpos.copy()
        adr = {n: int(m.jnt_qposadr[mdl.joint_id(m, n)]) for c in self.couplings for n in c.joints}
        for c in self.couplings:  # q_dep = c0 + Σ k_j q_j, whole columns at once
            zero = dict.fromkeys(c.joints, 0.0)
            c0 = c.solve(zero.__getitem__)
            col = np.full(len(q), c0)
            for j in dict.fromkeys(c.joints[1:]):
                k = c.solve(lambda n, j=j: 1.0 if n == j else 0.0) - c0
                col += k * q[:, adr[j]]
            q[:, adr[c.dependent]] = col
        return q

    def transform(self, qpos: np.ndarray) -> np.ndarray:
        """T (N, nθ_full, nθ): the inner coordinates' rates per unit rate of these."""
        if self.linear and len(qpos) > 1:
            return np.broadcast_to(self.transform(qpos[:1])[0], (len(qpos),)
                                   + (len(self.inner.names), len(self.names)))
        N, nf, n = qpos.shape[0], len(self.inner.names), len(self.names)
        T = np.zeros((N, nf, n))
        for k, i in enumerate(self.full_index):
            T[:, i, k] = 1.0
        m = self.model
        for i, q in enumerate(qpos):
            def value(name: str, q: np.ndarray = q) -> float:
                return float(q[int(m.jnt_qposadr[mdl.joint_id(m, name)])])
            for c in self.couplings:  # in order: a dependent may feed a later coupling
                row = T[i, self._pos[c.dependent]]
                row[:] = 0.0
                for j in dict.fromkeys(c.joints[1:]):
                    if j not in self._pos:  # held: its rate is zero
                        continue
                    def shifted(name: str, j: str = j, h: float = 0.0) -> float:
                        return value(name) + (h if name == j else 0.0)
                    d = (c.solve(lambda n: shifted(n, h=STEP))
                         - c.solve(lambda n: shifted(n, h=-STEP))) / (2 * STEP)
                    row += d * T[i, self._pos[j]]
        return T

    def apply(self, qpos: np.ndarray) -> MapResult:
        mr = self.inner.apply(self._fill(np.atleast_2d(qpos)))
        T = self.transform(mr.qpos)
        if mr.G is not None:
            G = mr.G @ T
        else:
            G = np.stack([self.inner.velocity_map(mr, i, self.nr)
                          for i in range(len(mr.qpos))]) @ T
        rate = None if mr.contact_rate is None else mr.contact_rate @ T
        return MapResult(mr.qpos, G, mr.contact, rate, mr.status)

    def complete(self, q: np.ndarray) -> np.ndarray:
        return self.inner.complete(q)

    def contact_geometry(self, d: mujoco.MjData) -> ContactGeometry:
        return self.inner.contact_geometry(d)

    def contact_radius(self, q: np.ndarray) -> float | None:
        return self.inner.contact_radius(q)

    def contact_radii(self, q: np.ndarray) -> tuple[PrincipalRadius, ...] | None:
        return self.inner.contact_radii(q)

    def with_side(self, side: str) -> Mapping:
        inner = self.inner.with_side(side)
        return self if inner is self.inner else CoupledMapping(inner, self.model, self.couplings,
                                                                self.nr)

    def passive_dofs(self, model: mujoco.MjModel) -> list[int]:
        return self.inner.passive_dofs(model)

    def passive_velocity(self, model: mujoco.MjModel, q: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        return self.inner.passive_velocity(model, q, qvel)

    def note(self) -> str | None:
        return self.inner.note()

    def base_qpos(self, qpos: np.ndarray) -> np.ndarray | None:
        return self.inner.base_qpos(self._fill(np.atleast_2d(qpos)))

    def base_pose(self, q: np.ndarray) -> dict | None:
        return self.inner.base_pose(q)

    def defaults(self) -> dict[str, float]:
        return self.inner.defaults()

    def pose_report(self, q: np.ndarray) -> dict:
        return self.inner.pose_report(q)

    def sim_constraints(self, model: mujoco.MjModel, q: np.ndarray) -> SimConstraints:
        return self.inner.sim_constraints(model, q)


def honour(problem: Problem) -> Problem:
    """``problem`` with the coupled joints in its mapping's coordinates eliminated: the
    balancing directions, weights and axis signs of the dependent joints dropped."""
    m = problem.model
    names = set(problem.mapping.names)
    used = tuple(c for c in problem.loaded.couplings if c.dependent in names)
    if not used:
        return problem
    deps = {c.dependent: c for c in used}
    act = list(problem.actuated_names)
    keep = [i for i, j in enumerate(act) if j not in deps]
    na = len(act)
    S = problem.S
    for k, v in enumerate(problem.direction_names[na:]):
        bad = [act[i] for i in range(na) if act[i] in deps and S[i, na + k] != 0]
        if bad:
            raise SpecError(f"{key_path(problem.spec, 'virtual_joints.' + v)}: '{bad[0]}' is "
                            f"computed from its coupling ({deps[bad[0]].describe()}); combine "
                            "the joints it follows instead")
    for j in problem.spec.metric.weights:
        if j in deps:
            raise SpecError(f"{key_path(problem.spec, 'metric.weights')}: '{j}' is computed from "
                            f"its coupling ({deps[j].describe()}) and has no direction of its own")
    cols = keep + list(range(na, S.shape[1]))
    mapping = CoupledMapping(problem.mapping, m, used, len(subtree_joints(m, problem.root)[2]))
    def kept(a: np.ndarray) -> np.ndarray:
        return a[keep] if len(a) else a

    return dataclasses.replace(
        problem, mapping=mapping, actuated_names=tuple(act[i] for i in keep),
        direction_names=tuple(problem.direction_names[i] for i in cols),
        S=S[np.ix_(keep, cols)], weights=problem.weights[keep],
        axis_sign=kept(problem.axis_sign), tree_sign=kept(problem.tree_sign),
        signs=tuple(problem.signs[i] for i in keep) if problem.signs else problem.signs,
        _point=None, _batch=None)
