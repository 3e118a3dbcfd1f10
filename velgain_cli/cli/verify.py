"""``velgain verify``: a simulated impulse in MuJoCo against the computed gains."""

from __future__ import annotations

from typing import Annotated, Optional

import typer

from velgain_cli.cli.common import (
    BalancedOpt,
    Format,
    LevelOpt,
    ModelArg,
    QOpt,
    SpecOpt,
    assignments,
    fmt,
    load_problem,
    stance_line,
    stdout_console,
)
from velgain_cli.cli.core import app
from velgain_cli.errors import InputError


@app.command()
def verify(
    model: ModelArg = None,
    spec: SpecOpt = None,
    q: QOpt = None,
    level: LevelOpt = False,
    balanced: BalancedOpt = False,
    tol: Annotated[float, typer.Option("--tol", help="Largest relative difference allowed.")]
    = 1e-3,
    height: Annotated[Optional[str], typer.Option("--height", help="A stance: the torso "
                      "height H [m] of the row to verify (the supporting legs solved as "
                      "velgain stance solves them).")] = None,
    config: Annotated[Optional[str], typer.Option("--config", help="A stance: the spec's "
                      "stance.configs entry to verify (-q values override its joints).")] = None,
    format_: Annotated[Format, typer.Option("--format", "-f", help="table or json.")] = Format.table,
) -> None:
    """Simulated impulse in MuJoCo against the computed gains; exit 1 past the tolerance."""
    from velgain_cli.verify import verify as run_verify

    if not tol > 0:
        raise InputError(f"--tol {tol}: must be > 0")
    problem = load_problem(model, spec, level=level, balanced=balanced)
    if height is None and config is None:
        qpos = problem.configuration(assignments(q))
    else:
        from velgain_cli import stance as S
        from velgain_cli.values import parse_number

        h = None if height is None else parse_number(height, "--height")
        values: dict[str, float] = {}
        if config is not None:
            if "," in config:
                raise InputError(f"--config {config}: verify takes one configuration")
            values.update(next(iter(S.configurations(problem, config).values())))
        else:  # the stance's default configuration, as without --height
            values.update(problem.mapping.defaults())
        if q:
            values.update(S.configurations(problem, None, assignments(q))["q"])
        qpos = S.row_configuration(problem, h, values)
    checks = run_verify(problem, qpos)
    worst = max(c.rel for c in checks)
    if format_ is Format.json:
        from velgain_cli.outputs import strict as strict_json

        typer.echo(strict_json.dumps({"model": str(problem.loaded.path), "tolerance": tol,
                               **({"height": float(qpos_height(problem, qpos))}
                                  if height is not None else {}),
                               **({"config": config} if config is not None else {}),
                               **problem.mapping.pose_report(qpos),
                               "passed": worst <= tol, "checks": [
                                   {"joint": c.joint, "gain": c.gain,
                                    "computed": c.computed.tolist(),
                                    "simulated": c.simulated.tolist(), "relative": c.rel}
                                   for c in checks]}, indent=2))
    else:
        from velgain_cli.cli.plain import Table

        t = Table(title=f"velgain verify {problem.loaded.path.name}: simulated impulse vs "
                  "computed")
        for c in ("joint", "gain", "computed", "simulated", "relative difference"):
            t.add_column(c, justify="left" if c in ("joint", "gain") else "right")
        for ck in checks:
            t.add_row(ck.joint, ck.gain, fmt([float(x) for x in ck.computed]),
                      fmt([float(x) for x in ck.simulated]), f"{ck.rel:.2e}")
        con = stdout_console()
        con.print(t)
        con.print(f"worst relative difference {worst:.2e} ({'within' if worst <= tol else 'PAST'}"
                  f" the tolerance {tol:g})")
        pose = problem.mapping.pose_report(qpos)
        if "stance_pose" in pose:
            con.print(stance_line(pose["stance_pose"]), markup=False)
    if not worst <= tol:  # NaN (an undefined gain) fails too
        raise typer.Exit(code=1)


def qpos_height(problem, qpos) -> float:  # type: ignore[no-untyped-def]
    """The torso origin's height above the first supporting foot point [m] at ``qpos``."""
    import mujoco

    mp = problem.mapping
    d = mujoco.MjData(problem.model)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(problem.model, d)
    return float(d.xpos[mp.torso][2] - mp.foot_points(d)[0][2])
