"""A 3-D foot's two principal radii of curvature (``contact_radii``) against closed forms: a
compliant sole's K_i l_i²/(m g) per sole axis, an ellipsoid's at its lowest point and tilted
(the ellipse's ρ = p²q²/h³ in the tilted section); ``contact_radius`` stays the smaller one."""

from __future__ import annotations

import math

import numpy as np
import pytest
from builders import MODELS, run_cli, sole_leg_xml

import velgain_cli as vg
from velgain_cli.bind import bind
from velgain_cli.model import load_model
from velgain_cli.spec import parse_spec

SIZE, KX, KY, G = (0.24, 0.12), 4.0e4, 9.0e4, 9.81
MASS = 10 + 4 + 3 + 1  # sole_leg_xml's bodies [kg]
Q = {"hip": 0.25, "knee": -0.6, "ankle": 0.1}
TURNED = "0.7071067811865476 0 0 0.7071067811865476"  # the foot turned 90 deg about z


def _sole(tmp_path):
    (tmp_path / "leg.xml").write_text(sole_leg_xml(TURNED, "1 0 0"))
    s = tmp_path / "leg.yaml"
    s.write_text(f"model: leg.xml\nlevel: true\ncontact: {{type: area, foot: {{body: foot, size: "
                 f"[{SIZE[0]}, {SIZE[1]}], center: [0, -0.05, -0.1]}}, stiffness: [{KX}, {KY}]}}\n")
    return s


def test_sole_reports_both_radii_with_their_axes(tmp_path):
    rec = vg.gains(vg.load(None, _sole(tmp_path)), q=Q).record
    rho_x, rho_y = KX * SIZE[0] ** 2 / (MASS * G), KY * SIZE[1] ** 2 / (MASS * G)
    assert rho_x > 1.5 * rho_y  # different enough that a mix-up shows
    rx, ry = rec["contact_radii"]
    assert (rx["axis"], ry["axis"]) == ("x", "y") and rx["body"] == ry["body"] == "foot"
    assert rx["radius"] == pytest.approx(rho_x, rel=1e-12)
    assert ry["radius"] == pytest.approx(rho_y, rel=1e-12)
    np.testing.assert_allclose(rx["body_axis"], [1, 0, 0], atol=1e-15)
    # level: the foot is back at its reference turn, its x along world y, its y along world -x
    np.testing.assert_allclose(rx["direction"], [0, 1, 0], atol=1e-9)
    np.testing.assert_allclose(ry["direction"], [-1, 0, 0], atol=1e-9)
    # the existing key: the smaller equivalent radius, as before
    assert rec["contact_radius"] == pytest.approx(min(rho_x, rho_y), rel=1e-12)


def test_sole_table_line(tmp_path, capsys):
    code, out, _ = run_cli(["gains", "-s", str(_sole(tmp_path)), "-q", "hip=0.25"], capsys)
    assert code == 0
    line = next(ln for ln in out.splitlines() if ln.startswith("principal radii"))
    rho_x, rho_y = KX * SIZE[0] ** 2 / (MASS * G), KY * SIZE[1] ** 2 / (MASS * G)
    assert f"of 'foot' at the contact: {rho_x:.6g} m along its x (world [" in line
    assert f", {rho_y:.6g} m along its y (world [" in line


def _ellipsoid(semi):
    text = (MODELS / "sphere_balancer.yaml").read_text().replace(
        "shape: sphere, radius: 0.15", f"shape: ellipsoid, semi_axes: {list(semi)}")
    return bind(load_model(MODELS / "sphere_balancer.xml"), parse_spec(text))


@pytest.mark.parametrize("tilt", [0.0, 0.4, -0.9])
def test_ellipsoid_radii_at_the_contact(tilt):
    """Turned by φ about its x axis, the ellipsoid (a, b, c) touches the ground where its
    outward normal is d = -(0, sin φ, cos φ) (body frame): the section along x has radius
    a²/h, the one in the y-z plane is the ellipse (b, c)'s b²c²/h³, h = √(b² sin²φ + c² cos²φ)
    the support function."""
    a, b, c = 0.2, 0.12, 0.15
    p = _ellipsoid((a, b, c))
    quat = f"{math.cos(tilt / 2)!r},{math.sin(tilt / 2)!r},0,0"
    q = p.configuration({"roll": quat})
    rec = vg.gains(p, q={"roll": quat}).record
    h = math.sqrt(b * b * math.sin(tilt) ** 2 + c * c * math.cos(tilt) ** 2)
    r1, r2 = rec["contact_radii"]
    assert r1["axis"] == "x" and r1["radius"] == pytest.approx(a * a / h, rel=1e-12)
    assert r2["radius"] == pytest.approx(b * b * c * c / h**3, rel=1e-12)
    t = np.array([0.0, math.cos(tilt), -math.sin(tilt)])  # tangent to the y-z section
    np.testing.assert_allclose(np.abs(r2["body_axis"]), np.abs(t), atol=1e-12)
    assert r2["axis"] == ("y" if tilt == 0.0 else None)
    np.testing.assert_allclose(np.abs(r2["direction"]), [0, 1, 0], atol=1e-12)  # horizontal
    assert rec["contact_radius"] == pytest.approx(min(a * a / h, b * b * c * c / h**3), rel=1e-12)
    assert p.mapping.contact_radius(q) == rec["contact_radius"]


def test_sphere_radii_are_its_radius():
    rec = vg.gains(vg.load("sphere_balancer"), q={"roll": "rpy:0.3,-0.2,0.5"}).record
    assert [r["radius"] for r in rec["contact_radii"]] == pytest.approx([0.15, 0.15], rel=1e-12)
    assert rec["contact_radius"] == pytest.approx(0.15, rel=1e-12)
    d1, d2 = (np.array(r["direction"]) for r in rec["contact_radii"])
    assert abs(d1 @ d2) < 1e-12 and abs(d1[2]) < 1e-12 and abs(d2[2]) < 1e-12  # tangent, apart


def test_planar_rolling_has_one_radius():
    rec = vg.gains(vg.load("ellipse_foot")).record
    assert rec["contact_radius"] > 0 and "contact_radii" not in rec
