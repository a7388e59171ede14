# All objects the head camera detects in one frame.

std_msgs/Header header
ObjectDetection[] detections
