# One named object as the head camera sees it (or last saw it).

string object_id
bool visible                     # in the camera's field of view now
geometry_msgs/Point position     # object position in the odom frame, as the robot estimates it
float64 distance_m               # from the robot base to the object
float64 bearing_rad              # direction of the object from the robot's heading, positive left
uint32 bbox_x                    # bounding box in the head camera image, pixels; all zero when none
uint32 bbox_y
uint32 bbox_width
uint32 bbox_height
