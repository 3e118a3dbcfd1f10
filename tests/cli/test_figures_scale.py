"""Figures and tables that scale to 30 joints (MPLBACKEND=Agg: axes, labels, legends, panel
counts — not pixels): a 29-joint humanoid-like robot on its left toe edge, written here; maps
with a bounded number of panels (none blank), the legend beside them, joint limits hatched;
G_min maps of a spatial robot; ``gains`` ranked by |G_omega|."""

from __future__ import annotations

import json

import numpy as np
import pytest

import velgain_cli as vg
from velgain_cli import plots as plotting
from velgain_cli.cli import main
from velgain_cli.model import ModelWarning
from velgain_cli.plots import maps, velocity_sets
from velgain_cli.plots.panels import MAX_PANELS, choose_panels, informative

# figures of a 29-joint robot: the fast suite (make test-fast) leaves them to make test, which runs them all
pytestmark = pytest.mark.slow


def _body(name, pos, joint, axis, mass, com, inertia, inner="", rng="-2.5 2.5") -> str:
    return (f'<body name="{name}" pos="{pos}"><joint name="{joint}" axis="{axis}" '
            f'limited="true" range="{rng}"/><inertial pos="{com}" mass="{mass}" '
            f'diaginertia="{inertia}"/>{inner}</body>')


def _leg(s: str, y: float) -> str:
    foot = _body(f"{s}_foot", "0 0 0", f"{s}_ankle_roll", "1 0 0", 0.9, "0.04 0 -0.04",
                 "0.001 0.004 0.004", rng="-0.4 0.4")
    ankle = _body(f"{s}_ankle", "0 0 -0.40", f"{s}_ankle_pitch", "0 1 0", 0.1, "0 0 0",
                  "1e-4 1e-4 1e-4", foot, rng="-0.9 0.5")
    shin = _body(f"{s}_shin", "0 0 -0.38", f"{s}_knee", "0 1 0", 2.8, "0.01 0 -0.18",
                 "0.03 0.03 0.004", ankle, rng="0 2.4")
    yaw = _body(f"{s}_thigh", "0 0 0", f"{s}_hip_yaw", "0 0 1", 4.2, "0 0 -0.19",
                "0.05 0.05 0.006", shin)
    roll = _body(f"{s}_hip_r", "0 0 0", f"{s}_hip_roll", "1 0 0", 0.6, "0 0 0",
                 "5e-4 5e-4 5e-4", yaw)
    return _body(f"{s}_hip_p", f"0 {y} -0.06", f"{s}_hip_pitch", "0 1 0", 0.6, "0 0 0",
                 "5e-4 5e-4 5e-4", roll, rng="-2.5 1.0")


def _arm(s: str, y: float) -> str:
    hand = _body(f"{s}_hand", "0 0 0", f"{s}_wrist_yaw", "0 0 1", 0.35, "0 0 -0.06",
                 "2e-4 2e-4 1e-4")
    wp = _body(f"{s}_wrist_p", "0 0 0", f"{s}_wrist_pitch", "0 1 0", 0.1, "0 0 0",
               "1e-4 1e-4 1e-4", hand)
    wr = _body(f"{s}_forearm", "0 0 -0.23", f"{s}_wrist_roll", "1 0 0", 0.1, "0 0 0",
               "1e-4 1e-4 1e-4", wp)
    elbow = _body(f"{s}_lower", "0 0 -0.23", f"{s}_elbow", "0 1 0", 0.9, "0.02 0 -0.1",
                  "0.004 0.004 5e-4", wr)
    yaw = _body(f"{s}_upper", "0 0 0", f"{s}_shoulder_yaw", "0 0 1", 1.3, "0 0 -0.11",
                "0.006 0.006 8e-4", elbow)
    roll = _body(f"{s}_sh_r", "0 0 0", f"{s}_shoulder_roll", "1 0 0", 0.2, "0 0 0",
                 "2e-4 2e-4 2e-4", yaw)
    return _body(f"{s}_sh_p", f"0 {y} 0.32", f"{s}_shoulder_pitch", "0 1 0", 0.2, "0 0 0",
                 "2e-4 2e-4 2e-4", roll)


