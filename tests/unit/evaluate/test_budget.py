"""Memory budget: chunk sizes from the model's size, refusal of grids that cannot fit (streamed
output equal to the in-memory one: tests/unit/outputs/test_text_stream.py)."""

from __future__ import annotations

import numpy as np
import pytest
from builders import chain_xml, problem_from

import velgain_cli as vg
from velgain_cli.errors import BudgetError, InputError
from velgain_cli.evaluate import evaluate, plan_chunks, work_bytes
from velgain_cli.values import format_size, parse_size


@pytest.mark.parametrize("text,expected", [("512M", 512 * 2**20), ("2G", 2 * 2**30),
                                           ("800MB", 800 * 2**20), ("1.5k", 1536),
                                           ("1000", 1000), (2e9, 2_000_000_000)])
def test_parse_size(text, expected):
    assert parse_size(text) == expected


@pytest.mark.parametrize("text", ["lots", "12Q", "-5M", "0"])
def test_parse_size_refuses(text):
    with pytest.raises(InputError, match="^memory "):
        parse_size(text)


def test_budget_refusal_message():
    p = vg.load("triple_pendulum_initial")
    with pytest.raises(BudgetError) as e:
        vg.map(p, "q2=0:3:400", "q3=-3:3:500", gains="G_omega", memory="1M")
    msg = str(e.value)
    assert "the 400 x 500 grid (200,000 points)" in msg
    assert "memory budget of 1 MB" in msg and msg.startswith("memory: ")  # the keyword (issue 23)
    # the results' size in the message is what the arrays really take (one G_omega per
    # direction, the best combination, T_c, status) plus the whole-grid passes' share
    small = vg.map(p, "q2=0:3:4", "q3=-3:3:5", gains="G_omega")
    per_point = sum(a.nbytes for a in small.grid.fields.values()) / 20 + 32
    assert format_size(per_point * 200_000) in msg


def test_budget_refusal_on_the_command_line(capsys):
    from velgain_cli.cli import main

    code = main(["map", "triple_pendulum_initial", "--x", "q2=0:3:20000", "--y", "q3=-3:3:20000"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "400,000,000 points" in err[0] and "512 MB" in err[0]


def test_long_chain_gets_small_chunks(tmp_path):
    """A 200-link chain: the chunk shrinks with n² so two chunks' working memory stay within
    the budget; the batched map equals per-point gains."""
    p = problem_from(chain_xml(200), "contact: {type: point, joint: q0}\nactuated: [q1, q2]\n",
                     tmp_path)
    budget = 64 * 2**20
    chunk = plan_chunks(p, 100, ("G_omega",), budget)
    assert 1 <= chunk < 16384
    assert 2 * chunk * work_bytes(p) <= budget
    assert work_bytes(p) > 8 * 203 * 203  # at least one inertia block per point
    run = vg.map(p, ("q1", np.linspace(-0.2, 0.2, 3)), ("q2", np.linspace(-0.1, 0.1, 4)),
                 gains="G_omega", memory=budget)
    q = p.configuration({"q1": -0.2, "q2": 0.1})
    one = evaluate(p, q[None, :], method="jacobian")
    assert run.gain("q1", "G_omega")[0, 3] == pytest.approx(one.result.G_omega[0, 0], rel=1e-10)




def test_every_budget_message_formats_sizes_alike():
    """A grid refused by its size and a study refused by its size print the same budget the
    same way: powers of 1024, as ``parse_size`` reads them (1K = 1024 B is ``1 kB``)."""
    from velgain_cli.design.study import check_memory
    from velgain_cli.grid import check_size

    p = vg.load("triple_pendulum_initial")
    budget = parse_size("1K")
    with pytest.raises(InputError) as grid:
        check_size(p, None, ("G_omega",), budget=budget, sizes=[10_000])
    with pytest.raises(InputError) as study:
        check_memory(10_000, "random", 2, 1, budget=budget)
    for e in (grid, study):
        assert "of 1 kB (" in str(e.value), str(e.value)
    assert format_size(1024) == "1 kB" and format_size(1536) == "1.5 kB"


BAD_BUDGET = "VELGAIN_MEMORY abc: expected a size such as 512M, 2G or 800MB"


@pytest.mark.parametrize("argv", [["gains", "triple_pendulum_initial"],
                                  ["map", "triple_pendulum_initial", "--x", "q2=0:1:3",
                                   "--y", "q3=0:1:3"],
                                  ["sweep", "triple_pendulum_initial", "--param", "q2=0:1:3"],
                                  ["verify", "triple_pendulum_initial"],
                                  ["balance", "triple_pendulum_initial", "-j", "q2", "--push",
                                   "0.01"],
                                  ["models"]])
def test_a_bad_budget_is_refused_by_every_command(argv, capsys, monkeypatch):
    """``VELGAIN_MEMORY`` applies to any command, so every command refuses a bad one with the
    same line (exit 2) before any work, whether or not it would have used the budget."""
    from velgain_cli.cli import main

    monkeypatch.setenv("VELGAIN_MEMORY", "abc")
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.strip().splitlines() == [f"velgain: error: {BAD_BUDGET}"]
