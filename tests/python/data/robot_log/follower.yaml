# The config sections that tests/python/test_record_convert.py needs, from the follower
# config of tests/python/test_robot_camera.py::test_leader_at_known_poses_then_vanishes,
# which wrote follower.jsonl (the leader at known poses, then out of view).
robot: {id: 2, role: follower, period_s: 0.1}
follower:
  leader_id: 1
  slot: {l_m: 0.8, phi_deg: 180}
cameras:
  - name: front
    mount: {x_m: 0.1, y_m: 0.05, yaw_deg: 10.0}
