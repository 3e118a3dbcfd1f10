"""Evaluation over grids (maps), sweeps and paths; zero crossings; position gains.

An axis is a joint (its values go into qpos) or a spec parameter (each value rebuilds the model,
:mod:`velgain_cli.parameters`). Joint-only grids go through one batched evaluation.

Modules, in the order data flows: :mod:`~velgain_cli.grid.axes` (axes and gains lists as users
give them), :mod:`~velgain_cli.grid.run` (a grid's results in memory),
:mod:`~velgain_cli.grid.crossings` (where a gain changes sign), :mod:`~velgain_cli.grid.summary`
(the summary table), :mod:`~velgain_cli.grid.blocks` (maps and sweeps in blocks, each handed to
an output writer).
"""

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # for the type checkers; at run time each name is imported when first used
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
    from velgain_cli.grid.summary import (
        SummaryRow,
        SummaryStats,
        noted_bits,
        status_counts,
        summary_rows,
    )

#: public name → the module of this package that defines it: a name is imported when first
#: used, so that ``velgain_cli.grid.axes`` (what a spec's check rules need to be validated)
#: does not bring the block runner, the summary and the crossings (~10 ms of every command)
_EXPORTS = {
    "Axis": "axes",
    "AxisSpec": "axes",
    "base_configuration": "axes",
    "check_within": "axes",
    "make_axis": "axes",
    "parse_axis": "axes",
    "parse_gains": "axes",
    "Sink": "blocks",
    "StreamedMap": "blocks",
    "map_in_blocks": "blocks",
    "sweep_in_blocks": "blocks",
    "ColumnCrossings": "crossings",
    "crossable": "crossings",
    "zero_crossings": "crossings",
    "zero_crossings_1d": "crossings",
    "zero_crossings_2d": "crossings",
    "zero_crossings_series": "crossings",
    "GridArrays": "run",
    "check_size": "run",
    "plan_grid": "run",
    "position_gain": "run",
    "run_grid": "run",
    "SummaryRow": "summary",
    "SummaryStats": "summary",
    "noted_bits": "summary",
    "status_counts": "summary",
    "summary_rows": "summary",
}


def __getattr__(name: str):
    if name in _EXPORTS:
        import importlib

        value = getattr(importlib.import_module(f"velgain_cli.grid.{_EXPORTS[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'velgain_cli.grid' has no attribute {name!r}")


__all__ = ["Axis", "AxisSpec", "ColumnCrossings", "GridArrays", "Sink", "StreamedMap", "SummaryRow",
           "SummaryStats",
           "base_configuration", "check_size", "check_within", "crossable", "make_axis",
           "map_in_blocks", "noted_bits",
           "parse_axis", "parse_gains", "plan_grid", "position_gain", "run_grid", "status_counts",
           "summary_rows", "sweep_in_blocks", "zero_crossings", "zero_crossings_1d",
           "zero_crossings_2d", "zero_crossings_series"]
