name: switching
description: Formation switching (the paper's future work) - a diamond becomes a line abreast at 15 s and a wedge at 30 s, which then turns.
duration_s: 66
leader:
  id: 1
  path:
    - {type: line, speed_m_s: 0.25, duration_s: 32}
    - {type: arc, speed_m_s: 0.25, radius_m: 6.0, angle_deg: 45}
    - {type: line, speed_m_s: 0.25, duration_s: 16}
formation: {shape: diamond, ids: [1, 2, 3, 4], spacing_m: 1.0}
switches:
  - {time_s: 15, formation: {shape: line, spacing_m: 1.2}}
  - {time_s: 30, formation: {shape: wedge, spacing_m: 1.0, angle_deg: 35}}
initial:
  in_formation: {offset_m: 0.2}
avoidance: {enabled: true}
