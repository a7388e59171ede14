//! Binary entry point of `arm_planner`: parses arguments and calls [`arm_planner::run`].
fn main() {}
