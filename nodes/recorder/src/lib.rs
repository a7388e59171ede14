//! Recorder node: records every topic of the robot domain to rosbag2-compatible MCAP, marking RCP sessions.
