"""A follower takes its slot behind a leader with the predictive l-phi controller.

Both robots are exact unicycles; the follower sees only the leader's pose in its own
frame (what its camera would give) and the leader's velocity (what the network would
give). Run: python examples/02_follow_leader.py [--paper] [--horizon M]
"""

import argparse
import math

import formation_cpp as fc

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--paper", action="store_true", help="the paper's method as written")
parser.add_argument("--horizon", type=int, default=10, help="prediction horizon m [periods]")
parser.add_argument("--seconds", type=float, default=30.0)
args = parser.parse_args()

cfg = fc.ControllerConfig(period=0.1, horizon=args.horizon,
                          method=fc.Method.PAPER if args.paper else fc.Method.REFINED)
ctrl = fc.FormationController(cfg)
slot = fc.Slot(l=0.8, phi=math.radians(150))          # Table 1, Exp. 1
leader, leader_twist = fc.Pose2(0, 0, 0), fc.Twist2(0.3, 0.0)
sx, sy = slot.l * math.cos(slot.phi), slot.l * math.sin(slot.phi)
follower, own = fc.Pose2(sx - 1.0, sy, 0.0), fc.Twist2(0.0, 0.0)  # at rest, 1 m behind

print(" t [s]   e_l [mm]  e_phi [deg]   v [m/s]  omega [rad/s]")
for k in range(int(args.seconds / cfg.period) + 1):
    seen = fc.relative(follower, leader)               # L in F's body frame
    e = fc.slot_error(slot, fc.slot_from_relative(seen))
    if k % 20 == 0:
        print(f"{k * cfg.period:6.1f} {1000 * e.e_l:10.2f} {math.degrees(e.e_phi):12.4f}"
              f" {own.v:9.3f} {own.omega:13.3f}")
    r = ctrl.step(seen, leader_twist, own, slot)
    own = r.twist
    follower = fc.predict(follower, own, cfg.period)
    leader = fc.predict(leader, leader_twist, cfg.period)
