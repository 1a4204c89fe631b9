name: exp1
description: Table 1 Exp. 1 - one follower at l = 0.8 m, phi = 150 deg; the leader drives straight at 0.3 m/s.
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
