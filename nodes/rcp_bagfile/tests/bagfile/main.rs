//! Integration tests of rcp_bagfile: write -> read round trips, splits, crash recovery, bad input.
mod common;
mod corrupt;
mod durability;
mod recover;
mod roundtrip;
mod split;
