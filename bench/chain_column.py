"""A column of followers, each following the one ahead (a chain), with exact information.

Each follower sees its leader's true pose in its own frame and knows the velocity its
leader applied during the previous period (one period of message delay); all robots are
exact unicycles with the default limits. Prints the RMS slot error sqrt(e_l^2 +
(l e_phi)^2) [mm] of each follower over the last two thirds of 60 s, for leader motions
and controller options. docs/controller.md quotes it.

Run: python bench/chain_column.py [--robots 7]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import formation_cpp as fc


def leader_twist(kind: str, t: float) -> tuple[float, float]:
    if kind == "stop-and-go":  # 8 s driving at 0.3 m/s, 8 s stopped
        return (0.3 if (t // 8) % 2 == 0 else 0.0), 0.0
    if kind == "gentle turns":  # omega 0, +0.1, 0, -0.1 rad/s, 10 s each (radius 3 m)
        seg = int(t // 10) % 4
        return 0.3, (0.1 if seg == 1 else (-0.1 if seg == 3 else 0.0))
    raise ValueError(kind)


def chain(cfg_kw: dict, kind: str, robots: int, seconds: float = 60.0, l: float = 0.8):
    dt = 0.1
    n = int(round(seconds / dt))
    ctrls = [fc.FormationController(fc.ControllerConfig(**cfg_kw)) for _ in range(robots)]
    slot = fc.Slot(l, math.pi)
    poses = [fc.Pose2(-i * l, 0.0, 0.0) for i in range(robots + 1)]
    tw = [fc.Twist2(0.3, 0.0) for _ in range(robots + 1)]
    err = np.zeros((n, robots))
    for k in range(n):
        v, w = leader_twist(kind, k * dt)
        # the head of the column obeys the same acceleration limits
        head = fc.Twist2(tw[0].v + float(np.clip(v - tw[0].v, -0.05, 0.05)),
                         tw[0].omega + float(np.clip(w - tw[0].omega, -0.3, 0.3)))
        new = [head]
        for i in range(1, robots + 1):
            seen = fc.relative(poses[i], poses[i - 1])
            e = fc.slot_error(slot, fc.slot_from_relative(seen))
            err[k, i - 1] = math.hypot(e.e_l, l * e.e_phi)
            new.append(ctrls[i - 1].step(seen, tw[i - 1], tw[i], slot).twist)
        tw = new
        poses = [fc.predict(p, u, dt) for p, u in zip(poses, tw)]
    return 1000 * np.sqrt(np.mean(err[n // 3:] ** 2, axis=0))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=7, help="followers in the column")
    args = ap.parse_args()
    variants = [("paper", dict(method=fc.Method.PAPER)), ("refined", dict()),
                ("refined, weight_omega 0.001", dict(weight_omega=0.001)),
                ("refined, weight_omega 0.01", dict(weight_omega=0.01))]
    for kind in ("stop-and-go", "gentle turns"):
        print(f"\n{kind}: RMS slot error [mm] of followers 1..{args.robots}")
        for label, kw in variants:
            rms = chain(kw, kind, args.robots)
            print(f"  {label:30s}" + "".join(f"{x:8.0f}" for x in rms), flush=True)


if __name__ == "__main__":
    main()
