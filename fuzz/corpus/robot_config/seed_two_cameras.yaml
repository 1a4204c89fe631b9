robot: {id: 2, role: follower}
follower: {leader_id: 1, slot: {l_m: 0.8, phi_deg: 180}, mark_spec: mark.json}
cameras:
  - {source: 'frames/*.png', camera_info: camera_front.yaml, mount: {x_m: 0.1, yaw_deg: 0}}
  - {source: 'b_%04d.png', camera_info: camera_front.yaml, mount: {x_m: -0.1, yaw_deg: 180, pitch_deg: 5}}
