//! Simulated HOAP-3 in the lunar scenario: executes joint trajectories, publishes joint states, tf, odometry with drift and detections.
