//! Binary entry point of `rcp_bag`: parses arguments and calls [`rcp_bag::run`].
fn main() {}
