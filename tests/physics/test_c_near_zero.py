"""G_ω where the CoM passes through the contact point: every reported value is good to six
digits, the others are NaN with the |c| bit (a value 70 % off used to pass as defined at
|c| = 7.5e-9 m).

The reference is the double pendulum's G_ω in 60-digit arithmetic (mpmath) from its kinetic
energy, written here from the model's numbers, not from velgain: H = Σ m_i J_iᵀ J_i + the
links' rotational inertias, Eq. 19 for the passive ankle's step, Δċ = J_c Δq̇ (Eq. 22) and
G_ω = n·(c × Δċ)/|c|² (Eq. 17) with n the hinges' +y axis.
"""

from __future__ import annotations

import mpmath as mp
import numpy as np
import pytest
from builders import problem_from

from velgain_cli.evaluate import evaluate
from velgain_cli.status import ZERO_C

#: link 2's CoM 1.5 m below its hip, 1 m up link 1: with equal masses the CoM is at the
#: ankle when both joints are at zero, and passes through it as the hip turns
CZERO = """<mujoco model="czero">
  <worldbody>
    <body name="link1">
      <joint name="ankle" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 0.5" mass="1" diaginertia="0.1 0.1 0.01"/>
      <body name="link2" pos="0 0 1">
        <joint name="hip" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 -1.5" mass="1" diaginertia="0.1 0.1 0.01"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
SPEC = "schema: 1\ncontact: {type: point, joint: ankle}\nactuated: [hip]\n"


def reference_g_omega(q1: float, q2: float) -> float:
    """G_ω of the hip at (ankle q1, hip q2) in 60-digit arithmetic (module docstring)."""
    mp.mp.dps = 60
    q1, q2 = mp.mpf(q1), mp.mpf(q2)
    # a hinge about +y turns (0, 0, z) into (z sin q, z cos q) in the (x, z) plane
    p1 = mp.matrix([mp.mpf("0.5") * mp.sin(q1), mp.mpf("0.5") * mp.cos(q1)])
    p2 = mp.matrix([mp.sin(q1) - mp.mpf("1.5") * mp.sin(q1 + q2),
                    mp.cos(q1) - mp.mpf("1.5") * mp.cos(q1 + q2)])
    J1 = mp.matrix([[mp.mpf("0.5") * mp.cos(q1), 0], [-mp.mpf("0.5") * mp.sin(q1), 0]])
    a = -mp.mpf("1.5") * mp.cos(q1 + q2)
    b = mp.mpf("1.5") * mp.sin(q1 + q2)
    J2 = mp.matrix([[mp.cos(q1) + a, a], [-mp.sin(q1) + b, b]])
    inertia = mp.mpf("0.1")  # both links about y
    H = J1.T * J1 + J2.T * J2 + inertia * mp.matrix([[1, 0], [0, 0]]) \
        + inertia * mp.matrix([[1, 1], [1, 1]])
    dq = mp.matrix([-H[0, 1] / H[0, 0], 1])  # Eq. 19: the ankle's step for a unit hip step
    c = (p1 + p2) / 2
    dc = (J1 + J2) * dq / 2
    # n·(c × Δċ) with n = +y and (x, z) components: c_z Δċ_x − c_x Δċ_z
    return float((c[1] * dc[0] - c[0] * dc[1]) / (c[0] ** 2 + c[1] ** 2))


HIPS = [s * 10.0 ** -e for e in (1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 12) for s in (1.0, -3.0)]


@pytest.mark.parametrize("method", ["jacobian", "augmented"])
@pytest.mark.parametrize("ankle", [0.0, 0.2])
def test_g_omega_near_zero_c_is_right_or_undefined(tmp_path, method, ankle):
    p = problem_from(CZERO, SPEC, tmp_path, "czero")
    q = np.array([p.configuration({"ankle": ankle, "hip": h}) for h in HIPS])
    ev = evaluate(p, q, method=method)
    got = ev.result.G_omega[:, 0]
    for h, g, st in zip(HIPS, got, ev.status):
        ref = reference_g_omega(ankle, h)
        if np.isnan(g):
            assert st & ZERO_C, (h, st)
        else:
            assert g == pytest.approx(ref, rel=1e-6, abs=1e-9), h
    # not NaN'd where the value is good: every hip of 1e-4 rad or more (|c| >= 7.5e-5 m)
    big = np.abs(HIPS) >= 1e-4
    assert np.all(np.isfinite(got[big])), got[big]
    assert np.all(np.isnan(got[np.abs(HIPS) <= 1e-8]))  # and undefined where it is lost
    assert np.all(np.isnan(ev.result.G_o[~np.isfinite(got), 0]))


def test_the_reference_is_the_tool_away_from_zero_c(tmp_path):
    """The reference agrees with velgain where nothing is delicate (a check of the reference,
    so that the test above compares like with like: axes, signs)."""
    p = problem_from(CZERO, SPEC, tmp_path, "czero")
    for ankle, hip in ((0.1, 0.5), (-0.3, 1.2)):
        ev = evaluate(p, p.configuration({"ankle": ankle, "hip": hip}), method="jacobian")
        assert ev.result.G_omega[0, 0] == pytest.approx(reference_g_omega(ankle, hip), rel=1e-12)


@pytest.mark.parametrize("k", [2, 12])  # both of velocity_gains' spatial branches
def test_spatial_g_omega_from_a_rounded_c_is_right_or_undefined(k):
    """Spatial G_ω = c × Δċ/|c|² from a c off by its rounding (2 units in the last place of
    positions of size 1 m) against the exact c's in 60 digits: where velocity_gains reports a
    value it is within 1e-6 of the exact one; near |c| = 0 with Δċ along c (where the
    rounding decides it) it is undefined, and away from there it is reported."""
    from velgain_cli.gainmath import Frame, velocity_gains

    rng = np.random.default_rng(7)
    mp.mp.dps = 60
    frame = Frame.spatial(np.array([0.0, 0.0, 1.0]))
    sizes = 10.0 ** -np.arange(1, 12)
    N = len(sizes) * 4
    c_exact = np.empty((N, 3))
    dc = np.empty((N, 3, k))
    for i in range(N):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        c_exact[i] = sizes[i // 4] * u
        # Δċ along c plus a part across it of the size of |c| (then G_ω is O(1), decided by
        # c's small components) or of O(1) (well defined)
        across = rng.normal(size=(3, k)) * (sizes[i // 4] if i % 2 else 1.0)
        dc[i] = u[:, None] * rng.uniform(0.5, 1.5, size=k) + across
    eps = np.finfo(float).eps
    c_rounded = c_exact + rng.choice([-1.0, 1.0], size=(N, 3)) * eps  # positions of 1 m
    G_v, G_w, zero = velocity_gains(c_rounded, dc, frame, length=np.ones(N),
                                    place=np.ones(N))
    for i in range(N):
        cm = [mp.mpf(float(x)) for x in c_exact[i]]
        c2 = sum(x * x for x in cm)
        for j in range(k):
            d = [mp.mpf(float(x)) for x in dc[i, :, j]]
            exact = [(cm[1] * d[2] - cm[2] * d[1]) / c2, (cm[2] * d[0] - cm[0] * d[2]) / c2,
                     (cm[0] * d[1] - cm[1] * d[0]) / c2]
            size = float(mp.sqrt(sum(e * e for e in exact)))
            if zero[i]:
                assert np.all(np.isnan(G_w[i])), i
                continue
            err = max(abs(float(e) - g) for e, g in zip(exact, G_w[i, j]))
            assert err <= max(1e-6 * size, 1e-9) * 1.0001, (i, j, err, size)
    assert not zero[: 4 * 3].any()  # |c| >= 1e-3 m: reported
    assert zero[-8:].all()  # |c| <= 1e-10 m: lost to the rounding either way
