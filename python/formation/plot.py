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


#: the GIF's palette: the background's colours (axes, grid, text) and, exactly, each
#: robot's overview.png colour, so frames need no quantizing and colours do not drift
GIF_BACKGROUND_COLOURS = 48
#: most robots labelled and listed in the legend (beyond, labels would cover the robots)
GIF_MAX_LABELS = 12


def _gif_background(res, title):
    """The animation's static part drawn once by matplotlib: axes, grid, the leader's whole
    path and the legend (robot ID -> the colour overview.png gives it). Returns (RGB
    array, world [m] -> pixel function, pixels per metre, the text's corner in pixels)."""
    from matplotlib.lines import Line2D  # noqa: PLC0415

    ids = [int(i) for i in res.ids]
    col = _colours(len(ids))
    fig, ax = plt.subplots(figsize=(5.5, 5.5), dpi=72)
    _limits(ax, res.poses[:, :, :2].reshape(-1, 2))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.2)
    ax.plot(res.poses[:, 0, 0], res.poses[:, 0, 1], color="0.85", lw=0.8)   # the leader's whole path
    if len(ids) <= GIF_MAX_LABELS:
        handles = [Line2D([], [], color=col[k], lw=2, label=f"R{r}" + (" (leader)" if k == 0 else ""))
                   for k, r in enumerate(ids)]
        ax.legend(handles=handles, fontsize=7, loc="best", framealpha=0.8)
    fig.subplots_adjust(left=0.14, right=0.97, bottom=0.1, top=0.93)   # tight_layout cost 0.4 s
    fig.canvas.draw()
    rgb = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    height = rgb.shape[0]
    trans = ax.transData

    def to_px(xy):
        d = trans.transform(np.asarray(xy, float).reshape(-1, 2))
        return np.column_stack([d[:, 0], height - d[:, 1]])

    scale = float(np.ptp(to_px([[0.0, 0.0], [1.0, 0.0]])[:, 0]))
    corner = ax.transAxes.transform((0.02, 0.98))   # where the time and error are written
    plt.close(fig)
    return rgb, to_px, scale, (float(corner[0]), float(height - corner[1]))


def _gif_palette(background, colours):
    """A 'P' image of the background and its palette list, with the robots' colours
    appended exactly at indices GIF_BACKGROUND_COLOURS.. and black after them. Pixels of
    the background in a robot's exact colour (its legend line) get that robot's index:
    median cut gives a colour of a few dozen pixels no entry of its own (R3's green
    legend line came out grey)."""
    from PIL import Image  # noqa: PLC0415  (matplotlib depends on Pillow)

    bg = Image.fromarray(background).quantize(colors=GIF_BACKGROUND_COLOURS, method=Image.Quantize.MEDIANCUT)
    pal = bg.getpalette()[:3 * GIF_BACKGROUND_COLOURS]
    pal += [0] * (3 * GIF_BACKGROUND_COLOURS - len(pal))
    index = np.asarray(bg).copy()
    for k, c in enumerate(colours):
        rgb = [int(round(255 * v)) for v in c[:3]]
        index[np.all(background == rgb, axis=-1)] = GIF_BACKGROUND_COLOURS + k
        pal += rgb
    pal += [0, 0, 0]
    bg = Image.fromarray(index, mode="P")
    bg.putpalette(pal)
    return bg


def _gif_label(text, font):
    """`text` as a two-level mask (no antialiasing: a palette image cannot blend)."""
    from PIL import Image, ImageDraw  # noqa: PLC0415

    left, top, right, bottom = font.getbbox(text)
    mask = Image.new("L", (right + 1, bottom + 1), 0)
    draw = ImageDraw.Draw(mask)
    draw.fontmode = "1"
    draw.text((0, 0), text, fill=255, font=font)
    return mask


