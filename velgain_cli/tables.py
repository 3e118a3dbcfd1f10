"""Output: JSON records, CSV rows, HDF5 tables (design document §3, §5). Writes are atomic:
a temporary file beside the target, renamed into place only when complete."""

from __future__ import annotations

import contextlib
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

import numpy as np

from . import gainmath as gm
from .binding import g_v_direction
from .errors import InputError
from .evaluate import Evaluation
from .model import joint_kind, joint_qpos
from .names import GAIN_FIELDS, POINT_THRESHOLD, UNITS
from .problem import Problem

if TYPE_CHECKING:
    from .balance import BalanceRun


def _num(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _vec(a) -> list | None:
    a = np.asarray(a, float)
    return None if not np.all(np.isfinite(a)) else [float(v) for v in a]


def joint_values(problem: Problem, qpos: np.ndarray) -> dict[str, float | list[float]]:
    """name → value of each input joint (hinge/slide: number; ball/free: MuJoCo qpos list)."""
    m = problem.model
    out: dict[str, float | list[float]] = {}
    for j in range(m.njnt):
        name = m.joint(j).name
        if not name:
            continue
        v = qpos[joint_qpos(m, j)]
        out[name] = float(v[0]) if joint_kind(m, j) in ("hinge", "slide") else [float(x) for x in v]
    return out


def record(problem: Problem, ev: Evaluation, i: int = 0) -> dict:
    """The ``gains --format json`` object for point ``i`` (keys: design document §3)."""
    r = ev.result
    scalar = problem.frame.scalar
    status = int(r.status[i])
    out: dict = {
        "model": str(problem.loaded.path),
        "q": joint_values(problem, ev.qpos[i]),
        "total_mass": problem.mass,
        "com": _vec(ev.com[i]),
        "c": _vec(r.c[i]),
        "analysis": problem.frame.kind,
        "contact": {"type": (problem.spec.contact.type if problem.spec.contact else "point"),
                    "joints": list(problem.contact_joints)},
        "metric": {"norm": problem.spec.metric.norm,
                   "weights": dict(zip(problem.actuated_names, map(float, problem.weights)))},
    }
    pose = problem.mapping.base_pose(ev.qpos[i])
    if pose is not None:  # the floating base as analysed (level / balanced turn it)
        out["base_pose"] = pose
    if problem.ground_joints:
        out["contact"]["ground_joints"] = list(problem.ground_joints)
    out["G_v_direction"] = g_v_direction(problem.frame)
    if scalar and len(problem.axis_sign):
        out["axis_sign"] = {n: int(s) for n, s in zip(problem.actuated_names, problem.axis_sign)}
    if scalar:
        out["T_c"] = _num(ev.T_c[i])
    gains = {}
    for k, name in enumerate(ev.names):
        g: dict = {}
        for f in GAIN_FIELDS:
            v = getattr(r, f)[i, k]
            g[f] = _num(v) if scalar else _vec(v)
        if scalar:
            g["Y1"] = _num(ev.Y1[i, k])
            g["Y2"] = _num(ev.Y2[i, k])
        gains[name] = g
    out["gains"] = gains
    if ev.best is not None:
        out["best"] = {"G_omega": _num(ev.best[i]), "G_v": _num(ev.best_G_v[i]),
                       "combination": dict(zip(problem.actuated_names,
                                               map(float, ev.best_s[i])))}
    if ev.G_min is not None:
        out["G_min"] = {k: _num(v[i]) for k, v in ev.G_min.items()}
        out["G_min_omega"] = {k: _num(v[i]) for k, v in ev.G_min_omega.items()}
    out["status"] = status
    out["undefined"] = gm.reasons(status)
    if scalar and ev.Y1 is not None and status & gm.ZERO_GV:
        for k, name in enumerate(ev.names):
            if np.isnan(ev.Y1[i, k]) and np.isfinite(r.G_v[i, k]):
                out["undefined"].append(f"G_v = 0 for '{name}': Y1 and Y2 are undefined (the "
                                        "joint cannot move the CoM sideways)")
    return out


def csv_columns(problem: Problem, ev: Evaluation) -> list[str]:
    """Gain column names ``<direction>.<gain>`` (vector gains get ``[i]`` suffixes)."""
    cols = []
    scalar = problem.frame.scalar
    for name in ev.names:
        for f in GAIN_FIELDS:
            if scalar:
                cols.append(f"{name}.{f}")
            else:
                n = 2 if f in ("G_v", "G_m") else 3
                cols += [f"{name}.{f}[{j}]" for j in range(n)]
        if scalar:
            cols += [f"{name}.Y1", f"{name}.Y2"]
    if ev.best is not None:
        cols += ["best.G_omega", "best.G_v"]
    if ev.G_min is not None:
        cols += ["G_min.inf", "G_min.2"]
    if scalar:
        cols.append("T_c")
    cols.append("status")
    return cols


def csv_matrix(problem: Problem, ev: Evaluation) -> np.ndarray:
    """(N, len(csv_columns)) values in the order of :func:`csv_columns`."""
    r = ev.result
    N = len(ev)
    parts = []
    scalar = problem.frame.scalar
    for k in range(len(ev.names)):
        for f in GAIN_FIELDS:
            v = getattr(r, f)[:, k]
            parts.append(v.reshape(N, -1))
        if scalar:
            parts += [ev.Y1[:, k:k + 1], ev.Y2[:, k:k + 1]]
    if ev.best is not None:
        parts += [ev.best[:, None], ev.best_G_v[:, None]]
    if ev.G_min is not None:
        parts += [ev.G_min["inf"][:, None], ev.G_min["2"][:, None]]
    if scalar:
        parts.append(ev.T_c[:, None])
    parts.append(r.status[:, None].astype(float))
    return np.hstack(parts)


def format_rows(M: np.ndarray, int_last: bool = True) -> Iterator[str]:
    """CSV text rows, ``repr`` precision (round-trips exactly), ``nan`` for undefined."""
    for row in M:
        vals = [repr(float(x)) if math.isfinite(x) else "nan" for x in row]
        if int_last:
            vals[-1] = str(int(row[-1]))
        yield ",".join(vals)


def write_csv(out: TextIO, problem: Problem, ev: Evaluation,
              axes: tuple[list[str], np.ndarray] | None = None, header: bool = True) -> None:
    """CSV rows of an evaluation: the input joints' values (or ``axes`` = (names, qpos)), then
    :func:`csv_columns`."""
    m = problem.model
    if axes is None:
        names = [n for n, v in joint_values(problem, ev.qpos[0]).items() if not isinstance(v, list)]
    else:
        names = list(axes[0])
    cols = [int(m.jnt_qposadr[m.joint(n).id]) for n in names]
    if header:
        out.write(",".join(csv_quote(c) for c in [*names, *csv_columns(problem, ev)]) + "\n")
    for line in format_rows(np.hstack([ev.qpos[:, cols], csv_matrix(problem, ev)])):
        out.write(line + "\n")


def csv_quote(text: str) -> str:
    """One CSV cell, quoted per RFC 4180 where it holds a comma, quote or line break."""
    if any(ch in text for ch in ',"\r\n'):
        return '"' + text.replace('"', '""') + '"'
    return text


def stream_gains(problem: Problem, inp: TextIO, out: TextIO, fmt: str, method: str) -> None:
    """``velgain gains -q -``: CSV configurations on ``inp`` → one output row each (``csv`` or
    ``json`` lines) on ``out``."""
    import json

    from .evaluate import evaluate
    from .stream import read_configurations

    names, qpos = read_configurations(problem, inp)
    m = "augmented" if method == "jacobian" and len(qpos) > POINT_THRESHOLD else method
    ev = evaluate(problem, qpos, method=m)
    if fmt == "json":
        for i in range(len(ev)):
            out.write(json.dumps(record(problem, ev, i)) + "\n")
    else:
        write_csv(out, problem, ev, axes=(names, qpos))


def stream_grid(out: TextIO, grid, fmt: str) -> None:
    """Every point of a map or sweep as CSV rows (``csv``) or JSON lines (``json``): the axis
    values, one column per scalar gain (``<direction>.<gain>``; vector gains one column per
    component ``<direction>.<gain>[i]``), then the status bits."""
    import json

    axes = [a.name for a in grid.axes]
    keys = [k for k in grid.fields if k[0] != "status"]
    cols: list[str] = []
    parts = []
    idx = np.indices(grid.shape).reshape(len(axes), -1).T
    parts.append(np.column_stack([a.values[idx[:, i]] for i, a in enumerate(grid.axes)]))
    for g, n in keys:
        arr = grid.fields[(g, n)]
        name = f"{g}.{n}" if n else g
        if arr.ndim == 1:
            cols.append(name)
            parts.append(arr[:, None])
        else:
            flat = arr.reshape(arr.shape[0], -1)
            cols += [f"{name}[{j}]" for j in range(flat.shape[1])]
            parts.append(flat)
    parts.append(grid.fields[("status", "")].astype(float)[:, None])
    M = np.hstack(parts)
    names = axes + cols + ["status"]
    if fmt == "csv":
        out.write(",".join(csv_quote(c) for c in names) + "\n")
        for line in format_rows(M):
            out.write(line + "\n")
    else:
        for row in M:
            rec: dict = {n: (float(v) if np.isfinite(v) else None) for n, v in zip(names, row)}
            rec["status"] = int(row[-1])
            out.write(json.dumps(rec) + "\n")


@contextlib.contextmanager
def atomic_path(target: str | Path, where: str = "-o"):
    """Yield a temporary path beside ``target``; rename it into place if the block succeeds."""
    target = Path(target)
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{where} {target}: directory {parent} does not exist")
    if target.is_dir():
        raise InputError(f"{where} {target}: is a directory")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=parent)
    except OSError as e:
        raise InputError(f"{where} {target}: cannot write there: {e.strerror}") from None
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp made it 0600; a new file gets the umask's mode
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_paths(items: list[tuple[str | Path | None, str]]):
    """One output transaction over several files: yield a temporary path (or None) per
    ``(target, where)``; all are renamed into place only if the whole block succeeds."""
    with contextlib.ExitStack() as stack:
        yield [None if t is None else stack.enter_context(atomic_path(t, w)) for t, w in items]


