"""Pictures of a robot's run, from its JSON-line log or an MCAP recording, in the style of
``formation simulate``'s overview (formation.plot): formation errors, velocities, safety
states over time, and the loop's period and work times.

Each helper returns a matplotlib figure; the caller saves it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from formation import plot as simplot   # headless backend, the simulator's colours

plt = simplot.plt

#: The safety modes in the order the state panel stacks them (docs/deployment.md).
MODES = ["ok", "coasting", "leader_lost", "velocity_stale", "liveliness_lost", "cmd_vel_timeout",
         "driver_fault", "shutdown"]


@dataclass
class RobotTrace:
    """One robot's series, times in seconds."""

    ns: str
    t_cmd: np.ndarray = field(default_factory=lambda: np.zeros(0))
    cmd: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))        #: [v, omega]
    t_err: np.ndarray = field(default_factory=lambda: np.zeros(0))
    err: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))        #: [e_l, e_phi]
    t_state: np.ndarray = field(default_factory=lambda: np.zeros(0))
    modes: list = field(default_factory=list)
    work_ms: np.ndarray = field(default_factory=lambda: np.zeros(0))         #: loop work per period (logs only)

    @property
    def period_ms(self) -> np.ndarray:
        """Time between two periods' starts [ms] (from the command stamps)."""
        return np.diff(self.t_cmd) * 1e3


def traces_from_log(log, cfg=None) -> dict:
    from formation.record.convert import RobotConfig  # noqa: PLC0415
    from formation.sim import geometry as geo  # noqa: PLC0415

    cfg = cfg or RobotConfig()
    tr = RobotTrace(log.ns, t_cmd=log.t,
                    cmd=np.column_stack([log.col("cmd", "v", default=0.0), log.col("cmd", "omega", default=0.0)]),
                    t_state=log.t, modes=[str(p.get("mode", "")) for p in log.periods],
                    work_ms=log.col("stage_ms", "total"))
    rel = np.column_stack([log.col("leader", "x"), log.col("leader", "y"), log.col("leader", "theta")])
    have = np.isfinite(rel).all(1)
    if cfg.slot is not None and have.any():
        tr.t_err = log.t[have]
        tr.err = geo.slot_error(np.asarray(cfg.slot), geo.slot_from_relative(rel[have]))
    return {log.ns: tr}


def traces_from_mcap(path) -> dict:
    from formation.record.mcap_io import read_series  # noqa: PLC0415

    out: dict = {}
    for topic, rows in read_series(path).items():
        parts = topic.strip("/").split("/")
        if len(parts) < 3 or parts[1] != "formation":
            continue
        tr = out.setdefault(parts[0], RobotTrace(parts[0]))
        t = np.array([r[0] for r in rows], dtype=np.int64) / 1e9
        if parts[2] == "command":
            tr.t_cmd, tr.cmd = t, np.array([[m.twist.linear.x, m.twist.angular.z] for _, m in rows])
        elif parts[2] == "error":
            tr.t_err, tr.err = t, np.array([[m.e_l, m.e_phi] for _, m in rows])
        elif parts[2] == "state":
            tr.t_state, tr.modes = t, [m.mode for _, m in rows]
    return {k: v for k, v in sorted(out.items()) if len(v.t_cmd) or len(v.t_err)}


def _style(ax, title, ylabel, legend=True):
    ax.set_title(title)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    if legend and ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=6, loc="upper right")


def run_figure(traces: dict, title: str):
    """(a) e_l, (b) e_phi, (c) v, (d) omega commanded, (e) safety state, (f) loop times."""
    col = simplot._colours(len(traces))
    fig, axs = plt.subplots(3, 2, figsize=(13, 10))
    fig.suptitle(title)
    (a_l, a_p), (a_v, a_w), (a_s, a_h) = axs
    for c, (ns, tr) in zip(col, traces.items()):
        kw = dict(color=c, lw=0.8, label=ns)
        if len(tr.t_err):
            a_l.plot(tr.t_err, tr.err[:, 0], **kw)
            a_p.plot(tr.t_err, np.degrees(tr.err[:, 1]), **kw)
        a_v.plot(tr.t_cmd, tr.cmd[:, 0], **kw)
        a_w.plot(tr.t_cmd, np.degrees(tr.cmd[:, 1]), **kw)
        if tr.modes:
            a_s.step(tr.t_state, [_mode_index(m) for m in tr.modes], where="post", **kw)
    for a in (a_l, a_p):
        if not a.lines:
            a.text(0.5, 0.5, "no formation errors (a leader, or a log without --config)", ha="center",
                   va="center", transform=a.transAxes, fontsize=8)
    _style(a_l, "(a) e_l = l_d - l", "e_l [m]")
    _style(a_p, "(b) e_phi = phi_d - phi", "e_phi [deg]")
    _style(a_v, "(c) commanded v", "v [m/s]")
    _style(a_w, "(d) commanded omega", "omega [deg/s]")
    used = sorted({_mode_index(m) for tr in traces.values() for m in tr.modes})
    a_s.set_yticks(used, [_mode_name(i) for i in used])
    _style(a_s, "(e) safety state", "")
    loop_histogram(a_h, traces, col)
    fig.tight_layout()
    return fig


def loop_histogram(ax, traces, col):
    """Periods (start to start) of every robot and, from a log, the work in each."""
    for c, (ns, tr) in zip(col, traces.items()):
        if len(tr.t_cmd) > 1:
            per = np.round(tr.period_ms, 3)   # [ms] to the us: a simulated period is exact
            lo, hi = per.min(), per.max()
            ax.hist(per, bins=40, range=(lo - 0.5, hi + 0.5) if hi - lo < 1.0 else None, color=c, alpha=0.6,
                    label=f"{ns} period")
        work = tr.work_ms[np.isfinite(tr.work_ms)]
        if len(work):
            ax.hist(work, bins=40, color=c, alpha=0.9, histtype="step", lw=1.2, label=f"{ns} work (stage total)")
    ax.set_title("(f) loop times")
    ax.set_xlabel("[ms]")
    ax.set_ylabel("periods")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=6)


def _mode_index(m: str) -> int:
    return MODES.index(m) if m in MODES else len(MODES)


def _mode_name(i: int) -> str:
    return MODES[i] if i < len(MODES) else "other"

