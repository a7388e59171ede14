# What the robot's hands hold: /arm_planner publishes it on /arm_planner/held_objects whenever it changes, and
# once at start (transient local, so a node that joins later reads the current state). A planner that keeps away
# from objects leaves these out: they move with the robot.

builtin_interfaces/Time stamp
string[] object_ids
string[] hands        # one per object: left or right
