"""The Python API speaks Python (issue 23, item 4): a library call's error names the keyword
argument, the same error inside a command names the command-line option; summaries are
numbers; arrays are checked at the entry points."""

from __future__ import annotations

import ast
import math
import re
from pathlib import Path

import numpy as np
import pytest
from builders import MODELS

import velgain_cli as vg
from velgain_cli import hyq
from velgain_cli import stance as S
from velgain_cli.api_grid import sweep_path
from velgain_cli.arguments import OPTIONS, arg, cli_names, using_options
from velgain_cli.balance import balance, balanced_configuration
from velgain_cli.cli import main
from velgain_cli.design.backend import Backend
from velgain_cli.design.scoring import Design
from velgain_cli.design.study import sample
from velgain_cli.errors import ArgumentError, VelgainError
from velgain_cli.evaluate import evaluate, gyroscopic, one_sided
from velgain_cli.verify import verify

PACKAGE = Path(__file__).resolve().parents[2] / "velgain_cli"
TP = "triple_pendulum_initial"  # joints q1 (contact), q2, q3; nq = 3


@pytest.fixture(scope="module")
def p():
    return vg.load(TP)


def both(call, python: str, cli: str, error=VelgainError) -> None:
    """``call()`` fails with ``python`` in its message; inside a command, with ``cli``."""
    with pytest.raises(error) as e:
        call()
    assert str(e.value).startswith(python), str(e.value)
    with cli_names(), pytest.raises(error) as e:
        call()
    assert str(e.value).startswith(cli), str(e.value)


# ---- the mechanism ----------------------------------------------------------------------------


def test_arg_renders_keyword_or_option_and_the_block_ends():
    assert (arg("q"), arg("q", "q2"), arg("workers", value=0)) == ("q", "q['q2']", "workers=0")
    assert not using_options()
    with cli_names():
        assert using_options()
        assert (arg("q"), arg("q", "q2"), arg("workers", value=0)) == ("-q", "-q q2", "--workers 0")
        assert arg("tau") == "--time-constant" and arg("model") == "MODEL"
        with cli_names():
            assert arg("v") == "-v"
        assert arg("v") == "-v"  # the inner block restores the outer one's state
    assert arg("q") == "q" and not using_options()
    with pytest.raises(RuntimeError), cli_names():
        raise RuntimeError  # an error leaves the block too
    assert arg("q") == "q"


def _keywords() -> set[str]:
    """Every keyword the package's ``arg(...)`` calls name (a literal first argument)."""
    out = set()
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "arg" \
                    and node.args and isinstance(node.args[0], ast.Constant):
                out.add(node.args[0].value)
    return out


def test_every_keyword_named_has_an_option_that_the_cli_defines():
    used = _keywords()
    assert {"q", "v", "x", "y", "workers", "memory", "samples", "tau"} <= used  # the scan works
    assert used <= set(OPTIONS), sorted(used - set(OPTIONS))
    cli = "".join(p.read_text(encoding="utf-8") for p in (PACKAGE / "cli").glob("*.py"))
    for keyword, option in OPTIONS.items():
        if option != "MODEL":
            assert re.search(rf"[\"']{re.escape(option)}[\"']", cli), (keyword, option)


def test_no_library_message_spells_a_cli_option():
    """Outside cli/, no string that becomes a message names an option literally (docstrings
    and comments may); the CLI's own strings are in cli/."""
    opts = sorted({o for o in OPTIONS.values() if o.startswith("-")}, key=len, reverse=True)
    pattern = re.compile(r"(?:^|[\s(/])(" + "|".join(re.escape(o) for o in opts) + r")(?=[\s:,)/]|$)")
    found = []
    for path in PACKAGE.rglob("*.py"):
        if "cli" in path.relative_to(PACKAGE).parts[:1]:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        docs = {id(n.body[0].value) for n in ast.walk(tree)
                if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef, ast.AsyncFunctionDef))
                and n.body and isinstance(n.body[0], ast.Expr)
                and isinstance(n.body[0].value, ast.Constant)}
        for n in ast.walk(tree):
            if isinstance(n, ast.Constant) and isinstance(n.value, str) and id(n) not in docs:
                m = pattern.search(n.value)
                if m:
                    found.append(f"{path.relative_to(PACKAGE)}:{n.lineno}: {n.value!r}")
    # kept on purpose: the table of options itself, the status reasons (data in JSON/HDF5
    # outputs), the inertia note (it names the command line and the spec key, either usable),
    # the transaction's --force (CLI only), the spec reference's page, the plots' line styles,
    # the page velgain view serves (its labels name that command's own options)
    allowed = ("arguments.py", "status.py", "model/load.py", "runtime/transaction.py",
               "spec/reference.py", "plots/", "view/")
    left = [f for f in found if not f.startswith(allowed)]
    assert not left, left


