"""velgain study: sampling, scoring through optimize's code path, resumable files, Dask backends."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from builders import MODELS, child_env, scheduler_and_two_workers, small_spec

from velgain_cli.bind import build_problem
from velgain_cli.design.optimize import optimize
from velgain_cli.design.scoring import Design
from velgain_cli.design.study import complete, quantiles, run_study, sample, sensitivity
from velgain_cli.errors import InputError
from velgain_cli.parameters import with_values

DESIGN_SPEC = MODELS / "triple_pendulum_design.yaml"


def read(path: Path) -> dict:
    """Every dataset and attribute of a study file (``created``/``updated`` left out)."""
    out: dict = {}
    with h5py.File(path, "r") as f:
        for k, v in f.attrs.items():
            if k not in ("created", "updated"):
                out[f"@{k}"] = v
        for name, ds in f.items():
            out[name] = ds[()]
            for k, v in ds.attrs.items():
                out[f"{name}@{k}"] = v
    return out


def same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        va, vb = np.asarray(a[k]), np.asarray(b[k])
        if va.dtype.kind == "f":
            assert np.array_equal(va, vb, equal_nan=True), k
        else:
            assert np.array_equal(va, vb), k


# ---- sampling -------------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["sobol", "lhs", "grid"])
def test_sampling_respects_bounds_and_sums(method):
    p = build_problem(None, DESIGN_SPEC)
    d = Design(p)
    s = sample(d, 200, method, seed=3)
    X = s.designs
    assert s.names == tuple(d.names) and X.shape[1] == 6
    assert len(X) == 200 if method != "grid" else 0 < len(X) <= 200
    col = {n: X[:, i] for i, n in enumerate(s.names)}
    for n, prm in p.spec.parameters.items():
        lo, hi = prm.bounds
        assert np.all((col[n] >= lo) & (col[n] <= hi)), n
    # the spec's sums hold to float precision: 0.9 m of links, 1.5 kg of mass
    assert np.abs(col["L1"] + col["L2"] + col["L3"] - 0.9).max() <= 4 * np.finfo(float).eps
    assert np.abs(col["m1"] + col["m2"] + col["m3"] - 1.5).max() <= 8 * np.finfo(float).eps
    # each row is what optimize's Design.full makes of its free values, bit for bit
    nfree = len(d.free)
    for row in X[:50]:
        full = d.full(row[:nfree])
        assert list(full) == list(s.names)
        assert [full[n] for n in s.names] == list(row)
        assert d.feasible(full)
    assert len(np.unique(X, axis=0)) == len(X)
    if method == "grid":  # k^4 <= 200: k = 3 levels of each free parameter, bounds included
        assert s.candidates == 3 ** 4
        for n in d.free:
            assert set(np.round(col[n], 12)) <= set(np.round(np.linspace(*p.spec.parameters[n]
                                                                          .bounds, 3), 12))
    else:  # seeded: reproducible, and another seed gives other designs
        assert np.array_equal(sample(d, 200, method, seed=3).designs, X)
        assert not np.array_equal(sample(d, 200, method, seed=4).designs, X)


def test_sobol_sample_extends_and_fills_the_feasible_region():
    d = Design(build_problem(None, DESIGN_SPEC))
    small, big = sample(d, 40, "sobol", 0), sample(d, 1000, "sobol", 0)
    assert np.array_equal(big.designs[:40], small.designs)  # a larger study extends a smaller
    # The feasible share of the free box, derived by hand: L1, L2 in [0.1, 0.6] with
    # L3 = 0.9 - L1 - L2 in [0.1, 0.6] keeps 0.165 of 0.25; the masses keep 0.705 of 1.21.
    share = (0.165 / 0.25) * (0.705 / 1.21)
    assert 1000 / big.candidates == pytest.approx(share, rel=0.1)
    # uniform over the feasible set: the mean of L1 there is 0.3 + ... computed by quadrature
    L1, L2 = np.meshgrid(np.linspace(0.1, 0.6, 2001), np.linspace(0.1, 0.6, 2001), indexing="ij")
    ok = (0.9 - L1 - L2 >= 0.1) & (0.9 - L1 - L2 <= 0.6)
    assert big.designs[:, 0].mean() == pytest.approx(L1[ok].mean(), abs=0.01)


def test_sampling_bad_input():
    d = Design(build_problem(None, DESIGN_SPEC))
    with pytest.raises(InputError, match="^samples=0: "):
        sample(d, 0)
    with pytest.raises(InputError, match="valid: sobol, lhs, grid"):
        sample(d, 10, "halton")
    with pytest.raises(InputError, match="2\\^4 = 16"):
        sample(d, 10, "grid")


def test_complete_matches_design_full():
    d = Design(build_problem(None, DESIGN_SPEC))
    rng = np.random.default_rng(1)
    free = d.bounds[:, 0] + rng.random((30, len(d.free))) * (d.bounds[:, 1] - d.bounds[:, 0])
    X = complete(d, free)
    for x, row in zip(free, X):
        assert list(d.full(x).values()) == list(row)


# ---- scoring and files ----------------------------------------------------------------------


def test_study_scores_are_optimize_scores(tmp_path):
    spec = small_spec(tmp_path)
    out = tmp_path / "s.h5"
    res = run_study(build_problem(None, spec), 16, seed=1, output=out, command="test")
    assert res.computed == 16 and res.done.all() and not res.stopped
    f = read(out)
    assert f["designs"].shape == (16, 6) and list(f["designs@parameters"]) == list(res.names)
    assert f["@kind"] == "velgain study" and f["@seed"] == 1 and f["@method"] == "sobol"
    assert f["@spec"] == spec.read_text() and f["@command"] == "test"
    assert f["@model_sha256"] in f["@model"]
    # independently: a fresh problem, optimize's own Design and score function
    d = Design(build_problem(None, spec))
    scores = [d.score_of(dict(zip(f["designs@parameters"], map(float, row))))
              for row in f["designs"]]
    assert np.array_equal(np.array(scores), f["score"])
    b = int(np.argmax(f["score"]))
    assert f["@best_index"] == b == res.best_index
    nfree = int(f["designs@free"].sum())
    assert d.score(f["designs"][b, :nfree]) == f["score"][b] == f["@best_score"]
    # one region: its score is the score
    assert np.array_equal(f["region_score"][:, 0], f["score"])
    # the also: entries hold in the best design's model (link1's CoM moves with L1)
    best = with_values(d.problem, res.best_values())
    assert best.loaded.spec.body("link1").ipos[2] == res.best_values()["L1"]
    assert best.loaded.spec.body("link2").pos[2] == res.best_values()["L1"]


def test_two_regions_are_scored_and_weighted(tmp_path):
    spec = small_spec(tmp_path)
    text = spec.read_text().replace(
        '    - {over: {q2: "0:3.1416:4", q3: "-3.1416:3.1416:5"}, weight: 1.0}',
        '    - {over: {q2: "0:3.1416:4", q3: "-3.1416:3.1416:5"}, weight: 1.0}\n'
        '    - {over: {q2: "0:1:3", q3: "-1:1:3"}, weight: 3.0}')
    spec.write_text(text)
    res = run_study(build_problem(None, spec), 8)
    assert res.region_score.shape == (8, 2)
    combined = (1.0 * res.region_score[:, 0] + 3.0 * res.region_score[:, 1]) / 4.0
    assert res.score == pytest.approx(combined, abs=1e-15)


def test_interrupted_study_resumes_to_the_same_file(tmp_path):
    spec = small_spec(tmp_path)
    p = build_problem(None, spec)
    whole = tmp_path / "whole.h5"
    run_study(p, 16, output=whole, batch=4, command="c")
    part = tmp_path / "part.h5"
    seen = []

    def progress(done, total):
        # on disk after every batch: a complete file of finished batches (written at least
        # after the first; later writes may be spaced out when writing costs more than scoring)
        with h5py.File(part, "r") as f:
            assert f.attrs["kind"] == "velgain study"
            on_disk = f["done"][()]
        assert on_disk.sum() % 4 == 0 and 4 <= on_disk.sum() <= done
        assert np.isfinite(f1_scores(part)[on_disk == 1]).all()
        seen.append(done)

    def f1_scores(path):
        with h5py.File(path, "r") as f:
            return f["score"][()]

    r1 = run_study(p, 16, output=part, batch=4, command="c", progress=progress,
                   should_stop=lambda: len(seen) >= 2)
    assert r1.stopped and r1.computed == 8 and r1.interrupted is None
    assert seen == [4, 8]
    f1 = read(part)
    assert f1["done"].sum() == 8 and np.isnan(f1["score"][f1["done"] == 0]).all()
    r2 = run_study(p, 16, output=part, batch=4, command="c")
    assert r2.computed == 8 and not r2.stopped
    same(read(part), read(whole))
    assert run_study(p, 16, output=part, batch=4).computed == 0  # nothing left to do


def test_signal_stops_between_batches(tmp_path):
    spec = small_spec(tmp_path)
    out = tmp_path / "s.h5"

    def progress(done, total):
        if done == 4:
            os.kill(os.getpid(), signal.SIGTERM)

    before = signal.getsignal(signal.SIGTERM)
    res = run_study(build_problem(None, spec), 16, output=out, batch=4, progress=progress,
                    handle_signals=True)
    assert res.interrupted == signal.SIGTERM and res.computed == 4
    assert signal.getsignal(signal.SIGTERM) is before
    assert read(out)["done"].sum() == 4


def test_resume_extends_a_sobol_study_and_refuses_another(tmp_path):
    spec = small_spec(tmp_path)
    p = build_problem(None, spec)
    out, ref = tmp_path / "s.h5", tmp_path / "ref.h5"
    run_study(p, 8, output=out, command="c")
    r = run_study(p, 20, output=out, command="c")
    assert r.computed == 12
    run_study(p, 20, output=ref, command="c")
    same(read(out), read(ref))
    with pytest.raises(InputError, match="seed 0 \\(now 1\\) differs"):
        run_study(p, 20, seed=1, output=out)
    with pytest.raises(InputError, match="method 'sobol' \\(now 'lhs'\\)"):
        run_study(p, 20, method="lhs", output=out)
    with pytest.raises(InputError, match="not the first"):
        run_study(p, 10, output=out)
    other = small_spec(tmp_path / "..", grid=(3, 3))
    with pytest.raises(InputError, match="spec text"):
        run_study(build_problem(None, other), 20, output=out)
    junk = tmp_path / "junk.h5"
    junk.write_text("not hdf5")
    with pytest.raises(InputError, match="not an HDF5 file"):
        run_study(p, 4, output=junk)
    assert junk.read_text() == "not hdf5"


def test_file_mode_follows_umask(tmp_path):
    spec = small_spec(tmp_path)
    old = os.umask(0o027)
    try:
        run_study(build_problem(None, spec), 4, output=tmp_path / "s.h5")
    finally:
        os.umask(old)
    assert (tmp_path / "s.h5").stat().st_mode & 0o777 == 0o640


def test_sensitivity_closed_form():
    # a full factorial: x0 on 8 levels, x1 on 5 levels; score = 3 x0 (x1 has no effect)
    x0, x1 = np.meshgrid(np.arange(8) / 7.0, np.linspace(-1, 1, 5), indexing="ij")
    X = np.column_stack([x0.ravel(), x1.ravel()])
    y = 3.0 * X[:, 0]
    s0, s1 = sensitivity(X, y, bins=8)
    assert s0.correlation == pytest.approx(1.0, abs=1e-12)
    assert s0.effect == pytest.approx(3.0, abs=1e-12)  # bins = levels: means 3 x0, range 3
    assert s0.means == pytest.approx(3.0 * np.arange(8) / 7.0, abs=1e-12)
    assert s1.correlation == pytest.approx(0.0, abs=1e-12)
    # x1's quantile bins hold its 5 levels, each with every x0 level: mean 3 * 0.5 = 1.5
    assert len(s1.means) == 5 and s1.means == pytest.approx(1.5, abs=1e-12)
    assert s1.effect == pytest.approx(0.0, abs=1e-12)
    assert s1.centers == pytest.approx(np.linspace(-1, 1, 5), abs=1e-12)
    const = sensitivity(np.column_stack([np.ones(5)]), np.arange(5.0))[0]
    assert np.isnan(const.correlation) and const.effect == 0.0


def test_quantiles_are_numpys():
    """The sensitivity's bin edges equal ``np.quantile``'s (its default method) on samples with
    ties, one or two values and any quantiles; unlike it, they import no ``numpy.ma``."""
    rng = np.random.default_rng(5)
    for trial in range(3000):
        n = int(rng.integers(1, 80))
        x = rng.normal(size=n) * 10 ** rng.uniform(-3, 3)
        if trial % 3 == 0:
            x = np.round(x, 1)  # ties
        q = np.linspace(0, 1, int(rng.integers(2, 12)))[1:-1] if trial % 2 else \
            rng.random(int(rng.integers(1, 9)))
        got = quantiles(x, q)
        assert got.shape == q.shape and np.array_equal(got, np.quantile(x, q)), (x, q)
    code = ("import sys, numpy as np\n"
            "from velgain_cli.design.study import sensitivity\n"
            "r = np.random.default_rng(0)\n"
            "sensitivity(r.random((50, 3)), r.random(50))\n"
            "print('numpy.ma' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# ---- Dask -----------------------------------------------------------------------------------


@pytest.mark.slow
def test_same_study_serially_on_a_local_cluster_and_on_a_scheduler(tmp_path):
    spec = small_spec(tmp_path)
    p = build_problem(None, spec)
    files = {}
    for name, kw in (("serial", {}), ("local", {"workers": 2})):
        files[name] = tmp_path / f"{name}.h5"
        res = run_study(p, 16, seed=2, output=files[name], **kw)
        assert res.done.all() and res.workers == kw.get("workers", 1)
    with scheduler_and_two_workers(tmp_path) as (sf, address):
        for name, where in (("file", sf), ("address", address)):
            files[name] = tmp_path / f"{name}.h5"
            assert run_study(p, 16, seed=2, output=files[name], scheduler=where).done.all()
        # the optimiser's population on the same scheduler: the serial result exactly
        de = build_problem(None, small_spec(tmp_path / "..", "differential-evolution", 2))
        a = optimize(de)
        b = optimize(de, scheduler=address)
        assert a == b and a.evaluations > 20
    ref = read(files["serial"])
    for name, f in files.items():
        got = read(f)
        assert np.array_equal(got["designs"], ref["designs"]), name
        assert np.array_equal(got["score"], ref["score"]), name
        assert np.array_equal(got["region_score"], ref["region_score"]), name


@pytest.mark.slow
def test_optimize_population_on_a_local_cluster_is_the_serial_result(tmp_path):
    de = build_problem(None, small_spec(tmp_path, "differential-evolution", 2))
    a = optimize(de)
    b = optimize(de, workers=2)
    assert a == b
    assert a.score > a.start_score


def test_nelder_mead_refuses_workers(tmp_path):
    with pytest.raises(InputError, match="nelder-mead"):
        optimize(build_problem(None, small_spec(tmp_path)), workers=2)


def test_worker_guard_names_a_changed_model(tmp_path):
    from velgain_cli.design.backend import ProblemKey, design_for
    from velgain_cli.errors import ModelError

    spec = small_spec(tmp_path)
    key = ProblemKey.of(build_problem(None, spec))
    bad = ProblemKey(key.model_path, "0" * 64, key.spec_text, key.spec_path, key.version)
    with pytest.raises(ModelError, match="differs from the parent's"):
        design_for(bad)
    gone = ProblemKey(str(tmp_path / "gone.xml"), key.model_sha256, key.spec_text, None,
                      key.version)
    with pytest.raises(ModelError, match="same path"):
        design_for(gone)
    old = ProblemKey(key.model_path, key.model_sha256, key.spec_text, None, "0.0.1")
    with pytest.raises(InputError, match="same version"):
        design_for(old)


# ---- command line ---------------------------------------------------------------------------


def cli(argv, capsys):
    from velgain_cli.cli import main

    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_study_prints_the_file_best_and_sensitivity(tmp_path, capsys):
    spec = small_spec(tmp_path)
    out = tmp_path / "s.h5"
    code, text, err = cli(["study", "-s", spec, "--samples", 24, "--seed", 5, "-o", out, "-f",
                           "json"], capsys)
    assert code == 0, err
    r = json.loads(text)
    f = read(out)
    b = int(np.argmax(f["score"]))
    assert r["best"]["index"] == b and r["best"]["score"] == f["score"][b]
    assert list(r["best"]["values"].values()) == list(f["designs"][b])
    assert r["done"] == r["computed"] == r["designs"] == 24 and r["seed"] == 5
    assert f["@command"].startswith("velgain study -s ")
    for k, n in enumerate(f["designs@parameters"]):
        assert r["sensitivity"][n]["correlation"] == pytest.approx(
            np.corrcoef(f["designs"][:, k], f["score"])[0, 1], abs=1e-12)
    code, text, err = cli(["study", "-s", spec, "--samples", 24, "--seed", 5, "-o", out], capsys)
    assert code == 0 and "24 of 24 designs" in text and "computed" not in text  # all done


def test_study_figure_panels(tmp_path, monkeypatch):
    from velgain_cli import plots as plotting
    from velgain_cli.plots import studies

    spec = small_spec(tmp_path)
    p = build_problem(None, spec)
    res = run_study(p, 12)
    sens = sensitivity(res.designs, res.score)
    figs = []
    monkeypatch.setattr(studies, "_save", lambda fig, target, thin_ticks=False: figs.append(fig))
    plotting.study_figure(p, with_values(p, res.best_values()), res, sens, tmp_path / "f.png", n=21)
    axes = figs[0].get_axes()
    labels = [a.get_xlabel() for a in axes]
    assert labels[:6] == ["L1 [m]", "L2 [m]", "m1 [kg]", "m2 [kg]", "L3 [m], from a sum",
                          "m3 [kg], from a sum"]
    assert [a.get_title() for a in axes[6:8]] == ["best design: G_omega of q2",
                                                  "best design: G_omega of q3"]
    for a, s, k in zip(axes, sens, range(6)):
        assert f"correlation {s.correlation:.2f}" in a.get_title()
        star = [ln for ln in a.get_lines() if ln.get_marker() == "*"][0]
        assert star.get_xdata()[0] == res.designs[res.best_index, k]
        assert star.get_ydata()[0] == res.score[res.best_index]


@pytest.mark.parametrize("args, message", [
    (["--workers", "0"], "--workers 0: expected a whole number >= 1"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "either --workers or --scheduler"),
    (["--method", "grid"], "2^4 = 16 samples"),
    (["--scheduler", "gone.json"], "no such scheduler file"),
])
def test_cli_study_bad_input(tmp_path, capsys, args, message):
    code, _, err = cli(["study", "-s", small_spec(tmp_path), "--samples", 8] + args, capsys)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_cli_study_plot_writes_a_png(tmp_path, capsys):
    png = tmp_path / "s.png"
    code, text, err = cli(["study", "-s", small_spec(tmp_path), "--samples", 8, "--plot", png],
                          capsys)
    assert code == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f"wrote figure: {png}" in text


def test_cli_study_needs_an_optimize_section(tmp_path, capsys):
    code, _, err = cli(["study", "triple_pendulum_initial", "--samples", 8], capsys)
    assert code == 2 and "no optimize: section" in err


@pytest.mark.slow
def test_cli_sigint_keeps_finished_batches_and_resumes(tmp_path):
    part, whole = tmp_path / "part.h5", tmp_path / "whole.h5"
    cmd = [sys.executable, "-m", "velgain_cli", "study", "-s", str(DESIGN_SPEC), "--samples",
           "400", "-o"]
    p = subprocess.Popen(cmd + [str(part)], env=child_env(), stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not part.exists():  # the first batch is written
        assert p.poll() is None and time.monotonic() < deadline
        time.sleep(0.01)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "rerun the same command to resume" in err
    done = read(part)["done"].sum()
    assert 0 < done < 400
    assert subprocess.run(cmd + [str(part)], env=child_env(), capture_output=True,
                          timeout=300).returncode == 0
    assert subprocess.run(cmd + [str(whole)], env=child_env(), capture_output=True,
                          timeout=300).returncode == 0
    a, b = read(part), read(whole)
    assert a.pop("@command").endswith("part.h5") and b.pop("@command").endswith("whole.h5")
    same(a, b)


@pytest.mark.slow  # 2-3 s
def test_in_process_study_never_imports_dask(tmp_path):
    spec = small_spec(tmp_path)
    code = ("import sys\nfrom velgain_cli.bind import build_problem\n"
            "from velgain_cli.design.study import run_study\n"
            f"r = run_study(build_problem(None, {str(spec)!r}), 4, output={str(tmp_path / 'a.h5')!r})\n"
            "assert r.done.all()\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')))\n")
    out = subprocess.run([sys.executable, "-c", code], env=child_env(), capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_cli_optimize_workers_need_differential_evolution(tmp_path, capsys):
    code, _, err = cli(["optimize", "-s", small_spec(tmp_path), "--workers", "2"], capsys)
    assert code == 2 and "only differential-evolution scores designs in parallel" in err


def test_worker_errors_name_the_worker():
    from velgain_cli.design.backend import _worker_error
    from velgain_cli.errors import SpecError

    e = _worker_error("tcp://10.0.0.7:4000", ModuleNotFoundError("No module named 'velgain_cli'"))
    assert isinstance(e, InputError) and "worker tcp://10.0.0.7:4000 cannot import velgain" in str(e)
    own = SpecError("x.yaml: optimize: bad")
    assert _worker_error(None, own) is own  # velgain's own errors pass as they are
    other = RuntimeError("boom")
    assert _worker_error(None, other) is other
