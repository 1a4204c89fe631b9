"""String stability of a column: every follower's slot error along a column of 8.

The column of issue 23: 8 followers, l = 0.8 m, phi = 180 deg, behind a leader at
0.3 m/s; exact unicycles with the default limits, exact relative poses, each robot's
velocity (and plan, where the variant shares it) received by its follower one period
late. Three leader motions (60 s; RMS over 10-60 s):

* ``turns``: left then right on 3 m radius arcs, entered and left on cosine ramps of
  ``--ramp`` seconds (default 3 s);
* ``stops``: two smooth stops (cosine ramps of 2 s down and up, 4 s at rest);
* ``sine``: omega = 0.15 sin(2 pi t / 15).

Prints, per variant and motion, the RMS slot error sqrt(e_l^2 + (l e_phi)^2) [mm] of
followers 1..8 and the ratio last / first, then the ideal column's need (see
``ideal_column``) against the limits. docs/controller.md quotes it.

Run: python bench/bench_teams.py [--robots 8] [--variants default,paper,...] [--out FILE]
"""

from __future__ import annotations

import argparse
import os
import math
import sys

import numpy as np

import formation_cpp as fc

L_SLOT = 0.8     # [m]
V_LEAD = 0.3     # [m/s]
R_TURN = 3.0     # [m]
DT = 0.1         # [s]
LIMITS = dict(v_min=0.0, v_max=0.6, omega_max=1.5, a_max=0.5, alpha_max=3.0)


def cos_ramp(t, t0, length):
    """0 before t0, 1 after t0 + length, a half cosine between."""
    s = np.clip((np.asarray(t, float) - t0) / length, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * s)


def leader_twist(kind: str, t, ramp: float = 3.0):
    """The head's (v [m/s], omega [rad/s]) at time t [s] (arrays welcome)."""
    t = np.asarray(t, float)
    if kind == "turns":
        w = V_LEAD / R_TURN
        omega = w * (cos_ramp(t, 10, ramp) - cos_ramp(t, 22, ramp)) \
            - w * (cos_ramp(t, 30, ramp) - cos_ramp(t, 42, ramp))
        return np.full_like(t, V_LEAD), omega
    if kind == "stops":
        v = V_LEAD * (1 - cos_ramp(t, 14, 2) + cos_ramp(t, 20, 2)
                      - cos_ramp(t, 34, 2) + cos_ramp(t, 40, 2))
        return v, np.zeros_like(t)
    if kind == "sine":
        return np.full_like(t, V_LEAD), 0.15 * np.sin(2 * np.pi * t / 15)
    raise ValueError(kind)


def head_plan(kind, k, now, ramp, lag, steps=10):
    """The head's plan: its own next commands (it knows its script) as a plan, the current
    rate held and clipped to their range (as the simulator's root does)."""
    seq = [(now.v, now.omega)]
    v, w = now.v, now.omega
    for j in range(1, steps + 1):
        tv, tw = leader_twist(kind, (k + j) * DT, ramp)
        v += float(np.clip(tv - v, -LIMITS["a_max"] * DT, LIMITS["a_max"] * DT))
        w += float(np.clip(tw - w, -LIMITS["alpha_max"] * DT, LIMITS["alpha_max"] * DT))
        seq.append((v, w))
    seq = np.array(seq)
    return fc.Plan(now, accel=(seq[1, 0] - seq[0, 0]) / DT, alpha=(seq[1, 1] - seq[0, 1]) / DT,
                   v_lo=seq[:, 0].min(), v_hi=seq[:, 0].max(), omega_lo=seq[:, 1].min(),
                   omega_hi=seq[:, 1].max(), period=DT, steps=steps, lag=lag)


def column(cfg_kw: dict, kind: str, robots: int = 8, share_plan: bool = True,
           seconds: float = 60.0, ramp: float = 3.0, delay_periods: int = 1):
    """RMS slot error [mm] of followers 1..robots over 10 s..end, and the error series."""
    n = int(round(seconds / DT))
    kw = dict(period=DT, horizon=10, limits=fc.Limits(**LIMITS))
    kw.update(cfg_kw)
    ctrls = [fc.FormationController(fc.ControllerConfig(**kw)) for _ in range(robots)]
    slot = fc.Slot(L_SLOT, math.pi)
    poses = [fc.Pose2(-i * L_SLOT, 0.0, 0.0) for i in range(robots + 1)]
    tw = [fc.Twist2(V_LEAD, 0.0) for _ in range(robots + 1)]
    # what each robot sent, newest last: (twist, plan)
    sent = [[(fc.Twist2(V_LEAD, 0.0), None)] * delay_periods for _ in range(robots + 1)]
    err = np.zeros((n, robots))
    for k in range(n):
        v, w = leader_twist(kind, k * DT, ramp)
        head = fc.Twist2(tw[0].v + float(np.clip(v - tw[0].v, -LIMITS["a_max"] * DT, LIMITS["a_max"] * DT)),
                         tw[0].omega + float(np.clip(w - tw[0].omega, -LIMITS["alpha_max"] * DT,
                                                     LIMITS["alpha_max"] * DT)))
        plan0 = None
        if share_plan:  # the head shares its plan too
            plan0 = head_plan(kind, k, head, ramp, DT * delay_periods)
        new, plans = [head], [plan0]
        for i in range(1, robots + 1):
            seen = fc.relative(poses[i], poses[i - 1])
            e = fc.slot_error(slot, fc.slot_from_relative(seen))
            err[k, i - 1] = math.hypot(e.e_l, L_SLOT * e.e_phi)
            lt, lp = sent[i - 1][0]
            r = ctrls[i - 1].step(seen, lt, tw[i], slot, leader_plan=lp if share_plan else None,
                                  leads=robots - i)   # generations below robot i
            new.append(r.twist)
            plans.append(r.plan)
        for i in range(robots + 1):
            sent[i] = sent[i][1:] + [(new[i], plans[i])]
        tw = new
        poses = [fc.predict(p, u, DT) for p, u in zip(poses, tw)]
    m0 = int(round(10.0 / DT))
    return 1000 * np.sqrt(np.mean(err[m0:] ** 2, axis=0)), err


