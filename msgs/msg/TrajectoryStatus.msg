# What became of a joint trajectory sent to the simulator.

uint8 ACCEPTED=0
uint8 REJECTED=1
uint8 EXECUTING=2
uint8 SUCCEEDED=3
uint8 PREEMPTED=4    # replaced by a newer trajectory before it finished
uint8 ABORTED=5      # ended by the robot itself (its sender was lost), at rest where the reason says

std_msgs/Header header
string trajectory_id   # identifies the trajectory the status is about
uint8 state            # one of the constants above
string reason          # why it was rejected, preempted or aborted; empty otherwise