# ---- every entry point, both renderings -------------------------------------------------------


def test_load(tmp_path):
    both(lambda: vg.load("no_such_robot_here"), "model: unknown model", "MODEL: unknown model")
    (tmp_path / "s.yaml").write_text("actuated: [q2]\n")
    both(lambda: vg.load(None, tmp_path / "s.yaml"), "model: no model given",
         "MODEL: no model given")


def test_gains(p):
    both(lambda: vg.gains(p, q={"x": 1}), "q: unknown joint 'x'", "-q: unknown joint 'x'")
    both(lambda: vg.gains(p, q={"q2": "abc"}), "q['q2']: 'abc' is not a number",
         "-q q2: 'abc' is not a number")
    both(lambda: vg.gains(p, q={"q2": [1.0, 2.0]}), "q['q2']:", "-q q2:")
    both(lambda: vg.gains(p, q=[0.1, 0.2]), "q: expected a mapping", "-q: expected a mapping",
         ArgumentError)
    both(lambda: vg.gains(p, v={"nope": 1}), "v: unknown joint 'nope'",
         "-v: unknown joint 'nope'")
    both(lambda: vg.gains(p, v={"q2": math.inf}), "v['q2']: inf is not a finite velocity",
         "-v q2: inf is not a finite velocity")
    both(lambda: vg.gains(p, v={"q2": 1e9}), "v['q2']: 1e+09 rad/s is beyond",
         "-v q2: 1e+09 rad/s is beyond")
    both(lambda: vg.gains(p, method="newton"), "method=newton: not a method",
         "--method newton: not a method", ArgumentError)


def test_map(p):
    ax = ("q2", np.linspace(0, 1, 3))
    both(lambda: vg.map(p, x=("nope", [0, 1]), y=ax), "x: unknown joint or parameter 'nope'",
         "--x: unknown joint or parameter 'nope'")
    both(lambda: vg.map(p, x=ax, y="q2=0:1:3"), "x and y both vary 'q2'",
         "--x and --y both vary 'q2'")
    both(lambda: vg.map(p, x=ax, y="q3=0:1"), "y q3: '0:1' is not START:STOP:N",
         "--y q3: '0:1' is not START:STOP:N")
    both(lambda: vg.map(p, x=ax, y="q3"), "y: 'q3' is not NAME=VALUE",
         "--y: 'q3' is not NAME=VALUE")
    both(lambda: vg.map(p, x=ax, y="q3=0:1:3", gains="G_x"), "gains: unknown gain 'G_x'",
         "--gains: unknown gain 'G_x'")
    both(lambda: vg.map(p, x=ax, y="q3=0:1:3", memory="lots"), "memory lots: expected a size",
         "--memory lots: expected a size")
    both(lambda: vg.map(p, x=ax, y="q3=0:1:3", q={"q2": 0.1}),
         "q['q2']: this joint is an axis", "-q q2: this joint is an axis")
    both(lambda: vg.map(p, x="q2=0:1:400", y="q3=0:1:400", memory=10_000),
         "memory: the 400 x 400 grid", "--memory: the 400 x 400 grid")


def test_budget_messages_give_a_call_or_a_command_line(p):
    with pytest.raises(VelgainError) as e:
        vg.map(p, x="q2=0:1:400", y="q3=0:1:400", memory=10_000)
    assert "(memory=SIZE, e.g. memory='4G')" in str(e.value)
    with cli_names(), pytest.raises(VelgainError) as e:
        vg.map(p, x="q2=0:1:400", y="q3=0:1:400", memory=10_000)
    assert "(--memory SIZE, e.g. --memory 4G)" in str(e.value)


