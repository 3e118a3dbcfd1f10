"""MJCF geoms that only draw the robot (no contact, no mass of their own) and the meshes only
they use are never compiled for the dynamics: results identical with and without them, a body
whose inertia MuJoCo infers from a mesh keeps that inertia, and an optimised model written out
keeps its meshes and loads from anywhere. The meshes are binary STL files written here."""

from __future__ import annotations

import re
import struct
import warnings

import mujoco
import numpy as np
import pytest

from velgain_cli import api, api_grid
from velgain_cli.bind import bind
from velgain_cli.errors import SpecError
from velgain_cli.model import load_model
from velgain_cli.parameters import output_model_xml, with_values
from velgain_cli.spec import parse_spec


def sphere_stl(path, n=40, radius=0.06):
    """A closed latitude-longitude sphere, 2 n (n - 1) triangles (3120 for n = 40)."""
    def p(i, j):
        t, f = np.pi * i / n, np.pi * j / n
        return radius * np.array([np.sin(t) * np.cos(f), np.sin(t) * np.sin(f), np.cos(t)])

    tris = []
    for i in range(n):
        for j in range(2 * n):
            a, b, c, d = p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1)
            if i > 0:
                tris.append((a, b, d))
            if i < n - 1:
                tris.append((b, c, d))
    with open(path, "wb") as fh:
        fh.write(b"\0" * 80 + struct.pack("<I", len(tris)))
        for t in tris:
            fh.write(struct.pack("<12fH", 0, 0, 0, *np.ravel(t), 0))
    return len(tris)


LEG = """
      <body name="thigh_{s}" pos="0 {y} -0.05">
        <joint name="hip_{s}" axis="0 1 0"/><joint name="hip_roll_{s}" axis="1 0 0"/>
        <inertial pos="0 0 -0.15" mass="1.2" diaginertia="0.01 0.012 0.004"/>
        <geom class="visual" mesh="thigh"/>
        <body name="shin_{s}" pos="0 0 -0.3">
          <joint name="knee_{s}" axis="0 1 0"/>
          <inertial pos="0 0 -0.15" mass="0.8" diaginertia="0.008 0.009 0.002"/>
          <geom class="visual" mesh="shin"/>
          <body name="foot_{s}" pos="0 0 -0.3">
            <joint name="ankle_{s}" axis="0 1 0"/>
            <inertial pos="0.02 0 -0.02" mass="0.4" diaginertia="0.001 0.002 0.002"/>
            <geom class="visual" mesh="foot"/>
            {sole}
          </body>
        </body>
      </body>"""

DEFAULTS = """<default><default class="visual"><geom type="mesh" contype="0" conaffinity="0"
  group="2" density="0"/></default></default>"""


def humanoid(meshes: bool, head_inertial: str = "") -> str:
    """A floating pelvis, two 4-joint legs and a head; with ``meshes``: every body drawn by a
    visual mesh, the head's inertia inferred from its (non-colliding) mesh, and the left sole
    colliding through a mesh of its own."""
    soles = {"l": '<geom name="sole_l" type="mesh" mesh="sole" pos="0.03 0 -0.04"/>',
             "r": '<geom name="sole_r" type="box" size="0.08 0.04 0.01" pos="0.03 0 -0.04"/>'}
    if not meshes:
        soles["l"] = '<geom name="sole_l" type="box" size="0.08 0.04 0.01" pos="0.03 0 -0.04"/>'
    legs = "".join(LEG.format(s=s, y=y, sole=soles[s]) for s, y in (("l", 0.1), ("r", -0.1)))
    head = ('<geom name="head_shell" type="mesh" mesh="head" contype="0" conaffinity="0" '
            'density="800"/>' if meshes else head_inertial)
    xml = f"""<mujoco model="mini_humanoid"><compiler meshdir="assets"/>{DEFAULTS}
  <asset><mesh name="thigh" file="thigh.stl"/><mesh name="shin" file="shin.stl"/>
    <mesh name="foot" file="foot.stl"/><mesh name="head" file="head.stl"/>
    <mesh name="sole" file="sole.stl" scale="1.2 0.6 0.15"/><mesh name="unused" file="shin.stl"/>
    <texture name="grid" type="2d" builtin="checker" width="64" height="64"/>
    <material name="skin" texture="grid"/></asset>
  <worldbody><body name="pelvis" pos="0 0 0.75">
    <inertial pos="0 0 0.05" mass="6" diaginertia="0.08 0.06 0.05"/>
    <geom class="visual" mesh="thigh" material="skin" name="pelvis_shell"/>
    {legs}
    <body name="head" pos="0 0 0.4">{head}</body>
  </body></worldbody></mujoco>"""
    if not meshes:
        xml = xml[:xml.index("<asset>")] + xml[xml.index("</asset>") + 8:]
        xml = re.sub(r'<geom class="visual"[^>]*/>', "", xml)
    return xml


SPEC = """floating_base: true
contact: {type: point, body: foot_l, point: [0.03, 0, -0.05]}
parameters:
  pelvis_mass: {body: pelvis, field: mass, bounds: [2, 12]}
  head_mass: {body: head, field: mass, bounds: [0.1, 5]}
"""

