# State of the delayed operator-robot link.

std_msgs/Header header
bool up                    # the link carries traffic now
float64 uplink_delay_s     # operator to robot
float64 downlink_delay_s   # robot to operator
uint64 queued              # messages waiting in the link now
uint64 dropped             # messages dropped since start
