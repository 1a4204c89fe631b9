name: switching
description: Formation switching (the paper's future work) - a diamond becomes a column at 20 s and a wedge at 40 s.
duration_s: 60
leader:
  id: 1
  path:
    - {type: line, speed_m_s: 0.25, duration_s: 25}
    - {type: arc, speed_m_s: 0.25, radius_m: 4.0, angle_deg: 60}
    - {type: line, speed_m_s: 0.25, duration_s: 20}
formation: {shape: diamond, ids: [1, 2, 3, 4], spacing_m: 1.0}
switches:
  - {time_s: 20, formation: {shape: column, spacing_m: 1.0}}
  - {time_s: 40, formation: {shape: wedge, spacing_m: 1.0, angle_deg: 35}}
initial:
  in_formation: {offset_m: 0.2}
avoidance: {enabled: true}
