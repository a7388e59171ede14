//! Integration tests of the `rcp_bag` binary, one test binary with a module per concern.
mod broken_pipe;
mod common;
