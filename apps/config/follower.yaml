# formation-robot example: a follower (robot 2) keeping a slot behind-left of robot 1.
# Angles are in degrees where the key says so (phi_deg, yaw_deg); everything else is SI.
# Validate with:  formation-robot --config follower.yaml --check
robot:
  id: 2                    # this robot's mark ID (0-255)
  # namespace: robot2      # default robot<ID>: topics rt/robot2/...
  role: follower
  period_s: 0.1            # [s] control period (the controller's delta)

follower:
  leader_id: 1             # the mark ID to follow; its topics are rt/robot1/...
  slot:
    l_m: 0.8               # [m] desired distance, centre to centre
    phi_deg: 150           # [deg] direction of this robot seen from the leader (180 = behind)
  mark_spec: mark.json     # the sidecar of `formation mark generate` (geometry of every mark)
  min_azimuth_margin: 0.05 # reads under it give the leader's position, not its heading

limits:
  v_min: 0.0               # [m/s] no reversing
  v_max: 0.6               # [m/s]
  omega_max: 1.5           # [rad/s]
  a_max: 0.5               # [m/s^2]
  alpha_max: 3.0           # [rad/s^2]

controller:
  horizon: 10              # m: periods predicted
  samples_v: 21
  samples_omega: 21
  method: refined          # refined | paper
  leads: auto              # generations of followers below: auto (1 if someone reads this
                           # robot's topics, else 0) | true (1) | false (0) | a number

avoidance:
  enabled: false           # true: keep safe_distance_m from every robot in view (docs/deployment.md)
  safe_distance_m: 0.65    # [m]

cameras:
  - name: front
    # The shipped frames (tools/make_sample_frames.py) make a dry run work without a
    # camera; on the robot name the camera: /dev/video0 (or a video file, or a pattern).
    source: sample_frames/front_%02d.jpg
    camera_info: camera_front.yaml   # ROS camera_info YAML from camera_calibration
    mount: {x_m: 0.12, y_m: 0.0, yaw_deg: 0}   # optical centre on the robot, axis direction
    width: 640
    height: 480

drive:
  driver: odrive_can       # null | odrive_ascii | odrive_can
  wheel_radius_m: 0.0825   # [m]
  wheel_separation_m: 0.36 # [m]
  max_wheel_turns_s: 4.0   # [turns/s] hard clamp before the driver
  direction: [1, -1]       # motor turns per wheel turn, left and right (mirrored motors)
  can:
    interface: slcan       # socketcan (channel can0) | slcan (channel: the adapter's port)
    channel: /dev/ttyACM0
    bitrate: 500000
  node_ids: [0, 1]         # CANSimple node ids of the left and right axes
  heartbeat_timeout_s: 0.5 # [s] no heartbeat this long, or axes not confirmed this soon after a connect: fault
  # The ODrive's own watchdog: set it with odrivetool (the app warns that it does not),
  # or on firmware 0.6 give the endpoint ids from its flat_endpoints.json so that the
  # app writes drive.watchdog_timeout_s and reads it back (docs/deployment.md, section 2):
  # watchdog_timeout_s: 0.5
  # options: {watchdog_timeout_endpoint: <id>, enable_watchdog_endpoint: <id>}
  error_exit_s: 5.0        # [s] of driver failure before exiting with code 3
  retry_initial_s: 0.2     # [s] reconnect backoff, doubling up to retry_max_s
  retry_max_s: 2.0

safety:
  leader_lost_timeout_s: 0.5  # [s] leader unseen this long: ramp to a stop
  velocity_stale_s: 2.5       # [s] leader velocity older than this: ramp to a stop

communication:
  domain: 0                # ROS_DOMAIN_ID
  # cyclone_config: cyclone.xml
  threshold_v: 0.01        # [m/s] publish own velocity when it changes more than this
  threshold_omega: 0.02    # [rad/s]
  republish_interval_s: 1.0
  lifespan_s: 2.0
  liveliness_lease_s: 1.0
  max_stamp_skew_s: 0.5    # [s] the leader's header.stamp vs this clock (keep clocks in sync)
  share_plan: true         # send own plan on /robot2/formation/plan, use the leader's (false: velocity only)
  # DDS Security (docs/security.md): files from `formation security init`.
  # security:
  #   enabled: true
  #   identity_ca: security/identity_ca.pem
  #   identity_certificate: security/identity.pem
  #   private_key: security/identity.key
  #   permissions_ca: security/permissions_ca.pem
  #   governance: security/governance.p7s
  #   permissions: security/permissions.p7s

log:
  path: /var/log/formation/robot2.jsonl   # one JSON line per period; "-" is stdout
