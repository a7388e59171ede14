//! Shared node plumbing: ROS 2 context and node creation, parameters from YAML, tracing, clock, shutdown.
