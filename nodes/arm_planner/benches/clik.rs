//! CLIK solve-time benchmark (placeholder until the HOAP-3 arm binding lands).
fn main() {}
