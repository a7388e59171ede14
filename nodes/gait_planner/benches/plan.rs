//! Benchmarks of gait planning.
fn main() {}
