"""velgain optimize: better than the paper's improved design by its objective, deterministic, within
the bounds and sums; the written model reproduces the optimised gains."""

from __future__ import annotations

import json

import pytest
from builders import MODELS, gains_at, run_cli

from velgain_cli.bind import build_problem


@pytest.mark.slow
def test_optimize_beats_improved_design_and_is_deterministic(capsys):
    from velgain_cli.design.scoring import Design

    spec = MODELS / "triple_pendulum_design.yaml"
    a = run_cli(["optimize", "-s", str(spec), "-f", "json"], capsys)
    b = run_cli(["optimize", "-s", str(spec), "-f", "json"], capsys)
    assert a[0] == 0 and a[1] == b[1]  # deterministic
    res = json.loads(a[1])
    p = build_problem(None, spec)
    d = Design(p)
    improved = {"L1": 0.2, "L2": 0.25, "L3": 0.35, "m1": 0.7, "m2": 0.5, "m3": 0.3}
    s_improved = d.score_of(improved)
    s_initial = d.score_of({"L1": 0.3, "L2": 0.3, "L3": 0.3, "m1": 0.5, "m2": 0.5, "m3": 0.5})
    assert s_improved > s_initial  # the paper's improvement, by this objective
    assert res["score"] >= s_improved
    assert res["score"] == pytest.approx(d.score_of(res["values"]), abs=1e-12)
    for n, v in res["values"].items():
        lo, hi = p.spec.parameters[n].bounds
        assert lo <= v <= hi
    assert sum(res["values"][k] for k in ("L1", "L2", "L3")) == pytest.approx(0.9)
    assert sum(res["values"][k] for k in ("m1", "m2", "m3")) == pytest.approx(1.5)


@pytest.mark.slow  # 2-3 s
def test_optimize_writes_model_and_plot(tmp_path, capsys):
    spec = MODELS / "triple_pendulum_design.yaml"
    xml, png = tmp_path / "best.xml", tmp_path / "ba.png"
    # one optimisation run writes the model, the figure and the optimised values (JSON)
    code, out, err = run_cli(["optimize", "-s", str(spec), "--output-model", str(xml), "--plot",
                          str(png), "-f", "json"], capsys)
    assert code == 0, err
    assert png.read_bytes()[:4] == b"\x89PNG"
    res = json.loads(out)
    # the written model reproduces the optimised score's design: compare its gains
    code, j1, _ = run_cli(["gains", str(xml), "-s", str(spec), "-q", "q2=1", "-f", "json"], capsys)
    assert code == 0
    from velgain_cli.parameters import with_values

    p = with_values(build_problem(None, spec), res["values"])
    q = p.model.qpos0.copy()
    q[1] = 1.0
    assert json.loads(j1)["gains"]["q2"]["G_omega"] == pytest.approx(
        gains_at(p, q).result.G_omega[0, 0], abs=1e-9)


@pytest.mark.parametrize("n", [1, 2, 3, 7, 33, 34, 35, 64, 100, 257, 2048])
@pytest.mark.parametrize("threads", [1, 2, 3, 8])
def test_even_batches_share_a_generation_evenly(n, threads):
    """optimize's batches of a generation: every design once, in order, at most 64 a batch,
    sizes within one of each other and the larger first, so that the workers' shares (batches
    taken in turn) end within one design of each other."""
    from velgain_cli.design.backend import batch_size, even_batches

    b = even_batches(n, threads)
    assert b[0][0] == 0 and b[-1][1] == n
    assert all(s1 == e0 for (_, e0), (s1, _) in zip(b, b[1:]))
    sizes = [e - s for s, e in b]
    assert min(sizes) >= 1 and max(sizes) <= min(64, batch_size(n, threads))
    assert max(sizes) - min(sizes) <= 1
    if n >= threads:
        shares = [sum(sizes[i::threads]) for i in range(threads)]  # claimed in turn
        assert max(shares) - min(shares) <= 1
