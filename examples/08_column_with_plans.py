"""A column of robots, each following the one ahead, wired the way the robots are: every
robot passes its own plan (r.plan) to its follower one period late, and tells its
controller whether anyone follows it (leads=...). The head stops and starts again.

Prints each follower's RMS slot error with and without the plans and the heading term
(docs/controller.md, "Teams"). Run: python examples/08_column_with_plans.py [--robots 6]
"""

import argparse
import math

import formation_cpp as fc

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--robots", type=int, default=6, help="followers in the column")
parser.add_argument("--seconds", type=float, default=40.0)
args = parser.parse_args()

DT, L = 0.1, 0.8
LIMITS = fc.Limits(v_min=0.0, v_max=0.6, omega_max=1.5, a_max=0.5, alpha_max=3.0)
slot = fc.Slot(l=L, phi=math.pi)   # straight behind


def head_speed(t):
    """0.3 m/s, a stop between 14 and 20 s (the head brakes and starts at its limits)."""
    return 0.0 if 14.0 <= t < 20.0 else 0.3


def run(team):
    """RMS slot error [mm] of followers 1..n; team=False: the velocity-only controller."""
    extra = {} if team else dict(weight_heading=0.0, weight_heading_leaf=0.0)
    cfg = fc.ControllerConfig(period=DT, horizon=10, limits=LIMITS, **extra)
    ctrls = [fc.FormationController(cfg) for _ in range(args.robots)]
    poses = [fc.Pose2(-L * i, 0.0, 0.0) for i in range(args.robots + 1)]
    twists = [fc.Twist2(0.3, 0.0) for _ in range(args.robots + 1)]
    sent = [(fc.Twist2(0.3, 0.0), None)] * (args.robots + 1)   # what each robot sent last period
    sq, n = [0.0] * args.robots, 0
    for k in range(int(args.seconds / DT)):
        v = twists[0].v + max(-LIMITS.a_max * DT, min(LIMITS.a_max * DT, head_speed(k * DT) - twists[0].v))
        new, plans = [fc.Twist2(v, 0.0)], [None]   # the head shares only its velocity here
        for i in range(1, args.robots + 1):
            seen = fc.relative(poses[i], poses[i - 1])      # what F's camera gives
            e = fc.slot_error(slot, fc.slot_from_relative(seen))
            if k * DT >= 10.0:
                sq[i - 1] += e.e_l ** 2 + (L * e.e_phi) ** 2
            leader_twist, leader_plan = sent[i - 1]
            r = ctrls[i - 1].step(seen, leader_twist, twists[i], slot,
                                  leader_plan=leader_plan if team else None,
                                  leads=args.robots - i)   # generations below it
            new.append(r.twist)
            plans.append(r.plan)
        n += k * DT >= 10.0
        sent = list(zip(new, plans))
        twists = new
        poses = [fc.predict(p, u, DT) for p, u in zip(poses, twists)]
    return [1000 * math.sqrt(s / n) for s in sq]


print("RMS slot error [mm] of followers 1..%d, 10 s to the end" % args.robots)
for label, team in (("velocity only", False), ("plans + heading term", True)):
    print(f"  {label:22s}" + "".join(f"{x:8.1f}" for x in run(team)))