#: 29 hinges under a free joint at the pelvis: legs 6 + 6, waist 3, arms 7 + 7.
HUMANOID = ("""<mujoco model="humanoid29"><compiler angle="radian" inertiafromgeom="false"/>
<worldbody><body name="pelvis" pos="0 0 0.9"><freejoint name="root"/>
<inertial pos="0 0 0.02" mass="5.5" diaginertia="0.05 0.04 0.05"/>"""
            + _leg("left", 0.1) + _leg("right", -0.1)
            + _body("waist_y", "0 0 0.1", "waist_yaw", "0 0 1", 0.5, "0 0 0", "5e-4 5e-4 5e-4",
                    _body("waist_r", "0 0 0", "waist_roll", "1 0 0", 0.5, "0 0 0",
                          "5e-4 5e-4 5e-4",
                          _body("torso", "0 0 0", "waist_pitch", "0 1 0", 13.0, "0.02 0 0.2",
                                "0.26 0.21 0.1",
                                '<body name="head" pos="0 0 0.46"><inertial pos="0 0 0.08" '
                                'mass="2.2" diaginertia="0.01 0.01 0.01"/></body>'
                                + _arm("left", 0.19) + _arm("right", -0.19))))
            + "</body></worldbody></mujoco>")
SPEC = ("floating_base: true\nlevel: true\ncontact: {type: line, points: "
        "[[left_foot, [0.13, -0.04, -0.06]], [left_foot, [0.13, 0.04, -0.06]]]}\n")
POSE = ["left_hip_pitch=-0.5", "left_knee=0.9", "left_ankle_pitch=-0.3", "right_hip_pitch=-0.8",
        "right_knee=1.2", "waist_pitch=0.1", "left_shoulder_pitch=-0.4",
        "right_shoulder_pitch=0.3", "left_elbow=-0.5", "right_elbow=-0.7"]


@pytest.fixture(scope="module")
def humanoid_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("h29")
    (d / "h29.xml").write_text(HUMANOID)
    (d / "h29.yaml").write_text(SPEC)
    return d / "h29.xml", d / "h29.yaml"


@pytest.fixture(scope="module")
def humanoid(humanoid_files):
    xml, spec = humanoid_files
    return vg.load(str(xml), str(spec))


@pytest.fixture
def run(capsys):
    def go(args):
        code = main(args)
        out, err = capsys.readouterr()
        return code, out, err
    return go


def _capture(monkeypatch, module):
    """Keep the figure that ``module`` saves (its axes, legends, texts) for the assertions."""
    seen = {}
    orig = module._save

    def keep(fig, target, thin_ticks=False):
        seen["fig"] = fig
        seen["axes"] = list(fig.axes)
        seen["legends"] = list(fig.legends)
        seen["texts"] = [t.get_text() for t in fig.texts]
        seen["size"] = tuple(fig.get_size_inches() * fig.dpi)
        orig(fig, target, thin_ticks)

    monkeypatch.setattr(module, "_save", keep)
    return seen


def _pose(p):
    return p.configuration(dict(a.split("=") for a in POSE))


