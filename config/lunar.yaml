# The lunar scenario of the seed paper (Section II, VI): a long corridor with cliffs either side and a uniform
# grey floor; the robot walks it under teleoperation, finds the antenna, grasps it and puts it on the drop site.
# Scenario frame = odom frame: x forward along the corridor from the start, y to the left, z up; metres, radians.
name: lunar
description: HOAP-3 in the lunar corridor; fetch the antenna and place it on the drop site.
world:
  corridor:
    x_min_m: -0.5
    x_max_m: 4.0
    y_min_m: -0.6
    y_max_m: 0.6
    wall_height_m: 0.5
  start: { x_m: 0.0, y_m: 0.0, yaw_rad: 0.0 }
  objects:
    # The "satellite dish": a dish on a mast, held at the mast 0.36 m above the floor. HOAP-3's one-way elbow and
    # 60-degree wrists leave it a small grasping region in front of the chest: with the pelvis at its walking
    # height (0.265 m) this grasp point is 0.095 m above the pelvis, where both arms reach when the robot stands
    # about 0.1 m in front of it.
    - id: antenna
      kind: graspable
      position_m: [2.2, 0.10, 0.0]
      yaw_rad: 0.0
      size_m: [0.05, 0.05, 0.45]
      grasp_height_m: 0.36
      colour_rgb: [230, 230, 240]
    # Where the antenna is to be set up: a marked patch of floor.
    - id: drop_site
      kind: site
      position_m: [2.6, -0.35, 0.0]
      yaw_rad: 0.0
      size_m: [0.30, 0.30, 0.005]
      grasp_height_m: 0.0
      colour_rgb: [220, 120, 40]
launch:
  params_file: params.yaml
  record: true
  ground_domain_offset: 1
  time_scale: 1.0
  # A node that ends unasked (crash, kill, even exit 0) is restarted after a backoff that doubles from the initial
  # one up to the max; one restarted max_restarts times within restart_window_s that ends again is given up
  # (an ERROR line and NOTIFY FAULT to the operators). One silent on /rcp/heartbeat for liveness_timeout_s after
  # its first beat is killed and restarted the same way.
  restart_initial_backoff_s: 0.5
  restart_max_backoff_s: 10.0
  max_restarts: 5
  restart_window_s: 60.0
  liveness_timeout_s: 3.0
  # Nodes start one at a time, in this order, each once the one before is on the DDS graph (or after this many
  # seconds): participants that start in the same instant can miss each other's discovery. 0: all at once.
  start_wait_s: 10.0
  nodes:
    - name: joint_state_sim
    - name: gait_planner
    - name: arm_planner
    - name: rcp_gateway
    - name: delay_relay
    - name: recorder
    # The operator's web HMI, on the ground side of the link: http://127.0.0.1:8047/
    - name: rcp_hmi
