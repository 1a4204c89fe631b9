name: diamond
description: Fig. 6 - four robots from seeded random starts form a diamond while the leader drives a line, an arc and a circle.
duration_s: 72
seed: 1
leader:
  id: 1
  path:
    - {type: line, speed_m_s: 0.3, duration_s: 12}
    - {type: arc, speed_m_s: 0.3, radius_m: 2.5, angle_deg: 90}
    - {type: line, speed_m_s: 0.3, duration_s: 6}
    - {type: circle, speed_m_s: 0.3, radius_m: -2.0, turns: 0.75}
    - {type: line, speed_m_s: 0.3, duration_s: 12}
formation: {shape: diamond, ids: [1, 2, 3, 4], spacing_m: 1.0}
initial:
  random: {x_m: [-4.0, -0.6], y_m: [-2.5, 2.5], theta_deg: [-180, 180], min_separation_m: 0.8}
avoidance: {enabled: true}