def test_sweep_and_sweep_path(p):
    both(lambda: vg.sweep(p, param="nope=0:1:3"), "param: unknown joint or parameter 'nope'",
         "--param: unknown joint or parameter 'nope'")
    both(lambda: vg.sweep(p, param="q2=0:1:3", series="q2=0:1:2"),
         "series=q2: the same name as param", "--series q2: the same name as --param")
    both(lambda: sweep_path(p, np.zeros((4, 2))), "qpos: expected shape (N, 3) or (3,)",
         "-q: expected shape (N, 3) or (3,)", ArgumentError)


def test_design_entry_points():
    both(lambda: Backend(workers=0), "workers=0: expected a whole number",
         "--workers 0: expected a whole number")
    both(lambda: Backend(workers=2, scheduler="tcp://127.0.0.1:1"),
         "give either workers or scheduler, not both", "give either --workers or --scheduler")
    d = Design(vg.load(None, MODELS / "triple_pendulum_design.yaml"))
    both(lambda: sample(d, 0), "samples=0: expected a whole number >= 1",
         "--samples 0: expected a whole number >= 1")
    both(lambda: sample(d, 10, "halton"), "method=halton: unknown sampling method",
         "--method halton: unknown sampling method")


def test_balance_entry_points(p):
    q = p.model.qpos0.copy()
    both(lambda: balance(p, q, "q9", 0.0), "joint: unknown balancing joint 'q9'",
         "--joint: unknown balancing joint 'q9'")
    both(lambda: balance(p, q, "q2", 0.0, tau=-1.0), "tau=-1: must be a positive number",
         "--time-constant -1: must be a positive number")
    both(lambda: balance(p, q, "q2", 0.0, tol_com=0.0), "tol_com=0: must be a positive",
         "--tol-com 0: must be a positive")
    both(lambda: balance(p, q, "q2", 0.0, max_speed=-2.0), "max_speed=-2: must be a positive",
         "--max-speed -2: must be a positive")
    both(lambda: balance(p, q[:2], "q2", 0.0), "qpos: expected shape (3,)",
         "-q: expected shape (3,)", ArgumentError)
    both(lambda: balanced_configuration(p, np.array([0.0, np.nan, 0.0])),
         "qpos: 1 value(s) are not finite, the first qpos[1] (q2) = nan",
         "-q: 1 value(s) are not finite", ArgumentError)


def test_stance_and_hyq_entry_points(tmp_path):
    both(lambda: S.load(TP), "support: name the two supporting feet",
         "--support: name the two supporting feet")
    both(lambda: hyq.parse_support("rf,rh"), "support=rf,rh: a diagonal pair",
         "--support rf,rh: a diagonal pair")
    both(lambda: hyq.parse_configs("", None, ("lf", "rh")), "config: name at least one",
         "--config: name at least one")
    both(lambda: hyq.parse_raised("lf=1,2;rh=1,2,3", ("lf", "rh")), "raised=lf: three angles",
         "--raised lf: three angles")


def test_the_command_line_still_names_its_options(capsys):
    """The CLI sets the rendering for the command it runs (its messages are as before)."""
    for argv, want in (
            (["gains", TP, "-q", "x=1"], "velgain: error: -q: unknown joint 'x'"),
            (["gains", TP, "-q", "q2=abc"], "velgain: error: -q q2: 'abc' is not a number"),
            (["gains", TP, "-v", "nope=1"], "velgain: error: -v: unknown joint 'nope'"),
            (["map", TP, "--x", "q2=0:1:3", "--y", "q2=0:1:3"],
             "velgain: error: --x and --y both vary 'q2'"),
            (["sweep", TP, "--param", "q2=0:1:3", "--gains", "G_x"],
             "velgain: error: --gains: unknown gain 'G_x'")):
        assert main(argv) == 2
        assert capsys.readouterr().err.startswith(want), argv
    assert not using_options()  # the command's block ended with it
    with pytest.raises(VelgainError, match="^q: unknown joint"):
        vg.gains(vg.load(TP), q={"x": 1})