@pytest.mark.slow  # ~3.6 s: a 29-joint map and its figure
def test_humanoid_map_has_bounded_panels_none_blank_legend_beside(humanoid, tmp_path,
                                                                   monkeypatch):
    q = {k: float(v) for k, v in (a.split("=") for a in POSE) if k not in ("left_knee",
                                                                            "left_ankle_pitch")}
    with pytest.warns(ModelWarning, match="passes its joint's limits"):
        m = vg.map(humanoid, ("left_knee", np.linspace(0, 2.6, 9)),
                   ("left_ankle_pitch", np.linspace(-1.0, 0.6, 8)), gains=["G_omega"], q=q)
    seen = _capture(monkeypatch, maps)
    plotting.map_figure(humanoid, m.grid, "G_omega", tmp_path / "h.png")
    panels = [a for a in seen["axes"] if a.get_title()]
    assert len(humanoid.direction_names) == 29
    assert len(panels) == MAX_PANELS  # 11 directions + the best combination
    w, h = seen["size"]
    assert h <= 1600 and w <= 2600  # bounded pixels (before bbox_inches="tight")
    # the 11 drawn: the largest 98th percentile of |G_omega| over the map, computed here
    p98 = {d: float(np.percentile(np.abs(m.gain(d, "G_omega")), 98))
           for d in humanoid.direction_names}
    top = sorted(p98, key=lambda d: -p98[d])[:11]
    drawn = [a.get_title().removeprefix("G_omega of ") for a in panels]
    assert set(drawn[:-1]) == set(top) and drawn[-1] == "best combination"
    assert min(p98[d] for d in top) >= max(p98[d] for d in p98 if d not in top)
    # none blank: every panel fills its points with colours of the bands, none of them white
    for a in panels:
        filled = [c for c in a.collections if hasattr(c, "levels") and c.get_array() is not None]
        assert filled, a.get_title()
        cmap = filled[0].cmap
        assert all(cmap(i)[:3] != (1.0, 1.0, 1.0) for i in range(cmap.N)), a.get_title()
    # the legend beside the panels, positive values named 'reversed sign', zero crossing
    (leg,) = seen["legends"]
    labels = [t.get_text() for t in leg.get_texts()]
    assert any("reversed sign" in t and "+" in t for t in labels)
    assert any("balancing impossible" in t for t in labels)
    seen["fig"].canvas.draw()
    right = max(a.get_position().x1 for a in panels)
    assert leg.get_window_extent().x0 >= right * seen["fig"].bbox.width - 1
    note = " ".join(seen["texts"])
    assert "11 of 29 directions" in note and "HDF5" in note and "joint limits" in note
    # past the limits: hatched spans
    assert any(getattr(p, "get_hatch", lambda: None)() == "//" for p in panels[0].patches)


def test_choose_panels_rule_and_directions():
    class G:
        def __init__(self, arrays):
            self.fields = {(k, "G_omega"): v for k, v in arrays.items()}

        def get(self, g, gain):
            return self.fields[(g, gain)]

    arr = {f"j{i}": np.linspace(-1, 0.5, 20).reshape(5, 4) * (i + 1) for i in range(15)}
    arr["best"] = -np.ones((5, 4))
    g = G(arr)
    names = [f"j{i}" for i in range(15)]
    panels, note = choose_panels(names, g, "G_omega")
    assert [k for k, _ in panels] == [f"j{i}" for i in range(4, 15)] + ["best"]
    assert "11 of 15" in note
    assert informative(np.array([[np.nan, -2.0]])) == pytest.approx(2.0)
    panels, note = choose_panels(names, g, "G_omega", ["j3", "best"])
    assert panels == [("j3", "j3"), ("best", "best combination")] and note == ""
    with pytest.raises(vg.UnknownName, match="--directions"):
        choose_panels(names, g, "G_omega", ["j99"])


def test_map_cli_directions_and_limits(run, humanoid_files, tmp_path):
    xml, spec = humanoid_files
    args = ["map", str(xml), "-s", str(spec), "--x", "left_knee=0:2.6:5", "--y",
            "left_ankle_pitch=-1:0.6:4", "--gains", "G_omega", "--plot", str(tmp_path / "m.png")]
    code, out, err = run(args + ["--directions", "left_knee,best"])
    assert code == 0, err
    assert "map axis left_knee = 0..2.6 rad passes its joint's limits [0, 2.4]" in err
    code, _, err = run(args + ["--directions", "left_kne"])
    assert code == 2 and "did you mean 'left_knee'" in err and "Traceback" not in err


def test_g_min_map_on_a_spatial_robot(run, tmp_path, monkeypatch):
    png = tmp_path / "g.png"
    code, out, err = run(["map", "spatial_double_pendulum", "--x", "hx=-0.4:0.4:5", "--y",
                          "hy=-0.4:0.4:4", "--gains", "G_min", "--plot-gain", "G_min", "--plot",
                          str(png)])
    assert code == 0, err
    assert png.read_bytes()[:4] == b"\x89PNG"
    p = vg.load("spatial_double_pendulum")
    m = vg.map(p, ("hx", np.linspace(-0.4, 0.4, 5)), ("hy", np.linspace(-0.4, 0.4, 4)),
               gains=["G_v", "G_min"])
    seen = _capture(monkeypatch, maps)
    plotting.map_figure(p, m.grid, "G_min", tmp_path / "g2.png")
    titles = [a.get_title() for a in seen["axes"] if a.get_title()]
    assert titles == ["G_min (∞-norm) [m]", "G_min (2-norm) [m]"]
    # G_min (2-norm) is the smallest singular value of the G_v columns (per unit weight)
    G = np.stack([m.gain(d, "G_v") for d in p.actuated_names], axis=-1)  # (5, 4, 2, na)
    sv = np.linalg.svd(G / p.weights, compute_uv=False)[..., -1]
    np.testing.assert_allclose(m.grid.get("G_min", "2"), sv, rtol=1e-9, atol=1e-15)
    code, _, err = run(["map", "triple_pendulum_initial", "--x", "q2=0:1:3", "--y", "q3=0:1:3",
                        "--gains", "G_min"])
    assert code == 2 and "spatial robots only" in err