def animation(res, path, fps: float = 10.0, max_frames: int = 150, trail_s: float = 8.0) -> Path:
    """An animated GIF of the run: every robot in its overview.png colour with its ID, a
    legend, recent trails, the time and the worst error.

    matplotlib draws the static background once; each frame is that background with
    the robots drawn by Pillow straight into a palette image that already holds their
    colours (no figure redraw, no per-frame quantizing: on the diamond about 0.2 s for
    150 frames, where blitting matplotlib artists took about 3 s)."""
    from PIL import ImageDraw, ImageFont  # noqa: PLC0415
    from matplotlib import font_manager  # noqa: PLC0415

    sc = res.scenario
    ids = [int(i) for i in res.ids]
    n = len(ids)
    stride = max(1, int(np.ceil(len(res.t) / max_frames)))
    frames = list(range(0, len(res.t), stride))
    background, to_px, ppm, corner = _gif_background(res, f"{sc.name}: {res.controller.get('spec')}")
    bg = _gif_palette(background, _colours(n))
    black = GIF_BACKGROUND_COLOURS + n
    font = ImageFont.truetype(font_manager.findfont("DejaVu Sans"), 9)
    px = to_px(res.poses[:, :, :2].reshape(-1, 2)).reshape(len(res.t), n, 2)
    rad = max(2.0, ROBOT_RADIUS_M * ppm)
    trail = max(1, int(trail_s / sc.period))
    labels = [_gif_label(f"R{r}", font) for r in ids] if n <= GIF_MAX_LABELS else None
    images = []
    for s_ in frames:
        img = bg.copy()
        draw = ImageDraw.Draw(img)
        a = max(0, s_ - trail)
        for k in range(n):
            c = GIF_BACKGROUND_COLOURS + k
            if s_ > a:
                draw.line([tuple(q) for q in px[a:s_ + 1:max(1, stride // 2), k]] + [tuple(px[s_, k])], fill=c)
            x, y = px[s_, k]
            th = res.poses[s_, k, 2]
            draw.ellipse([x - rad, y - rad, x + rad, y + rad], outline=c)
            draw.line([(x, y), (x + rad * np.cos(th), y - rad * np.sin(th))], fill=c)
            if labels:   # drawn once, pasted: rendering text took half of the frames' time
                mask = labels[k]
                img.paste(c, (int(x + rad + 1), int(y - rad - 1) - mask.height), mask)
        worst = np.abs(res.errors[s_, :, 0]).max() if res.errors.shape[1] else 0.0
        draw.text(corner, f"t = {res.t[s_]:5.1f} s   max |e_l| = {100 * worst:5.1f} cm", fill=black, font=font)
        images.append(img)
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
    """compare.png: compare_figure(results), saved."""
    fig = compare_figure(results)
    path = Path(path)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def compare_figure(results: dict):
    """|e_l| and |e_phi| over time (log scale): one column of panels per controller, each
    follower in its overview.png colour with its ID in the legend, and the 2 cm / 2 deg
    settling band."""
    names = list(results)
    first = results[names[0]]
    ids = [int(i) for i in first.ids]
    col = _colours(len(ids))
    nc = len(names)
    fig, axes = plt.subplots(2, nc, figsize=(max(6.0, 3.6 * nc), 6.5), sharex=True, sharey="row", squeeze=False)
    for c, name in enumerate(names):
        res = results[name]
        a1, a2 = axes[0, c], axes[1, c]
        for j, fid in enumerate(res.follower_ids):
            kw = dict(color=col[ids.index(int(fid))], lw=0.8, alpha=0.9, label=f"R{int(fid)}")
            a1.semilogy(res.t, np.maximum(np.abs(res.errors[:, j, 0]), 1e-5), **kw)
            a2.semilogy(res.t, np.maximum(np.degrees(np.abs(res.errors[:, j, 1])), 1e-4), **kw)
        a1.axhline(0.02, color="k", ls="--", lw=0.8)
        a2.axhline(2.0, color="k", ls="--", lw=0.8)
        a1.set_title(name, fontsize=9)
        a2.set_xlabel("t [s]")
        for a in (a1, a2):
            a.grid(alpha=0.3, which="both")
    axes[0, 0].set_ylabel("|e_l| [m]")
    axes[1, 0].set_ylabel("|e_phi| [deg]")
    if len(first.follower_ids) <= GIF_MAX_LABELS:
        axes[0, -1].legend(fontsize=7, loc="upper right", title="follower", title_fontsize=7)
    fig.suptitle(f"{first.scenario.name}: formation errors of every follower, per controller "
                 "(dashed: settling band)", fontsize=10)
    fig.tight_layout()
    return fig
