name: exp1_mujoco
description: Exp. 1 in the MuJoCo world - physics for the robots, and the follower's three cameras rendered by MuJoCo and read by the real mark detector (needs the mujoco extra).
duration_s: 40
leader:
  id: 1
  path:
    - {type: line, speed_m_s: 0.3, duration_s: 40}
formation:
  - {follower: 2, leader: 1, l_m: 0.8, phi_deg: 150}
initial:
  poses:
    - {id: 1, x_m: 0.0, y_m: 0.0, theta_deg: 0}
    - {id: 2, x_m: -1.0, y_m: 0.9, theta_deg: 0}
sensor:
  model: vision            # the frames come from the MuJoCo cameras at these mounts
  cameras:                 # each sees 62 deg (VGA, f = 525 px), overlapping by 17 deg
    - {x_m: 0.1, y_m: 0.0, yaw_deg: 0}
    - {x_m: 0.07, y_m: 0.07, yaw_deg: 45}
    - {x_m: 0.07, y_m: -0.07, yaw_deg: -45}
world:
  model: mujoco            # default drive: wheels 0.0825 m, track 0.36 m, 12 kg chassis
  clutter: 10              # boxes and bins along the walls
  posters: 6
