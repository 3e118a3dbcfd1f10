"""Pure gain math (IJRR 2016). No I/O, no MuJoCo: arrays in, frozen dataclasses of arrays out.

Every function is batched over a leading axis of ``N`` configurations. Shapes use ``nθ`` for the
number of independent velocity coordinates (passive + actuated), ``k`` for the number of balancing
directions (actuated joints and virtual joints, Eq. 21) and ``na`` for the number of actuated
coordinates.

Conventions (design document §2): planar and line contact give scalar gains with
``G_v = x̂·Δċ`` and ``G_ω = n·(c × Δċ)/|c|²`` (Eq. 7/17); spatial point contact gives
``G_v = [e1·Δċ, e2·Δċ]`` (horizontal world components) and ``G_ω = c × Δċ/|c|²`` (Eq. 32).

One module per job: :mod:`~velgain_cli.gainmath.frame` (the analysis frame),
:mod:`~velgain_cli.gainmath.passive` (Eq. 19), :mod:`~velgain_cli.gainmath.core` (Eq. 7/17/32,
momentum), :mod:`~velgain_cli.gainmath.metrics` (best combination, G_min) and
:mod:`~velgain_cli.gainmath.control` (Eq. 46, the gyroscopic gains). Their names are
re-exported here.
"""

from velgain_cli.gainmath.control import (
    acceleration_gains,
    balance_parameters,
    frozen_linearisation,
    toppling_height,
    toppling_time,
)
from velgain_cli.gainmath.core import (
    GainResult,
    com_step,
    finish,
    gains,
    length_scale,
    unresolved_c,
    velocity_gains,
)
from velgain_cli.gainmath.frame import Frame
from velgain_cli.gainmath.metrics import (
    BLOCK,
    best_combination,
    dual_norm,
    g_min,
    g_min_columns,
    g_min_parts,
)
from velgain_cli.gainmath.passive import (
    SMALL_TERMS,
    PassiveRows,
    com_step_rows,
    passive_response,
    passive_response_rows,
    steps_from_passive,
)
from velgain_cli.gainmath.passive import _solve_spd as _solve_spd  # the tests check it alone

# The status bits, their reasons and the tolerances live in velgain_cli.status (re-exported
# here for older imports).
from velgain_cli.status import (
    CONTACT_TILTED,
    CURVATURE_STEP,
    HPP_RCOND,
    LOW_COM,
    OK,
    REASONS,
    REL_TOL,
    SINGULAR_HPP,
    ZERO_C,
    ZERO_GV,
    ZERO_INERTIA,
    reasons,
)

__all__ = [
    "CONTACT_TILTED", "CURVATURE_STEP", "HPP_RCOND", "LOW_COM", "OK", "REASONS", "REL_TOL",
    "SINGULAR_HPP", "SMALL_TERMS", "ZERO_C", "ZERO_GV", "ZERO_INERTIA",
    "Frame", "GainResult",
    "acceleration_gains", "balance_parameters", "best_combination", "com_step", "dual_norm",
    "BLOCK", "finish", "frozen_linearisation", "g_min", "g_min_columns", "g_min_parts", "gains",
    "length_scale", "PassiveRows", "passive_response", "passive_response_rows", "com_step_rows",
    "reasons", "steps_from_passive",
    "toppling_height", "toppling_time", "unresolved_c", "velocity_gains",
]