def probe_writable(target: str | Path | None, where: str) -> None:
    """Fail early (before long work) if ``target`` cannot be written; writes nothing there."""
    if target is None:
        return
    try:
        with atomic_path(target, where):
            raise _NothingWritten  # atomic_path removes its temporary file, renames nothing
    except _NothingWritten:
        pass


class _NothingWritten(Exception):
    pass


def _base_attrs(f, problem: Problem, poses: np.ndarray) -> None:
    """Root attributes of the base pose: how it was chosen, the free joint, and the pose itself
    where every point shares it."""
    info = problem.mapping.base_pose(problem.model.qpos0)
    if info is not None:
        f.attrs["base_joint"] = info["joint"]
        f.attrs["base_level"] = bool(info["level"])
        f.attrs["base_balanced"] = bool(info["balanced"])
    if len(poses) and np.allclose(poses, poses[0], rtol=0, atol=1e-12):
        f.attrs["base_pose"] = [float(x) for x in poses[0]]


def write_h5(target: str | Path, problem: Problem, grid, command: str,
             zero: dict | None = None, position: dict | None = None,
             axis_labels: dict | None = None) -> None:
    """Write a map or sweep in the HDF5 layout of design document §5 (atomically).

    Args:
        grid: a :class:`~velgain_cli.grid.GridResult`.
        zero: ``{(group, gain): (K, n_axes) points}`` where the gain changes sign.
        position: ``{(group, gain): cumulative position gain}`` (sweeps).
    """
    import datetime
    import json

    import h5py

    from . import __version__

    axes = [a.name for a in grid.axes]
    with atomic_path(target) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["velgain_version"] = __version__
            f.attrs["model"] = f"{problem.loaded.path} sha256:{problem.loaded.sha256}"
            f.attrs["model_sha256"] = problem.loaded.sha256
            f.attrs["spec"] = problem.spec.text or "# default spec (no file)"
            f.attrs["command"] = command
            f.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat()
            f.attrs["analysis"] = problem.frame.kind
            f.attrs["total_mass"] = problem.mass
            f.attrs["G_v_direction"] = np.asarray(g_v_direction(problem.frame), float)
            if problem.frame.scalar and len(problem.axis_sign):
                f.attrs["axis_sign"] = json.dumps(
                    {n: int(x) for n, x in zip(problem.actuated_names, problem.axis_sign)})
            for a in grid.axes:
                ds = f.create_dataset(f"axes/{a.name}", data=a.values)
                ds.attrs["units"] = a.units
                ds.attrs["kind"] = a.kind
                if axis_labels and a.name in axis_labels:
                    ds.attrs["labels"] = list(axis_labels[a.name])
            for (group, gain), arr in grid.fields.items():
                data = arr.reshape(grid.shape + arr.shape[1:])
                if group == "status":
                    ds = f.create_dataset("status", data=data)
                    ds.attrs["reasons"] = json.dumps({str(b): t for b, t in gm.REASONS.items()})
                    ds.attrs["meaning"] = "bitmask per point; 0 = all gains defined"
                elif group == "base_pose":  # the floating base as levelled / balanced
                    ds = f.create_dataset("base_pose", data=data)
                    ds.attrs["columns"] = ["x", "y", "z", "qw", "qx", "qy", "qz"]
                    ds.attrs["units"] = "m, quaternion"
                    ds.attrs["meaning"] = "the floating base's pose used at each point"
                    _base_attrs(f, problem, arr)
                elif group == "T_c":
                    ds = f.create_dataset("T_c", data=data)
                    ds.attrs["units"] = UNITS["T_c"]
                elif group in ("G_min", "G_min_omega"):
                    ds = f.create_dataset(f"{group}/{gain}", data=data)
                    ds.attrs["units"] = UNITS[group]
                else:
                    ds = f.create_dataset(f"gains/{group}/{gain}", data=data)
                    ds.attrs["units"] = UNITS.get(gain, "")
                    if gain == "combination":
                        ds.attrs["joints"] = list(problem.actuated_names)
                ds.attrs["axes"] = axes
            for (group, gain), pts in (zero or {}).items():
                ds = f.create_dataset(f"zero_crossings/{group}/{gain}", data=pts)
                ds.attrs["axes"] = axes
                ds.attrs["meaning"] = "points where the gain changes sign (balancing impossible)"
            for (group, gain), arr in (position or {}).items():
                ds = f.create_dataset(f"position_gain/{group}/{gain}", data=arr)
                ds.attrs["axes"] = axes
                ds.attrs["total"] = arr[-1] if arr.ndim == 1 else arr[-1].tolist()
                ds.attrs["meaning"] = "cumulative integral of the velocity gain along the axis"


