"""Pictures of simulation runs: the paper's Fig. 6 panels, comparison plots, GIF, CSV.

Headless: the Agg backend is used unless one was chosen (MPLBACKEND), so nothing here
ever opens a window.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

if "MPLBACKEND" not in os.environ:
    import matplotlib

    matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from formation.sim import geometry as geo  # noqa: E402
from formation.sim.world import ROBOT_RADIUS_M  # noqa: E402

#: Most outlines of each robot on the trajectory plot (beyond it outline_every_s stretches).
MAX_OUTLINES = 200


def _colours(n):
    cmap = plt.get_cmap("tab10" if n <= 10 else "viridis")
    return [cmap(k % 10) if n <= 10 else cmap(k / max(1, n - 1)) for k in range(n)]


def _draw_robot(ax, pose, colour, label=None, alpha=1.0, lw=1.2):
    x, y, th = pose
    ax.add_patch(Circle((x, y), ROBOT_RADIUS_M, fill=False, ec=colour, lw=lw, alpha=alpha))
    ax.plot([x, x + ROBOT_RADIUS_M * np.cos(th)], [y, y + ROBOT_RADIUS_M * np.sin(th)], color=colour,
            lw=lw, alpha=alpha)
    if label is not None:
        ax.annotate(label, (x, y), ha="center", va="center", fontsize=7, color=colour)


def _limits(ax, xy, pad=0.8):
    lo, hi = xy.min(0) - pad, xy.max(0) + pad
    c, h = (lo + hi) / 2, max(hi - lo) / 2
    ax.set_xlim(c[0] - h, c[0] + h)
    ax.set_ylim(c[1] - h, c[1] + h)
    ax.set_aspect("equal")


def overview(res, path) -> Path:
    """Fig. 6 of the paper and more: (a) initial positions, (b) trajectories with robot
    outlines at intervals, (c) the designed shape, (d) the leader's velocity, (e, f) the
    followers' velocities, (g, h) the formation errors over time."""
    sc = res.scenario
    ids = [int(i) for i in res.ids]
    n = len(ids)
    big = n > 12
    col = _colours(n)
    fig = plt.figure(figsize=(15, 12))
    gs = fig.add_gridspec(3, 3)
    fig.suptitle(f"{sc.name}: {res.controller.get('spec', res.controller.get('name'))}"
                 f"  (seed {res.extra.get('seed')}, {n} robots)")

    ax = fig.add_subplot(gs[0, 0])
    for k in range(n):
        _draw_robot(ax, res.poses[0, k], col[k], None if big else f"R{ids[k]}")
    _limits(ax, res.poses[0, :, :2])
    ax.set_title("(a) initial positions")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")

    ax = fig.add_subplot(gs[0, 1:])
    # At most MAX_OUTLINES outlines of each robot: a long run at a short outline_every_s
    # asked matplotlib for millions of patches and never finished.
    every = max(1, int(round(sc.output.outline_every / sc.period)), -(-len(res.t) // MAX_OUTLINES))
    for k in range(n):
        ax.plot(res.poses[:, k, 0], res.poses[:, k, 1], color=col[k], lw=1.8 if k == 0 else 0.8,
                label=None if big else (f"R{ids[k]} (leader)" if k == 0 else f"R{ids[k]}"))
        for s in range(0, len(res.t), every):
            _draw_robot(ax, res.poses[s, k], col[k], alpha=0.5, lw=0.7)
    if not big:
        ax.legend(fontsize=7, loc="best")
    _limits(ax, res.poses[:, :, :2].reshape(-1, 2))
    ax.set_title(f"(b) trajectories, outlines every {sc.output.outline_every:g} s")
    ax.set_xlabel("x [m]")

    ax = fig.add_subplot(gs[1, 0])
    shape = _shape_poses(res, 0)
    for k in range(n):
        _draw_robot(ax, shape[k], col[k], None if big else f"R{ids[k]}")
    for j, fid in enumerate(res.follower_ids):
        li = res.leader_of[0, j]
        fk = ids.index(int(fid))
        ax.plot([shape[li, 0], shape[fk, 0]], [shape[li, 1], shape[fk, 1]], "k:", lw=0.7)
        if not big:
            l, phi = res.desired[0, j]
            mid = (shape[li, :2] + shape[fk, :2]) / 2
            ax.annotate(f"{l:.2g} m, {np.degrees(phi):.0f}\u00b0", mid, fontsize=6)
    _limits(ax, shape[:, :2])
    ax.set_title("(c) designed shape (leader frame, x forward)")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")

    ax = fig.add_subplot(gs[1, 1])
    ax.plot(res.t, res.twists[:, 0, 0], "k-", label="v [m/s]")
    ax.set_ylabel("v [m/s]")
    ax2 = ax.twinx()
    ax2.plot(res.t, np.degrees(res.twists[:, 0, 1]), "r-", lw=0.8, label="omega [deg/s]")
    ax2.set_ylabel("omega [deg/s]", color="r")
    ax.set_title("(d) leader's velocity")
    ax.set_xlabel("t [s]")

    ax_v = fig.add_subplot(gs[1, 2])
    ax_w = fig.add_subplot(gs[2, 0])
    ax_l = fig.add_subplot(gs[2, 1])
    ax_p = fig.add_subplot(gs[2, 2])
    for j, fid in enumerate(res.follower_ids):
        k = ids.index(int(fid))
        kw = dict(color=col[k], lw=0.8, label=None if big else f"R{fid}")
        ax_v.plot(res.t, res.twists[:, k, 0], **kw)
        ax_w.plot(res.t, np.degrees(res.twists[:, k, 1]), **kw)
        ax_l.plot(res.t, res.errors[:, j, 0], **kw)
        ax_p.plot(res.t, np.degrees(res.errors[:, j, 1]), **kw)
    for a, title, yl in ((ax_v, "(e) followers' v", "v [m/s]"), (ax_w, "(f) followers' omega", "omega [deg/s]"),
                         (ax_l, "(g) e_l = l_d - l", "e_l [m]"), (ax_p, "(h) e_phi = phi_d - phi", "e_phi [deg]")):
        a.set_title(title)
        a.set_xlabel("t [s]")
        a.set_ylabel(yl)
        a.grid(alpha=0.3)
        for s in res.phase_starts[1:]:
            a.axvline(s, color="k", lw=0.6, ls="--")
        if not big:
            a.legend(fontsize=6, loc="upper right")
    for a, lim in ((ax_l, 0.3), (ax_p, 45.0)):
        lo, hi = a.get_ylim()
        a.set_ylim(max(lo, -lim), min(hi, lim))
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _shape_poses(res, tick: int) -> np.ndarray:
    """Everyone's designed pose in the leader's frame (followers parallel to the leader)."""
    ids = [int(i) for i in res.ids]
    pose = {0: np.zeros(3)}
    todo = list(range(len(res.follower_ids)))
    while todo:
        rest = []
        for j in todo:
            li = int(res.leader_of[tick, j])
            if li in pose:
                xy = geo.slot_position(res.desired[tick, j])
                pose[ids.index(int(res.follower_ids[j]))] = geo.compose(pose[li], np.array([xy[0], xy[1], 0.0]))
            else:
                rest.append(j)
        if len(rest) == len(todo):
            break
        todo = rest
    return np.array([pose.get(k, np.zeros(3)) for k in range(len(ids))])


def animation(res, path, fps: float = 10.0, max_frames: int = 150, trail_s: float = 8.0) -> Path:
    """An animated GIF of the run: robots, their recent trails, the time and worst error.

    Frames are blitted: the axes, ticks and labels are drawn once, then each frame only
    restores that background and draws the moving artists, and Pillow writes the GIF
    (what matplotlib's PillowWriter does, without redrawing the whole figure per frame,
    which made a 150-frame GIF take ~20 s instead of ~2 s)."""
    from PIL import Image  # noqa: PLC0415  (matplotlib depends on Pillow)

    sc = res.scenario
    n = len(res.ids)
    col = _colours(n)
    stride = max(1, int(np.ceil(len(res.t) / max_frames)))
    frames = list(range(0, len(res.t), stride))
    fig, ax = plt.subplots(figsize=(5.5, 5.5), dpi=72)
    _limits(ax, res.poses[:, :, :2].reshape(-1, 2))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{sc.name}: {res.controller.get('spec')}")
    ax.grid(alpha=0.2)
    ax.plot(res.poses[:, 0, 0], res.poses[:, 0, 1], color="0.85", lw=0.8)   # the leader's whole path
    discs = [ax.add_patch(Circle((0, 0), ROBOT_RADIUS_M, fill=False, ec=col[k], lw=1.0, animated=True))
             for k in range(n)]
    heads = [ax.plot([], [], color=col[k], lw=1.0, animated=True)[0] for k in range(n)]
    trails = [ax.plot([], [], color=col[k], lw=0.6, alpha=0.6, animated=True)[0] for k in range(n)]
    label = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=8, animated=True)
    trail = max(1, int(trail_s / sc.period))
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    images = []
    for s_ in frames:
        canvas.restore_region(background)
        p = res.poses[s_]
        a = max(0, s_ - trail)
        for k in range(n):
            discs[k].center = (p[k, 0], p[k, 1])
            heads[k].set_data([p[k, 0], p[k, 0] + ROBOT_RADIUS_M * np.cos(p[k, 2])],
                              [p[k, 1], p[k, 1] + ROBOT_RADIUS_M * np.sin(p[k, 2])])
            trails[k].set_data(res.poses[a:s_ + 1, k, 0], res.poses[a:s_ + 1, k, 1])
        worst = np.abs(res.errors[s_, :, 0]).max() if res.errors.shape[1] else 0.0
        label.set_text(f"t = {res.t[s_]:5.1f} s   max |e_l| = {100 * worst:5.1f} cm")
        for art in trails + discs + heads + [label]:
            ax.draw_artist(art)
        canvas.blit(fig.bbox)
        rgba = np.asarray(canvas.buffer_rgba())
        frame = Image.fromarray(rgba[..., :3].copy())
        # one palette for all frames (from the first): no colour flicker, and faster
        images.append(frame.quantize(colors=64, method=Image.Quantize.MEDIANCUT) if not images
                      else frame.quantize(palette=images[0], dither=Image.Dither.NONE))
    plt.close(fig)
    path = Path(path)
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(round(1000 / fps)), loop=0,
                   optimize=False)
    return path