# ---- summaries hold numbers -------------------------------------------------------------------


def test_summary_rows_are_numbers_computed_from_the_arrays(p):
    m = vg.map(p, x="q2=-3:3:41", y="q3=-3:3:31", gains="G_omega,G_v")
    rows, bad = m.summary()
    assert isinstance(bad, int) and bad == int(np.count_nonzero(m.status))
    by = {(r.direction, r.label): r for r in rows}
    g = m.gain("q2", "G_omega")
    r = by[("q2", "G_omega")]
    ok = g[np.isfinite(g)]
    assert isinstance(r.min, float) and isinstance(r.count, int)
    assert (r.count, r.min, r.max) == (ok.size, float(ok.min()), float(ok.max()))
    assert r.share_le == np.count_nonzero(ok <= -0.1) / ok.size
    assert r.share_reversed == np.count_nonzero(ok > 1e-10) / ok.size
    # sign changes between neighbours along either axis: at least one crossing point is listed
    flips = np.count_nonzero(np.diff(np.sign(g), axis=0)) + np.count_nonzero(
        np.diff(np.sign(g), axis=1))
    assert isinstance(r.zero_crossings, int) and (r.zero_crossings > 0) == (flips > 0)
    v = by[("q2", "G_v")]  # no band, no reversed sign for G_v: NaN, not None or ""
    assert math.isnan(v.share_le) and math.isnan(v.share_reversed)


def test_summary_of_a_vector_gain_is_its_norms_extremes_bit_for_bit():
    """A vector gain's row (|G_omega|) holds np.linalg.norm's extremes over its finite rows,
    exactly, whether the points come in one block or several; NaN and inf rows are not
    counted; a signed gain's shares are unchanged by the vector gains beside it. Also for
    gains of 8 or more components, where numpy's own sum of the squares is pairwise."""
    from velgain_cli.grid.summary import _squares

    G = np.random.default_rng(9).normal(size=(20000, 7))
    for k in range(1, 8):  # the squares numpy takes the root of, bit for bit
        assert np.array_equal(np.sqrt(_squares(G[:, :k])), np.linalg.norm(G[:, :k], axis=1))
    from velgain_cli.grid.summary import SummaryStats

    rng = np.random.default_rng(8)
    for k in (2, 3, 7, 8, 12):  # (numpy's own sum turns pairwise from 8 values)
        G = rng.normal(size=(5000, k)) * 10.0 ** rng.uniform(-8, 3, size=(5000, 1))
        G[7] = np.nan
        G[11, 1] = np.inf
        if k >= 8:  # the largest row one whose sum in order rounds otherwise than numpy's
            row = next(r for r in rng.normal(size=(10000, k))
                       if np.sqrt(sum(v * v for v in r)) != np.linalg.norm(r[None], axis=1)[0])
            G[13] = row * 2.0**20  # (a power of two: the same roundings)
        y = rng.normal(size=5000)
        fields = {("a", "G_omega"): G, ("a", "G_o"): y, ("status", ""): np.zeros(5000, np.uint8)}
        whole, parts = SummaryStats(("G_omega", "G_o")), SummaryStats(("G_omega", "G_o"))
        whole.add(fields)
        for s0 in range(0, 5000, 1300):
            parts.add({key: v[s0:s0 + 1300] for key, v in fields.items()})
        n = np.linalg.norm(G, axis=1)
        ok = n[np.isfinite(n)]
        for st in (whole, parts):
            rows = {r.label: r for r in st.rows({})[0]}
            r = rows["|G_omega|"]
            assert (r.count, r.min, r.max) == (ok.size, float(ok.min()), float(ok.max())), k
            assert math.isnan(r.share_le) and math.isnan(r.share_reversed)
            assert rows["G_o"].share_reversed == np.count_nonzero(y > 1e-10) / y.size


def test_summary_of_a_gain_undefined_everywhere_is_nan():
    """The impossible balancer at q2 = 0 (G_v = 0): Y1, Y2 = f(1/G_v) are undefined there."""
    s = vg.sweep(vg.load("impossible_balancer"), param=("q2", [0.0]), gains="Y1,G_v")
    y1 = next(r for r in s.summary()[0] if r.label == "Y1" and r.direction == "q2")
    assert np.all(np.isnan(s.gain("q2", "Y1")))
    assert y1.count == 0 and math.isnan(y1.min) and math.isnan(y1.max)


