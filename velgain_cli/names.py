"""Single sources for names and constants shared across velgain: the gain names and their
units, the zero tolerance of sign changes, the per-point threshold, joint sizes.

Everything that prints, writes or tests a gain name or unit takes it from here.
"""

from __future__ import annotations

#: The per-direction gains of every analysis, in report order.
GAIN_FIELDS: tuple[str, ...] = ("G_v", "G_omega", "G_m", "G_o")
#: Per-direction quantities a map or sweep can compute (Eq. 46 parameters included).
PER_DIRECTION: tuple[str, ...] = ("G_v", "G_omega", "G_m", "G_o", "Y1", "Y2")
#: Names accepted by ``--gains`` (``combination`` = the best combination's joint mix).
MAP_GAINS: tuple[str, ...] = ("G_omega", "G_v", "G_m", "G_o", "Y1", "Y2", "combination")

#: Units of each quantity (HDF5 ``units`` attributes, table headers, the README).
UNITS: dict[str, str] = {
    "G_omega": "1 (per rad)",
    "G_v": "m (per rad)",
    "G_m": "1/(kg m) (per unit impulse)",
    "G_o": "1 (dimensionless)",
    "Y1": "1/(N m s^2)",
    "Y2": "1/(N m)",
    "combination": "1",
    "T_c": "s",
    "G_min": "m",
    "G_min_omega": "1",
    "G_gv": "m/s",
    "G_gomega": "1/s",
}
#: Short units for table column headers.
SHORT_UNITS: dict[str, str] = {"G_omega": "[-]", "G_v": "[m]", "G_m": "", "G_o": "[-]",
                               "Y1": "", "Y2": "", "G_gomega": "[1/s]", "G_gv": "[m/s]"}

#: |gain| at or below this counts as zero for sign changes (zero crossings, check rules, the
#: optimiser's sign penalty, the share of points with the reversed sign).
ZERO_TOL = 1e-10

#: Up to this many points, single evaluations use the per-point Jacobian path; more use the
#: batched augmented path.
POINT_THRESHOLD = 16

#: qpos and dof sizes of MuJoCo joint kinds.
JOINT_NQ: dict[str, int] = {"free": 7, "ball": 4, "slide": 1, "hinge": 1}
JOINT_NV: dict[str, int] = {"free": 6, "ball": 3, "slide": 1, "hinge": 1}
