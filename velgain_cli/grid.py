"""Evaluation over grids (maps), sweeps and paths; zero crossings; position gains.

An axis is a joint (its values go into qpos) or a spec parameter (each value rebuilds the model,
:mod:`velgain_cli.parameters`). Joint-only grids go through one batched evaluation.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .errors import InputError, UnknownName
from .evaluate import PER_DIRECTION, evaluate_fields
from .model import joint_id, joint_kind
from .parameters import UNITS, with_values
from .problem import Problem
from .values import Range


@dataclass(frozen=True)
class Axis:
    """One axis of a map or sweep."""

    name: str
    values: np.ndarray
    kind: str  # "joint" | "parameter"
    units: str


def make_axis(problem: Problem, name: str, values: np.ndarray, where: str) -> Axis:
    m = problem.model
    if name in problem.spec.parameters:
        p = problem.spec.parameters[name]
        return Axis(name, values, "parameter", UNITS.get(p.field, "-"))
    names = problem.input_joints()
    if name not in names:
        raise UnknownName("joint or parameter", name, names + list(problem.spec.parameters), where)
    kind = joint_kind(m, joint_id(m, name))
    if kind not in ("hinge", "slide"):
        raise InputError(f"{where} {name}: a {kind} joint cannot be an axis (hinge or slide only)")
    return Axis(name, values, "joint", "rad" if kind == "hinge" else "m")


def axis_from_range(problem: Problem, name: str, rng: Range, where: str) -> Axis:
    return make_axis(problem, name, rng.values(), where)


@dataclass(frozen=True)
class GridResult:
    """Named result arrays (see :func:`~velgain_cli.evaluate.fields`) shaped by the axes."""

    axes: tuple[Axis, ...]
    fields: dict
    names: tuple[str, ...]

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(a.values) for a in self.axes)

    def get(self, group: str, gain: str) -> np.ndarray:
        """A result array shaped by the axes (plus any component dimension)."""
        a = self.fields[(group, gain)]
        return a.reshape(self.shape + a.shape[1:])


def run_grid(
    problem: Problem,
    axes: list[Axis],
    base_qpos: np.ndarray,
    gains_wanted=PER_DIRECTION,
    method: str = "auto",
    progress: Callable[[int], None] | None = None,
) -> GridResult:
    """Gains at every point of the grid spanned by ``axes`` (C order: last axis fastest)."""
    shape = tuple(len(a.values) for a in axes)
    N = int(np.prod(shape))
    joint_axes = [i for i, a in enumerate(axes) if a.kind == "joint"]
    par_axes = [i for i, a in enumerate(axes) if a.kind == "parameter"]

    def filler(prob, points):
        m = prob.model
        cols = [(int(m.jnt_qposadr[joint_id(m, axes[i].name)]), i) for i in joint_axes]

        def qpos_of(s, e):
            idx = np.unravel_index(points[s:e], shape)
            q = np.tile(base_qpos, (e - s, 1))
            for adr, i in cols:
                q[:, adr] = axes[i].values[idx[i]]
            return q
        return qpos_of

    if not par_axes:
        f = evaluate_fields(problem, filler(problem, np.arange(N)), N, gains_wanted, method,
                            progress)
        return GridResult(tuple(axes), f, problem.direction_names)
    idx = np.indices(shape).reshape(len(axes), -1).T
    out: dict | None = None
    done = 0
    for combo in itertools.product(*(range(shape[i]) for i in par_axes)):
        pts = np.nonzero(np.all(idx[:, par_axes] == np.array(combo), axis=1))[0]
        values = {axes[i].name: float(axes[i].values[c]) for i, c in zip(par_axes, combo)}
        sub = with_values(problem, values)
        f = evaluate_fields(sub, filler(sub, pts), len(pts), gains_wanted,
                            method if len(pts) > 16 else "jacobian")
        if out is None:
            out = {k: np.empty((N,) + v.shape[1:], v.dtype) for k, v in f.items()}
        for k, v in f.items():
            out[k][pts] = v
        done += len(pts)
        if progress is not None:
            progress(done)
    return GridResult(tuple(axes), out, problem.direction_names)


def zero_crossings_1d(x: np.ndarray, z: np.ndarray, tol: float = 1e-10) -> np.ndarray:
    """Positions where ``z(x)`` changes sign, linearly interpolated.

    Values within ``tol`` of zero count as zero (round-off is not a sign change); NaN points
    are skipped. A run of zeros between opposite signs is reported once, at its middle.
    """
    z = np.asarray(z, float)
    s = np.where(np.isfinite(z), np.sign(np.where(np.abs(z) <= tol, 0.0, z)), np.nan)
    out = []
    last_i, last_s = None, 0.0
    for i in range(len(z)):
        si = s[i]
        if np.isnan(si):
            last_i, last_s = None, 0.0
            continue
        if si == 0:
            continue
        if last_i is not None and last_s * si < 0:
            if i == last_i + 1:
                a, b = z[last_i], z[i]
                out.append(x[last_i] + (x[i] - x[last_i]) * a / (a - b))
            else:
                out.append(0.5 * (x[last_i + 1] + x[i - 1]))
        last_i, last_s = i, si
    return np.array(out)


def zero_crossings_2d(x: np.ndarray, y: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """(K, 2) points (x, y) on grid edges where ``Z[ix, iy]`` changes sign."""
    pts = []
    for ix in range(len(x)):
        for v in zero_crossings_1d(y, Z[ix, :]):
            pts.append((x[ix], v))
    for iy in range(len(y)):
        for v in zero_crossings_1d(x, Z[:, iy]):
            pts.append((v, y[iy]))
    return np.array(pts, float).reshape(-1, 2)


def position_gain(q: np.ndarray, G: np.ndarray) -> np.ndarray:
    """Cumulative integral of velocity gains along a path (IJRR Sec. 3, "Position Gain").

    ``P(s) = ∫ Σ_j G_j(q) dq_j`` by the trapezoid rule (the gains are linear in the joint
    velocity, Eq. 25, so a path's gain is the sum over the joints that move).

    Args:
        q: (N, na) actuated joint values along the path [rad or m].
        G: (N, na) scalar gains or (N, na, d) vector gains per actuated joint.
    Returns:
        (N,) or (N, d) cumulative position gain, starting at 0.
    """
    dq = np.diff(q, axis=0)
    mid = 0.5 * (G[1:] + G[:-1])
    inc = np.einsum("nj,nj...->n...", dq, mid)
    return np.concatenate([np.zeros((1,) + inc.shape[1:]), np.cumsum(inc, axis=0)])