def _no_none(value) -> None:
    """No None anywhere in ``value`` (a dict of numbers and arrays)."""
    assert value is not None
    if isinstance(value, dict):
        for v in value.values():
            _no_none(v)


def test_undefined_gains_are_nan_in_the_api_and_null_in_the_json(tmp_path):
    """A free-based leg on its heel-toe line with the ankle pitched (the line not horizontal,
    status 64): every gain of a direction is NaN in ``result[direction]`` (docs/api.md), null
    only in the JSON record; a defined point's numbers are the evaluation's arrays."""
    from builders import TALOS_HEEL, TALOS_LEG, TALOS_TOE

    from velgain_cli.names import GAIN_FIELDS
    from velgain_cli.status import CONTACT_TILTED

    (tmp_path / "leg.xml").write_text(TALOS_LEG)
    (tmp_path / "line.yaml").write_text(
        f"model: leg.xml\ncontact: {{type: line, points: [[foot, {TALOS_HEEL}], "
        f"[foot, {TALOS_TOE}]]}}\n")
    leg = vg.load(None, tmp_path / "line.yaml")
    r = vg.gains(leg, q={"hip": 0.2, "knee": -0.5, "ankle": 0.6})
    assert r.record["status"] & CONTACT_TILTED
    for name in ("hip", "knee", "ankle"):
        g = r[name]
        _no_none(g)
        assert set(GAIN_FIELDS) | {"Y1", "Y2", "rank"} <= set(g)
        assert all(isinstance(v, float) and math.isnan(v) for v in g.values()), g
        assert r.record["gains"][name]["G_v"] is None  # the JSON keeps null
        assert r.to_dict()["gains"][name]["G_omega"] is None
    ok = vg.gains(leg)  # the reference pose: the sole flat, every gain defined
    assert ok.record["status"] == 0
    k = list(ok.evaluation.names).index("knee")
    assert ok["knee"]["G_omega"] == ok.evaluation.result.G_omega[0, k]
    assert ok["knee"]["Y1"] == ok.evaluation.Y1[0, k] and isinstance(ok["knee"]["rank"], int)


def test_a_spatial_robots_vector_gains_are_arrays(tmp_path):
    """On a floating base's point contact (spatial) the vector gains are arrays (G_v: its 2
    horizontal components), not lists, and None appears nowhere, the gyroscopic gains included."""
    from builders import TALOS_HEEL, TALOS_LEG

    (tmp_path / "leg.xml").write_text(TALOS_LEG)
    (tmp_path / "pt.yaml").write_text(
        f"model: leg.xml\ncontact: {{type: point, body: foot, point: {TALOS_HEEL}}}\n")
    leg = vg.load(None, tmp_path / "pt.yaml")
    r = vg.gains(leg, q={"knee": -0.3}, v={"hip": 1.0})
    g = r["hip"]
    _no_none(g)
    k = list(r.evaluation.names).index("hip")
    assert isinstance(g["G_v"], np.ndarray) and g["G_v"].shape == (2,)
    np.testing.assert_array_equal(g["G_v"], r.evaluation.result.G_v[0, k])
    assert isinstance(g["G_gv"], np.ndarray) and g["G_gv"].shape == (2,)
    assert isinstance(g["G_omega"], np.ndarray) and isinstance(r.record["gains"]["hip"]["G_v"], list)


def test_summary_table_formats_the_numbers(p, capsys):
    from velgain_cli.cli.map import summary_cells

    run = vg.sweep(p, param="q2=0:1:11", gains="all")
    rows, _ = run.summary()
    assert main(["sweep", TP, "--param", "q2=0:1:11", "--gains", "all"]) == 0
    out = capsys.readouterr().out
    for r in rows:
        cells = summary_cells(r)
        assert cells[2] == f"{r.min:.4g}" and cells[3] == f"{r.max:.4g}"
        line = next(ln for ln in out.splitlines()
                    if re.search(rf"\b{re.escape(r.direction)}\b.*\s{re.escape(r.label)}\s", ln))
        assert [c for c in cells if c] == [c.strip() for c in re.split(r"[│┃|]", line)
                                           if c.strip()], line


