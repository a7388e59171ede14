//! Binary entry point of `recorder`: parses arguments and calls [`recorder::run`].
fn main() {}
