name: exp3
description: Table 1 Exp. 3 - a triangle of three, followers at phi = 150 deg (3-1) and 220 deg (3-2), l = 0.8 m, leader straight at 0.3 m/s.
duration_s: 40
leader:
  id: 1
  path:
    - {type: line, speed_m_s: 0.3, duration_s: 40}
formation:
  - {follower: 2, leader: 1, l_m: 0.8, phi_deg: 150}
  - {follower: 3, leader: 1, l_m: 0.8, phi_deg: 220}
initial:
  poses:
    - {id: 1, x_m: 0.0, y_m: 0.0, theta_deg: 0}
    - {id: 2, x_m: -1.0, y_m: 0.9, theta_deg: 0}
    - {id: 3, x_m: -1.1, y_m: -0.9, theta_deg: 0}
