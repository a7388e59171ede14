//! Benchmark of the link scheduler (placeholder while it is written).
fn main() {}
