"""Foot shapes: support points and how they move as the foot turns (IJRR Sec. 6).

A 2-D shape lies in its foot body's x-z plane. ``support(psi)`` gives, for the in-plane unit
direction ``u = (cos psi, sin psi)`` (body x, body z), the point of the shape farthest along u
(the contact point when u points down) and its derivative with respect to psi — the contact
point's speed along the foot surface per radian of relative rotation, i.e. the local radius of
curvature times the tangent. Where the curvature steps at the contact the derivative has two
one-sided values; ``support`` then returns both (``dp_left``, ``dp_right``) and ``step=True``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from velgain_cli.errors import SpecError
from velgain_cli.mapping import PrincipalRadius


@dataclass(frozen=True, eq=False)
class Support:
    p: np.ndarray  # (2,) support point, body (x, z) [m] (the left one where the curvature steps)
    dp: np.ndarray  # (2,) dp/dpsi [m/rad]
    step: bool  # the curvature steps at the contact (a flat side faces the ground)
    radius: float  # local radius of curvature [m]
    p_right: np.ndarray | None = None  # the right-hand support point where step


def _u(psi):
    return np.array([math.cos(psi), math.sin(psi)])


def _du(psi):
    return np.array([-math.sin(psi), math.cos(psi)])


class Circle:
    def __init__(self, radius: float, center=(0.0, 0.0)) -> None:
        self.r, self.c = float(radius), np.asarray(center, float)

    def support(self, psi: float) -> Support:
        return Support(self.c + self.r * _u(psi), self.r * _du(psi), False, self.r)


class Ellipse:
    """Semi-axes a (body x) and b (body z)."""

    def __init__(self, a: float, b: float, center=(0.0, 0.0)) -> None:
        self.a, self.b, self.c = float(a), float(b), np.asarray(center, float)

    def support(self, psi: float) -> Support:
        a2, b2 = self.a**2, self.b**2
        c, s = math.cos(psi), math.sin(psi)
        w = math.sqrt(a2 * c * c + b2 * s * s)
        p = np.array([a2 * c, b2 * s]) / w
        dw = (b2 - a2) * s * c / w
        dp = np.array([-a2 * s, b2 * c]) / w - p * dw / w
        rho = (a2 * b2) / w**3  # radius of curvature at the support point
        return Support(self.c + p, dp, False, rho)


class RoundedPolygon:
    """A convex polygon grown by a disc of radius ``rounding`` (corners become arcs; the
    curvature steps from 1/rounding to 0 where an arc meets a flat side)."""

    def __init__(self, points, rounding: float, center=(0.0, 0.0), where="contact.foot") -> None:
        P = np.asarray(points, float) + np.asarray(center, float)
        self.v = _convex_ccw(P, where)
        self.r = float(rounding)

    def support(self, psi: float) -> Support:
        u = _u(psi)
        h = self.v @ u
        k = int(np.argmax(h))
        ties = np.nonzero(h >= h[k] - 1e-12 * max(1.0, abs(h[k])))[0]
        dp = self.r * _du(psi)
        if len(ties) > 1:  # a flat side faces u: the contact curvature steps (area contact)
            # left (psi decreasing side) and right support points: the two ends of the side
            ends = sorted(ties, key=lambda i: float(self.v[i] @ _du(psi)))
            return Support(self.v[ends[0]] + self.r * u, dp, True, self.r,
                           self.v[ends[-1]] + self.r * u)
        return Support(self.v[k] + self.r * u, dp, False, self.r)


class Spline:
    """A periodic cubic spline through the points (chord-length parameter): smooth and, when
    convex, with continuous curvature."""

    def __init__(self, points, center=(0.0, 0.0), where="contact.foot") -> None:
        from scipy.interpolate import CubicSpline

        P = np.asarray(points, float) + np.asarray(center, float)
        P = _convex_ccw(P, where)
        Q = np.vstack([P, P[:1]])
        t = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(Q, axis=0), axis=1))])
        self.T = t[-1]
        self.s = CubicSpline(t, Q, bc_type="periodic")
        tt = np.linspace(0, self.T, 4000, endpoint=False)
        d1, d2 = self.s(tt, 1), self.s(tt, 2)
        cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        if np.any(cross <= 0):
            raise SpecError(f"{where}.points: the closed spline through the points is not "
                            "strictly convex (its curvature changes sign); add points or use "
                            "rounding:")
        self._tt, self._pp = tt, self.s(tt)

    def support(self, psi: float) -> Support:
        u, du = _u(psi), _du(psi)
        t = float(self._tt[int(np.argmax(self._pp @ u))])
        for _ in range(50):  # Newton on p'(t)·u = 0
            f = float(self.s(t, 1) @ u)
            g = float(self.s(t, 2) @ u)
            step = f / g
            t = (t - step) % self.T
            if abs(step) < 1e-15 * self.T:
                break
        d1, d2 = self.s(t, 1), self.s(t, 2)
        dt = -float(d1 @ du) / float(d2 @ u)
        dp = d1 * dt
        k = abs(d1[0] * d2[1] - d1[1] * d2[0]) / np.linalg.norm(d1) ** 3
        return Support(self.s(t), dp, False, 1.0 / k)


def _convex_ccw(P: np.ndarray, where: str) -> np.ndarray:
    """The points as a strictly convex counter-clockwise polygon, or a SpecError."""
    n = len(P)
    if n < 3:
        raise SpecError(f"{where}.points: at least three points")
    area = 0.5 * np.sum(P[:, 0] * np.roll(P[:, 1], -1) - np.roll(P[:, 0], -1) * P[:, 1])
    if abs(area) < 1e-15:
        raise SpecError(f"{where}.points: the points enclose no area (collinear, or a "
                        "self-intersecting outline)")
    if area < 0:
        P = P[::-1]
    e = np.roll(P, -1, axis=0) - P
    cross = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
    if np.any(cross <= 0):
        raise SpecError(f"{where}.points: the profile is not convex (or its points are not in "
                        "order around it: a self-intersecting outline); give the points of a "
                        "convex outline in order")
    turning = np.sum(np.arctan2(cross, np.einsum("ij,ij->i", e, np.roll(e, -1, axis=0))))
    if abs(turning - 2 * math.pi) > 1e-6:
        raise SpecError(f"{where}.points: the outline winds {turning / (2 * math.pi):.0f} times: "
                        "it intersects itself")
    return P


def make_shape(foot, where: str = "contact.foot"):
    """The shape object of a spec Foot (2-D shapes)."""
    c = (foot.center[0], foot.center[2])
    if foot.shape == "circle":
        return Circle(foot.radius, c)
    if foot.shape == "ellipse":
        if len(foot.semi_axes) != 2:
            raise SpecError(f"{where}.semi_axes: an ellipse has two semi-axes [a, b]")
        a, b = foot.semi_axes
        return Ellipse(a, b, center=c)
    if foot.shape == "profile":
        if foot.rounding is not None:
            return RoundedPolygon(foot.points, foot.rounding, c, where)
        return Spline(foot.points, c, where)
    raise SpecError(f"{where}.shape: '{foot.shape}' is not a 2-D shape (circle, ellipse, profile)")


def support_many(shape, psi: np.ndarray):
    """Support points (N, 2), their derivatives (N, 2), radii (N,) of a shape for N directions,
    vectorised for circles, ellipses and rounded polygons away from their flat sides; ``scalar``
    (N,) marks the points left to the shape's own ``support`` (steps, splines, other shapes)."""
    c, s = np.cos(psi), np.sin(psi)
    u = np.stack([c, s], axis=1)
    du = np.stack([-s, c], axis=1)
    N = len(psi)
    scalar = np.zeros(N, bool)
    if isinstance(shape, Circle):
        return shape.c + shape.r * u, shape.r * du, np.full(N, shape.r), scalar
    if isinstance(shape, Ellipse):
        a2, b2 = shape.a ** 2, shape.b ** 2
        w = np.sqrt(a2 * c * c + b2 * s * s)
        p = np.stack([a2 * c, b2 * s], axis=1) / w[:, None]
        dw = (b2 - a2) * s * c / w
        dp = np.stack([-a2 * s, b2 * c], axis=1) / w[:, None] - p * (dw / w)[:, None]
        return shape.c + p, dp, (a2 * b2) / w ** 3, scalar
    if isinstance(shape, RoundedPolygon):
        h = u @ shape.v.T  # (N, nv)
        kk = np.argmax(h, axis=1)
        hk = h[np.arange(N), kk]
        ties = (h >= (hk - 1e-12 * np.maximum(1.0, np.abs(hk)))[:, None]).sum(axis=1)
        return (shape.v[kk] + shape.r * u, shape.r * du, np.full(N, shape.r), ties > 1)
    return np.zeros((N, 2)), np.zeros((N, 2)), np.zeros(N), np.ones(N, bool)


