"""Joint couplings: joints tied to others (URDF ``<mimic>``, MJCF joint equalities, and
equalities of fixed tendons — lengths Σ c_i q_i, linear in the joints), read from the compiled
model and applied to a configuration; the other equality constraints (connect, weld, spatial
tendons, flex) are refused."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from velgain_cli.errors import ModelError
from velgain_cli.model.joints import joint_id, joint_kind

#: Name given to the joint equality that carries a URDF ``<mimic>``.
MIMIC_PREFIX = "mimic:"


@dataclass(frozen=True)
class JointCoupling:
    """A joint whose value is tied to others'.

    MuJoCo's equality ``y − y₀ = Σ_i polycoef[i] (x − x₀)^i`` (``y₀``, ``x₀``: the values at the
    reference configuration ``qpos0``), solved for the dependent joint. A joint equality (a
    mimic is ``(offset, multiplier, 0, 0, 0)``) has ``y = q_dependent``, ``x = q_source``; with
    no source, ``y − y₀ = polycoef[0]``. A fixed-tendon equality has ``y = scale·q_dependent +
    Σ others`` (tendon1's length: the dependent is its last joint not in tendon2) and ``x =
    Σ inputs`` (tendon2's length; ``inputs`` empty without a tendon2).
    """

    dependent: str
    source: str | None
    polycoef: tuple[float, ...]
    element: str
    #: the dependent joint's coefficient in ``y`` and the other joints' (a fixed tendon's)
    scale: float = 1.0
    others: tuple[tuple[str, float], ...] = ()
    #: ``x``'s joints and coefficients (a fixed tendon's); None: ``x = q_source``
    inputs: tuple[tuple[str, float], ...] | None = None
    y0: float = 0.0
    x0: float = 0.0

    @property
    def terms(self) -> tuple[tuple[str, float], ...]:
        """``x`` as joints and coefficients."""
        if self.inputs is not None:
            return self.inputs
        return ((self.source, 1.0),) if self.source else ()

    @property
    def joints(self) -> tuple[str, ...]:
        """Every joint the coupling ties (the dependent first)."""
        return (self.dependent, *(j for j, _ in self.others), *(j for j, _ in self.terms))

    def solve(self, value) -> float:
        """The dependent joint's value, ``value(name)`` giving the other joints'."""
        x = sum(c * value(j) for j, c in self.terms)
        dx = x - self.x0
        has_x = bool(self.terms)
        y = self.y0 + self.polycoef[0] + (sum(c * dx**i for i, c in enumerate(self.polycoef)
                                              if i > 0) if has_x else 0.0)
        return float((y - sum(c * value(j) for j, c in self.others)) / self.scale)

    def value(self, q_source: float) -> float:
        """A joint equality's dependent value at ``q_source`` (references at 0)."""
        return self.solve(lambda j: q_source)

    def describe(self) -> str:
        if not self.terms and not self.others:
            return f"{self.element}: '{self.dependent}' = {self.y0 + self.polycoef[0]:g}"
        if self.inputs is None and not self.others:
            c = self.polycoef
            rel = f"{c[0]:g} + {c[1]:g} '{self.source}'" + (" + …" if any(c[2:]) else "")
            return f"{self.element}: '{self.dependent}' = {rel}"
        linear = not any(self.polycoef[2:])
        zero = {j: 0.0 for j in self.joints}
        c0 = self.solve(lambda j: zero[j])
        parts = [f"{c0:g}"]
        for j in self.joints[1:]:
            k = self.solve(lambda n, j=j: 1.0 if n == j else 0.0) - c0
            parts.append(f"{k:+g} '{j}'".replace("+", "+ ").replace("-", "- ", 1))
        return (f"{self.element}: '{self.dependent}' = {' '.join(parts)}"
                + ("" if linear else " + …"))


def _label(model: mujoco.MjModel, i: int) -> str:
    name = model.equality(i).name
    return f"equality '{name}'" if name else f"equality #{i}"


def _fixed_terms(model: mujoco.MjModel, t: int) -> list[tuple[str, float]] | None:
    """A fixed tendon's joints and coefficients (summed per joint), or None for a spatial one."""
    out: dict[str, float] = {}
    for w in range(int(model.tendon_adr[t]), int(model.tendon_adr[t] + model.tendon_num[t])):
        if int(model.wrap_type[w]) != int(mujoco.mjtWrap.mjWRAP_JOINT):
            return None
        j = int(model.wrap_objid[w])
        name = model.joint(j).name
        out[name] = out.get(name, 0.0) + float(model.wrap_prm[w])
    return [(j, c) for j, c in out.items() if c != 0.0]


def _tendon_coupling(model: mujoco.MjModel, i: int, label: str) -> JointCoupling:
    t1, t2 = int(model.eq_obj1id[i]), int(model.eq_obj2id[i])
    y, x = _fixed_terms(model, t1), (_fixed_terms(model, t2) if t2 >= 0 else [])
    if y is None or x is None:
        spatial = model.tendon(t1 if y is None else t2).name or f"#{t1 if y is None else t2}"
        raise ModelError(f"{label} (tendon) ties the spatial tendon '{spatial}', whose length "
                         "depends on the path through its sites, not linearly on the joints: "
                         "velgain honours equalities of fixed tendons only")
    in_x = {j for j, _ in x}
    cands = [(j, c) for j, c in y if j not in in_x
             and joint_kind(model, joint_id(model, j)) in ("hinge", "slide")]
    if not cands:
        raise ModelError(f"{label} (tendon): no joint of tendon "
                         f"'{model.tendon(t1).name or t1}' can be solved for (every one is a "
                         "ball or free joint or also in the second tendon)")
    dep, scale = max(cands, key=lambda jc: joint_id(model, jc[0]))  # the deepest joint
    others = tuple((j, c) for j, c in y if j != dep)
    return JointCoupling(dep, None, tuple(float(c) for c in model.eq_data[i, :5]), label, scale,
                         others, tuple(x), float(model.tendon_length0[t1]),
                         float(model.tendon_length0[t2]) if t2 >= 0 else 0.0)


def joint_couplings(model: mujoco.MjModel) -> tuple[JointCoupling, ...]:
    """The model's active joint and fixed-tendon equalities (URDF ``<mimic>`` included) as
    couplings."""
    out = []
    for i in range(model.neq):
        kind = int(model.eq_type[i])
        if not model.eq_active0[i]:
            continue
        if kind == int(mujoco.mjtEq.mjEQ_TENDON):
            out.append(_tendon_coupling(model, i, _label(model, i)))
            continue
        if kind != int(mujoco.mjtEq.mjEQ_JOINT):
            continue
        name = model.equality(i).name
        j1 = int(model.eq_obj1id[i])
        j2 = int(model.eq_obj2id[i])
        label = f"<mimic> of joint '{model.joint(j1).name}'" if name.startswith(MIMIC_PREFIX) \
            else _label(model, i)
        out.append(JointCoupling(
            model.joint(j1).name, model.joint(j2).name if j2 >= 0 else None,
            tuple(float(c) for c in model.eq_data[i, :5]), label,
            y0=float(model.qpos0[model.jnt_qposadr[j1]]),
            x0=float(model.qpos0[model.jnt_qposadr[j2]]) if j2 >= 0 else 0.0))
    return tuple(out)


def refuse_cycles(couplings: tuple[JointCoupling, ...], path: Path) -> None:
    """Couplings through which a joint follows itself (URDF ``knee`` mimics ``hip`` and ``hip``
    mimics ``knee``; a longer loop of mimics or joint equalities) leave no joint of the loop
    free to set the others: refused, naming the joints, rather than leaving the robot with no
    joint to balance with."""
    by_dep = {c.dependent: c for c in couplings}
    done: set[str] = set()
    for start in by_dep:
        trail: list[str] = []
        on_trail: set[str] = set()
        stack = [(start, iter(j for j in by_dep[start].joints[1:] if j in by_dep))]
        trail.append(start)
        on_trail.add(start)
        while stack:
            joint, nxt = stack[-1]
            j = next(nxt, None)
            if j is None:
                stack.pop()
                trail.pop()
                on_trail.discard(joint)
                done.add(joint)
                continue
            if j in on_trail:
                loop = trail[trail.index(j):]
                steps = ", ".join(f"'{a}' follows '{b}' ({by_dep[a].element})"
                                  for a, b in zip(loop, loop[1:] + loop[:1]))
                raise ModelError(f"{path}: a cycle of joint couplings: {steps}; every joint of "
                                 "it follows another, so none is free to set them or to balance "
                                 "with: remove one of these couplings")
            if j not in done:
                stack.append((j, iter(k for k in by_dep[j].joints[1:] if k in by_dep)))
                trail.append(j)
                on_trail.add(j)


EQ_KIND = {
    int(mujoco.mjtEq.mjEQ_CONNECT): "connect",
    int(mujoco.mjtEq.mjEQ_WELD): "weld",
    int(mujoco.mjtEq.mjEQ_JOINT): "joint",
    int(mujoco.mjtEq.mjEQ_TENDON): "tendon",
}


def _refuse_equalities(model: mujoco.MjModel, path: Path) -> None:
    """Active equalities other than joint and fixed-tendon couplings (connect, weld, spatial
    tendons, flex) close a loop or constrain the robot in a way velgain's velocity maps do not
    honour: refused rather than silently dropped."""
    for i in range(model.neq):
        kind = EQ_KIND.get(int(model.eq_type[i]), "flex")
        if not model.eq_active0[i] or kind == "joint":
            continue
        if kind == "tendon":
            try:
                _tendon_coupling(model, i, _label(model, i))
            except ModelError as e:
                raise ModelError(f"{path}: {e}; remove it or set active=\"false\"") from None
            continue
        raise ModelError(
            f"{path}: {_label(model, i)} ({kind}) constrains the robot: velgain analyses kinematic "
            "trees without equality constraints other than joint and fixed-tendon couplings; "
            "remove it or set active=\"false\"")


def apply_couplings(model: mujoco.MjModel, couplings, qpos: np.ndarray) -> np.ndarray:
    """``qpos`` (nq,) with every coupled joint set from the others (in the order given)."""
    if not couplings:
        return qpos
    q = qpos.copy()

    def value(name: str) -> float:
        return float(q[int(model.jnt_qposadr[joint_id(model, name)])])

    for c in couplings:
        q[int(model.jnt_qposadr[joint_id(model, c.dependent)])] = c.solve(value)
    return q