# ----------------------------------------------------------------------------------------
# The ideal column: where every follower is exactly in its slot at every instant.
#
# p_i = p_{i-1} + R(theta_{i-1}) (l cos phi, l sin phi), and a unicycle heads along its
# velocity, theta_i = atan2(dp_i/dt): the zero-error motion of follower i is fixed by the
# head's motion and its first i derivatives. Truncated Taylor series ("jets") at each
# instant carry those derivatives exactly (no numerical differentiation), so the speed,
# turn rate and accelerations that exact tracking needs can be read off per follower.

JET = 26   # Taylor orders carried; each follower uses up one


def _mul(a, b):
    return np.convolve(a, b)[:JET]


def _div(a, b):
    c = np.zeros(JET)
    for k in range(JET):
        c[k] = (a[k] - np.dot(c[:k], b[k:0:-1])) / b[0]
    return c


def _deriv(a):
    d = np.zeros(JET)
    d[:-1] = a[1:] * np.arange(1, JET)
    return d


def _integ(a, c0):
    r = np.zeros(JET)
    r[0] = c0
    r[1:] = a[:-1] / np.arange(1, JET)
    return r


def _sincos(th):
    s, c = np.zeros(JET), np.zeros(JET)
    s[0], c[0] = math.sin(th[0]), math.cos(th[0])
    d = _deriv(th)
    for k in range(1, JET):   # s' = c th', c' = -s th'
        s[k] = np.dot(c[:k], d[k - 1::-1][:k]) / k
        c[k] = -np.dot(s[:k], d[k - 1::-1][:k]) / k
    return s, c


def ideal_column(omega_derivs, theta_at, times, robots=8, l=L_SLOT, phi=math.pi):
    """(len(times), robots, 4): speed [m/s], turn rate [rad/s], acceleration [m/s^2] and
    angular acceleration [rad/s^2] that each follower of the ideal column needs. The head
    drives at V_LEAD; omega_derivs(t, k) is the k-th derivative of its turn rate, theta_at
    its heading."""
    fact = np.array([math.factorial(k) for k in range(JET)], float)
    out = np.zeros((len(times), robots, 4))
    ox, oy = l * math.cos(phi), l * math.sin(phi)
    for a, t in enumerate(times):
        vj = np.zeros(JET)
        vj[0] = V_LEAD
        wj = np.array([omega_derivs(t, k) for k in range(JET)]) / fact
        th = _integ(wj, theta_at(t))
        s, c = _sincos(th)
        x, y = _integ(_mul(vj, c), 0.0), _integ(_mul(vj, s), 0.0)
        for i in range(robots):
            s, c = _sincos(th)
            x, y = x + ox * c - oy * s, y + ox * s + oy * c
            dx, dy = _deriv(x), _deriv(y)
            sp2 = _mul(dx, dx) + _mul(dy, dy)
            thd = _div(_mul(dx, _deriv(dy)) - _mul(dy, _deriv(dx)), sp2)
            h0 = math.atan2(dy[0], dx[0])
            th = _integ(thd, h0 + 2 * math.pi * round((th[0] - h0) / (2 * math.pi)))
            v = math.sqrt(sp2[0])
            out[a, i] = [v, thd[0], (dx[0] * dx[1] + dy[0] * dy[1]) / v * 2 / 2, thd[1]]
    return out


def ideal_needs(kind: str, ramp: float = 3.0, robots: int = 8):
    """Per follower: (max speed, max |omega|, max |a|, max |alpha|) of the ideal column over
    the motion (the turns: inside one ramp, where the needs peak; the sine: one period)."""
    if kind == "sine":
        amp, om = 0.15, 2 * math.pi / 15
        d = lambda t, k: amp * om ** k * math.sin(om * t + k * math.pi / 2)   # noqa: E731
        th = lambda t: amp / om * (1 - math.cos(om * t))                       # noqa: E731
        times = np.arange(10.0, 25.0, 0.05)
    elif kind == "turns":
        w, c = V_LEAD / R_TURN, math.pi / ramp
        d = lambda t, k: (0.5 * w if k == 0 else 0.0) - 0.5 * w * c ** k * math.cos(c * t + k * math.pi / 2)  # noqa: E731
        th = lambda t: 0.5 * w * t - 0.5 * w / c * math.sin(c * t)            # noqa: E731
        times = np.arange(0.001, ramp, 0.01)
    else:
        raise ValueError(kind)
    need = ideal_column(d, th, times, robots)
    return np.stack([need[:, :, 0].max(0), np.abs(need[:, :, 1]).max(0), np.abs(need[:, :, 2]).max(0),
                     np.abs(need[:, :, 3]).max(0)], -1)


