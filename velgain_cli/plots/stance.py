"""Stance figures (IJRR Fig. 11, Sec. 7.2): |G_omega| against torso height, stick drawings of the
configurations, and several robots side by side."""

from __future__ import annotations

import mujoco
import numpy as np

from velgain_cli.plots._mpl import _plt, _save


def stance_figure(res, target, title: str = "") -> None:  # type: ignore[no-untyped-def]
    """|G_omega| versus torso height, one curve per configuration (IJRR Fig. 11)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.8, 4.5))
    desc = res.problem.spec.stance.describe if res.problem.spec.stance else {}
    feas = res.feasible_by_config()
    for c, g in res.by_config().items():
        line, = ax.plot(res.heights, np.abs(feas[c]), marker="o", ms=3,
                        label=f"{c}: {desc[c]}" if c in desc else c)
        bad = np.isfinite(g) & ~np.isfinite(feas[c])  # computed, but a raised foot below ground
        if bad.any():
            ax.plot(res.heights[bad], np.abs(g[bad]), "x", ms=4, color=line.get_color())
    if res.below_ground:
        ax.plot([], [], "x", color="0.3", label="raised foot below the ground (not in the summary)")
    ax.set_xlabel(f"torso height [m] ({res.summary['height_definition']})")
    ax.set_ylabel("|G_omega| of theta2 [-]")
    ax.set_title(title or f"{res.problem.loaded.path.stem} on two feet: |G_omega| vs torso height",
                 fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, target, thin_ticks=True)
    plt.close(fig)


def stance_render(res, height: float, target) -> None:  # type: ignore[no-untyped-def]
    """Stick drawings per configuration at one torso height: a 3-D view, a side view (x–z:
    knees and feet) and the view along the foot line (the plane of the double pendulum), with
    the foot line (θ1), the hip line (θ2), the CoM and its ground projection."""
    plt = _plt()

    p = res.problem
    m, mp = p.model, p.mapping
    items = {c: mp.configuration(height, v) for c, v in res.configs.items()}
    n = len(items)
    fig = plt.figure(figsize=(4.6 * n, 10.5))
    gs = fig.add_gridspec(3, n, height_ratios=[1.5, 1.0, 1.0])
    support_bodies = {b for f in mp.support for b in mp._chain(f)}
    axis = mp.foot_axis()
    xh = np.cross(np.asarray(p.spec.up, float), axis)
    xh /= np.linalg.norm(xh)
    for k, (c, q) in enumerate(items.items()):
        d = mujoco.MjData(m)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        sticks, torso = _stance_sticks(m, d, mp, support_bodies)
        hips = np.array(mp.hip_points(d))
        feet = np.array(mp.foot_points(d))
        com = d.subtree_com[p.root].copy()
        pts = np.vstack([torso, feet, hips, com[None]] + [s[0] for s in sticks])
        lo, hi = pts.min(0), pts.max(0)
        half = 0.55 * float(max(hi - lo)) + 1e-3
        mid = 0.5 * (lo + hi)
        ax = fig.add_subplot(gs[0, k], projection="3d")
        views: list = [(ax, None)]
        for row, (u, label) in ((1, (np.array([1.0, 0, 0]), "x [m]")),
                                (2, (xh, "across the foot line [m]"))):
            a2 = fig.add_subplot(gs[row, k])
            views.append((a2, (u, label)))
        for a, proj in views:
            def P(X, proj=proj):  # noqa: ANN001, ANN202
                X = np.atleast_2d(X)
                if proj is None:
                    return X[:, 0], X[:, 1], X[:, 2]
                return X @ proj[0], X[:, 2]

            tor = np.vstack([torso, torso[:1]])
            a.plot(*P(tor), "-", color="0.45", lw=2.5)
            for xs, raised in sticks:
                a.plot(*P(xs), "-o", color="tab:orange" if raised else "0.15", lw=2, ms=2.5)
            a.plot(*P(feet), "r-", lw=1.8, label="foot line (theta1)")
            a.plot(*P(hips), "b--", lw=1.8, label="hip line (theta2)")
            a.plot(*P(com), "ko", ms=5, label="CoM")
            a.plot(*P(np.array([com, [com[0], com[1], 0.0]])), "k:", lw=1)
            if proj is None:
                a.set_xlim(mid[0] - half, mid[0] + half)
                a.set_ylim(mid[1] - half, mid[1] + half)
                a.set_zlim(min(0.0, lo[2]) - 0.02 * half, min(0.0, lo[2]) + 2 * half)
                a.set_box_aspect((1, 1, 1))
                a.view_init(elev=18, azim=-60)
                a.set_title(f"config {c}, torso height {height:.3g} m", fontsize=10)
                a.legend(fontsize=7, loc="upper left")
            else:
                a.axhline(0.0, color="0.6", lw=1)
                a.set_aspect("equal", adjustable="datalim")
                a.set_xlabel(proj[1], fontsize=8)
                a.set_ylabel("z [m]", fontsize=8)
                a.tick_params(labelsize=7)
                a.set_title("side view" if proj[1] == "x [m]" else
                            "along the foot line (pendulum plane)", fontsize=9)
    fig.suptitle("supporting legs black, raised legs orange", fontsize=9)
    fig.tight_layout()
    _save(fig, target, thin_ticks=True)
    plt.close(fig)


def _stance_sticks(m, d, mp, support_bodies):  # type: ignore[no-untyped-def]
    """Leg sticks [(points (k, 3), raised?)] through the joint anchors to the feet, and the
    torso outline through the legs' first joints (the hips), ordered around its centre."""
    feet = set(mp.support) | set(mp.raised_feet)
    legs, hips = [], []
    for f in feet:
        chain = list(reversed(mp._chain(f)))
        pts = [d.xanchor[int(m.body_jntadr[b])].copy() for b in chain if m.body_jntnum[b] > 0]
        if not pts:
            continue
        pts.append(d.xpos[f].copy())
        hips.append(pts[0])
        legs.append((np.array(pts), f not in mp.support))
    H = np.array(hips)
    ctr = H.mean(0)
    R = d.xmat[mp.torso].reshape(3, 3)
    loc = (H - ctr) @ R
    order = np.argsort(np.arctan2(loc[:, 1], loc[:, 0]))
    return legs, H[order]


