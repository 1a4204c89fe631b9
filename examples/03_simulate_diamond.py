"""Fig. 6 of the paper: four robots from random starts form a diamond behind a leader
that drives a line, an arc and a circle. Writes the plots, the GIF, the CSV and the metrics.

    python examples/03_simulate_diamond.py [OUT_DIR]     (default out/examples/diamond)

The same as ``formation simulate diamond --out OUT_DIR``, through the Python API.
"""

import json
import sys
from pathlib import Path

from formation import plot
from formation.sim import load_scenario, run_metrics, simulate

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/examples/diamond")
out.mkdir(parents=True, exist_ok=True)

scenario = load_scenario("diamond")          # a built-in; a YAML path works the same way
result = simulate(scenario, seed=1)          # the seed fixes the random starts and the noise
metrics = run_metrics(result)

for f in metrics["followers"]:
    print(f"R{f['id']} follows R{f['leader']} at l = {f['slot']['l_m']} m, phi = {f['slot']['phi_deg']} deg: "
          f"formed after {f['formed_time_s']} s, min distance {f['min_distance_m']} m")
print(f"messages: {metrics['team']['messages_sent']} (periodic sending would send "
      f"{metrics['team']['periodic_equivalent_messages']}), collisions: {metrics['team']['collisions']}")

(out / "metrics.json").write_text(json.dumps(metrics, indent=2))
plot.write_csv(result, out / "timeseries.csv")
plot.overview(result, out / "overview.png")
plot.animation(result, out / "run.gif", fps=10, max_frames=100)
print(f"wrote {out}/overview.png, run.gif, timeseries.csv, metrics.json")
