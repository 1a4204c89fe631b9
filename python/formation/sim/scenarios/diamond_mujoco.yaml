name: diamond_mujoco
description: Fig. 6 in the MuJoCo world - four robots from seeded random starts form a diamond, each seeing through eight MuJoCo cameras all around read by the real mark detector (slow; needs the mujoco extra).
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
sensor:
  model: vision            # random starts face anywhere: eight cameras 45 deg apart see all
  cameras:                 # around (62 deg each, 17 deg overlap: more than a mark's width)
    - {x_m: 0.1, y_m: 0.0, yaw_deg: 0}
    - {x_m: 0.0707, y_m: 0.0707, yaw_deg: 45}
    - {x_m: 0.0, y_m: 0.1, yaw_deg: 90}
    - {x_m: -0.0707, y_m: 0.0707, yaw_deg: 135}
    - {x_m: -0.1, y_m: 0.0, yaw_deg: 180}
    - {x_m: -0.0707, y_m: -0.0707, yaw_deg: -135}
    - {x_m: 0.0, y_m: -0.1, yaw_deg: -90}
    - {x_m: 0.0707, y_m: -0.0707, yaw_deg: -45}
world: mujoco