#: Line styles of the configurations in ``compare``'s figure (one per configuration name).
STYLES = ["-", "--", ":", "-.", (0, (5, 1, 1, 1, 1, 1)), (0, (1, 3)), (0, (8, 3))]


def compare_figure(cmp, target) -> None:  # type: ignore[no-untyped-def]
    """Robots side by side: each robot's best and worst configuration's |G_omega| over height
    (feasible rows), one colour per robot and one line style per configuration name, with two
    legends (robots, configurations)."""
    plt = _plt()
    from matplotlib.lines import Line2D

    fig, ax = plt.subplots(figsize=(8.6, 5.0))
    n = len(cmp.robots)
    cmap = plt.get_cmap("tab10" if n <= 10 else "tab20")
    robot_col = {name: cmap(k % cmap.N) for k, name in enumerate(cmp.robots)}
    cfgs: list[str] = []
    for s in cmp.robots.values():
        for c in (s.summary["best_config"], s.summary["worst_config"]):
            if c is not None and c not in cfgs:
                cfgs.append(c)
    style = {c: STYLES[k % len(STYLES)] for k, c in enumerate(cfgs)}
    for name, s in cmp.robots.items():
        by = s.feasible_by_config()
        x = s.heights / s.summary["leg_length"] if cmp.relative else s.heights
        for c in dict.fromkeys((s.summary["best_config"], s.summary["worst_config"])):
            if c is not None:
                ax.plot(x, np.abs(by[c]), ls=style[c], color=robot_col[name], lw=1.6)
    ax.set_xlabel("torso height / leg length [-]" if cmp.relative else "torso height [m]")
    ax.set_ylabel("|G_omega| of theta2 [-]")
    ax.set_title("Balancing on two diagonal feet: each robot's best and worst configuration "
                 "(feasible rows)", fontsize=10)
    ax.grid(alpha=0.3)
    robots = ax.legend(handles=[Line2D([], [], color=robot_col[r], lw=2.5, label=r)
                                for r in cmp.robots], title="robot (colour)", fontsize=7,
                       title_fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                       frameon=False)
    ax.add_artist(robots)
    ax.legend(handles=[Line2D([], [], color="0.2", ls=style[c], lw=1.6, label=c) for c in cfgs],
              title="configuration (line style)", fontsize=7, title_fontsize=8,
              loc="lower left", bbox_to_anchor=(1.01, 0.0), frameon=False)
    fig.tight_layout()
    _save(fig, target, thin_ticks=True)
    plt.close(fig)