VARIANTS = {
    "paper": (dict(method=fc.Method.PAPER), False),
    "before (refined; velocity only)": (dict(weight_heading=0.0, weight_heading_leaf=0.0), False),
    "default (plans + heading term)": (dict(), True),
}


def plot(results, robots, path):
    """Per-follower RMS error along the column, one panel per motion, a line per variant."""
    import matplotlib  # noqa: PLC0415
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), sharey=False)
    for ax, kind in zip(axes, ("turns", "stops", "sine")):
        for name, per in results.items():
            ax.semilogy(np.arange(1, robots + 1), np.maximum(per[kind], 0.1), "o-", label=name)
        ax.set_title(kind)
        ax.set_xlabel("follower along the column")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("RMS slot error [mm]")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=8)
    ap.add_argument("--ramp", type=float, default=3.0, help="cosine ramp of the turns [s]")
    ap.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated names of VARIANTS")
    ap.add_argument("--set", action="append", default=[],
                    help="extra variant NAME:key=value[:key=value...] (ControllerConfig fields)")
    ap.add_argument("--out", help="write the tables as markdown here (e.g. bench/results/team_column.md)")
    ap.add_argument("--plot", help="write the per-follower figure here (PNG)")
    args = ap.parse_args(argv)
    variants = {k: VARIANTS[k] for k in args.variants.split(",") if k}
    for spec in args.set:
        name, *pairs = spec.split(":")
        kw = {}
        share = True
        for p in pairs:
            key, val = p.split("=")
            if key == "plan":
                share = val not in ("0", "false", "no")
            else:
                kw[key] = float(val) if "." in val or "e" in val else int(val)
        variants[name] = (kw, share)
    results = {}
    lines = [f"# Column of {args.robots} (generated by bench/bench_teams.py)", "",
             f"RMS slot error [mm] of followers 1..{args.robots}, 10-60 s; exact sensing, one period "
             f"late; turns with {args.ramp:g} s ramps. Last/first in the last column.", ""]
    for kind in ("turns", "stops", "sine"):
        print(f"\n{kind}: RMS slot error [mm] of followers 1..{args.robots} (10-60 s), last/first")
        lines += [f"**{kind}**", "", "| variant | " + " | ".join(f"F{i + 1}" for i in range(args.robots)) +
                  " | last/first |", "|---" * (args.robots + 2) + "|"]
        for name, (kw, share) in variants.items():
            rms, _ = column(kw, kind, args.robots, share, ramp=args.ramp)
            results.setdefault(name, {})[kind] = rms
            print(f"  {name:28s}" + "".join(f"{x:7.1f}" for x in rms) + f"   x{rms[-1] / rms[0]:.2f}",
                  flush=True)
            lines.append(f"| {name} | " + " | ".join(f"{x:.1f}" for x in rms) + f" | {rms[-1] / rms[0]:.2f} |")
        lines.append("")
    lines += ["**What exact tracking needs** (the ideal column, see `ideal_column`); limits: "
              f"v <= {LIMITS['v_max']} m/s, |omega| <= {LIMITS['omega_max']} rad/s, "
              f"|a| <= {LIMITS['a_max']} m/s^2, |alpha| <= {LIMITS['alpha_max']} rad/s^2", "",
              "| motion | quantity | " + " | ".join(f"F{i + 1}" for i in range(args.robots)) + " |",
              "|---" * (args.robots + 2) + "|"]
    print("\nideal column: what zero error needs (max over the motion)")
    for label, kind, ramp in [(f"turns, {args.ramp:g} s ramps", "turns", args.ramp),
                              ("turns, 10 s ramps", "turns", 10.0), ("sine", "sine", 0.0)]:
        need = ideal_needs(kind, ramp or 3.0, args.robots)
        for q, col, lim in [("v [m/s]", 0, LIMITS["v_max"]), ("|omega| [rad/s]", 1, LIMITS["omega_max"]),
                            ("|alpha| [rad/s^2]", 3, LIMITS["alpha_max"])]:
            cells = [f"**{x:.2f}**" if x > lim else f"{x:.2f}" for x in need[:, col]]
            lines.append(f"| {label} | {q} | " + " | ".join(cells) + " |")
            print(f"  {label:20s} {q:18s}" + "".join(f"{x:8.2f}" for x in need[:, col]))
    lines += ["", "Bold: beyond the robot's limit."]
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w") as f:
            f.write("\n".join(lines) + "\n")
    if args.plot:
        plot(results, args.robots, args.plot)
    return 0


if __name__ == "__main__":
    sys.exit(main())