# ---- velgain balance ---------------------------------------------------------------------------


def _qpos_columns(problem: Problem) -> list[str]:
    """A label per qpos column: the joint's name (``name[i]`` for ball and free joints)."""
    m = problem.model
    cols = [""] * m.nq
    for j in range(m.njnt):
        idx = joint_qpos(m, j)
        for i, c in enumerate(idx):
            cols[c] = m.joint(j).name if len(idx) == 1 else f"{m.joint(j).name}[{i}]"
    return cols


def balance_record(problem: Problem, run: BalanceRun) -> dict:
    """The ``balance --format json`` object of a :class:`~velgain_cli.balance.BalanceRun`."""
    d = run.design
    pl = d.plant
    return {
        "model": str(problem.loaded.path),
        "joint": run.joint,
        "passive": run.passive,
        "target": run.target,
        "push": run.push,
        "schedule": run.schedule,
        "design": {
            "T_c": _num(pl.T_c), "tau": d.tau, "Y1": _num(pl.Y1), "Y2": _num(pl.Y2),
            "G_v": pl.G_v, "H_pp": pl.H_pp, "H_pa": pl.H_pa, "c_z": pl.c_z,
            "total_mass": d.mass, "g": d.g,
            "gains": dict(zip(("k_q", "k_L", "k_Ldot"), (float(k) for k in d.gains))),
            "poles": [{"re": float(p.real), "im": float(p.imag)} for p in d.poles],
        },
        "outcome": {
            "balanced": run.balanced, "fell": run.fell, "diverged": run.diverged,
            "reason": run.reason,
            "duration": float(run.t[-1]), "settling_time": _num(run.settling_time),
            "final_com_offset": run.final_com_offset, "final_joint_error": run.final_joint_error,
            "largest_lean": run.largest_lean, "largest_com_offset": run.largest_com_offset,
            "passive_swing": run.passive_swing, "joint_swing": run.joint_swing,
            "peak_command": run.peak_command,
            "tol_com": run.tol_com, "tol_joint": run.tol_joint,
        },
        "servo": {"bandwidth": run.servo_bandwidth, "dt": run.dt, "substeps": run.substeps,
                  "max_speed": run.max_speed},
        "q_start": joint_values(problem, run.q_start),
        "q_target": joint_values(problem, run.q_target),
        "q_final": joint_values(problem, run.final_qpos),
        "warnings": list(run.warnings),
    }


