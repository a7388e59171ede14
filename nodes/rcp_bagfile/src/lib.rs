//! rosbag2-compatible MCAP bags: writer, reader, metadata.yaml, recovery of unfinished files.
