# formation-robot example: the leader (robot 1), driven by a scripted path or by cmd_vel
# from a ROS 2 teleop / Nav2 on the same DDS domain (topic /robot1/cmd_vel).
robot:
  id: 1
  role: leader
  period_s: 0.1

leader:
  source: script           # script | cmd_vel
  loop: true               # repeat the script
  script:                  # constant velocities held for a duration
    - {v: 0.3, omega: 0.0, duration_s: 10}
    - {v: 0.3, omega: 0.3, duration_s: 5}
    - {v: 0.3, omega: 0.0, duration_s: 10}
    - {v: 0.3, omega: -0.3, duration_s: 5}
  # or, instead of script, a scenario's path segments (docs/deployment.md):
  # path:
  #   - {type: line, speed_m_s: 0.3, duration_s: 10}
  #   - {type: arc, speed_m_s: 0.3, radius_m: 1.0, angle_deg: 86}

limits: {v_min: 0.0, v_max: 0.5, omega_max: 1.0, a_max: 0.4, alpha_max: 2.0}

drive:
  driver: odrive_ascii
  port: /dev/ttyACM0       # the ODrive's USB CDC port
  baud: 115200
  axes: [0, 1]             # ODrive axis of the left and right wheel
  watchdog_timeout_s: 0.5  # [s] the ODrive stops the motors if no command for this long
  wheel_radius_m: 0.0825
  wheel_separation_m: 0.36
  max_wheel_turns_s: 4.0
  direction: [1, -1]

safety:
  cmd_vel_timeout_s: 0.5   # [s] (source cmd_vel) no command this long: ramp to a stop

communication:
  domain: 0
  share_plan: true         # announce the script's next commands on /robot1/formation/plan

log:
  path: /var/log/formation/robot1.jsonl