def write_csv(res, path) -> Path:
    """Time series, SI units, one row per control tick: every robot's true pose, velocity
    and command, every follower's desired and true (l, phi) and errors, and its status."""
    ids = [int(i) for i in res.ids]
    head = ["t_s"]
    for r in ids:
        head += [f"r{r}_x_m", f"r{r}_y_m", f"r{r}_theta_rad", f"r{r}_v_m_s", f"r{r}_omega_rad_s",
                 f"r{r}_cmd_v_m_s", f"r{r}_cmd_omega_rad_s"]
    for f in res.follower_ids:
        head += [f"f{f}_leader", f"f{f}_l_d_m", f"f{f}_phi_d_rad", f"f{f}_l_m", f"f{f}_phi_rad",
                 f"f{f}_e_l_m", f"f{f}_e_phi_rad", f"f{f}_status"]
    n, nf, T = len(ids), len(res.follower_ids), len(res.t)
    cols = [res.t[:, None]]
    per_robot = np.concatenate([res.poses, res.twists, res.commands], -1).reshape(T, n * 7)
    cols.append(per_robot)
    lead_ids = res.ids[res.leader_of].astype(float)[..., None]
    per_f = np.concatenate([lead_ids, res.desired, res.measured, res.errors, res.status[..., None]], -1)
    cols.append(per_f.reshape(T, nf * 8))
    data = np.concatenate(cols, 1)
    path = Path(path)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        int_cols = {k for k, h in enumerate(head) if h.endswith("_leader") or h.endswith("_status")}
        for row in data:
            w.writerow([str(int(v)) if k in int_cols else f"{v:.6g}" for k, v in enumerate(row)])
    return path


def compare_plot(results: dict, path) -> Path:
    """|e_l| and |e_phi| over time (log scale) of every follower, one colour per
    controller, and the 2 cm / 2 deg settling band."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    cmap = plt.get_cmap("tab10")
    for c, (name, res) in enumerate(results.items()):
        for j in range(res.errors.shape[1]):
            kw = dict(color=cmap(c % 10), lw=0.8, alpha=0.9, label=name if j == 0 else None)
            a1.semilogy(res.t, np.maximum(np.abs(res.errors[:, j, 0]), 1e-5), **kw)
            a2.semilogy(res.t, np.maximum(np.degrees(np.abs(res.errors[:, j, 1])), 1e-4), **kw)
    a1.axhline(0.02, color="k", ls="--", lw=0.8)
    a2.axhline(2.0, color="k", ls="--", lw=0.8)
    a1.set_ylabel("|e_l| [m]")
    a2.set_ylabel("|e_phi| [deg]")
    a2.set_xlabel("t [s]")
    first = next(iter(results.values()))
    a1.set_title(f"{first.scenario.name}: formation errors of every follower (dashed: settling band)")
    a1.legend(fontsize=8)
    for a in (a1, a2):
        a.grid(alpha=0.3, which="both")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
