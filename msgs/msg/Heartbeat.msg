# A node's sign of life. Every node of the project publishes one at a fixed rate on /rcp/heartbeat; a node
# whose beats stop has died or hangs, and the gateway and the launcher act on it within a second (the DDS
# participant lease, about a minute, is far too slow for that).

builtin_interfaces/Time stamp
string node         # fully qualified node name, e.g. /gait_planner
uint32 pid          # the process id, so a supervisor can tell which process of the node beats
string incarnation  # the DDS participant's GUID prefix in hex: new at every start of the node
float64 period_s    # the time between two beats; a watcher waits a few periods before calling the node lost
uint64 seq          # counts beats from 0 at the node's start
