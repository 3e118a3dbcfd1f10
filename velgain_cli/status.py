"""Status bits of undefined values, their reasons, and the tolerances that decide them.

One rule (design document §2): a quotient whose denominator is below :data:`REL_TOL` times its
scale is undefined — NaN (JSON null, never ±inf), with the bit of its reason set in the point's
status. The denominators and their scales:

============================  ==============================================  ==============
denominator                   scale                                           bit
============================  ==============================================  ==============
H_pp (Eq. 19)                 its largest eigenvalue (ratio :data:`HPP_RCOND`) SINGULAR_HPP
|c| (G_ω, G_o)                ℓ = sqrt(tr H_pp / m), the frozen robot's        ZERO_C
                              radius of gyration about the contact; also
                              where c's rounding could move G_ω by more
                              than 1e-6 of it (gainmath.unresolved_c)
effective inertia (G_m, G_o)  sᵀ H_aa s, the same without the passive          ZERO_INERTIA
                              response
G_v (Y1, Y2)                  sqrt(inertia / m): ½ m |Δċ|² ≤ ½ inertia, so     ZERO_GV
                              no unit step moves the CoM faster
h, the CoM height above the   ℓ                                                LOW_COM
contact (T_c)                 (T_c needs h > 0)
============================  ==============================================  ==============
"""

from __future__ import annotations

OK = 0
ZERO_C = 1  #: |c| = 0: G_ω, G_o, the best combination and G_min_omega undefined.
SINGULAR_HPP = 2  #: H_pp singular: the passive response (Eq. 19) and every gain undefined.
CURVATURE_STEP = 4  #: step change of foot curvature at the contact.
ZERO_GV = 8  #: G_v = 0 for a balancing direction: its Y1, Y2 (Eq. 46) undefined.
LOW_COM = 16  #: the CoM is not above the contact (centre of curvature): T_c undefined (set
#: whatever gains a run asks for: it says the frozen robot does not topple).
ZERO_INERTIA = 32  #: a balancing direction moves no mass: its G_m, G_o (and Y1, Y2) undefined.
CONTACT_TILTED = 64  #: a floating base's contact line is not horizontal here: every gain undefined.
UNREACHABLE = 128  #: a stance's supporting legs cannot reach their feet at this torso height.

REASONS = {
    ZERO_C: "|c| = 0: the CoM is at the contact point (or nearer than G_omega can be formed "
            "from: c's rounding would move it by more than 1e-6 of itself), so G_omega is "
            "undefined",
    SINGULAR_HPP: "H_pp is singular: the passive freedoms have no inertia (Eq. 19 undefined)",
    CURVATURE_STEP: "step change of foot curvature at the contact: gains undefined",
    ZERO_GV: "G_v = 0 for a balancing direction: its Y1 and Y2 (Eq. 46, 1/G_v) are undefined",
    LOW_COM: "the CoM is not above the contact (for a rolling foot: its centre of curvature): "
             "the frozen robot does not topple, so T_c is undefined (Y1 = h/(H_pp G_v) is not); "
             "on a rolling or compliant foot whose radius of curvature passes the CoM's height "
             "the robot stands (statically stable), and its gains describe the foot rocking "
             "about a support point that far away, growing with the radius",
    ZERO_INERTIA: "a balancing direction moves no mass (zero effective inertia): its G_m, G_o, "
                  "Y1 and Y2 are undefined",
    CONTACT_TILTED: "the contact line is not horizontal here: gains undefined (--level turns the "
                    "floating base so that it is)",
    UNREACHABLE: "out of reach: the supporting legs cannot reach their feet at this torso height "
                 "(no stance, so no gains)",
}

#: A denominator below REL_TOL times its scale counts as zero.
REL_TOL = 1e-10
#: H_pp with λ_min/λ_max below this counts as singular.
HPP_RCOND = 1e-13


def reasons(status: int) -> list[str]:
    """The reason texts of a status bitmask."""
    return [text for bit, text in REASONS.items() if status & bit]


__all__ = ["OK", "ZERO_C", "SINGULAR_HPP", "CURVATURE_STEP", "ZERO_GV", "LOW_COM", "ZERO_INERTIA",
           "CONTACT_TILTED", "UNREACHABLE", "REASONS", "REL_TOL", "HPP_RCOND", "reasons"]
