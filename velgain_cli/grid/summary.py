"""The summary table of a map or sweep (what ``velgain map`` and ``sweep`` print), accumulated
block by block, and the count of points per status bit."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from velgain_cli.grid.run import GridArrays
from velgain_cli.names import ZERO_TOL
from velgain_cli.status import LOW_COM, REASONS


@dataclass(frozen=True, eq=False)
class SummaryRow:
    """One row of the summary table of a map or sweep, as numbers (the CLI formats them).

    Attributes:
        direction: the result group (a balancing direction, ``best``, ``G_min``, ...).
        gain: the gain (for ``G_min``, ``G_min_omega``: the norm, ``2`` or ``inf``).
        label: the table's name of the row: the gain, ``|G_v|`` for a vector gain's norm,
            ``G_min (2-norm)``.
        count: points where the value is defined.
        min, max: over those points (NaN where none is).
        share_le: the share of them at or below -0.1 (G_omega, the paper's bands; else NaN).
        share_reversed: the share with the reversed sign, > 0 (G_omega and G_o; else NaN).
        zero_crossings: points where the gain changes sign (scalar gains; NaN for norms).
    """

    direction: str
    gain: str
    label: str
    count: int
    min: float
    max: float
    share_le: float
    share_reversed: float
    zero_crossings: float

    def astuple(self) -> tuple:
        return (self.direction, self.gain, self.label, self.count, self.min, self.max,
                self.share_le, self.share_reversed, self.zero_crossings)

    def __eq__(self, other: object) -> bool:
        """Equal field by field, NaN equal to NaN (two runs of one grid give equal rows)."""
        if not isinstance(other, SummaryRow):
            return NotImplemented
        return all(a == b or (isinstance(a, float) and isinstance(b, float) and a != a and b != b)
                   for a, b in zip(self.astuple(), other.astuple()))

    __hash__ = None  # type: ignore[assignment]


class SummaryStats:
    """The summary table of a map or sweep accumulated block by block (:func:`summary_rows`
    on the whole grid is one block): per direction and gain (vector gains as their norm
    ``|G_v|``; ``G_min`` per norm where spatial) the count of defined values, the minimum,
    maximum, the share at or below -0.1 (G_omega, the paper's bands), the share with the reversed
    sign (> 0: G_omega and G_o), the zero-crossing count, and the undefined points."""

    def __init__(self, wanted) -> None:
        self.wanted = tuple(wanted)
        self.acc: dict = {}
        self.bad = 0
        self.reasons: dict[int, int] = {}  # status bit -> points with that bit

    def add(self, fields: dict) -> None:
        """One block of result arrays keyed by ``(group, gain)`` (as :attr:`GridArrays.fields`)."""
        for (g, gain), arr in fields.items():
            if g in ("status", "T_c"):
                continue
            if g in ("G_min", "G_min_omega"):
                label, a = f"{g} ({gain}-norm)", arr
            elif gain not in self.wanted or gain == "combination":
                continue
            elif arr.ndim == 1:
                label, a = gain, arr
            elif arr.shape[1] < 8:  # the norm's extremes from the squares' (sqrt is monotonic,
                label, a = f"|{gain}|", _squares(arr)  # correctly rounded)
            else:
                label, a = f"|{gain}|", np.linalg.norm(arr, axis=1)
            signed = arr.ndim == 1 and g not in ("G_min", "G_min_omega")
            fin = np.isfinite(a)
            n = int(np.count_nonzero(fin))
            v = a if n == len(a) else a[fin]
            st = self.acc.setdefault((g, gain), [label, signed, 0, np.inf, -np.inf, 0, 0])
            if n:
                lo, hi = float(v.min()), float(v.max())
                if arr.ndim > 1 and arr.shape[1] < 8:
                    lo, hi = math.sqrt(lo), math.sqrt(hi)
                st[2] += n
                st[3] = min(st[3], lo)
                st[4] = max(st[4], hi)
                if signed:  # (the shares of the signed gains only)
                    st[5] += int(np.count_nonzero(v <= -0.1))
                    st[6] += int(np.count_nonzero(v > ZERO_TOL))
        st = np.asarray(fields[("status", "")], int)
        for bit, k in status_counts(st).items():
            self.reasons[bit] = self.reasons.get(bit, 0) + k
        self.bad += int(np.count_nonzero(st & ~noted_bits(fields)))

    def rows(self, zero: dict) -> tuple[list[SummaryRow], int]:
        """The rows (numbers, NaN where a column does not apply) and the undefined points."""
        nan = math.nan
        out: list[SummaryRow] = []
        for (g, gain), (label, signed, n, lo, hi, le, gt) in self.acc.items():
            # the share at or below -0.1 only for G_omega (the paper's bands); the reversed sign
            # only for G_omega and G_o (which shares its sign): a positive G_v is no reversal
            out.append(SummaryRow(
                g, gain, label, n, lo if n else nan, hi if n else nan,
                le / n if n and signed and gain == "G_omega" else nan,
                gt / n if n and signed and gain in ("G_omega", "G_o") else nan,
                len(zero.get((g, gain), [])) if signed else nan))
        return out, self.bad


def _squares(arr: np.ndarray) -> np.ndarray:
    """The squared 2-norms of the rows of ``arr`` (N, k < 8), summed column by column: bit for
    bit the squares ``np.linalg.norm(arr, axis=1)`` takes the root of (numpy sums fewer than 8
    values in order; from 8 on, pairwise), ~6 times faster (its reduction along a short last
    axis is slow)."""
    sq = arr[:, 0] * arr[:, 0]
    for k in range(1, arr.shape[1]):
        sq += arr[:, k] * arr[:, k]
    return sq


def noted_bits(fields) -> int:
    """The status bits of these results that leave none of them undefined: LOW_COM (the frozen
    robot does not topple) makes only T_c NaN, so where a run has no T_c among its results
    it is a note on the point, not an undefined value."""
    return 0 if ("T_c", "") in fields else LOW_COM


def status_counts(status: np.ndarray) -> dict[int, int]:
    """status bit → the number of points carrying it (bits that occur only)."""
    st = np.asarray(status, int)
    out = {bit: int(np.count_nonzero(st & bit)) for bit in REASONS}
    return {b: k for b, k in out.items() if k}


def summary_rows(grid: GridArrays, wanted, zero: dict) -> tuple[list[SummaryRow], int]:
    """The summary table of a map or sweep: per direction and gain (vector gains as their norm
    ``|G_v|``; ``G_min`` per norm where spatial) the minimum, maximum, the share of points at or
    below -0.1, the share with the reversed sign (> 0), and the zero-crossing count; plus the
    number of points with any undefined gain. Numbers: :class:`SummaryRow`."""
    st = SummaryStats(wanted)
    st.add(grid.fields)
    return st.rows(zero)


__all__ = ["SummaryRow", "SummaryStats", "noted_bits", "status_counts", "summary_rows"]