def test_gains_ranks_by_abs_g_omega(run, humanoid_files):
    xml, spec = humanoid_files
    qs = [a for p in POSE for a in ("-q", p)]
    code, out, err = run(["gains", str(xml), "-s", str(spec), *qs, "-f", "json"])
    assert code == 0, err
    rec = json.loads(out)
    names = list(rec["gains"])
    assert names == list(vg.load(str(xml), str(spec)).direction_names)  # file order kept
    mag = {n: abs(g["G_omega"]) for n, g in rec["gains"].items()}
    big = [n for n in names if mag[n] > 1e-10]
    expect = sorted(big, key=lambda n: -mag[n])
    assert [n for n in sorted(big, key=lambda n: rec["gains"][n]["rank"])] == expect
    assert sorted(g["rank"] for g in rec["gains"].values()) == list(range(1, 30))
    code, table, err = run(["gains", str(xml), "-s", str(spec), *qs])
    assert code == 0, err
    rows = [ln.split("│")[2].strip() for ln in table.splitlines() if ln.startswith("│")]
    assert rows[:len(expect)] == expect
    assert f"best single joint: {expect[0]}," in table
    code, table, err = run(["gains", str(xml), "-s", str(spec), *qs, "--sort", "file"])
    rows = [ln.split("│")[2].strip() for ln in table.splitlines() if ln.startswith("│")]
    assert rows == names
    code, table, err = run(["gains", str(xml), "-s", str(spec), *qs, "--sort", "G_v"])
    rows = [ln.split("│")[2].strip() for ln in table.splitlines() if ln.startswith("│")]
    gv = {n: abs(g["G_v"]) for n, g in rec["gains"].items()}
    assert rows[:5] == sorted(names, key=lambda n: -gv[n])[:5]


def test_spatial_table_has_norm_columns_and_velocity_set_labels_few(run, humanoid_files, tmp_path,
                                                                    monkeypatch):
    """The humanoid on a point under its left toe: a spatial analysis with 29 joints."""
    xml, _ = humanoid_files
    spec = tmp_path / "pt.yaml"
    spec.write_text("floating_base: true\nlevel: true\ncontact: {type: point, body: left_foot, "
                    "point: [0.13, 0, -0.06]}\n")
    qs = [a for p in POSE for a in ("-q", p)]
    code, out, err = run(["gains", str(xml), "-s", str(spec), *qs, "-f", "json"])
    assert code == 0, err
    rec = json.loads(out)
    assert rec["analysis"] == "spatial"
    code, table, err = run(["gains", str(xml), "-s", str(spec), *qs])
    assert code == 0, err
    head = next(ln for ln in table.splitlines() if "|G_v| [m]" in ln)
    cols = [c.strip() for c in head.split("┃")]
    k_w, k_v = cols.index("|G_omega| [-]"), cols.index("|G_v| [m]")
    for ln in (ln for ln in table.splitlines() if ln.startswith("│")):
        c = [x.strip() for x in ln.split("│")]
        g = rec["gains"][c[2]]
        assert float(c[k_w]) == pytest.approx(np.linalg.norm(g["G_omega"]), rel=1e-5, abs=1e-12)
        assert float(c[k_v]) == pytest.approx(np.linalg.norm(g["G_v"]), rel=1e-5, abs=1e-12)
    p = vg.load(str(xml), str(spec))
    seen = _capture(monkeypatch, velocity_sets)
    plotting.velocity_set_figure(p, rec, tmp_path / "v.png")
    ax = seen["axes"][0]
    named = [t.get_text() for t in ax.texts if t.get_text() in p.actuated_names]
    assert len(named) == velocity_sets.LABELLED
    L = {n: np.linalg.norm(rec["gains"][n]["G_v"]) / w for n, w in zip(p.actuated_names,
                                                                       p.weights)}
    assert set(named) == set(sorted(L, key=lambda n: -L[n])[:velocity_sets.LABELLED])
    side = next(t.get_text() for t in ax.texts if t.get_text().startswith("grey arrows"))
    assert sum(n in side for n in p.actuated_names if n not in named) >= 18
    assert "[m]" in ax.get_xlabel() and "[m]" in ax.get_ylabel()


