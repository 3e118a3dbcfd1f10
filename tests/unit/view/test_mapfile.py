"""The view's map file (velgain_cli/view/mapfile.py): what a planar and a spatial map offer."""

from __future__ import annotations

import h5py
import numpy as np

from tests.builders import run_cli
from velgain_cli import api
from velgain_cli.view.mapfile import default_gain, map_image, read_map


def _map(tmp_path, capsys, model: str, *args: str):  # type: ignore[no-untyped-def]
    out = tmp_path / "m.h5"
    code, _, err = run_cli(["map", model, *args, "-o", str(out)], capsys)
    assert code == 0, err
    return out


def test_spatial_map_offers_g_min_and_vector_lengths(tmp_path, capsys) -> None:
    """A spatial map written with default options: G_min and G_min_omega (both norms) and
    every direction's G_omega and G_v by their length; G_min (∞-norm) shown first."""
    f = _map(tmp_path, capsys, "spatial_double_pendulum", "--x", "hx=-0.5:0.5:6",
             "--y", "hy=-0.5:0.5:5")
    mf = read_map(f, api.load("spatial_double_pendulum", None))
    with h5py.File(f) as h:
        want = {f"{g}/{n}": h[f"{g}/{n}"][()] for g in ("G_min", "G_min_omega") for n in ("inf", "2")}
        for d in ("hx", "hy", "diagonal"):
            for g in ("G_omega", "G_v"):
                want[f"|{d}/{g}|"] = np.linalg.norm(h[f"gains/{d}/{g}"][()], axis=-1)
    assert set(mf.gains) == set(want)
    for k, v in want.items():
        assert mf.gains[k].shape == (6, 5)
        np.testing.assert_array_equal(mf.gains[k], v)
    assert default_gain(mf) == "G_min/inf"
    img = map_image(mf.gains["G_min/inf"])
    assert img.ndim == 3 and img.shape[2] == 3 and img.std() > 0


def test_planar_map_offers_its_scalar_gains(tmp_path, capsys) -> None:
    f = _map(tmp_path, capsys, "triple_pendulum_initial", "--x", "q2=-0.6:0.6:4",
             "--y", "q3=-0.6:0.6:3")
    mf = read_map(f, api.load("triple_pendulum_initial", None))
    assert "q2/G_omega" in mf.gains and "best/G_omega" in mf.gains
    assert not any(k.startswith(("|", "G_min")) for k in mf.gains)
    first = default_gain(mf)  # a direction's G_omega, not the best combination's
    assert first.endswith("/G_omega") and not first.startswith("best/")
