name: sine
description: Leader weaves (omega = 20 deg/s sin(2 pi t / 12 s)) at 0.3 m/s with a triangle behind it.
duration_s: 48
leader:
  id: 1
  path:
    - {type: sine, speed_m_s: 0.3, omega_amp_deg_s: 20, period_s: 12, duration_s: 48}
formation: {shape: triangle, ids: [1, 2, 3], spacing_m: 0.8}
initial:
  in_formation: {offset_m: 0.2}
