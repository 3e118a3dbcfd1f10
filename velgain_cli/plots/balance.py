"""Balance-run figures (IJRR Fig. 12): a closed-loop run against the linear plant's prediction,
and pushes balanced by different joints."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from velgain_cli.balance import BalanceRun
from velgain_cli.balance.over import BalanceGrid
from velgain_cli.plots._mpl import _plt, _save, _savefig
from velgain_cli.problem import Problem


def balance_figure(problem: Problem, run: BalanceRun, path: str | Path, fmt: str = "png") -> None:
    """``balance --plot``: q_a, q_p, L and the command against time, the linear plant's
    prediction dashed. Writes ``path`` directly (use :func:`~velgain_cli.outputs.h5.atomic_paths`).

    Args:
        run: a :class:`~velgain_cli.balance.BalanceRun`; fmt: png, svg or pdf.
    """
    plt = _plt()
    d = run.design
    lin = run.linear_prediction()
    unit = "rad" if run.joint_column < 0 or \
        problem.model.joint(run.joint).type == mujoco.mjtJoint.mjJNT_HINGE else "m"
    fig, axs = plt.subplots(4, 1, figsize=(7.5, 9.0), sharex=True)
    t = run.t
    rows = [
        (run.q_a, lin["q_a"], f"{run.joint} [{unit}]", "balancing joint q_a"),
        (run.q_p, lin["q_p"], f"{run.passive} [rad]", "passive angle q_p"),
        (run.L, lin["L"], "L [N m s]", "momentum about the contact"),
        (run.command, lin["u"], f"u [{unit}/s]", "velocity command"),
    ]
    for ax, (sim, pred, ylabel, title) in zip(axs, rows):
        ax.plot(t, sim, color="C0", lw=1.6, label="MuJoCo (nonlinear)")
        ax.plot(t, pred, color="C1", lw=1.2, ls="--", label="linear plant (Eq. 46)" +
                (", no speed limit" if run.max_speed is not None else ""))
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize=9, loc="left")
        ax.grid(alpha=0.3)
    axs[0].plot(t, run.reference, color="k", lw=0.9, ls=":", label="reference")
    axs[1].axhline(run.q_target[run.passive_column], color="k", lw=0.9, ls=":",
                   label="balanced at the target")
    axs[0].legend(fontsize=8, loc="best")
    axs[1].legend(fontsize=8, loc="best")
    if math.isfinite(run.settling_time):
        for ax in axs:
            ax.axvline(run.settling_time, color="0.5", lw=0.8, ls="-.")
        axs[3].annotate("settled", (run.settling_time, 0.02), xycoords=("data", "axes fraction"),
                        xytext=(3, 0), textcoords="offset points", fontsize=8, color="0.4")
    axs[-1].set_xlabel("t [s]")
    verdict = "balanced at the target" if run.balanced else f"NOT balanced: {run.reason}"
    fig.suptitle(f"{problem.loaded.path.name}: {run.joint} → {run.target:.4g} {unit}"
                 f"{f', push L0 = {run.push:.3g} N m s' if run.push else ''}\n"
                 f"T_c = {d.T_c:.3g} s, τ = {d.tau:.3g} s, G_v = {d.G_v:.3g} m/rad, "
                 f"Y1 = {d.Y1:.3g}, Y2 = {d.Y2:.3g}; {verdict}", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    _savefig(fig, path, fmt)
    plt.close(fig)


def push_figure(problem: Problem, runs: list[BalanceRun], target: str | Path) -> None:
    """Why a larger |G_v| needs less motion: the same robot, pose, push and τ balanced by
    different joints. Left: each joint's excursion; right: the excursion times |G_v| (one curve,
    as the plant ℓ̈ = ℓ/T_c² + u with ℓ = Y2 L predicts)."""
    plt = _plt()
    fig, (a0, a1, a2) = plt.subplots(1, 3, figsize=(13.5, 4.0))
    for i, r in enumerate(runs):
        d = r.design
        dq = r.q_a - r.q_a[0]
        lab = f"{r.joint}: G_v = {d.G_v:.3g} m/rad, swing {r.joint_swing:.3g} rad"
        a0.plot(r.t, dq, color=f"C{i}", lw=1.6, label=lab)
        a1.plot(r.t, r.q_p - r.q_p[0], color=f"C{i}", lw=1.6, label=f"{r.joint} balancing")
        a2.plot(r.t, dq * d.G_v * 1e3, color=f"C{i}", lw=3.2 - 1.4 * i,
                ls="-" if i == 0 else "--", label=f"{r.joint}")
    r0 = runs[0]
    a0.set_title("balancing joint's excursion", fontsize=10)
    a0.set_ylabel("q_a − q_a(0) [rad]")
    a1.set_title("passive angle", fontsize=10)
    a1.set_ylabel("q_p − q_p(0) [rad]")
    a2.set_title("excursion × G_v: one curve", fontsize=10)
    a2.set_ylabel("(q_a − q_a(0)) G_v [mm]")
    for a in (a0, a1, a2):
        a.set_xlabel("t [s]")
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle(f"{problem.loaded.path.name}: push L0 = {r0.push:.3g} N m s at the same pose, "
                 f"T_c = {r0.design.T_c:.3g} s, τ = {r0.design.tau:.3g} s", fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    _save(fig, target)
    plt.close(fig)


def tracking_figure(problem: Problem, runs: list[BalanceRun], path: str | Path,
                    fmt: str = "png") -> None:
    """``balance --track … --plot``: the runs (without and with preview) overlaid — J against
    the command (and the previewed reference the controller followed), the lean and the joint
    speed against time."""
    plt = _plt()
    unit = "rad" if runs[0].joint_column < 0 or \
        problem.model.joint(runs[0].joint).type == mujoco.mjtJoint.mjJNT_HINGE else "m"
    fig, axs = plt.subplots(3, 1, figsize=(7.5, 7.5), sharex=True)
    r0 = runs[0]
    axs[0].plot(r0.t, r0.reference, color="k", lw=1.0, ls=":", label="command r")
    for i, r in enumerate(runs):
        tr = r.tracking
        lab = (f"preview {r.preview:g} s" if r.preview else "no preview") + \
            f": RMS error {tr.error_rms:.3g} {unit}"
        c = f"C{i}"
        axs[0].plot(r.t, r.q_a, color=c, lw=1.6, label=lab)
        if r.preview and r.controller_reference is not None:
            axs[0].plot(r.t, r.controller_reference, color=c, lw=0.9, ls="--",
                        label="previewed reference r_p")
        axs[1].plot(r.t, r.com_offset * 1e3, color=c, lw=1.6,
                    label=f"peak lean {math.degrees(tr.largest_lean):.3g}°")
        axs[2].plot(r.t, r.command, color=c, lw=1.6,
                    label=f"peak speed {tr.peak_speed:.3g} {unit}/s")
    axs[0].set_ylabel(f"{r0.joint} [{unit}]")
    axs[0].set_title("balancing joint against the command", fontsize=9, loc="left")
    axs[1].set_ylabel("c_x [mm]")
    axs[1].set_title("lean: CoM offset from above the contact", fontsize=9, loc="left")
    axs[2].set_ylabel(f"u [{unit}/s]")
    axs[2].set_title("joint speed", fontsize=9, loc="left")
    for ax in axs:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    axs[-1].set_xlabel("t [s]")
    d = runs[-1].design
    fig.suptitle(f"{problem.loaded.path.name}: {r0.joint} tracking "
                 f"{r0.track.text if r0.track is not None else ''}\n"
                 f"T_c = {d.T_c:.3g} s, τ = {d.tau:.3g} s, G_v = {d.G_v:.3g} m/rad", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    _savefig(fig, path, fmt)
    plt.close(fig)


def grid_figure(problem: Problem, grid: BalanceGrid, path: str | Path, fmt: str = "png") -> None:
    """``balance --over … --plot``: peak joint speed, excursion and settling time at every grid
    point against the linear theory's prediction from the gains (the line y = x), balanced
    points filled, the others hollow; the correlation r over the balanced points."""
    plt = _plt()
    a = grid.unit
    panels = [("peak_speed", f"peak joint speed [{a}/s]"),
              ("excursion", f"excursion of {grid.joint} [{a}]"),
              ("settling_time", "settling time [s]")]
    if "largest_push" in grid.fields:  # --largest-push: against the unsaturated linear bound
        panels.append(("largest_push", "largest push survived [N m s]\n(predicted: the "
                                       "command just reaches the speed limit)"))
    fig, axs = plt.subplots(1, len(panels), figsize=(4.5 * len(panels), 4.3))
    ok = grid.fields["balanced"] == 1
    for ax, (name, label) in zip(axs, panels):
        x, y = grid.fields[f"predicted_{name}"], grid.fields[name]
        ax.scatter(x[ok], y[ok], s=22, color="C0", label=f"balanced ({int(ok.sum())})")
        if (~ok).any():
            ax.scatter(x[~ok], y[~ok], s=22, facecolors="none", edgecolors="C3",
                       label=f"not balanced ({int((~ok).sum())})")
        good = np.isfinite(x) & np.isfinite(y)
        if good.any():
            lo, hi = float(min(x[good].min(), y[good].min())), float(max(x[good].max(),
                                                                          y[good].max()))
            ax.plot([lo, hi], [lo, hi], color="k", lw=0.8, ls="--", label="measured = predicted")
        r = grid.correlation(name)
        ax.set_title(f"{label}\nr = {r:.4f}" if math.isfinite(r) else label, fontsize=9)
        ax.set_xlabel("predicted (linear Eq. 46 closed loop)")
        ax.set_ylabel("measured (MuJoCo)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes = " × ".join(f"{ax.name} {ax.values[0]:.3g}…{ax.values[-1]:.3g} ({len(ax.values)})"
                      for ax in grid.axes)
    fig.suptitle(f"{problem.loaded.path.name}: {grid.joint} balancing, push L0 = {grid.push:.3g}"
                 f" N m s over {axes}; peak speed predicted 4 L0/(m g G_v T_c²) at τ = T_c",
                 fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    _savefig(fig, path, fmt)
    plt.close(fig)
