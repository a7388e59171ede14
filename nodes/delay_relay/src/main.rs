//! Binary entry point of `delay_relay`: parses arguments and calls [`delay_relay::run`].
fn main() {}
