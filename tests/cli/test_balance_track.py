"""balance --track/--preview on the command line: the record's tracking figures, the CSV
command, and the faults (one line, exit 2)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from velgain_cli.balance.track import parse_track


def _cli(argv, capsys):
    from velgain_cli.cli import main

    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.slow  # two runs, ~4 s
def test_track_json_reports_both_runs(tmp_path, capsys):
    png = tmp_path / "t.svg"
    code, out, err = _cli(["balance", "double_pendulum", "-j", "q2", "--track", "step(0.8, 0.1)",
                           "--preview", "0.8", "--duration", "2.5", "--dt", "0.002", "-f", "json",
                           "--plot", str(png)], capsys)
    assert code == 0, err
    rec = json.loads(out)
    tr = rec["tracking"]
    assert tr["command"] == "step(0.8, 0.1)" and tr["preview"] == 0.8
    a, b = tr["without_preview"], tr["with_preview"]
    assert a["balanced"] and b["balanced"]
    assert b["largest_lean"] < a["largest_lean"] and b["peak_speed"] < a["peak_speed"]
    assert b["error_rms"] < a["error_rms"]
    assert rec["target"] == pytest.approx(0.1)
    text = png.read_text()
    assert "previewed reference" in text and "no preview" in text


def test_csv_command_interpolates_and_holds(tmp_path):
    f = tmp_path / "c.csv"
    f.write_text("t,q\n0.5,0.0\n1.5,0.2deg\n")
    c = parse_track(str(f))
    np.testing.assert_allclose(c.at(np.array([0.0, 1.0, 2.0]), 9.0),
                               [0.0, np.radians(0.1), np.radians(0.2)])
    s = parse_track("ramp(1, 2, 0.4)")
    np.testing.assert_allclose(s.at(np.array([0.0, 1.5, 3.0]), 0.2), [0.2, 0.3, 0.4])


@pytest.mark.parametrize("argv,msg", [
    (["--to", "0.1", "--track", "step(1, 0.2)"], "--to and --track: give one"),
    (["--preview", "0.5"], "--preview 0.5: previews a --track command"),
    (["--track", "step(1)"], "--track step(1): step takes 2 arguments"),
    (["--track", "nofile.csv"], "--track nofile.csv: neither step"),
    (["--track", "ramp(2, 1, 0.3)"], "T1 must be after T0"),
    (["--track", "step(1, 0.1)", "--preview", "-1"], "--preview -1: must be >= 0"),
])
def test_track_bad_input_exit_2(argv, msg, capsys):
    code, out, err = _cli(["balance", "double_pendulum", "-j", "q2", *argv], capsys)
    assert code == 2 and msg in err and err.count("\n") == 1, err


@pytest.mark.parametrize("argv", [
    ["hyq", "-j", "theta2", "--to", "0.05"],  # a stance's own direction, with a target
    ["go1", "-j", "FL_hip_joint"],            # a model joint (not a stance direction)
    ["solo12", "-j", "theta2", "--over", "height=0.2:0.25:2"],
])
def test_balance_refuses_a_stance_before_reading_its_options(argv, capsys):
    """A stance preset (two supporting feet: the virtual double pendulum of IJRR Sec. 7.2) is
    refused with the same line as controller's, whatever the joint and options (a stance's
    direction theta2 used to reach the model's joint table: exit 70), and nothing is written."""
    code, out, err = _cli(["balance", *argv], capsys)
    lines = [ln for ln in err.splitlines() if "warning" not in ln]
    assert code == 2 and len(lines) == 1, err
    assert "balance cannot run a stance" in lines[0] and "contact type line" in lines[0]
    assert out == ""


def test_tracking_errors_are_over_the_whole_run_against_the_command():
    """docs/balance.md's definition: error_max = max |θ_J − r| and error_rms = √(mean (θ_J − r)²)
    over every sample of the run, t = 0 to its end (default: 15 τ after the command's last
    change), r the command (not the previewed reference), computed here from the run's series."""
    from velgain_cli.balance import balance
    from velgain_cli.balance.simulate import DURATION_TAUS
    from velgain_cli.bind import build_problem

    p = build_problem("double_pendulum", None)
    cmd = parse_track("step(0.3, 0.05)")
    run = balance(p, p.model.qpos0.copy(), "q2", 0.0, track=cmd, preview=0.3)
    assert run.t[0] == 0.0
    assert run.t[-1] == pytest.approx(cmd.last_change + DURATION_TAUS * run.design.tau,
                                      abs=run.dt)
    r = cmd.at(run.t, float(run.reference[0]))
    np.testing.assert_array_equal(run.reference, r)  # the command itself, at every sample
    assert not np.allclose(run.controller_reference, r)  # not the previewed r_p
    e = run.q_a - r
    tr = run.tracking
    assert tr.error_rms == pytest.approx(math.sqrt(float(np.sum(e * e)) / len(run.t)), rel=1e-12)
    assert tr.error_max == pytest.approx(float(np.max(np.abs(e))), rel=1e-12)
    # the window matters: the settled tail dilutes the RMS (a shorter run gives a larger one)
    short = run.t <= cmd.last_change + 3 * run.design.tau
    assert math.sqrt(float(np.mean(e[short] ** 2))) > 1.3 * tr.error_rms


def test_the_docs_table_states_the_run_length_the_code_uses():
    """docs/balance.md's tracking table names the run it was made from: the default duration
    (15 τ after the step at t = 1 s, τ = T_c of the triple pendulum straight up), which the
    code's constant and the model's T_c give independently of any simulation."""
    import re
    from pathlib import Path

    import velgain_cli as vg
    from velgain_cli.balance.simulate import DURATION_TAUS

    text = (Path(__file__).resolve().parents[2] / "docs" / "balance.md").read_text()
    m = re.search(r"default run of (\d+) τ after the command's last change: 1 \+ \d+ × "
                  r"([0-9.]+) =\s+([0-9.]+) s", text)
    assert m is not None
    T_c = vg.gains(vg.load("triple_pendulum_initial")).record["T_c"]
    assert float(m.group(1)) == DURATION_TAUS and float(m.group(2)) == round(T_c, 3)
    assert float(m.group(3)) == round(1 + DURATION_TAUS * T_c, 1)
