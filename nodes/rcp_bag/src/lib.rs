//! rcp_bag: info, play, sessions and recover on rosbag2 MCAP bags.
