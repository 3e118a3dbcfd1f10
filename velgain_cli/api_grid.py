"""The public Python API of grids: maps and sweeps over joints and spec parameters
(:func:`map`, :func:`sweep`, :func:`sweep_path`) and their streamed forms, written block by
block to an HDF5 file or a table (:func:`map_to_h5`, :func:`sweep_to_text`). ``velgain map``
and ``velgain sweep`` print what these return; a run of ``velgain gains`` never imports this
module or the grid engine behind it (:mod:`velgain_cli.grid`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np

from velgain_cli.arguments import arg
from velgain_cli.errors import ArgumentError, InputError, UnknownName
from velgain_cli.evaluate import checked_qpos, evaluate, fields
from velgain_cli.grid import (
    Axis,
    AxisSpec,
    GridArrays,
    StreamedMap,
    SummaryRow,
    base_configuration,
    map_in_blocks,
    noted_bits,
    parse_axis,
    parse_gains,
    plan_grid,
    position_gain,
    run_grid,
    status_counts,
    summary_rows,
    sweep_in_blocks,
    zero_crossings,
    zero_crossings_series,
)
from velgain_cli.grid.crossings import series_points
from velgain_cli.grid.limits import DOTTED, HATCHED, joint_columns, warn_limits
from velgain_cli.names import MAP_EXTRAS, MAP_GAINS, POINT_THRESHOLD, field_key
from velgain_cli.outputs.streamed import StreamedH5
from velgain_cli.outputs.text import TableStream
from velgain_cli.problem import JointValue, Problem
from velgain_cli.values import budget_of


@dataclass(frozen=True)
class GridRun:
    """A map or sweep: the grid of results, its zero crossings and position gains.

    Attributes:
        problem: the bound problem.
        grid: the :class:`~velgain_cli.grid.GridArrays` (flat arrays by ``(group, gain)``).
        gains: the gains asked for.
        zero: ``{(group, gain): (K, n_axes)}`` points where a scalar gain changes sign.
        zero_series: sweeps only: ``{(group, gain, series index): (K,)}`` positions along the
            swept axis, per curve.
        position: ``{(group, gain): cumulative position gain}`` along joint sweeps and paths:
            (N[, d]), with a series (N, S[, d]), one integral along the swept axis per value.
    """

    problem: Problem
    grid: GridArrays
    gains: tuple[str, ...]
    zero: dict = field(default_factory=dict, repr=False)
    zero_series: dict = field(default_factory=dict, repr=False)
    position: dict = field(default_factory=dict, repr=False)
    #: (nq,) the configuration the axes vary (maps: the HDF5 file's ``base_q``)
    base: np.ndarray | None = field(default=None, repr=False)

    @property
    def axes(self) -> tuple[Axis, ...]:
        return self.grid.axes

    @property
    def shape(self) -> tuple[int, ...]:
        return self.grid.shape

    def gain(self, direction: str, name: str) -> np.ndarray:
        """The array the HDF5 file holds at ``/gains/<direction>/<name>``: shaped by the axes
        (len(x), len(y)) plus a component axis for vector gains."""
        if (direction, name) not in self.grid.fields:
            have = sorted({f"{g}/{n}" for g, n in self.grid.fields if g != "status"})
            raise UnknownName("gain", f"{direction}/{name}", have)
        return self.grid.get(direction, name)

    @property
    def status(self) -> np.ndarray:
        """Reason bits per point, shaped by the axes."""
        return self.grid.get("status", "")

    def status_counts(self) -> dict[int, int]:
        """status bit → the number of points carrying it."""
        return status_counts(self.status)

    def noted_bits(self) -> int:
        """The status bits that leave none of this run's results undefined (bit 16 where the
        run has no T_c: :func:`~velgain_cli.grid.summary.noted_bits`)."""
        return noted_bits(self.grid.fields)

    def summary(self) -> tuple[list[SummaryRow], int]:
        """The summary table's rows and the number of points with undefined gains: per
        direction and gain the count of defined values, min, max, the shares at or below -0.1
        and with the reversed sign, the zero crossings — numbers, NaN where a column does not
        apply (:class:`~velgain_cli.grid.summary.SummaryRow`; ``velgain map`` formats them)."""
        return summary_rows(self.grid, self.gains, self.zero)


def _map_inputs(problem: Problem, x: AxisSpec, y: AxisSpec, gains: str | Sequence[str],
                q: Mapping[str, JointValue] | None) -> tuple[tuple[str, ...], Axis, Axis, np.ndarray]:
    """A map's gains, axes and base configuration; warnings for joints (axes included) past the
    model's limits, as ``gains`` warns."""
    wanted = parse_gains(gains, extras=MAP_EXTRAS)
    if "G_min" in wanted and problem.frame.scalar:
        raise InputError(f"{arg('gains', value='G_min')}: G_min (the smallest |G_v| over "
                         "horizontal directions) is defined for spatial robots only; this "
                         f"analysis is {problem.frame.kind}")
    ax_x, ax_y = parse_axis(problem, x, arg("x")), parse_axis(problem, y, arg("y"))
    if ax_x.name == ax_y.name:
        raise InputError(f"{arg('x')} and {arg('y')} both vary '{ax_x.name}'")
    base = base_configuration(problem, q, (ax_x, ax_y))
    warn_limits(problem.model, base, (ax_x, ax_y), "map axis", HATCHED)
    return wanted, ax_x, ax_y, base


