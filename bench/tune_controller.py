"""Closed-loop figures behind the controller's defaults (docs/controller.md).

Runs one follower with an exact unicycle behind a leader on Table 1 and on harder leader
motions (turns in steps, speed changes, other starts), for a set of controller options,
and prints settle time [s] (|e_l| < 2 cm and |e_phi| < 2 deg from then on), RMS e_l [mm]
and e_phi [deg] over the last half, and the peak |e_l| after settling [mm].

Run: python bench/tune_controller.py [--quick] [--plot docs/img/controller_residual.png]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import formation_cpp as fc

DEG = math.pi / 180


def ramp(x, step):
    """x limited to change by at most `step` per sample (a leader's acceleration limit)."""
    out = np.array(x, dtype=float)
    for k in range(1, len(out)):
        out[k] = out[k - 1] + np.clip(out[k] - out[k - 1], -step, step)
    return out


def leader_profile(kind: str, n: int, dt: float):
    t = np.arange(n) * dt
    if kind == "line":
        return np.stack([np.full(n, 0.3), np.zeros(n)], 1)
    if kind == "circle":
        return np.stack([np.full(n, 0.3), np.full(n, 10 * DEG)], 1)
    if kind == "turns":  # omega 0, +0.3, 0, -0.3 rad/s, 10 s each
        seg = (t // 10).astype(int) % 4
        w = np.where(seg == 1, 0.3, np.where(seg == 3, -0.3, 0.0))
        return np.stack([np.full(n, 0.3), w], 1)
    if kind == "speeds":  # 0.3 -> 0.45 -> 0.15 m/s with a gentle turn
        v = np.where(t < 15, 0.3, np.where(t < 30, 0.45, 0.15))
        return np.stack([v, np.full(n, 0.1)], 1)
    if kind == "sine":
        return np.stack([np.full(n, 0.3), 0.4 * np.sin(2 * math.pi * t / 12)], 1)
    if kind == "stopgo":  # 8 s at 0.3 m/s, 8 s stopped, ... braking at a_max
        v = np.where((t // 8) % 2 == 0, 0.3, 0.0)
        return np.stack([ramp(v, 0.5 * dt), np.zeros(n)], 1)
    raise ValueError(kind)


def trace(cfg, phi_deg, kind, start=(-1.0, 0.0, 0.0), seconds=40.0):
    """Errors e_l [m] and e_phi [rad] of every period of one closed-loop run."""
    ctrl = fc.FormationController(cfg)
    dt = cfg.period
    n = int(round(seconds / dt))
    prof = leader_profile(kind, n, dt)
    slot = fc.Slot(0.8, phi_deg * DEG)
    sx, sy = slot.l * math.cos(slot.phi), slot.l * math.sin(slot.phi)
    L = fc.Pose2(0, 0, 0)
    F = fc.Pose2(sx + start[0], sy + start[1], start[2])
    own = fc.Twist2(0, 0)
    el = np.zeros(n)
    ep = np.zeros(n)
    for k in range(n):
        lt = fc.Twist2(*prof[k])
        seen = fc.relative(F, L)
        e = fc.slot_error(slot, fc.slot_from_relative(seen))
        el[k], ep[k] = e.e_l, e.e_phi
        own = ctrl.step(seen, lt, own, slot).twist
        F = fc.predict(F, own, dt)
        L = fc.predict(L, lt, dt)
    return el, ep


def run(cfg, phi_deg, kind, start=(-1.0, 0.0, 0.0), seconds=40.0):
    """(settle [s], RMS e_l [mm], RMS e_phi [deg] over the last half, peak |e_l| [mm])."""
    el, ep = trace(cfg, phi_deg, kind, start, seconds)
    n, dt = len(el), cfg.period
    bad = (np.abs(el) >= 0.02) | (np.abs(ep) >= 2 * DEG)
    if not bad.any():
        settle = 0.0
    elif bad[-1]:
        settle = math.inf
    else:
        settle = (np.nonzero(bad)[0][-1] + 1) * dt
    h = n // 2
    after = int(settle / dt) if math.isfinite(settle) else n
    peak = float(np.max(np.abs(el[after:]))) if after < n else math.nan
    return settle, 1000 * np.sqrt(np.mean(el[h:] ** 2)), np.degrees(np.sqrt(np.mean(ep[h:] ** 2))), 1000 * peak


SCENARIOS = [
    ("exp1", 150, "line", (-1.0, 0.0, 0.0)),
    ("exp2", 150, "circle", (-1.0, 0.0, 0.0)),
    ("exp3-2", 220, "line", (-1.0, 0.0, 0.0)),
    ("turns", 150, "turns", (-1.0, 0.0, 0.0)),
    ("speeds", 220, "speeds", (-1.0, 0.0, 0.0)),
    ("sine", 180, "sine", (-1.0, 0.0, 0.0)),
    ("stopgo", 150, "stopgo", (-1.0, 0.0, 0.0)),
    ("ahead", 150, "line", (1.2, 0.3, 0.0)),
    ("side", 220, "line", (0.0, 1.5, 1.5)),
]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="m = 10 only, fewer variants")
    ap.add_argument("--plot", metavar="PNG", help="also draw |e_l(t)| on Exp. 1, paper vs refined")
    args = ap.parse_args()
    if args.plot:
        plot(args.plot)
    variants = [
        ("paper (as written)", dict(method=fc.Method.PAPER)),
        ("refined, default", dict()),
        ("refined, raw phi weight (no arc)", dict(phi_as_arc=False)),
        ("refined, weight_phi 4", dict(weight_phi=4.0)),
        ("refined, weight_phi 0.25", dict(weight_phi=0.25)),
        ("refined, terminal 0.25", dict(terminal_weight=0.25)),
        ("refined, terminal 4", dict(terminal_weight=4.0)),
        ("refined, 2 levels of 5x5", dict(refine_levels=2)),
        ("refined, weight_omega 0", dict(weight_omega=0.0)),
        ("refined, weight_omega 0.01", dict(weight_omega=0.01)),
    ]
    horizons = [10] if args.quick else [3, 10, 20]
    if args.quick:
        variants = variants[:3]
    names = [s[0] for s in SCENARIOS]
    for m in horizons:
        print(f"\n== m = {m}: settle [s] / RMS e_l [mm] / RMS e_phi [deg] over the last half")
        print(f"{'variant':34s}" + "".join(f"{n:>20s}" for n in names))
        for label, kw in variants:
            cfg = fc.ControllerConfig(horizon=m, **kw)
            cells = []
            for _, phi, kind, start in SCENARIOS:
                s, el, ep, _ = run(cfg, phi, kind, start)
                cells.append(f"{s:5.1f}/{el:6.2f}/{ep:5.2f}")
            print(f"{label:34s}" + "".join(f"{c:>20s}" for c in cells), flush=True)


def plot(path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for a, kind, title in ((ax[0], "line", "Exp. 1 (line)"), (ax[1], "turns", "turns in steps")):
        for m, style in ((3, ":"), (10, "-"), (20, "--")):
            for method, colour in ((fc.Method.PAPER, "tab:red"), (fc.Method.REFINED, "tab:blue")):
                el, _ = trace(fc.ControllerConfig(horizon=m, method=method), 150, kind)
                t = np.arange(len(el)) * 0.1
                a.semilogy(t, np.maximum(np.abs(el), 1e-6) * 1000, style, color=colour, lw=1,
                           label=f"{'paper' if method == fc.Method.PAPER else 'refined'} m={m}")
        a.set_title(title)
        a.set_xlabel("t [s]")
        a.grid(True, which="both", alpha=0.3)
    ax[0].set_ylabel("|e_l| [mm]")
    ax[0].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
