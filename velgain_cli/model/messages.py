"""What MuJoCo says, as velgain says it: the warning classes of model loading, MuJoCo's warning
hook (a Python warning instead of a raw ``WARNING:`` line on stderr and a ``MUJOCO_LOG.TXT``),
the first line of a MuJoCo error and the body it names."""

from __future__ import annotations

import warnings
from collections.abc import Iterable

import mujoco


class ModelWarning(UserWarning):
    """Something about the model the user should know, that does not stop the analysis."""


class MujocoWarning(UserWarning):
    """A warning MuJoCo raised (shown as a velgain warning; no MUJOCO_LOG.TXT is written)."""


def warn_model(messages: Iterable[str], stacklevel: int = 2) -> None:
    """Each of ``messages`` as a :class:`ModelWarning`; ``stacklevel`` as :func:`warnings.warn`'s
    for a call in this function's caller (2: the line that called the caller)."""
    for w in messages:
        warnings.warn(w, ModelWarning, stacklevel=stacklevel + 1)


def _mujoco_warning(message: str) -> None:
    """MuJoCo's warning hook: a Python warning instead of a raw ``WARNING:`` line on stderr and
    a ``MUJOCO_LOG.TXT`` in the current directory."""
    try:
        warnings.warn(f"MuJoCo: {' '.join(str(message).split())[:300]}", MujocoWarning,
                      stacklevel=2)
    except Exception:  # never raise into MuJoCo's C code (e.g. warnings turned into errors)
        pass


mujoco.set_mju_user_warning(_mujoco_warning)


def _first_line_mujoco(e: Exception) -> str:
    return "; ".join(s.strip() for s in str(e).replace("Error: ", "").splitlines() if s.strip())


def _element_body(spec: mujoco.MjSpec, msg: str):
    import re

    m = re.search(r"Element name '([^']*)'", msg)
    return spec.body(m.group(1)) if m else None
