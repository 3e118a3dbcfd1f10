"""The position gain of a sweep with --series: one integral per series value along the swept
joint, in the API (``GridRun.position``), the HDF5 file, the printed lines and the figure;
checked against the gains computed point by point by another method and integrated here, and
against the sweep without a series run once per value."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from builders import named_chain, problem_from, run_cli

import velgain_cli as vg
from velgain_cli import plots as plotting
from velgain_cli.evaluate import evaluate
from velgain_cli.outputs.h5 import write_h5
from velgain_cli.plots import sweeps

SPEC = "contact: {type: point, joint: foot}\nactuated: [knee, hip]\n"
XS = np.linspace(-2.0, 2.0, 41)
SERIES = [-0.5, 0.0, 0.5]


@pytest.fixture
def chain(tmp_path):
    return problem_from(named_chain("knee", "hip"), SPEC, tmp_path)


def _integral(p, s: float, gain: str) -> np.ndarray:
    """∫ G dθ of the knee's own gain along XS with hip = s: the gains by the Jacobian method
    (Eq. 22) at each point, θ = sign × q (docs/decisions.md), the trapezoid rule written out."""
    m = p.model
    q = np.tile(p.configuration({}), (len(XS), 1))
    q[:, m.jnt_qposadr[m.joint("knee").id]] = XS
    q[:, m.jnt_qposadr[m.joint("hip").id]] = s
    k = p.actuated_names.index("knee")
    G = getattr(evaluate(p, q, method="jacobian").result, gain)[:, k]
    theta = float(p.sign[k]) * XS
    steps = [0.5 * (theta[i + 1] - theta[i]) * (G[i + 1] + G[i]) for i in range(len(XS) - 1)]
    return np.concatenate([[0.0], np.cumsum(steps)])


def test_series_position_gain_one_integral_per_value(chain):
    s = vg.sweep(chain, ("knee", XS), series=("hip", SERIES), gains=["G_omega", "G_v"])
    for gain in ("G_omega", "G_v"):
        P = s.position["knee", gain]
        assert P.shape == (len(XS), len(SERIES))
        for j, v in enumerate(SERIES):
            np.testing.assert_allclose(P[:, j], _integral(chain, v, gain), rtol=1e-9, atol=1e-12)
            one = vg.sweep(chain, ("knee", XS), gains=[gain], q={"hip": v})
            np.testing.assert_allclose(P[:, j], one.position["knee", gain], rtol=1e-12)
    # the hip's angle changes the integral (the series is not one curve repeated)
    assert abs(s.position["knee", "G_v"][-1, 0] - s.position["knee", "G_v"][-1, 1]) > 1e-3


def test_series_position_gain_in_hdf5(chain, tmp_path):
    s = vg.sweep(chain, ("knee", XS), series=("hip", SERIES), gains=["G_omega"])
    h5 = tmp_path / "s.h5"
    write_h5(h5, chain, s.grid, "test", zero=s.zero, position=s.position)
    with h5py.File(h5) as f:
        ds = f["position_gain/knee/G_omega"]
        assert ds.shape == (len(XS), len(SERIES))
        assert list(ds.attrs["axes"]) == ["knee", "hip"]
        np.testing.assert_allclose(ds[...][:, 1], _integral(chain, 0.0, "G_omega"), rtol=1e-9)
        np.testing.assert_allclose(ds.attrs["total"], ds[...][-1])
        assert ds.dims[1][0].name.endswith("hip")  # attached to the series axis's scale


def test_series_position_gain_printed_per_value(chain, tmp_path, capsys):
    xml = tmp_path / "chain.xml"
    xml.write_text(named_chain("knee", "hip"))
    spec = tmp_path / "chain.yaml"
    spec.write_text(SPEC)
    code, out, err = run_cli(["sweep", str(xml), "-s", str(spec), "--param", "knee=-2:2:41",
                              "--series", "hip=-0.5,0,0.5", "--gains", "G_omega"], capsys)
    assert code == 0, err
    lines = [ln for ln in out.splitlines() if ln.startswith("position gain")]
    assert len(lines) == 3
    for ln, v in zip(lines, SERIES):
        assert f"at hip = {v:.4g}:" in ln
        assert float(ln.rsplit(":", 1)[1]) == pytest.approx(_integral(chain, v, "G_omega")[-1],
                                                            rel=1e-5)


def test_series_figure_draws_the_position_gains(chain, tmp_path, monkeypatch):
    s = vg.sweep(chain, ("knee", XS), series=("hip", SERIES), gains=["G_omega", "G_v"])
    seen = {}

    def keep(fig, target):
        seen["axes"] = [a for a in fig.axes if a.axison]

    monkeypatch.setattr(sweeps, "_save", keep)
    plotting.sweep_figure(chain, s.grid, ["G_omega", "G_v"], tmp_path / "s.png",
                          position=s.position)
    pos = [a for a in seen["axes"] if a.get_title() == "position gain of knee"]
    assert len(pos) == 2  # one row per position gain, in the knee's column only
    for a in pos:
        assert len(a.get_lines()) == len(SERIES)
    y = pos[0].get_lines()[2].get_ydata()
    np.testing.assert_allclose(y, s.position["knee", "G_omega"][:, 2])
