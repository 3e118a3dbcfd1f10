"""Parsing of user-given numbers: ``30deg``, ``START:STOP:N`` ranges, ``NAME=VALUE`` pairs."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from velgain_cli.arguments import arg
from velgain_cli.errors import InputError, clip
from velgain_cli.names import MEMORY_BUDGET


def parse_number(text: str, where: str) -> float:
    """A finite float; a ``deg`` suffix converts degrees to radians.

    Raises:
        InputError: not a number, or NaN/inf.
    """
    s = str(text).strip()
    scale = 1.0
    if s.lower().endswith("deg"):
        s, scale = s[:-3].strip(), math.pi / 180.0
    try:
        v = float(s)
    except ValueError:
        raise InputError(f"{where}: '{clip(text)}' is not a number (e.g. 0.5, -1e-3, 30deg)") from None
    if not math.isfinite(v):
        raise InputError(f"{where}: '{clip(text)}' is not a finite number")
    return v * scale


@dataclass(frozen=True)
class Range:
    """An inclusive range of ``n`` evenly spaced values (``numpy.linspace``)."""

    start: float
    stop: float
    n: int

    def values(self) -> np.ndarray:
        return np.linspace(self.start, self.stop, self.n)


def parse_range(text: str, where: str, allow_single: bool = False) -> Range:
    """``START:STOP:N`` (values may carry ``deg``); ``N`` >= 2 unless ``allow_single``."""
    parts = str(text).split(":")
    if len(parts) != 3:
        raise InputError(f"{where}: '{clip(text)}' is not START:STOP:N (e.g. 0:3.1416:101 or 0:180deg:91)")
    a = parse_number(parts[0], where)
    b = parse_number(parts[1], where)
    try:
        n = int(parts[2])
    except ValueError:
        raise InputError(f"{where}: N in '{clip(text)}' must be a whole number of points") from None
    lo = 1 if allow_single else 2
    if n < lo:
        raise InputError(f"{where}: N = {n} in '{clip(text)}': a range needs at least {lo} points")
    if n > 1 and a == b:
        raise InputError(f"{where}: '{clip(text)}' has START = STOP: the range is empty")
    if n > 20_000_000:
        raise InputError(f"{where}: N = {n} is more points than velgain will hold in memory")
    if not math.isfinite(b - a):
        raise InputError(f"{where}: '{clip(text)}': STOP - START overflows (|STOP - START| must be "
                         "below 1.8e308)")
    r = Range(a, b, n)
    if n > 1:
        v = r.values()
        if not np.all(np.isfinite(v)) or np.any(np.diff(v) == 0):
            raise InputError(f"{where}: '{clip(text)}': {n} points between {a:g} and {b:g} are not "
                             "distinct floating-point numbers (a wider range or fewer points)")
    return r


def split_assignment(text: str, where: str) -> tuple[str, str]:
    """``NAME=VALUE`` → (name, value), split at the last ``=``: no value holds one, while a
    model's joint may be named ``a=b``."""
    if "=" not in text:
        raise InputError(f"{where}: '{clip(text)}' is not NAME=VALUE (e.g. q2=30deg)")
    name, _, value = text.rpartition("=")
    name = name.strip()
    if not name:
        raise InputError(f"{where}: '{clip(text)}' has no name before '='")
    return name, value.strip()


_SIZE_UNITS = {"": 1, "b": 1, "k": 2**10, "kb": 2**10, "m": 2**20, "mb": 2**20, "g": 2**30,
               "gb": 2**30, "t": 2**40, "tb": 2**40}


def parse_size(text: str | int | float, where: str | None = None) -> int:
    """A memory size in bytes from ``512M``, ``1.5G``, ``800MB``, ``2e9`` (K/M/G/T are powers
    of 1024); ``where`` names it in errors (default: the ``memory`` argument)."""
    import re

    where = arg("memory") if where is None else where

    if not isinstance(text, str):
        try:
            v = float(text)
        except (TypeError, ValueError):
            raise InputError(f"{where} {clip(repr(text))}: expected a size such as 512M, 2G or "
                             "800MB, or a number of bytes") from None
        unit = ""
    else:
        mt = re.fullmatch(r"\s*([0-9.eE+]+)\s*([A-Za-z]*)\s*", text)
        if mt is None or mt.group(2).lower() not in _SIZE_UNITS:
            raise InputError(f"{where} {text}: expected a size such as 512M, 2G or 800MB")
        try:
            v = float(mt.group(1))
        except ValueError:
            raise InputError(f"{where} {text}: expected a size such as 512M, 2G or 800MB") from None
        unit = mt.group(2).lower()
    if not math.isfinite(v) or v <= 0:
        raise InputError(f"{where} {text}: the size must be positive")
    return int(v * _SIZE_UNITS[unit])


def format_size(n: float) -> str:
    """Bytes as ``12.3 MB`` / ``1.50 GB`` (powers of 1024, as :func:`parse_size`)."""
    for unit, f in (("TB", 2**40), ("GB", 2**30), ("MB", 2**20), ("kB", 2**10)):
        if n >= f:
            return f"{n / f:.3g} {unit}"
    return f"{int(n)} B"


def memory_budget() -> int:
    """The memory budget [bytes] when none is given: ``VELGAIN_MEMORY`` if set (``2G``,
    ``512M``, ``8e9``), else :data:`~velgain_cli.names.MEMORY_BUDGET`."""
    import os

    text = os.environ.get("VELGAIN_MEMORY", "").strip()
    return parse_size(text, "VELGAIN_MEMORY") if text else MEMORY_BUDGET


def budget_of(memory: int | str | None) -> int:
    """The memory budget [bytes] of a run given ``memory`` (bytes or text such as ``512M``; None:
    :func:`memory_budget`)."""
    return memory_budget() if memory is None else parse_size(memory)


def budget_name() -> str:
    """What set the memory budget of a run without a ``memory`` argument, for messages: ``the
    memory budget VELGAIN_MEMORY`` when the variable is set, else ``the default memory
    budget``."""
    import os

    if os.environ.get("VELGAIN_MEMORY", "").strip():
        return "the memory budget VELGAIN_MEMORY"
    return "the default memory budget"


def budget_words(given: bool = False) -> tuple[str, str] | None:
    """(what set the memory budget, how to raise it) for messages when ``VELGAIN_MEMORY`` set
    it (no ``memory`` argument given); None when the argument or the default holds (messages
    then name the argument)."""
    import os

    if not given and os.environ.get("VELGAIN_MEMORY", "").strip():
        return "VELGAIN_MEMORY", "VELGAIN_MEMORY=SIZE, e.g. VELGAIN_MEMORY=4G"
    return None
