"""velgain: Featherstone's balance velocity gains for any robot given as URDF or MJCF.

The public API (see the README's "Python API")::

    import velgain_cli as vg

    p = vg.load("triple_pendulum_initial")            # a shipped model's name or a file path
    r = vg.gains(p, q={"q2": 0.3})                     # = velgain gains -f json, as r.to_dict()
    m = vg.map(p, x=("q2", xs), y=("q3", ys))          # m.gain("q2", "G_omega"): (len(xs), len(ys))
    s = vg.sweep(p, param=("q2", xs))

The library is organised along the data flow of the design document: model
(:mod:`velgain_cli.model`) → spec (:mod:`velgain_cli.spec`) → mapping
(:mod:`velgain_cli.mappings`, one module per contact kind) → dynamics
(:mod:`velgain_cli.dynamics`, the only MuJoCo caller) → pure gain math
(:mod:`velgain_cli.gainmath`) → evaluation (:mod:`velgain_cli.evaluate`, :mod:`velgain_cli.grid`).
Names are loaded on first use, so ``velgain --help`` stays instant.
"""

from __future__ import annotations

import importlib
import os as _os
from typing import Any

# velgain never renders with MuJoCo: skip loading its OpenGL bindings (~30 ms at start-up).
# An application that sets MUJOCO_GL itself, or imported mujoco first, keeps its choice.
_os.environ.setdefault("MUJOCO_GL", "disable")

from velgain_cli.version import __version__  # noqa: E402

#: public name → the module that defines it
_EXPORTS = {
    "load": "api", "gains": "api", "contact_info": "api", "GainsResult": "api",
    "map": "api_grid", "sweep": "api_grid", "sweep_path": "api_grid", "GridRun": "api_grid",
    "Problem": "problem", "Evaluation": "evaluate",
    "parse_spec": "spec", "load_spec": "spec", "Spec": "spec",
    "load_model": "model", "shipped_models": "model",
    "bind": "bind", "build_problem": "bind",
    "VelgainError": "errors", "SpecError": "errors", "ModelError": "errors",
    "InputError": "errors", "UnknownName": "errors",
}

#: lower layers reached as ``vg.<name>`` (modules: a module and a function of one name cannot
#: both be the package's attribute — importing the module makes it that, whatever was there)
_MODULES = ("evaluate",)

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    if name in _MODULES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'velgain_cli' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