def test_planar_bars_rank_and_units(humanoid, tmp_path, monkeypatch):
    rec = vg.gains(humanoid, q=dict(a.split("=") for a in POSE)).to_dict()
    seen = _capture(monkeypatch, velocity_sets)
    plotting.velocity_set_figure(humanoid, rec, tmp_path / "b.png")
    a0, a1 = seen["axes"][:2]
    labels = [t.get_text() for t in a0.get_yticklabels()]
    assert len(labels) == 29 and labels[0] == next(iter(sorted(
        rec["gains"], key=lambda n: -abs(rec["gains"][n]["G_omega"]))))
    assert a0.get_xlabel() == "G_omega [-]" and a1.get_xlabel() == "G_v [m]"
    assert seen["size"][1] <= 9.5 * 130 + 1


def test_sweep_with_few_series_has_a_legend(tmp_path, monkeypatch):
    from velgain_cli.plots import sweeps

    p = vg.load("triple_pendulum_initial")
    s = vg.sweep(p, ("q2", np.linspace(0, 3, 7)), series=("q3", [-0.5, 0.0, 0.5]),
                 gains=["G_omega", "G_v"])
    seen = _capture(monkeypatch, sweeps)
    plotting.sweep_figure(p, s.grid, ["G_omega", "G_v"], tmp_path / "s.png")
    assert not [a for a in seen["axes"] if a.get_label() == "<colorbar>"]
    (leg,) = seen["legends"]
    assert [t.get_text() for t in leg.get_texts()] == [f"q3 = {v:g} rad" for v in (-0.5, 0, 0.5)]
    ylabels = [a.get_ylabel() for a in seen["axes"] if a.get_ylabel()]
    assert "G_omega [-]" in ylabels and "G_v [m]" in ylabels
    assert all("[" in a.get_xlabel() for a in seen["axes"] if a.get_xlabel())


def test_compare_one_colour_per_robot_one_style_per_configuration(tmp_path, monkeypatch):
    from types import SimpleNamespace

    from velgain_cli.plots import stance as pst

    def study(best, worst):
        h = np.linspace(0.2, 0.3, 4)
        return SimpleNamespace(heights=h, summary={"best_config": best, "worst_config": worst,
                                                   "leg_length": 0.4},
                               feasible_by_config=lambda: {c: -h for c in ("A", "B", "C")})

    cmp = SimpleNamespace(robots={"a1": study("A", "B"), "go1": study("A", "C"),
                                  "go2": study("B", "C")}, relative=True)
    seen = _capture(monkeypatch, pst)
    plotting.compare_figure(cmp, tmp_path / "c.png")
    ax = seen["axes"][0]
    lines = ax.get_lines()
    assert len(lines) == 6
    colours = {}
    styles = {}
    for ln, (robot, cfg) in zip(lines, [("a1", "A"), ("a1", "B"), ("go1", "A"), ("go1", "C"),
                                        ("go2", "B"), ("go2", "C")]):
        colours.setdefault(robot, set()).add(ln.get_color())
        styles.setdefault(cfg, set()).add(ln.get_linestyle())
    assert all(len(v) == 1 for v in colours.values()) and len(
        {next(iter(v)) for v in colours.values()}) == 3
    assert all(len(v) == 1 for v in styles.values()) and len(
        {next(iter(v)) for v in styles.values()}) == 3
    texts = [t.get_text() for lg in ax.findobj(lambda o: hasattr(o, "get_texts"))
             for t in lg.get_texts()]
    assert {"a1", "go1", "go2", "A", "B", "C"} <= set(texts)
    assert "[-]" in ax.get_xlabel() and "[-]" in ax.get_ylabel()


def test_nothing_spins_is_said(run):
    code, out, err = run(["gains", "wheel_pendulum", "-v", "tilt=1"])
    assert code == 0, err
    assert "zero because nothing spins" in out
