# The space link between the robot's DDS domain and the ground's, and the delayed RCP port.
# Times in seconds; outage windows in seconds since the relay started; bandwidth in bytes per second (0: unlimited).
# When the simulation runs scaled (rcp_launch --time-scale), these are simulated seconds: see link_time.
# Every link setting can also be changed while running through the ROS 2 parameters of /delay_relay
# (uplink_delay_s, downlink_jitter_s, ...); a change applies to messages sent after it.
robot_domain_id: null        # null: ROS_DOMAIN_ID, else 0
ground_domain_id: null       # null: robot domain + ground_domain_offset
ground_domain_offset: 1
uplink:                      # ground -> robot (operator commands)
  delay_s: 1.3               # Earth-Moon, one way
  jitter_s: 0.0
  loss: 0.0
  bandwidth_bps: 0
  outages: []                # e.g. [{start_s: 600, duration_s: 300, period_s: 3600}]
  topics:                    # regular expressions matched against whole topic names
    - /joint_trajectory
    - /initialpose
downlink:                    # robot -> ground (telemetry)
  delay_s: 1.3
  jitter_s: 0.0
  loss: 0.0
  bandwidth_bps: 0
  outages: []
  topics:
    - /joint_states
    - /tf
    - /tf_static
    - /robot_description
    - /odom
    - /detections
    - /joint_trajectory_status
    - /camera/.*
    - /rcp/.*
rcp:
  enabled: true
  listen: 127.0.0.1:4748     # operators connect here
  gateway: 127.0.0.1:4747    # the gateway's own port
  connect_timeout_s: 3.0
  buffer_bytes: 1048576      # per connection and direction; a line beyond it is refused with a KO LINK line
  max_line_bytes: 4096
  apply_loss: false          # RCP is a reliable stream: loss would show as delay, not as missing lines
  max_connections: 64
  write_timeout_s: 30.0      # a peer whose socket takes no byte for this long is dropped
  idle_timeout_s: 3600.0     # no byte either way for this long: closed (the gateway's own idle timeout comes first)
rcp_tls:                     # TLS connections' bytes, delayed unread (the certificate check stays end to end)
  enabled: false             # --tls-listen ADDR turns it on
  listen: 127.0.0.1:4750
  gateway: 127.0.0.1:4749    # the gateway's TLS port
  connect_timeout_s: 3.0
  buffer_bytes: 1048576      # a chunk beyond it closes the connection: nothing can be said inside a TLS stream
  max_line_bytes: 16384      # chunk size
  apply_loss: false          # must stay false: a lost chunk breaks the TLS stream
  max_connections: 64
  write_timeout_s: 30.0
  idle_timeout_s: 3600.0
store:                       # per direction: RAM first, then disk, then drop (counted)
  memory_bytes: 67108864     # 64 MiB of payload in RAM
  max_messages: 2000000      # index entries, about 80 B of RAM each (168 MiB at most)
  spill:
    dir: null                # null: $TMPDIR/delay_relay-<uid>; mode 0700, earlier runs' segments removed at start
    max_bytes: 8589934592    # 8 GiB on disk
    segment_bytes: 67108864
qos_depth: 10
discovery_interval_s: 0.5
link_state_rate_hz: 1.0
keepalive_s: 1.0             # the ground end sends a keepalive through the uplink this often
link_timeout_s: 5.0          # nothing from the ground for this long: /link_state on the robot domain says down
rng_seed: null               # null: fresh each run
dds_enabled: true
link_time: sim               # under --use-sim-time: sim (follow /clock) or wall (wall-clock seconds at any time scale)
