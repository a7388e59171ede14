//! Integration tests of the `rcp_bag` binary, one test binary with a module per concern.
mod actuation;
mod broken_pipe;
mod common;