def ellipsoid_support(semi2: np.ndarray, center: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The point of an ellipsoid (squared semi-axes ``semi2`` (3,) along its body's axes, centre
    ``center`` (3,)) farthest along the body-frame unit direction ``d`` (the contact point when d
    points down), and its derivative (3, 3) with respect to d [m]."""
    s = math.sqrt(float(d @ (semi2 * d)))
    p = center + semi2 * d / s
    Js = np.diag(semi2) / s - np.outer(semi2 * d, semi2 * d) / s**3
    return p, Js


def ellipsoid_support_many(semi2: np.ndarray, center: np.ndarray,
                           d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`ellipsoid_support` for N directions d (N, 3): points (N, 3), derivatives
    (N, 3, 3)."""
    Ad = semi2 * d
    s = np.sqrt(np.einsum("ni,ni->n", d, Ad))
    Js = np.eye(3) * (semi2 / s[:, None])[:, None, :] \
        - Ad[:, :, None] * Ad[:, None, :] / (s ** 3)[:, None, None]
    return center + Ad / s[:, None], Js


def ellipsoid_radii(semi2: np.ndarray, d: np.ndarray) -> list[tuple[float, np.ndarray]]:
    """The two principal radii of curvature [m] of an ellipsoid (squared semi-axes ``semi2``
    (3,)) at the point whose outward normal is the body-frame unit direction ``d`` (3,), each
    with its principal direction (a unit tangent (3,) in the body frame).

    They are the eigenvalues of the support point's derivative J_s (:func:`ellipsoid_support`,
    the Hessian of the support function √(dᵀ A d)) on the plane normal to d (J_s d = 0): at the
    lowest point of an upright ellipsoid (a, b, c), a²/c along x and b²/c along y. Where the
    two are equal (a sphere) the directions are the body axes farthest from d, made tangent.
    """
    d = np.asarray(d, float) / np.linalg.norm(d)
    _, Js = ellipsoid_support(np.asarray(semi2, float), np.zeros(3), d)
    k = int(np.argsort(np.abs(d))[0])  # the body axis farthest from d starts the tangent basis
    t1 = np.eye(3)[k] - d[k] * d
    t1 /= np.linalg.norm(t1)
    T = np.column_stack([t1, np.cross(d, t1)])
    M = T.T @ Js @ T
    lam, V = np.linalg.eigh(0.5 * (M + M.T))
    if abs(lam[1] - lam[0]) <= 1e-12 * max(abs(lam[1]), 1e-300):
        V = np.eye(2)
    out = []
    for i in range(2):
        t = T @ V[:, i]
        t = t / np.linalg.norm(t)
        if t[int(np.argmax(np.abs(t)))] < 0:
            t = -t
        out.append((float(V[:, i] @ M @ V[:, i]), t))
    out.sort(key=lambda rt: int(np.argmax(np.abs(rt[1]))))  # x before y before z
    return out


def principal_radii(body: str, R: np.ndarray,
                    radii: list[tuple[float, np.ndarray]]) -> tuple[PrincipalRadius, ...]:
    """:class:`~velgain_cli.mapping.PrincipalRadius` records of (radius, body-frame axis) pairs,
    the foot body's world rotation ``R`` (3, 3) turning each axis into its world direction."""
    def v3(v: np.ndarray) -> tuple[float, float, float]:
        return float(v[0]), float(v[1]), float(v[2])

    return tuple(PrincipalRadius(float(r), body, v3(a), v3(R @ a)) for r, a in radii)
