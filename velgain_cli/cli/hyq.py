"""``velgain hyq``: HyQ on two diagonal feet (IJRR Section 7.2, Table 1, Figure 11)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Optional

import typer

from .app import app
from .common import (
    Format,
    OutOpt,
    PlotOpt,
    check_outputs,
    command_line,
    stderr_console,
    stdout_console,
    wrote,
)


@app.command()
def hyq(
    config: Annotated[str, typer.Option("--config", help="Raised-leg configurations of IJRR "
                      "Table 1 (A, B, C), comma separated.")] = "A,B,C",
    height: Annotated[Optional[str], typer.Option("--height", help="Torso heights "
                      "START:STOP:N [m]: the height of the trunk frame's origin above the "
                      "supporting foot points. Default: the supporting legs' reachable range.")]
    = None,
    support: Annotated[str, typer.Option("--support", help="Supporting diagonal: rf,lh or "
                       "lf,rh.")] = "rf,lh",
    raised: Annotated[Optional[str], typer.Option("--raised", help="Custom raised legs "
                      "'lf=HAA,HFE,KFE;rh=HAA,HFE,KFE' [deg] (configuration 'custom').")] = None,
    output: OutOpt = None,
    plot: PlotOpt = None,
    render: Annotated[Optional[Path], typer.Option("--render", help="Stick drawing (3D) of "
                      "each configuration at the middle height, with foot and hip lines.")]
    = None,
    format_: Annotated[Format, typer.Option("--format", "-f", help="Output format.")] = Format.table,
    imu_noise: Annotated[Optional[str], typer.Option("--imu-noise", help="IMU noise (e.g. "
                         "0.5deg; a bare number is in degrees): the minimum correction "
                         "noise/|G_omega| at the worst point, and the 2-3x wobble of IJRR Sec. 7.2 "
                         "against the 30 deg torso limit.")] = None,
) -> None:
    """HyQ balancing on two diagonal feet: G_omega and G_v of the virtual double pendulum
    versus torso height (IJRR Section 7.2, Table 1, Figure 11)."""
    from .. import hyq as H
    from ..values import parse_number, parse_range

    check_outputs(output, plot)
    if render is not None:
        check_outputs(None, render, "--render")
    sup = H.parse_support(support)
    configs = H.parse_configs(config, raised, H.legs_of(sup))
    noise = None
    if imu_noise is not None:
        text = imu_noise.strip()
        noise = parse_number(text if text.lower().endswith("deg") else text + "deg", "--imu-noise")
    heights = None if height is None else \
        parse_range(height, "--height", allow_single=True).values()
    res = H.study(sup, configs, heights, noise)
    for w in res.warnings:
        stderr_console().print(f"velgain: warning: {w}", markup=False)
    if output is not None:
        H.write_h5(output, res, command_line())
    if plot is not None:
        from ..plotting import hyq_figure

        hyq_figure(res.heights, res.by_config(), plot)
    if render is not None:
        from ..plotting import hyq_render

        mid = float(res.heights[len(res.heights) // 2])
        hyq_render({c: (p, p.mapping.configuration(mid))  # type: ignore[attr-defined]
                    for c, p in res.problems.items()}, mid, render)
    if format_ is Format.json:
        typer.echo(json.dumps({"rows": [{"config": r.config, "height": r.height,
                                         "G_omega": r.G_omega, "G_v": r.G_v, "T_c": r.T_c}
                                        for r in res.rows], **res.summary}, indent=2))
        return
    if format_ is Format.csv:
        typer.echo("config,height,G_omega,G_v,abs_G_omega,T_c")
        for r in res.rows:
            typer.echo(f"{r.config},{r.height!r},{r.G_omega!r},{r.G_v!r},{abs(r.G_omega)!r},"
                       f"{r.T_c!r}")
        return
    _table(res, output, plot, render)


def _table(res, output, plot, render) -> None:  # type: ignore[no-untyped-def]
    from rich.table import Table

    from ..mappings.hyq import DESCRIBE

    s = res.summary
    sup = res.support
    con = stdout_console()
    t = Table(title=f"HyQ on {sup[0].upper()}+{sup[1].upper()} (torso height = trunk origin "
              "above the foot points)")
    t.add_column("height [m]", justify="right")
    configs = list(res.problems)
    for c in configs:
        t.add_column(f"{c}: G_omega", justify="right")
        t.add_column(f"{c}: G_v [m]", justify="right")
    by = {c: [r for r in res.rows if r.config == c] for c in configs}
    for k, h in enumerate(res.heights):
        cells = []
        for c in configs:
            r = by[c][k]
            cells += [f"{r.G_omega:.4f}", f"{r.G_v:.4f}"]
        t.add_row(f"{h:.3f}", *cells)
    con.print(t)
    con.print(f"best configuration: {s['best_config']} "
              f"({DESCRIBE.get(s['best_config'], 'custom')}); worst |G_omega| "
              f"{s['worst_abs_G_omega']:.4f}")
    if "imu_noise_deg" in s:
        con.print(f"IMU noise {s['imu_noise_deg']:.3g} deg at |G_omega| "
                  f"{s['worst_abs_G_omega']:.4f}: minimum correction "
                  f"{s['min_correction_deg']:.3g} deg; typical wobble {s['wobble_deg'][0]:.3g}-"
                  f"{s['wobble_deg'][1]:.3g} deg against the 30 deg torso limit")
    wrote(con, [("HDF5", output), ("figure", plot), ("drawing", render)])
