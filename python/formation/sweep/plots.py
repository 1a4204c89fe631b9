"""Summary plots of a sweep's table. Each function returns a matplotlib Figure (close it
with ``plt.close(fig)``); :func:`write_all` saves them as the CLI's DIR/*.png."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from formation.plot import _colours, plt

#: (column, axis label, scale) of the distributions plot, per run: the worst follower's
#: errors and the team's settle time, messages and contacts.
RUN_METRICS = [
    ("last_half_rms_e_l_m", "worst last-half RMS e_l [mm]", 1000.0),
    ("last_half_rms_e_phi_deg", "worst last-half RMS e_phi [deg]", 1.0),
    ("team_settle_time_s", "team settle time [s]", 1.0),
    ("team_messages_sent", "messages sent", 1.0),
]
#: points are jittered by at most this share of a box's spacing
JITTER = 0.15
#: [in] width per box of the per-follower plot, and the widest figure (a 100-robot team)
BOX_IN = 0.35
MAX_WIDTH_IN = 40.0
#: a panel is at least this many followers wide, so a one-follower scenario stays narrow
MIN_PANEL_FOLLOWERS = 3


def per_run(df):
    """One row per run: the worst follower's value of each follower column (max), the
    team columns as they are. A follower that never settled keeps the run's settle NaN."""
    keys = ["run_id", "scenario", "controller", "seed"]
    follower_cols = [c for c, _, _ in RUN_METRICS if not c.startswith("team_") and c in df]
    worst = df.groupby("run_id", sort=False)[follower_cols].max()
    first = df.drop_duplicates("run_id").set_index("run_id")
    team = [c for c in df.columns if c.startswith("team_")]
    return first[keys[1:] + team].join(worst).reset_index()


def _strip_box(ax, groups: list, labels: list, colours_of: list, legend=None):
    """Boxes of each group's finite values, with the points over them; the number of
    missing values (never settled) under each label."""
    finite = [g[np.isfinite(g)] for g in groups]
    pos = np.arange(1, len(groups) + 1)
    ax.boxplot([f if len(f) else [np.nan] for f in finite], positions=pos, widths=0.5, showfliers=False)
    rng = np.random.default_rng(0)   # fixed jitter: the same table gives the same picture
    for p, f, cs in zip(pos, finite, colours_of):
        ax.scatter(p + rng.uniform(-JITTER, JITTER, len(f)), f, s=12, c=cs[:len(f)] if len(cs) else None,
                   alpha=0.8, zorder=3)
    shown = [lab if np.all(np.isfinite(g)) else f"{lab}\n(never: {int(np.sum(~np.isfinite(g)))}/{len(g)})"
             for lab, g in zip(labels, groups)]
    ax.set_xticks(pos, shown, rotation=20, ha="right", fontsize=8)
    ax.grid(True, axis="y", alpha=0.3)


def distributions(df, metrics=None):
    """Per-controller distributions of each run's main metrics (box and points; one colour
    per scenario). ``metrics``: [(column, label, scale)], default :data:`RUN_METRICS`."""
    metrics = metrics or RUN_METRICS
    runs = per_run(df)
    ctrls = list(dict.fromkeys(runs["controller"]))
    scen = list(dict.fromkeys(runs["scenario"]))
    colour = dict(zip(scen, _colours(len(scen))))
    cols = 2 if len(metrics) > 1 else 1
    rows = math.ceil(len(metrics) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5.5 * cols, 3.6 * rows), squeeze=False)
    for ax, (col, label, scale) in zip(axes.flat, metrics):
        groups, cs = [], []
        for c in ctrls:
            sel = runs[runs["controller"] == c]
            v = sel[col].to_numpy(dtype=float) * scale
            order = np.argsort(~np.isfinite(v), kind="stable")   # finite first, as _strip_box draws them
            groups.append(v)
            cs.append([colour[s] for s in sel["scenario"].to_numpy()[order]])
        _strip_box(ax, groups, ctrls, cs)
        ax.set_ylabel(label)
    for ax in list(axes.flat)[len(metrics):]:
        ax.set_visible(False)
    handles = [plt.Line2D([], [], marker="o", ls="", color=colour[s], label=s) for s in scen]
    fig.legend(handles=handles, loc="upper right", fontsize=8, title="scenario")
    fig.suptitle(f"{len(runs)} runs: per controller (box: quartiles, whiskers 1.5 IQR)")
    fig.tight_layout(rect=(0, 0, 0.88, 0.95))
    return fig


def follower_errors(df, column: str = "last_half_rms_e_l_m", label: str = "last-half RMS e_l [mm]",
                    scale: float = 1000.0):
    """Per-follower errors: one panel per scenario (side by side, as wide as its team), a
    box and the points per (follower, controller) over the runs (seeds and grid points),
    one colour per controller."""
    scen = list(dict.fromkeys(df["scenario"]))
    ctrls = list(dict.fromkeys(df["controller"]))
    colour = dict(zip(ctrls, _colours(len(ctrls))))
    sizes = [max(MIN_PANEL_FOLLOWERS, df[df["scenario"] == s]["follower_id"].nunique()) for s in scen]
    width = min(MAX_WIDTH_IN, max(6.0, BOX_IN * sum(sizes) * len(ctrls)))
    fig, axes = plt.subplots(1, len(scen), squeeze=False, figsize=(width, 3.8),
                             gridspec_kw={"width_ratios": sizes})
    for ax, s in zip(axes[0], scen):
        _follower_panel(ax, df[df["scenario"] == s], column, scale, ctrls, colour)
        ax.set_title(s, fontsize=9)
    axes[0, 0].set_ylabel(label)
    handles = [plt.Rectangle((0, 0), 1, 1, color=colour[c], alpha=0.6, label=c) for c in ctrls]
    fig.legend(handles=handles, fontsize=8, loc="upper right", title="controller")
    fig.tight_layout(rect=(0, 0, 0.9, 1))
    return fig


def _follower_panel(ax, sel, column, scale, ctrls, colour):
    fids = sorted(sel["follower_id"].unique())
    width = 0.8 / max(1, len(ctrls))
    rng = np.random.default_rng(0)
    for k, c in enumerate(ctrls):
        data = [sel[(sel["controller"] == c) & (sel["follower_id"] == f)][column].to_numpy(dtype=float) * scale
                for f in fids]
        data = [d[np.isfinite(d)] for d in data]
        pos = np.arange(len(fids)) + (k - (len(ctrls) - 1) / 2) * width
        b = ax.boxplot([d if len(d) else [np.nan] for d in data], positions=pos, widths=width * 0.85,
                       showfliers=False, patch_artist=True, medianprops={"color": "black"})
        for patch in b["boxes"]:
            patch.set(facecolor=colour[c], alpha=0.45)
        for p, d in zip(pos, data):
            ax.scatter(p + rng.uniform(-JITTER, JITTER, len(d)) * width, d, s=6, color=colour[c], zorder=3)
    many = len(fids) > 20
    ax.set_xticks(np.arange(len(fids)), [f"R{int(f)}" for f in fids], fontsize=5 if many else 8,
                  rotation=90 if many else 0)
    ax.set_xlim(-0.6, max(len(fids), MIN_PANEL_FOLLOWERS) - 0.4)
    ax.grid(True, axis="y", alpha=0.3)


def write_all(df, out: Path) -> list[Path]:
    """DIR/distributions.png and DIR/followers.png."""
    written = []
    for name, make in (("distributions.png", distributions), ("followers.png", follower_errors)):
        fig = make(df)
        path = Path(out) / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written
