//! Space-link relay: delayed, lossy, type-agnostic forwarding between two DDS domains, and a delayed RCP port.
//!
//! The link itself is a sans-IO model ([`link::Link`]) driven by a precise thread ([`runner`]) for
//! DDS traffic and by tokio time for the RCP port ([`rcp_port`]), so the same rules (delay, jitter,
//! loss, bandwidth, outages, order within a topic) apply to both.

pub mod config;
pub mod link;
pub mod store;

pub use config::Config;
pub use link::{Delivery, DropReason, Link, LinkParams, LinkStats, OutageWindow, Submitted, TopicId};
pub use store::{SpillConfig, StoreConfig};
