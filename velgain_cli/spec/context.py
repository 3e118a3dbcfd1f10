"""The parsing context: key paths in messages and the checks of a value's shape.

:class:`_Ctx` turns a misshapen value into a :class:`~velgain_cli.errors.SpecError` that names
the spec file and the key path (unknown keys with a did-you-mean); :func:`_t` and :func:`_short`
describe a value in a message, never printing an unbounded one.
"""

from __future__ import annotations

import math
from typing import Any

from velgain_cli.errors import InputError, SpecError, suggest
from velgain_cli.values import parse_number


class _Ctx:
    def __init__(self, source: str) -> None:
        self.source = source

    def err(self, where: str, msg: str) -> SpecError:
        return SpecError(f"{self.source}: {where}: {msg}" if where else f"{self.source}: {msg}")

    def mapping(self, v: Any, where: str, allowed: tuple[str, ...]) -> dict:
        if not isinstance(v, dict):
            raise self.err(where, f"expected a mapping with keys {', '.join(allowed)}, got {_t(v)}")
        for k in v:
            if not isinstance(k, str) or k not in allowed:
                k = str(k)[:60]
                raise self.err(
                    f"{where}.{k}" if where else k,
                    f"unknown key{suggest(k, allowed)} (valid: {', '.join(allowed)})",
                )
        return v

    def free_mapping(self, v: Any, where: str) -> dict:
        if v is None:
            return {}
        if not isinstance(v, dict):
            raise self.err(where, f"expected a mapping, got {_t(v)}")
        return v

    def number(self, v: Any, where: str, positive: bool = False, nonneg: bool = False) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            if isinstance(v, str):
                try:
                    v = parse_number(v, where)
                except InputError:
                    raise self.err(where, f"'{v}' is not a number") from None
            else:
                raise self.err(where, f"expected a number, got {_t(v)}")
        v = float(v)
        if not math.isfinite(v):
            raise self.err(where, f"{v} is not a finite number")
        if positive and v <= 0:
            raise self.err(where, f"{v:g} must be > 0")
        if nonneg and v < 0:
            raise self.err(where, f"{v:g} must be >= 0")
        return v

    def vector(self, v: Any, where: str, n: int | tuple[int, ...]) -> tuple[float, ...]:
        ns = (n,) if isinstance(n, int) else n
        if not isinstance(v, (list, tuple)) or len(v) not in ns:
            want = " or ".join(str(k) for k in ns)
            raise self.err(where, f"expected a list of {want} numbers, got {_t(v)}")
        return tuple(self.number(x, f"{where}[{i}]") for i, x in enumerate(v))

    def name(self, v: Any, where: str) -> str:
        if not isinstance(v, str) or not v:
            raise self.err(where, f"expected a name, got {_t(v)}")
        if len(v) > 1000:
            raise self.err(where, f"a name of {len(v)} characters ({_short(v)})")
        return v

    def names(self, v: Any, where: str) -> tuple[str, ...]:
        if isinstance(v, str):
            return (v,)
        if not isinstance(v, (list, tuple)) or not v:
            raise self.err(where, f"expected a name or a list of names, got {_t(v)}")
        out = tuple(self.name(x, f"{where}[{i}]") for i, x in enumerate(v))
        for i, x in enumerate(out):
            if x in out[:i]:
                raise self.err(f"{where}[{i}]", f"{_short(x)} is listed twice")
        return out


def _t(v: Any) -> str:
    if v is None:
        return "nothing"
    if isinstance(v, (list, tuple)):
        return f"a list of {len(v)}"
    if isinstance(v, dict):
        return "a mapping"
    return f"{type(v).__name__} {_short(v)}"


def _short(v: Any, n: int = 60) -> str:
    """``repr(v)`` cut to ``n`` characters (error messages never print unbounded values)."""
    if isinstance(v, (list, tuple, dict)):
        return f"a {type(v).__name__} of {len(v)}"
    r = repr(v) if isinstance(v, str) and len(v) <= n else None
    if r is None:
        r = repr(v[: n + 1]) if isinstance(v, str) else repr(v)
    return r if len(r) <= n else r[: n - 1] + "…"
