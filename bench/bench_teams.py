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
import json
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
                                  leads=i < robots)
            new.append(r.twist)
            plans.append(r.plan)
        for i in range(robots + 1):
            sent[i] = sent[i][1:] + [(new[i], plans[i])]
        tw = new
        poses = [fc.predict(p, u, DT) for p, u in zip(poses, tw)]
    m0 = int(round(10.0 / DT))
    return 1000 * np.sqrt(np.mean(err[m0:] ** 2, axis=0)), err


VARIANTS = {
    "paper": (dict(method=fc.Method.PAPER), False),
    "refined (before)": (dict(), False),
    "default": (dict(), True),
}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=8)
    ap.add_argument("--ramp", type=float, default=3.0, help="cosine ramp of the turns [s]")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--set", action="append", default=[],
                    help="extra variant NAME:key=value[:key=value...] (ControllerConfig fields)")
    ap.add_argument("--out", help="write the table as JSON here")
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
    for kind in ("turns", "stops", "sine"):
        print(f"\n{kind}: RMS slot error [mm] of followers 1..{args.robots} (10-60 s), last/first")
        for name, (kw, share) in variants.items():
            rms, _ = column(kw, kind, args.robots, share, ramp=args.ramp)
            results.setdefault(name, {})[kind] = [round(float(x), 2) for x in rms]
            print(f"  {name:28s}" + "".join(f"{x:7.1f}" for x in rms) + f"   x{rms[-1] / rms[0]:.2f}",
                  flush=True)
    if args.out:
        with open(args.out, "w") as f:
            json.dump(results, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
