# ROS 2 parameters of every node (the params-file format of `ros2 run ... --ros-args --params-file`).
# Each node's parameters are declared from its own parameter struct; a key here that the node does not know is
# an error at start-up. Every parameter can be read and set while running over the parameter services.
/**:
  ros__parameters:
    use_sim_time: false
joint_state_sim:
  ros__parameters:
    rate_hz: 200.0
gait_planner:
  ros__parameters:
    # Every gait, navigation and streaming parameter is a ROS 2 parameter (`--print-params` lists all
    # with their defaults); the ones users tune most are given here.
    step_length_m: 0.05
    step_height_m: 0.04
    step_period_s: 0.6
    double_support_ratio: 0.2
    com_height_m: 0.26
    max_turn_per_step_rad: 0.17
    max_steps: 40
    approach_range_m: 0.15
    clearance_m: 0.12
    trajectory_chunk_s: 0.0          # 0: each plan whole; > 0: chunks of about this many seconds
    status_timeout_s: 10.0           # a busy simulator takes a while to validate a 1500-point trajectory
recorder:
  ros__parameters:
    # Bags go to <output_dir>/<UTC start>/; a relative folder is taken from the checkout root (the parent of
    # the scenario file's folder). Every topic is recorded, /rosout and /parameter_events included, unless
    # excluded here (lists of names, or regexes; an empty regex matches nothing).
    output_dir: bags
    exclude_topics: []
    exclude_regex: ""
    reader_depth: 1000
    # A new file at 512 MiB or 10 minutes (0 turns either off): a crash or a bad sector costs one file.
    split_max_bytes: 536870912
    split_max_duration_s: 600.0
    # Chunks reach the OS at least every flush_interval_s (what a kill -9 can lose) and the disk at least
    # every fsync_interval_s (what a power cut can lose; 0 = after every chunk).
    flush_interval_s: 1.0
    fsync_interval_s: 1.0
    compression: zstd
rcp_gateway:
  ros__parameters:
    # Profiles, limits and the RCP parameter name map live in the gateway config; relative to this folder.
    gateway_config: gateway.yaml
    listen: ""                      # empty: the gateway config's listen (127.0.0.1:4747); --listen overrides
    detection_hold_off_s: 2.0       # an object missing this long from the camera is NOTIFY OBJECT LOST
    link_degraded_s: 5.0            # the link reads DEGRADED this long after a dropped message
    link_state_timeout_s: 3.0       # no /link_state this long (a dead or hung relay): the link reads DOWN
    heartbeat_timeout_s: 0.8        # a node silent on /rcp/heartbeat this long is lost: its motions fail at once
    watched_nodes: [/gait_planner, /arm_planner, /joint_state_sim, /delay_relay, /recorder]   # lost or back: NOTIFY FAULT
    still_velocity_rad_s: 0.05      # STOP completes once every joint is slower than this...
    still_hold_s: 0.2               # ...for this long
    transcript_queue: 65536
arm_planner:
  ros__parameters:
    # Every grasp, CLIK, head and execution parameter is a ROS 2 parameter (`arm_planner --print-params` lists
    # all with their defaults; nested ones are dotted, e.g. grasp.clik.max_iterations); the ones users tune
    # most are given here.
    grasp_types: [side]
    grasp.linear_speed_m_s: 0.05
    grasp.max_joint_speed_rad_s: 1.0
    grasp.approach_distance_m: 0.04
    grasp.lift_height_m: 0.03
    head.max_speed_rad_s: 1.0
    trajectory_lead_s: 0.1
    completion_tolerance_rad: 0.01
    completion_timeout_s: 2.0
    use_sim_truth: true
rcp_hmi:
  ros__parameters:
    # Listen address, gateway addresses, allowed origins and limits live in the HMI config; relative to this folder.
    hmi_config: hmi.yaml
