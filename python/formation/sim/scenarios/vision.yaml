name: vision
description: Exp. 1 with vision in the loop - the follower's three cameras are rendered each period and read by the real mark detector (slow, about 0.4 s per period).
duration_s: 15
leader:
  id: 1
  path:
    - {type: line, speed_m_s: 0.3, duration_s: 15}
formation:
  - {follower: 2, leader: 1, l_m: 0.8, phi_deg: 150}
initial:
  poses:
    - {id: 1, x_m: 0.0, y_m: 0.0, theta_deg: 0}
    - {id: 2, x_m: -1.0, y_m: 0.9, theta_deg: 0}
sensor:
  model: vision            # render each camera, run formation_cpp.MarkDetector on it
  cameras:                 # mounts; each sees 62 deg, overlapping by 17 deg (a mark at 0.8 m spans 14)
    - {x_m: 0.1, y_m: 0.0, yaw_deg: 0}
    - {x_m: 0.07, y_m: 0.07, yaw_deg: 45}
    - {x_m: 0.07, y_m: -0.07, yaw_deg: -45}