def write_balance_h5(path: str | Path, problem: Problem, run: BalanceRun, command: str) -> None:
    """A balance run as HDF5 at ``path`` (write into a temporary path of :func:`atomic_paths`):
    root attributes as design document §5; ``/t``, ``/qpos`` (T, nq; attribute ``columns``),
    ``/L``, ``/command`` (J's velocity command), ``/reference``, ``/com_offset``; the design and
    the outcome as attributes of the groups ``/design``, ``/outcome`` and ``/servo`` (NaN where
    the JSON record has null: an undefined value, or no speed limit)."""
    import datetime
    import json

    import h5py

    from . import __version__

    rec = balance_record(problem, run)
    units = "rad" if joint_kind(problem.model, problem.model.joint(run.joint).id) == "hinge" else "m"
    with h5py.File(path, "w") as f:
        f.attrs["velgain_version"] = __version__
        f.attrs["model"] = f"{problem.loaded.path} sha256:{problem.loaded.sha256}"
        f.attrs["model_sha256"] = problem.loaded.sha256
        f.attrs["spec"] = problem.spec.text or "# default spec (no file)"
        f.attrs["command"] = command
        f.attrs["created"] = datetime.datetime.now(datetime.timezone.utc).isoformat()
        f.attrs["analysis"] = problem.frame.kind
        f.attrs["total_mass"] = problem.mass
        f.attrs["joint"] = run.joint
        f.attrs["passive"] = run.passive
        f.attrs["target"] = run.target
        f.attrs["push"] = run.push
        f.attrs["schedule"] = run.schedule
        for name, data, unit, meaning in (
                ("t", run.t, "s", "time"),
                ("qpos", run.qpos, "rad or m per column", "MuJoCo qpos of the whole model"),
                ("L", run.L, "N m s", "angular momentum about the contact (about the hinge axis)"),
                ("command", run.command, f"{units}/s", f"velocity command u to joint {run.joint}"),
                ("reference", run.reference, units, f"reference of joint {run.joint}"),
                ("com_offset", run.com_offset, "m", "horizontal CoM offset c_x from the contact")):
            ds = f.create_dataset(name, data=data, compression="gzip", shuffle=True)
            ds.attrs["units"] = unit
            ds.attrs["meaning"] = meaning
        f["qpos"].attrs["columns"] = _qpos_columns(problem)
        for group in ("design", "outcome", "servo"):
            g = f.create_group(group)
            for k, v in rec[group].items():
                if k == "poles":
                    g.attrs["poles_re"] = [p["re"] for p in v]
                    g.attrs["poles_im"] = [p["im"] for p in v]
                elif k == "gains":
                    for gk, gv in v.items():
                        g.attrs[gk] = gv
                else:
                    g.attrs[k] = math.nan if v is None else v
        f.attrs["q_start"] = json.dumps(rec["q_start"])
        f.attrs["q_target"] = json.dumps(rec["q_target"])
