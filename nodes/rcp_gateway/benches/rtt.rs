//! Round-trip benchmark of QUERY POSITION against a plain line-echo floor (filled in below).
fn main() {}
