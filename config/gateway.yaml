# rcp_gateway's config: listen address, limits, CONNECT profiles and the RCP parameter name map.
# Read by rcp_gateway through its `gateway_config` ROS parameter (config/params.yaml) or `--gateway-config FILE`;
# `rcp_gateway --print-default-config` prints the config in use. Every key is optional (the built-in defaults
# are exactly this file); an unknown key is an error. Field meanings: docs/rcp-protocol.md, "Limits".
listen: 127.0.0.1:4747          # `--listen ADDR` overrides it (tests use a free port)
max_sessions: 64                # at most half of them unauthenticated (one more closes the oldest of those), a quarter
                                # of profiles without a secret: a quarter is always left to an operator with the secret
auth_timeout_s: 10.0            # no CONNECT within this: KO RCP NOT_CONNECTED, then closed
max_bad_secrets: 3              # BAD_SECRET answers before the session is closed
bad_secret_delay_s: 1.0         # then each CONNECT with a secret from that peer address waits this, doubling,
bad_secret_max_delay_s: 30.0    # up to this (logged at WARN with the peer address)
max_inflight: 16                # commands of one session waiting on the robot; one more: KO ... BUSY
line_rate_hz: 200.0             # lines/s one session may send; beyond it (after line_burst) the gateway reads
line_burst: 400                 # its socket later: nothing is refused or lost, STOP from others goes first
keepalive_s: 30.0               # TCP keepalive on every RCP socket
idle_timeout_s: 3600.0          # long: lines may cross a link with minutes of delay
resume_grace_s: 300.0           # a dropped session waits this long for CONNECT ... RESUME <token> (0: never)
resume_buffer_lines: 10000      # lines kept for it meanwhile; beyond it the oldest are dropped
max_line_bytes: 1024
output_queue_lines: 1024
write_timeout_s: 30.0
queue_capacity: 32
robot_timeout_s: 15.0           # a planner or node that does not answer in this time: KO ... UNAVAILABLE
cancel_timeout_s: 10.0
progress_interval_s: 1.0
position_query_below: 0.5       # the robot asks the controlling session for a fix below this confidence (0: never)
position_query_interval_s: 60.0 # at most once per this many seconds
strategy:
  timeout_s: 120.0
  on_timeout: take_best         # or: fail
on_failure: halt                # a queued motion that fails aborts the queue behind it; or: continue
on_link_loss: finish_current    # the ground went silent: the running motion ends, the queue waits for the link; or: hold, continue
default_subscriptions: [object, control, link, fault]
# RCP over TLS (README, "RCP over TLS"): the same protocol on a second port, served when cert and key are set (or
# with --tls-cert/--tls-key). Files are relative to this folder. Beyond loopback with the shipped secret, the
# gateway serves TLS only with client_ca.
tls:
  listen: 127.0.0.1:4749          # --tls-listen ADDR
  cert: null                      # PEM chain, the gateway's own certificate first
  key: null
  client_ca: null                 # with it: a client needs a certificate signed by this CA (refused in the handshake)
  crl: null                       # revoked client certificates (PEM); a change is read within reload_s, and a
  reload_s: 5.0                   # session whose certificate it revokes is told and closed
  handshake_timeout_s: 10.0
  profiles: {}                    # certificate subject, as `openssl x509 -noout -subject -nameopt RFC2253` prints
                                  # it -> profile: its CONNECT <profile> needs no secret
# CONNECT <profile> [<secret>]. The operator's shipped secret only guards against mistakes on loopback (the gateway
# refuses to listen beyond loopback while a profile has it): set your own here, in a file (`secret_file: PATH`,
# first line, relative to this folder, instead of `secret`), or in the environment as RCP_GATEWAY_SECRET_<PROFILE>
# (e.g. RCP_GATEWAY_SECRET_OPERATOR), which wins. `--print-default-config` prints secrets as ***.
profiles:
  observer: { secret: null, may_control: false }
  operator: { secret: hoap3, may_control: true, may_take_control: true }
