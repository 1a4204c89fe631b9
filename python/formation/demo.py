"""``formation demo``: one follower taking its slot behind a leader, printed as it goes.

The smallest closed loop of the project: two exact unicycles, the follower stepping the
predictive controller on the leader's pose in its own frame and the leader's velocity.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from formation.errors import UserError


def run_demo(horizon: int = 10, paper: bool = False, seconds: float = 30.0,
             phi_deg: float = 150.0, omega_deg: float = 0.0):
    """Returns rows (t [s], e_l [m], e_phi [rad], v [m/s], omega [rad/s]) every period."""
    import formation_cpp as fc

    cfg = fc.ControllerConfig(horizon=horizon,
                              method=fc.Method.PAPER if paper else fc.Method.REFINED)
    ctrl = fc.FormationController(cfg)
    slot = fc.Slot(0.8, math.radians(phi_deg))
    leader, lt = fc.Pose2(0.0, 0.0, 0.0), fc.Twist2(0.3, math.radians(omega_deg))
    sx, sy = slot.l * math.cos(slot.phi), slot.l * math.sin(slot.phi)
    follower, own = fc.Pose2(sx - 1.0, sy, 0.0), fc.Twist2(0.0, 0.0)
    rows = []
    for k in range(int(round(seconds / cfg.period)) + 1):
        seen = fc.relative(follower, leader)
        e = fc.slot_error(slot, fc.slot_from_relative(seen))
        rows.append((k * cfg.period, e.e_l, e.e_phi, own.v, own.omega))
        own = ctrl.step(seen, lt, own, slot).twist
        follower = fc.predict(follower, own, cfg.period)
        leader = fc.predict(leader, lt, cfg.period)
    return rows


def _cmd(args) -> int:
    if args.horizon < 1:
        raise UserError(f"--horizon: must be >= 1 period, got {args.horizon}")
    if not args.seconds > 0:
        raise UserError(f"--seconds: must be > 0, got {args.seconds}")
    rows = run_demo(args.horizon, args.paper, args.seconds, args.phi_deg, args.omega_deg)
    method = "paper" if args.paper else "refined"
    print(f"follower 1 m behind its slot (l = 0.8 m, phi = {args.phi_deg:g} deg), leader at "
          f"0.3 m/s, {args.omega_deg:g} deg/s; {method} controller, m = {args.horizon}")
    print(" t [s]    e_l [mm]  e_phi [deg]   v [m/s]  omega [rad/s]")
    for t, el, ep, v, w in rows[::20]:
        print(f"{t:6.1f} {1000 * el:11.2f} {math.degrees(ep):12.4f} {v:9.3f} {w:13.3f}")
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        t = [r[0] for r in rows]
        fig, ax = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
        ax[0].plot(t, [1000 * r[1] for r in rows])
        ax[0].set_ylabel("e_l [mm]")
        ax[1].plot(t, [math.degrees(r[2]) for r in rows])
        ax[1].set_ylabel("e_phi [deg]")
        ax[1].set_xlabel("t [s]")
        for a in ax:
            a.grid(True, alpha=0.3)
        fig.suptitle(f"Follower taking its slot ({method}, m = {args.horizon})")
        fig.tight_layout()
        fig.savefig(out / "demo_errors.png", dpi=110)
        plt.close(fig)
        print(f"wrote {out / 'demo_errors.png'}", file=sys.stderr)
    return 0


def register(sub) -> None:
    p = sub.add_parser("demo", help="a follower taking its slot behind a leader (closed loop)",
                       description=__doc__.splitlines()[0])
    p.add_argument("--horizon", type=int, default=10, help="prediction horizon m [periods]")
    p.add_argument("--paper", action="store_true", help="the paper's method as written")
    p.add_argument("--seconds", type=float, default=30.0, help="duration [s]")
    p.add_argument("--phi-deg", type=float, default=150.0, help="slot angle phi [deg]")
    p.add_argument("--omega-deg", type=float, default=0.0, help="leader's turn rate [deg/s]")
    p.add_argument("--out", help="folder for a plot of the errors (optional)")
    p.set_defaults(func=_cmd)
