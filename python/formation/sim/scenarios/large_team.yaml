name: large_team
description: A 10 x 10 grid of 100 robots (front row abreast, columns behind) follows one leader through a gentle turn.
duration_s: 40
leader:
  id: 1
  path:
    - {type: line, speed_m_s: 0.3, duration_s: 15}
    - {type: arc, speed_m_s: 0.3, radius_m: 8.0, angle_deg: 45}
    - {type: line, speed_m_s: 0.3, duration_s: 10}
formation: {shape: grid, n: 100, cols: 10, spacing_m: 1.2}
initial:
  in_formation: {offset_m: 0.15}
controller: 'refined:weight_heading=0.05:heading_own_rate=0.75'   # chains 14 deep: a stronger heading term (docs/controller.md, "Teams")
output: {gif_max_frames: 80}
