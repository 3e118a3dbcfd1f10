"""Many configurations from CSV text (``velgain gains -q -``): a header of joint names, then one
row of values per configuration (``deg`` suffixes allowed)."""

from __future__ import annotations

import csv
from typing import TextIO

import numpy as np

from .errors import InputError, UnknownName
from .model import joint_id, joint_qpos
from .problem import Problem, joint_value


def read_configurations(problem: Problem, stream: TextIO,
                        where: str = "stdin") -> tuple[list[str], np.ndarray]:
    """Parse CSV rows into qpos (N, nq); joints not in the header keep their reference values."""
    reader = csv.reader(line for line in stream if line.strip() and not line.startswith("#"))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise InputError(f"{where}: no CSV header (joint names) and no rows") from None
    m = problem.model
    valid = problem.input_joints()
    for h in header:
        if h not in valid:
            raise UnknownName("joint", h, valid, f"{where} header")
    if len(set(header)) != len(header):
        raise InputError(f"{where} header: a joint is named twice")
    cols = [(joint_id(m, h), joint_qpos(m, joint_id(m, h))) for h in header]
    rows = []
    for n, row in enumerate(reader, start=2):
        if len(row) != len(header):
            raise InputError(f"{where} line {n}: {len(row)} values for {len(header)} columns")
        q = m.qpos0.copy()
        for (jid, adr), h, text in zip(cols, header, row):
            q[adr] = joint_value(m, jid, text, f"{where} line {n}, column {h}")
        rows.append(q)
    if not rows:
        raise InputError(f"{where}: a header but no rows")
    return header, np.array(rows)
