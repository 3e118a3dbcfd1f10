"""Evaluation over grids (maps), sweeps and paths; zero crossings; position gains.

An axis is a joint (its values go into qpos) or a spec parameter (each value rebuilds the model,
:mod:`velgain_cli.parameters`). Joint-only grids go through one batched evaluation.

Modules, in the order data flows: :mod:`~velgain_cli.grid.axes` (axes and gains lists as users
give them), :mod:`~velgain_cli.grid.run` (a grid's results in memory),
:mod:`~velgain_cli.grid.crossings` (where a gain changes sign), :mod:`~velgain_cli.grid.summary`
(the summary table), :mod:`~velgain_cli.grid.blocks` (maps and sweeps in blocks, each handed to
an output writer).
"""

from velgain_cli.grid.axes import (
    Axis,
    AxisSpec,
    base_configuration,
    check_within,
    make_axis,
    parse_axis,
    parse_gains,
)
from velgain_cli.grid.blocks import Sink, StreamedMap, map_in_blocks, sweep_in_blocks
from velgain_cli.grid.crossings import (
    ColumnCrossings,
    crossable,
    zero_crossings,
    zero_crossings_1d,
    zero_crossings_2d,
    zero_crossings_series,
)
from velgain_cli.grid.run import GridArrays, check_size, plan_grid, position_gain, run_grid
from velgain_cli.grid.summary import SummaryRow, SummaryStats, status_counts, summary_rows

__all__ = ["Axis", "AxisSpec", "ColumnCrossings", "GridArrays", "Sink", "StreamedMap", "SummaryRow",
           "SummaryStats",
           "base_configuration", "check_size", "check_within", "crossable", "make_axis", "map_in_blocks",
           "parse_axis", "parse_gains", "plan_grid", "position_gain", "run_grid", "status_counts",
           "summary_rows", "sweep_in_blocks", "zero_crossings", "zero_crossings_1d",
           "zero_crossings_2d", "zero_crossings_series"]