def map(problem: Problem, x: AxisSpec, y: AxisSpec, gains: str | Sequence[str] = ("G_omega",),
        q: Mapping[str, JointValue] | None = None, method: str = "augmented",
        progress: Callable[[int], None] | None = None, workers: int | None = 1,
        memory: int | str | None = None) -> GridRun:
    """2-D maps of the gains over two joints or spec parameters (IJRR Fig. 8).

    Args:
        x, y: ``(name, values)`` or ``"NAME=START:STOP:N"``.
        gains: names from :data:`~velgain_cli.names.MAP_GAINS` (or ``"all"``).
        q: values of the other joints.
        workers: processes to split a large grid between (fork; 1 = this process only, None =
            up to 2 where ``os.fork`` exists).
        memory: the memory budget (bytes, or text such as ``"512M"``; default
            :func:`~velgain_cli.values.memory_budget`): chunk sizes follow from it, and a grid
            whose results do not fit is refused (:class:`~velgain_cli.errors.BudgetError`).
    """
    wanted, ax_x, ax_y, base = _map_inputs(problem, x, y, gains, q)
    chunk, budget = plan_grid(problem, (ax_x, ax_y), wanted, memory)
    grid = run_grid(problem, [ax_x, ax_y], base, wanted, method, progress, workers=workers,
                    chunk=chunk, budget=budget)
    return GridRun(problem, grid, wanted, zero=zero_crossings(grid, wanted), base=base)


def sweep(problem: Problem, param: AxisSpec, series: AxisSpec | None = None,
          gains: str | Sequence[str] = MAP_GAINS, q: Mapping[str, JointValue] | None = None,
          method: str = "augmented", progress: Callable[[int], None] | None = None,
          workers: int | None = 1, memory: int | str | None = None) -> GridRun:
    """Gains along one joint or spec parameter (IJRR Fig. 11 style), optionally one curve per
    value of a second one (``series``), with the position gain along a joint sweep.
    ``memory``: the memory budget, as for :func:`map`."""
    wanted, axes, base = _sweep_inputs(problem, param, series, gains, q)
    ax = axes[0]
    chunk, budget = plan_grid(problem, axes, wanted, memory)
    grid = run_grid(problem, axes, base, wanted, method, progress, workers=workers, chunk=chunk,
                    budget=budget)
    zs = zero_crossings_series(grid, wanted)
    position = {}
    if ax.kind == "joint" and ax.name in problem.actuated_names:
        # the gains are per unit step of the sign-normalised direction: its coordinate is
        # sign × the joint's own q, so the integral is the same however the file writes it.
        # With a series, G is (N, S[, d]): as (N, 1, S[, d]) the series is a trailing axis of
        # the integrand, one integral per series value, (N, S[, d])
        sign = float(problem.sign[problem.actuated_names.index(ax.name)])
        for gain in ("G_omega", "G_v"):
            if (field_key(ax.name), gain) in grid.fields:
                position[(field_key(ax.name), gain)] = position_gain(
                    sign * ax.values[:, None], grid.get(field_key(ax.name), gain)[:, None])
    return GridRun(problem, grid, wanted, zero=series_points(grid, zs), zero_series=zs,
                   position=position)


def _sweep_inputs(problem: Problem, param: AxisSpec, series: AxisSpec | None,
                  gains: str | Sequence[str], q: Mapping[str, JointValue] | None
                  ) -> tuple[tuple[str, ...], list[Axis], np.ndarray]:
    """A sweep's gains, axes (the swept one, then the series) and base configuration; warnings
    for joints (axes included) past the model's limits, as :func:`map` warns."""
    wanted = parse_gains(gains)
    ax = parse_axis(problem, param, arg("param"))
    axes = [ax]
    if series is not None:
        axes.append(parse_axis(problem, series, arg("series")))
        if axes[1].name == ax.name:
            raise InputError(f"{arg('series', value=ax.name)}: the same name as {arg('param')}")
    base = base_configuration(problem, q, axes)
    warn_limits(problem.model, base, axes[:1], "sweep axis", HATCHED,
                skip=[a.name for a in axes], stacklevel=4)
    warn_limits(problem.model, None, axes[1:], "sweep series", DOTTED, stacklevel=4)
    return wanted, axes, base


