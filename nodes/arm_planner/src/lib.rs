//! Arm planner: grasping-arm selection by manipulability, CLIK with quaternion error, grab, drop and head motions.
