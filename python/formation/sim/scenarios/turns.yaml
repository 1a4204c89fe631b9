name: turns
description: Leader turns in steps (omega 0, +0.3, 0, -0.3 rad/s every 10 s) with a diamond behind it.
duration_s: 50
leader:
  id: 1
  path:
    - {type: line, speed_m_s: 0.3, duration_s: 10}
    - {type: twist, speed_m_s: 0.3, omega_deg_s: 17.19, duration_s: 10}
    - {type: line, speed_m_s: 0.3, duration_s: 10}
    - {type: twist, speed_m_s: 0.3, omega_deg_s: -17.19, duration_s: 10}
    - {type: line, speed_m_s: 0.3, duration_s: 10}
formation: {shape: diamond, ids: [1, 2, 3, 4], spacing_m: 1.0}
initial:
  in_formation: {offset_m: 0.2}
avoidance: {enabled: true}   # chains and stops: without it the predictive controllers touch (docs/simulator.md)
