"""Best combination (Sec. 4.1) and G_min (Fig. 6) against brute force."""

from __future__ import annotations

import numpy as np
import pytest

from velgain_cli import gainmath as gm
from velgain_cli.evaluate import evaluate


def _unit_sphere(norm, w, n_pts, rng, dim):
    s = rng.normal(size=(n_pts, dim))
    if norm == "inf":
        s = np.clip(s, -1, 1)
        s /= np.abs(s).max(axis=1, keepdims=True)
        # corners carry the optimum of a linear function over the cube: include them
        corners = np.array(np.meshgrid(*[[-1, 1]] * dim)).reshape(dim, -1).T
        s = np.vstack([s, corners])
    elif norm == "2":
        s /= np.linalg.norm(s, axis=1, keepdims=True)
    else:
        s /= np.abs(s).sum(axis=1, keepdims=True)
        s = np.vstack([s, np.eye(dim), -np.eye(dim)])
    return s / w


@pytest.mark.parametrize("norm", ["1", "2", "inf"])
def test_best_combination_brute_force(norm):
    rng = np.random.default_rng(4)
    g = rng.normal(size=(20, 3))
    w = np.array([1.0, 2.5, 0.7])
    best, s = gm.best_combination(g, w, norm)
    S = _unit_sphere(norm, w, 20000, rng, 3)
    brute = np.abs(g @ S.T).max(axis=1)
    np.testing.assert_allclose(-best, brute, rtol=2e-3)
    assert np.all(-best >= brute - 1e-12)
    # the returned combination has unit weighted norm and attains the value
    ws = s * w
    nrm = {"1": np.abs(ws).sum(1), "2": np.linalg.norm(ws, axis=1), "inf": np.abs(ws).max(1)}[norm]
    np.testing.assert_allclose(nrm, 1.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ni,ni->n", g, s), best, atol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("norm", ["1", "2", "inf"])
def test_g_min_brute_force(norm):
    """Distance from the origin to the boundary of {M s : ||w s|| <= 1}, by sampling."""
    rng = np.random.default_rng(9)
    for na in (1, 2, 3):
        M = rng.normal(size=(6, 2, na))
        w = rng.uniform(0.5, 2, na)
        got = gm.g_min(M, w, norm)
        S = _unit_sphere(norm, w, 8000, rng, na) if na > 1 else np.array([[1.0], [-1.0]]) / w
        ang = np.linspace(0, np.pi, 7201)
        U = np.stack([np.cos(ang), np.sin(ang)], 1)
        for i in range(6):
            pts = M[i] @ S.T  # (2, P) boundary points
            support = (U @ pts).max(axis=1)  # support function over directions
            brute = support.min()
            assert got[i] == pytest.approx(brute, rel=5e-3, abs=2e-3 * np.abs(M[i]).max() / w.min())


def test_spatial_gmin_reported(shipped):
    p = shipped["spatial_double_pendulum"]
    q = p.model.qpos0.copy()
    ev = evaluate(p, q[None, :])
    M = np.swapaxes(ev.result.G_v[:, :2, :], 1, 2)
    s2 = np.linalg.svd(M[0], compute_uv=False)[-1]
    assert ev.G_min["2"][0] == pytest.approx(s2, rel=1e-12)
    assert 0 < ev.G_min["2"][0] <= ev.G_min["inf"][0]


def test_triple_best_combination(shipped):
    p = shipped["triple_pendulum_initial"]
    ev = evaluate(p, p.model.qpos0[None, :])
    # inf-norm, unit weights: both joints at full speed in the same sense: -1/14 - 1/21
    assert ev.best[0] == pytest.approx(-1 / 14 - 1 / 21, abs=1e-10)  # 1e-12 kg m² stand-ins
    np.testing.assert_allclose(ev.best_s[0], [1, 1])
