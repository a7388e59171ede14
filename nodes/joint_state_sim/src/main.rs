//! Binary entry point of `joint_state_sim`: parses arguments and calls [`joint_state_sim::run`].
fn main() {}
