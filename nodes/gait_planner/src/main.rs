//! Binary entry point of `gait_planner`: parses arguments and calls [`gait_planner::run`].
fn main() {}