Q = {"hip_l": "0.2", "knee_l": "-0.4", "ankle_l": "0.15", "hip_r": "-0.3", "knee_r": "0.6",
     "hip_roll_l": "0.05", "hip_roll_r": "-0.1"}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("meshes")
    (tmp_path / "assets").mkdir()
    for name in ("thigh", "shin", "foot", "head", "sole"):
        assert sphere_stl(tmp_path / "assets" / f"{name}.stl") > 3000
    full = tmp_path / "meshes.xml"
    full.write_text(humanoid(True))
    raw = mujoco.MjModel.from_xml_path(str(full))  # MuJoCo's own compile, meshes and all
    h = raw.body("head").id
    def v(a):
        return " ".join(repr(float(x)) for x in np.atleast_1d(a))

    inertial = (f'<inertial pos="{v(raw.body_ipos[h])}" quat="{v(raw.body_iquat[h])}" '
                f'mass="{v(raw.body_mass[h])}" diaginertia="{v(raw.body_inertia[h])}"/>')
    twin = tmp_path / "twin.xml"
    twin.write_text(humanoid(False, inertial))
    return full, twin, raw


def _load(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_model(path, floating_base=True, **kw)


def test_visual_geoms_and_their_meshes_are_not_compiled(files):
    full, _, raw = files
    lm = _load(full)
    m = lm.model
    colliding = [raw.geom(g).name for g in range(raw.ngeom)
                 if raw.geom_contype[g] or raw.geom_conaffinity[g]]
    assert sorted(m.geom(g).name for g in range(m.ngeom)) == sorted(colliding) == ["sole_l", "sole_r"]
    assert [m.mesh(i).name for i in range(m.nmesh)] == ["sole"]  # the colliding mesh stays
    assert m.ntex == 0 and m.nmat == 0
    assert {"pelvis_shell", "head_shell"} <= set(lm.visual_geoms)
    # the head's inertia came from its mesh: the same as MuJoCo's compile with the mesh
    h, hr = m.body("head").id, raw.body("head").id
    assert raw.body_mass[hr] > 0.5  # 800 kg/m³ x a 6 cm sphere's volume
    np.testing.assert_allclose(m.body_mass[h], raw.body_mass[hr], rtol=1e-12)
    np.testing.assert_allclose(m.body_inertia[h], raw.body_inertia[hr], rtol=1e-12)
    np.testing.assert_allclose(m.body_ipos[h], raw.body_ipos[hr], atol=1e-15)
    np.testing.assert_allclose(m.body_subtreemass[0], raw.body_subtreemass[0], rtol=1e-14)


def test_gains_and_a_sweep_identical_with_and_without_meshes(files):
    full, twin, _ = files
    spec = parse_spec(SPEC)
    problems = {"stripped": bind(_load(full), spec), "kept": bind(_load(full, visual=True), spec),
                "twin": bind(_load(twin), spec)}
    assert problems["kept"].model.nmesh == 6  # "unused" too
    g = {k: api.gains(p, Q).record["gains"] for k, p in problems.items()}
    for k in ("kept", "twin"):
        for j, rec in g["stripped"].items():
            for name in ("G_v", "G_omega"):
                np.testing.assert_allclose(rec[name], g[k][j][name], rtol=1e-10, atol=1e-13)
    s = {k: api_grid.sweep(problems[k], "pelvis_mass=3:9:4", gains="G_omega", q=Q).grid
         for k in ("stripped", "twin")}
    assert set(s["stripped"].fields) == set(s["twin"].fields)
    for key in s["stripped"].fields:
        a, b = s["stripped"].get(*key), s["twin"].get(*key)
        assert a.shape == b.shape and a.shape[0] == 4
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-13)
    omega = [k for k in s["stripped"].fields if k[1] == "G_omega"]
    assert omega and all(np.all(np.isfinite(s["stripped"].get(*k))) for k in omega)


def test_a_visual_geom_is_no_parameter(files):
    full, _, _ = files
    p = bind(_load(full), parse_spec(SPEC + "  shell: {geom: head_shell, field: pos, index: 2}\n"))
    with pytest.raises(SpecError, match="geom 'head_shell' only draws the robot"):
        with_values(p, {"shell": 0.1})


def test_output_model_keeps_its_meshes_and_loads_from_anywhere(files, tmp_path, monkeypatch):
    full, _, raw = files
    p = bind(_load(full), parse_spec(SPEC))
    best = with_values(p, {"pelvis_mass": 7.5, "head_mass": 1.25})
    elsewhere = tmp_path / "elsewhere" / "deeper"
    elsewhere.mkdir(parents=True)
    out = elsewhere / "best.xml"
    out.write_text(output_model_xml(best))
    monkeypatch.chdir(elsewhere)
    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.nmesh == raw.nmesh and m.ngeom == raw.ngeom and m.ntex == raw.ntex
    assert m.body_mass[m.body("pelvis").id] == 7.5
    assert m.body_mass[m.body("head").id] == pytest.approx(1.25, rel=1e-12)
    # the head's inertia (from its mesh) scaled with the mass, its centre of mass unchanged
    h = m.body("head").id
    np.testing.assert_allclose(m.body_ipos[h], raw.body_ipos[h], atol=1e-12)
    # and velgain reads the written file as it reads the original with those values
    lo = _load(out)
    assert lo.model.body_mass[lo.model.body("head").id] == pytest.approx(1.25, rel=1e-12)


def test_the_viewer_draws_the_meshes_the_dynamics_leave_out(files):
    """velgain view poses the analysed model's bodies but draws the file's own geoms."""
    from velgain_cli.view.robot import _drawn_model

    full, twin, raw = files
    p = bind(_load(full), parse_spec(SPEC))
    drawn = _drawn_model(p)
    assert p.model.nmesh == 1 and drawn.nmesh == raw.nmesh and drawn.ngeom == raw.ngeom
    assert [drawn.body(b).name for b in range(drawn.nbody)] == \
        [p.model.body(b).name for b in range(p.model.nbody)]
    pt = bind(_load(twin), parse_spec(SPEC))
    assert _drawn_model(pt) is pt.model
