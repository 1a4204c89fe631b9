"""The formation simulator: a world of true unicycles, agents that see only local
information (their own velocity, mark readings of robots in view, velocity messages),
pluggable sensor and communication models, four controllers side by side, scenarios,
metrics and pictures. See docs/simulator.md.

>>> from formation.sim import load_scenario, simulate, run_metrics
>>> res = simulate(load_scenario("exp1"))
>>> run_metrics(res)["team"]["settle_time_s"]
"""

from formation.sim.metrics import run_metrics
from formation.sim.run import Result, simulate
from formation.sim.scenario import Scenario, builtin_names, parse as parse_scenario, load as load_scenario

__all__ = ["Result", "Scenario", "builtin_names", "load_scenario", "parse_scenario", "run_metrics", "simulate"]
