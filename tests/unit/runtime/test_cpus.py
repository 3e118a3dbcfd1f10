"""How many processes a run splits its work between: the processors this process may run on
(its affinity, e.g. ``taskset -c 0`` or a container's CPU set), not the machine's count, in each
of the three places that fork (the grid's evaluation, the table's formatting, a file's
compression)."""

from __future__ import annotations

import io
import os

import numpy as np
import pytest
from builders import MODELS

import velgain_cli as vg
from velgain_cli.runtime import workers


def test_usable_cpus_follows_the_affinity(monkeypatch):
    """The affinity decides (set here, also where the platform has none)."""
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {3}, raising=False)
    assert workers.usable_cpus() == 1
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 2, 5}, raising=False)
    assert workers.usable_cpus() == 3


def test_usable_cpus_without_affinity(monkeypatch):
    """Where the affinity is unknown (no call, or it fails), the machine's count; never 0."""
    monkeypatch.delattr(os, "sched_getaffinity", raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 6)
    assert workers.usable_cpus() == 6
    monkeypatch.setattr(os, "cpu_count", lambda: None)
    assert workers.usable_cpus() == 1

    def refused(pid):
        raise OSError("no affinity here")

    monkeypatch.setattr(os, "sched_getaffinity", refused, raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 4)
    assert workers.usable_cpus() == 4


def _forks(monkeypatch, module) -> list[str]:
    """Record every helper ``module`` starts (and let it start)."""
    started: list[str] = []
    real = module.start_helper

    def spy(job, doing="evaluating the grid", *a, **k):
        started.append(doing)
        return real(job, doing, *a, **k)

    monkeypatch.setattr(module, "start_helper", spy)
    return started


@pytest.mark.parametrize("cpus", [1, 2])
def test_the_grid_splits_only_over_usable_processors(monkeypatch, cpus):
    """A large grid with the default worker count forks its second process only where this
    process may use two processors, and gives the same values either way."""
    from velgain_cli.evaluate import chunks

    started = _forks(monkeypatch, chunks)
    monkeypatch.setattr(chunks, "usable_cpus", lambda: cpus)
    p = vg.load(MODELS / "triple_pendulum_improved.xml")
    base = p.configuration({})
    q = np.repeat(base[None, :], 40000, axis=0)
    q[:, 1] = np.linspace(0.0, 3.0, len(q))
    got = chunks.evaluate_fields(p, lambda s, e: q[s:e], len(q), ("G_omega",), method="augmented",
                                  chunk=2048)
    assert started == (["evaluating the grid"] if cpus == 2 else [])
    ref = chunks.evaluate(p, q[::997], method="jacobian")
    for j, name in enumerate(ref.names):
        np.testing.assert_allclose(got[name, "G_omega"][::997], ref.result.G_omega[:, j],
                                   rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("cpus", [1, 2])
def test_the_table_forks_its_formatter_only_over_usable_processors(monkeypatch, cpus):
    from velgain_cli.outputs import text

    started = _forks(monkeypatch, text)
    monkeypatch.setattr(text, "usable_cpus", lambda: cpus)
    out = io.StringIO()
    text.table_writer(out, ["a", "status"], "csv").blocks(
        4, lambda i: np.array([[0.5 + i, 0.0]]), workers=None)
    assert out.getvalue() == "a,status\n0.5,0\n1.5,0\n2.5,0\n3.5,0\n"
    assert started == (["formatting the table"] if cpus == 2 else [])