# ---- arrays checked at the entry points -------------------------------------------------------


@pytest.mark.parametrize(("qpos", "message"), [
    (np.zeros((1, 2)), r"qpos: expected shape \(N, 3\) or \(3,\) \(nq = 3: the model's qpos "
                       r"width\), got \(1, 2\)"),
    (np.zeros(4), r"qpos: expected shape \(N, 3\) or \(3,\) .*got \(4,\)"),
    (np.zeros((2, 2, 3)), r"got \(2, 2, 3\)"),
    (np.zeros((0, 3)), r"qpos: no configuration"),
    (np.array([["a", "b", "c"]]), r"qpos: expected real numbers .*dtype <U1"),
    (np.array([[0, 1j, 0]]), r"dtype complex128"),
    ([[0.0, 1.0], [0.0]], r"qpos: expected a numeric array of shape \(N, 3\)"),
    (np.array([[0.0, 0.0, 0.0], [0.1, 0.0, np.inf]]),
     r"qpos: 1 value\(s\) are not finite, the first qpos\[1, 2\] \(q3\) = inf"),
])
def test_evaluate_refuses_a_wrong_qpos_in_one_line(p, qpos, message):
    with pytest.raises(ArgumentError, match=message) as e:
        evaluate(p, qpos)
    assert isinstance(e.value, ValueError) and "\n" not in str(e.value)


def test_evaluate_takes_one_row_or_many_and_integers(p):
    one = evaluate(p, [0.1, 0.3, -0.2])
    many = evaluate(p, np.array([[0.1, 0.3, -0.2]]))
    ints = evaluate(p, np.array([[0, 1, 0]]))
    np.testing.assert_array_equal(one.result.G_omega, many.result.G_omega)
    np.testing.assert_array_equal(ints.result.G_omega,
                                  evaluate(p, np.array([[0.0, 1.0, 0.0]])).result.G_omega)


def test_the_other_array_entry_points_check_their_arrays(p):
    two = np.zeros((2, 3))
    for call in (lambda: gyroscopic(p, two), lambda: verify(p, two),
                 lambda: gyroscopic(p, np.zeros(2))):
        with pytest.raises(ArgumentError, match=r"^qpos: expected shape \(3,\)"):
            call()
    with pytest.raises(ArgumentError, match=r"^qpos: expected shape \(N, 3\)"):
        one_sided(p, np.zeros((1, 5)))
    with pytest.raises(ArgumentError, match="qvel: expected a mapping"):
        gyroscopic(p, np.zeros(3), qvel=[1.0, 2.0])  # type: ignore[arg-type]
    with pytest.raises(ArgumentError, match=r"^x q2: expected shape \(N,\)"):
        vg.map(p, x=("q2", np.zeros((2, 2))), y="q3=0:1:3")
    with pytest.raises(ArgumentError, match=r"^y q3: expected real numbers"):
        vg.map(p, x="q2=0:1:3", y=("q3", ["a", "b"]))
    with pytest.raises(ArgumentError, match=r"^param q2: 1 value\(s\) are not finite"):
        vg.sweep(p, param=("q2", [0.0, np.nan]))
    with pytest.raises(ArgumentError, match=r"^param: expected 'NAME=START:STOP:N' or"):
        vg.sweep(p, param=("q2",))  # type: ignore[arg-type]


def test_the_grid_api_is_still_reachable_from_api():
    """The maps' and sweeps' names that moved to ``api_grid`` are the same objects when taken
    from ``velgain_cli.api`` (code written against 0.2 keeps working); other names fail."""
    import velgain_cli.api as api
    import velgain_cli.api_grid as api_grid
    from velgain_cli.api import map_to_h5 as m

    assert m is api_grid.map_to_h5
    for name in api.MOVED:
        assert getattr(api, name) is getattr(api_grid, name), name
    assert vg.map is api_grid.map and vg.GridRun is api_grid.GridRun
    with pytest.raises(AttributeError):
        api.no_such_name  # noqa: B018

