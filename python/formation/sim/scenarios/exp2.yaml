name: exp2
description: Table 1 Exp. 2 - the Exp. 1 formation while the leader circles at 0.3 m/s and 10 deg/s.
duration_s: 40
leader:
  id: 1
  path:
    - {type: twist, speed_m_s: 0.3, omega_deg_s: 10, duration_s: 40}
formation:
  - {follower: 2, leader: 1, l_m: 0.8, phi_deg: 150}
initial:
  poses:
    - {id: 1, x_m: 0.0, y_m: 0.0, theta_deg: 0}
    - {id: 2, x_m: -1.0, y_m: 0.9, theta_deg: 0}
