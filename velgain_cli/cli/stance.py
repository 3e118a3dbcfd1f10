"""``velgain stance``: the virtual double pendulum of IJRR Sec. 7.2 on any legged robot, and
``velgain compare``: several robots side by side."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Optional

import typer

from velgain_cli.cli.common import (
    ForceOpt,
    Format,
    ModelArg,
    OutOpt,
    PlotOpt,
    QOpt,
    SpecOpt,
    assignments,
    begin_outputs,
    bind_inputs,
    bound_checks,
    command_line,
    stderr_console,
    stdout_console,
    wrote,
)
from velgain_cli.cli.core import app
from velgain_cli.errors import InputError

if TYPE_CHECKING:
    import numpy as np

HeightOpt = Annotated[Optional[str], typer.Option("--height", help="Torso heights START:STOP:N "
                      "[m]: the torso origin's height above the supporting feet. Default: the "
                      "spec's stance.heights, else the supporting legs' reachable range.")]
ImuOpt = Annotated[Optional[str], typer.Option("--imu-noise", help="IMU noise (e.g. 0.5deg; a "
                   "bare number is in degrees): the minimum correction noise/|G_omega| at the "
                   "worst point and the 2-3x wobble (IJRR Sec. 7.2) against the 30 deg torso "
                   "limit.")]
RelOpt = Annotated[bool, typer.Option("--relative", help="--height values are fractions of the "
                   "supporting leg's length (robots of different size compare).")]


def imu_noise_value(text: str | None) -> float | None:
    from velgain_cli.stance import imu_noise_check
    from velgain_cli.values import parse_number

    if text is None:
        return None
    t = text.strip()
    try:
        v = parse_number(t if t.lower().endswith("deg") else t + "deg", "--imu-noise")
    except InputError:
        raise InputError(f"--imu-noise: '{t[:40]}' is not an angle (e.g. 0.5 or 0.5deg; a bare "
                         "number is in degrees)") from None
    return imu_noise_check(v, t[:40])


def heights_value(text: str | None) -> np.ndarray | None:
    from velgain_cli.values import parse_range

    return None if text is None else parse_range(text, "--height", allow_single=True).values()


@app.command()
def stance(
    model: ModelArg = None,
    spec: SpecOpt = None,
    support: Annotated[Optional[str], typer.Option("--support", help="The two supporting feet "
                       "FOOT,FOOT (body names). Default: the spec's contact.support.")] = None,
    torso: Annotated[Optional[str], typer.Option("--torso", help="The torso body (default: the "
                     "floating-base body).")] = None,
    height: HeightOpt = None,
    relative: RelOpt = False,
    config: Annotated[Optional[str], typer.Option("--config", help="Configurations of the "
                      "spec's stance.configs, comma separated (default: all).")] = None,
    q: QOpt = None,
    format_: Annotated[Format, typer.Option("--format", "-f", help="Output format.")] = Format.table,
    output: OutOpt = None,
    plot: PlotOpt = None,
    render: Annotated[Optional[Path], typer.Option("--render", help="3-D stick drawing of each "
                      "configuration at the middle height, with foot and hip lines.")] = None,
    imu_noise: ImuOpt = None,
    force: ForceOpt = False,
) -> None:
    """A robot balancing on two feet (IJRR Sec. 7.2 on any legged robot): G_omega and G_v of
    the virtual double pendulum versus torso height, per configuration."""
    from velgain_cli import stance as S

    tx = begin_outputs([("-o", output), ("--plot", plot), ("--render", render)], model, spec,
                       force)
    sup = None
    if support is not None:
        sup = [s.strip() for s in support.split(",") if s.strip()]
        if len(sup) != 2:
            raise InputError(f"--support {support}: two supporting feet FOOT,FOOT")
    problem = S.load(model, spec, sup, torso)
    bound_checks(problem)
    bind_inputs(tx, problem)
    configs = S.configurations(problem, config, assignments(q))
    res = S.study(problem, configs, heights_value(height), imu_noise_value(imu_noise), relative)
    render_study(tx, res, format_, output, plot, render, f"{problem.loaded.path.stem} on "
                 f"{' + '.join(problem.contact_joints)}")


def render_study(tx: Any, res: Any, format_: Format, output: Path | None, plot: Path | None,
                 render: Path | None, title: str) -> None:
    """Warnings, files (one output transaction ``tx``) and the table / CSV / JSON of a stance
    study (shared with hyq)."""
    from velgain_cli import stance as S
    from velgain_cli.outputs.text import csv_quote

    for w in res.warnings:
        stderr_console().print(f"velgain: warning: {w}", markup=False)
    with tx:
        if output is not None:
            with tx.writing("-o") as tmp:
                S.write_h5(tmp, res, command_line())
        if plot is not None:
            from velgain_cli.plots import stance_figure

            with tx.writing("--plot") as tmp:
                stance_figure(res, tmp)
        if render is not None:
            from velgain_cli.plots import stance_render

            ok = sorted({r.height for r in res.rows if not r.status})
            with tx.writing("--render") as tmp:
                stance_render(res, ok[len(ok) // 2], tmp)
    if format_ is Format.json:
        from velgain_cli.outputs import strict as strict_json

        typer.echo(strict_json.dumps({"model": str(res.problem.loaded.path), "rows": [
            {"config": r.config, "height": r.height, "G_omega": _n(r.G_omega), "G_v": _n(r.G_v),
             "T_c": _n(r.T_c), "qpos": None if r.status else [float(x) for x in r.qpos],
             "status": r.status, **({"reason": r.reason} if r.reason else {})}
            for r in res.rows],
            "qpos_order": "free joint first: x y z qw qx qy qz, then the model's joints",
            **res.summary}, indent=2))
        return
    if format_ is Format.csv:
        typer.echo("config,height,G_omega,G_v,abs_G_omega,T_c,status")
        for r in res.rows:
            typer.echo(f"{csv_quote(r.config)},{r.height!r},{r.G_omega!r},{r.G_v!r},{abs(r.G_omega)!r},"
                       f"{r.T_c!r},{r.status}")
        return
    from velgain_cli.cli.plain import Table

    s = res.summary
    con = stdout_console()
    t = Table(title=f"{title} (torso height = {s['height_definition']})")
    t.add_column("height [m]", justify="right")
    configs = list(res.configs)
    for c in configs:
        t.add_column(f"{c}: G_omega", justify="right")
        t.add_column(f"{c}: G_v [m]", justify="right")
    by = {c: [r for r in res.rows if r.config == c] for c in configs}
    for k, h in enumerate(res.heights):
        cells = []
        for c in configs:
            r = by[c][k]
            cells += ["out of reach", ""] if r.status else [f"{r.G_omega:.4f}", f"{r.G_v:.4f}"]
        t.add_row(f"{h:.3f}", *cells)
    con.print(t)
    reach = s.get("reachable_heights")
    con.print(f"feet held {' and '.join(dict.fromkeys(s['feet']))}; reachable torso heights "
              + (f"{reach[0]:.4g} to {reach[1]:.4g} m" if reach else "not scanned (heights given)"),
              markup=False)
    desc = res.problem.spec.stance.describe if res.problem.spec.stance else {}
    for line in summary_lines(res, desc):
        con.print(line, markup=False)
    if "imu_noise_deg" in s:
        at = s["worst_abs_at"]
        con.print(f"IMU noise {s['imu_noise_deg']:.3g} deg at that |G_omega| "
                  f"{s['worst_abs_G_omega']:.4f} ({at['config']} at {at['height']:.4g} m): "
                  "minimum correction "
                  f"{s['min_correction_deg']:.3g} deg; typical wobble {s['wobble_deg'][0]:.3g}-"
                  f"{s['wobble_deg'][1]:.3g} deg against the 30 deg torso limit")
    wrote(con, [("HDF5", output), ("figure", plot), ("drawing", render)])


def summary_lines(res: Any, desc: dict) -> list[str]:
    """The summary's lines: every number names the configuration and height it belongs to; from
    the feasible rows only (the rows left out are counted)."""
    s = res.summary
    ex = s["excluded_rows"]
    left = [f"{n} {what}" for n, what in ((ex["raised_foot_below_ground"], "with a raised foot "
                                           "below the ground"), (ex["out_of_reach"], "out of reach"))
            if n]
    rows = len(res.rows)
    basis = f"from the {rows - sum(ex.values())} feasible of {rows} rows" + (
        f" ({' and '.join(left)} left out)" if left else "")
    if s["best_config"] is None:
        return [f"no feasible row: {basis}; no best configuration"]
    b, w = s["best_config"], s["worst_config"]
    means = s["mean_abs_G_omega"]
    lo, hi = s["worst_abs_at"], s["best_abs_at"]

    def named(c: str) -> str:
        return f"{c} ({desc[c]})" if c in desc else c

    return [f"best configuration: {named(b)}, mean |G_omega| {means[b]:.4f} over its feasible "
            f"heights; worst: {named(w)}, {means[w]:.4f} ({basis})",
            f"smallest |G_omega| of any feasible row: {s['worst_abs_G_omega']:.4f} ({lo['config']} "
            f"at {lo['height']:.4g} m); largest {s['best_abs_G_omega']:.4f} ({hi['config']} at "
            f"{hi['height']:.4g} m)"]


def _n(x: float) -> float | None:
    import math

    return float(x) if math.isfinite(x) else None


@app.command()
def compare(
    robots: Annotated[Optional[list[str]], typer.Argument(help="Robots to compare: stance "
                      "preset names, spec files with a stance contact, or models with one beside "
                      "them (default: every shipped preset).", show_default=False)] = None,
    height: HeightOpt = None,
    relative: Annotated[bool, typer.Option("--relative/--metres", help="--height values as "
                        "fractions of each robot's leg length (default) or in metres.")] = True,
    imu_noise: ImuOpt = None,
    format_: Annotated[Format, typer.Option("--format", "-f", help="Output format.")] = Format.table,
    plot: PlotOpt = None,
    force: ForceOpt = False,
) -> None:
    """Stance results of several robots side by side: the best and worst configuration's
    |G_omega| over height, with the IMU-noise consequence (IJRR Sec. 7.2)."""
    from velgain_cli import stance as S
    from velgain_cli.runtime.progress import progress_bar

    tx = begin_outputs([("--plot", plot)], force=force)
    names = list(robots or S.presets())
    with progress_bar(len(names), "compare") as tick:
        cmp = S.compare(names, heights_value(height), relative, imu_noise_value(imu_noise),
                        progress=tick)
    rows = cmp.rows()
    with tx:
        if plot is not None:
            from velgain_cli.plots import compare_figure

            with tx.writing("--plot") as tmp:
                compare_figure(cmp, tmp)
    if format_ is Format.json:
        from velgain_cli.outputs import strict as strict_json

        typer.echo(strict_json.dumps({"relative_heights": cmp.relative, "robots": rows}, indent=2))
        return
    keys = ["robot", "mass", "leg_length", "best_config", "best_mean_abs_G_omega",
            "worst_config", "worst_mean_abs_G_omega", "worst_abs_G_omega"]
    if imu_noise is not None:
        keys += ["min_correction_deg", "wobble_deg"]
    if format_ is Format.csv:
        typer.echo(",".join(keys))
        for r in rows:
            typer.echo(",".join(_cell(r[k]) for k in keys))
        return
    from velgain_cli.cli.plain import Table

    t = Table(title="robots on two diagonal feet (theta2 of the virtual double pendulum)")
    for k in keys:
        t.add_column(k, justify="left" if k in ("robot", "best_config", "worst_config")
                     else "right")
    for r in rows:
        t.add_row(*(_cell(r[k], 4) for k in keys))
    con = stdout_console()
    con.print(t)
    wrote(con, [("figure", plot)])


def _cell(v: Any, digits: int = 17) -> str:
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    if isinstance(v, list):
        return "-".join(f"{x:.3g}" for x in v)
    return str(v)