def sweep_path(problem: Problem, qpos: np.ndarray, gains: str | Sequence[str] = MAP_GAINS,
               method: str = "augmented") -> GridRun:
    """Gains along a path of configurations ``qpos`` (N, nq), with the position gain along it.

    Raises:
        ArgumentError: ``qpos`` not (N, nq) real, finite numbers (nq: the model's qpos width).
    """
    wanted = parse_gains(gains)
    qpos = checked_qpos(problem, qpos)
    warn_limits(problem.model, None, joint_columns(problem.model, qpos), "path joint")
    ev = evaluate(problem, qpos, method=method if len(qpos) > POINT_THRESHOLD else "jacobian")
    f = fields(problem, ev, wanted)
    grid = GridArrays((Axis("index", np.arange(len(qpos)), "path", "-"),), f,
                      problem.direction_names)
    adr = [int(problem.model.jnt_qposadr[problem.model.joint(a).id])
           for a in problem.actuated_names]
    na = len(adr)
    theta = qpos[:, adr] * problem.sign  # the directions' coordinates (sign-normalised)
    position = {("path", g): position_gain(theta, getattr(ev.result, g)[:, :na])
                for g in ("G_omega", "G_v") if g in wanted}
    return GridRun(problem, grid, wanted, position=position)


# ---- streamed: the map or sweep handed to an output writer block by block -----------------


def can_stream(problem: Problem, x: AxisSpec, y: AxisSpec) -> bool:
    """Whether a map over these axes can be streamed to its file (both are joints)."""
    return all(parse_axis(problem, a, w).kind == "joint" for a, w in ((x, arg("x")), (y, arg("y"))))


def map_to_h5(problem: Problem, x: AxisSpec, y: AxisSpec, target: str | Path, command: str,
              gains: str | Sequence[str] = ("G_omega",), q: Mapping[str, JointValue] | None = None,
              method: str = "augmented", progress: Callable[[int], None] | None = None,
              workers: int | None = 1, memory: int | str | None = None,
              compression: str = "lzf", label: str | None = None) -> StreamedMap:
    """A map written straight to ``target`` (atomically), in blocks of rows sized to the
    memory budget: only one block's results are in memory at a time.

    Arguments as :func:`map`; ``command`` goes into the file's attributes; ``label`` names the
    output in messages (a map whose file could never fit on its disk is refused before any
    work).
    """
    wanted, ax_x, ax_y, base = _map_inputs(problem, x, y, gains, q)
    if ax_x.kind != "joint" or ax_y.kind != "joint":
        raise ArgumentError(f"{arg('x')}, {arg('y')}: map_to_h5 streams grids over two joints; "
                            "a parameter axis goes through map()")
    budget = budget_of(memory)
    with StreamedH5(target, problem, (ax_x, ax_y), command, compression, workers, budget,
                    base=base, label=label or arg("target")) as sink:
        res, zero = map_in_blocks(problem, ax_x, ax_y, base, wanted, method, progress, workers,
                                  budget, sink, given_budget=memory is not None)
        sink.finish(zero)
    return res


def sweep_to_text(problem: Problem, param: AxisSpec, out: TextIO, fmt: str,
                  series: AxisSpec | None = None, gains: str | Sequence[str] = ("G_omega",),
                  q: Mapping[str, JointValue] | None = None, method: str = "augmented",
                  progress: Callable[[int], None] | None = None, workers: int | None = 1,
                  memory: int | str | None = None) -> int:
    """A joint sweep's table (``sweep -f csv|json``) computed and written block by block: the
    same rows as :func:`~velgain_cli.outputs.text.stream_grid` of :func:`sweep`, in memory
    bounded by the budget whatever the number of points. Returns the number of rows."""
    wanted, axes, base = _sweep_inputs(problem, param, series, gains, q)
    if any(a.kind != "joint" for a in axes):
        raise ArgumentError(f"{arg('param')}: sweep_to_text streams sweeps over joints; a "
                            "parameter axis goes through sweep()")
    budget = budget_of(memory)
    return sweep_in_blocks(problem, axes, base, wanted, method, progress, workers, budget,
                           TableStream(out, fmt, axes, workers))


__all__ = ["AxisSpec", "GridRun", "StreamedMap", "map", "map_to_h5", "can_stream", "parse_gains",
           "sweep", "sweep_path", "sweep_to_text", "zero_crossings", "zero_crossings_series"]
