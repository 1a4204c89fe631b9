"""A scenario written as YAML: a wedge of five that switches to a column and back, with
collision avoidance, periodic versus on-change messages.

    python examples/06_formation_switching.py [OUT_DIR]     (default out/examples/switching)
"""

import sys
from pathlib import Path

from formation import plot
from formation.sim import load_scenario, run_metrics, simulate

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/examples/switching")
out.mkdir(parents=True, exist_ok=True)
yaml_file = out / "wedge_line.yaml"
yaml_file.write_text("""\
name: wedge_line
description: A wedge of five becomes a line abreast at 15 s and a wedge again at 30 s.
duration_s: 45
seed: 3
leader:
  id: 1
  path:
    - {type: line, speed_m_s: 0.25, duration_s: 20}
    - {type: arc, speed_m_s: 0.25, radius_m: 6.0, angle_deg: 30}
    - {type: line, speed_m_s: 0.25, duration_s: 20}
formation: {shape: wedge, ids: [1, 2, 3, 4, 5], spacing_m: 1.0, angle_deg: 40}
switches:
  - {time_s: 15, formation: {shape: line, spacing_m: 1.2}}
  - {time_s: 30, formation: {shape: wedge, spacing_m: 1.0, angle_deg: 40}}
initial:
  in_formation: {offset_m: 0.2}
avoidance: {enabled: true}
controller: desai
""")
scenario = load_scenario(str(yaml_file))
for mode in ("on_change", "periodic"):
    result = simulate(scenario, comms_mode=mode)
    m = run_metrics(result)
    print(f"{mode:>9}: {m['team']['messages_sent']} messages, collisions {m['team']['collisions']}, "
          f"min distance {m['team']['min_distance_m']} m")
for f in m["followers"]:
    print(f"R{f['id']}: formed after each switch in " + ", ".join(
        "-" if p["formed_time_s"] is None else f"{p['formed_time_s']:.1f} s" for p in f["phases"]))
plot.overview(result, out / "overview.png")
print(f"wrote {out}/overview.png")