# RCP name (QUERY PARAM <name>, SET <name> <value>) -> the node's real ROS 2 parameter, read and written over the
# node's parameter services (rcl_interfaces GetParameters / SetParameters). `min`/`max` are checked by the gateway
# (OUT_OF_RANGE) and lie inside the node's own range; the node may still refuse a value (BAD_VALUE with its reason,
# e.g. step_length above max_step_length_m). Types: float (ROS double), integer, bool, string.
params:
  # Gait planner (walking, turning, GOTO): /gait_planner
  approach_range: { node: /gait_planner, parameter: approach_range_m, type: float, min: 0.05, max: 2.0,
    description: "GOTO OBJECT stops this far from the object's centre, m" }
  com_height: { node: /gait_planner, parameter: com_height_m, type: float, min: 0.1, max: 0.4,
    description: "centre-of-mass height of the walking model, m" }
  double_support_ratio: { node: /gait_planner, parameter: double_support_ratio, type: float, min: 0.05, max: 0.6,
    description: "share of a step on both feet" }
  max_steps: { node: /gait_planner, parameter: max_steps, type: integer, min: 1, max: 500,
    description: "most steps one walk may ask for" }
  max_turn_per_step: { node: /gait_planner, parameter: max_turn_per_step_rad, type: float, min: 0.01, max: 0.35,
    description: "largest heading change in one step, rad" }
  step_height: { node: /gait_planner, parameter: step_height_m, type: float, min: 0.005, max: 0.08,
    description: "swing foot lift, m" }
  step_length: { node: /gait_planner, parameter: step_length_m, type: float, min: 0.005, max: 0.08,
    description: "forward length of one step, m (at most max_step_length_m)" }
  step_period: { node: /gait_planner, parameter: step_period_s, type: float, min: 0.2, max: 3.0,
    description: "duration of one step, s" }
  zmp_margin: { node: /gait_planner, parameter: zmp_margin_m, type: float, min: 0.0, max: 0.03,
    description: "ZMP distance kept from the support polygon's edge, m" }
  # Arm planner (grasp, drop, head): /arm_planner
  arm_speed: { node: /arm_planner, parameter: grasp.linear_speed_m_s, type: float, min: 0.005, max: 0.2,
    description: "speed of the hand's straight-line segments, m/s" }
  head_speed: { node: /arm_planner, parameter: head.max_speed_rad_s, type: float, min: 0.05, max: 3.0,
    description: "peak head pan/tilt speed, rad/s" }
  # Simulator: /joint_state_sim
  camera_hfov: { node: /joint_state_sim, parameter: camera_hfov_deg, type: float, min: 1.0, max: 170.0,
    description: "head camera horizontal field of view, degrees" }
  camera_range: { node: /joint_state_sim, parameter: camera_range_m, type: float, min: 0.1, max: 100.0,
    description: "farthest distance the head camera detects objects at, m" }
  odom_drift: { node: /joint_state_sim, parameter: odom_sigma_per_m, type: float, min: 0.0, max: 10.0,
    description: "growth of the position uncertainty per metre walked, m/m" }
  odom_scale_error: { node: /joint_state_sim, parameter: odom_scale_error, type: float, min: -0.5, max: 0.5,
    description: "fraction by which odometry overshoots distances" }
  # Space link relay: /delay_relay
  downlink_bandwidth: { node: /delay_relay, parameter: downlink_bandwidth_bps, type: integer, min: 0, max: 1000000000000,
    description: "robot-to-ground bandwidth, bytes/s (0: unlimited)" }
  downlink_delay: { node: /delay_relay, parameter: downlink_delay_s, type: float, min: 0.0, max: 3600.0,
    description: "robot-to-ground delay, s" }
  downlink_jitter: { node: /delay_relay, parameter: downlink_jitter_s, type: float, min: 0.0, max: 600.0,
    description: "robot-to-ground delay jitter, s" }
  downlink_loss: { node: /delay_relay, parameter: downlink_loss, type: float, min: 0.0, max: 1.0,
    description: "robot-to-ground loss probability" }
  uplink_bandwidth: { node: /delay_relay, parameter: uplink_bandwidth_bps, type: integer, min: 0, max: 1000000000000,
    description: "ground-to-robot bandwidth, bytes/s (0: unlimited)" }
  uplink_delay: { node: /delay_relay, parameter: uplink_delay_s, type: float, min: 0.0, max: 3600.0,
    description: "ground-to-robot delay, s" }
  uplink_jitter: { node: /delay_relay, parameter: uplink_jitter_s, type: float, min: 0.0, max: 600.0,
    description: "ground-to-robot delay jitter, s" }
  uplink_loss: { node: /delay_relay, parameter: uplink_loss, type: float, min: 0.0, max: 1.0,
    description: "ground-to-robot loss probability" }
