//! Binary entry point of `rcp_gateway`: parses arguments and calls [`rcp_gateway::run`].
fn main() {}
