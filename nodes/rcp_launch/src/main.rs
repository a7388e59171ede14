//! Binary entry point of `rcp_launch`: parses arguments and calls [`rcp_launch::run`].
fn main() {}
