"""What a follower robot sees, and how to plug in another sensor.

Part 1 drives one follower agent by hand, the way the on-robot app does: each period it
gets an Observation (its own velocity, the marks it read, the messages it received) and
returns the velocity for the next period. It never sees the leader's true pose.

Part 2 plugs a custom sensor into the simulator through the one sensor interface (here:
a single forward camera of 120 deg that misses marks farther than 2.5 m), which is where
a renderer plus the real mark detector will go.

    python examples/05_agent_and_sensor.py
"""

import math

import numpy as np

from formation.sim import load_scenario, run_metrics, simulate
from formation.sim import geometry as geo
from formation.sim.agents import FollowerAgent, Observation
from formation.sim.comms import Message
from formation.sim.controllers import make_controller
from formation.sim.sensors import MarkSensor, MarkSensorConfig, PerObserverSensor
from formation.sim.world import ActuatorLimits

# -- Part 1: one agent, by hand ---------------------------------------------------------
limits = ActuatorLimits()
controller = make_controller("refined", {}, limits, 0.1)
agent = FollowerAgent(robot_id=2, leader_id=1, slot=(0.8, math.radians(150)), controller=controller)
leader = np.array([0.0, 0.0, 0.0])              # truth, known only to this script
follower = np.array([-1.0, 0.9, 0.0])
own = (0.0, 0.0)
for k in range(60):
    # what F's camera reads of L's mark (noise-free here): distance, bearing, azimuth
    d, b, a = geo.mark_from_relative(geo.relative(follower, leader))
    obs = Observation(own_twist=own, detections=[(1, d, b, a)],
                      messages=[Message(sender=1, v=0.3, omega=0.0, stamp=0.0)])
    own = agent.step(obs)
    leader = geo.predict(leader, np.array([0.3, 0.0]), 0.1)
    follower = geo.predict(follower, np.array(own), 0.1)
l, phi = geo.slot_from_relative(geo.relative(follower, leader))
print(f"after 6 s by hand: l = {l:.3f} m, phi = {math.degrees(phi):.1f} deg (asked 0.8 m, 150 deg)")


# -- Part 2: a custom sensor in the simulator ------------------------------------------
class ForwardCamera(PerObserverSensor):
    """One 120 deg camera, marks readable up to 2.5 m, the default noise otherwise."""

    def __init__(self):
        self.inner = MarkSensor(MarkSensorConfig(cameras=[(0.0, math.radians(120))], max_range=2.5))

    def sense_one(self, truth, observer, rng):
        return self.inner.sense(truth, rng).for_observer(observer)


for name, sensor in (("four 90 deg cameras (default)", None), ("one forward 120 deg camera", ForwardCamera())):
    m = run_metrics(simulate(load_scenario("exp3"), sensor=sensor))
    print(f"exp3 with {name}: formed after {m['team']['formed_time_s']} s, "
          f"leader out of view {sum(f['leader_not_seen_ticks'] for f in m['followers'])} periods")
