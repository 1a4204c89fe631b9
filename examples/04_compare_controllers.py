"""The controllers side by side on Table 1's Exp. 2 (the leader circles at 10 deg/s):
the paper's method (m = 10 and its one-step m = 1), the refined default, Desai/Kumar
feedback linearisation and a one-step dynamic window, all under the same limits, sensor
noise and messages.

    python examples/04_compare_controllers.py [SCENARIO]      (default exp2)
"""

import sys

from formation.sim import load_scenario, run_metrics, simulate

scenario = load_scenario(sys.argv[1] if len(sys.argv) > 1 else "exp2")
print(f"{scenario.name}: {scenario.description}")
print(f"{'controller':<12}{'formed [s]':>11}{'settle [s]':>11}{'last-half RMS e_l [mm]':>24}{'messages':>10}")
for spec in ("paper", "paper:m=1", "refined", "desai", "dwa"):
    m = run_metrics(simulate(scenario, controller=spec))
    worst = max(f["last_half_rms_e_l_m"] for f in m["followers"])
    t = m["team"]

    def show(x):
        return "never" if x is None else f"{x:.1f}"

    print(f"{spec:<12}{show(t['formed_time_s']):>11}{show(t['settle_time_s']):>11}{1000 * worst:>24.1f}"
          f"{t['messages_sent']:>10}")
