//! The error type of the shared node plumbing.

use std::path::PathBuf;

/// What can go wrong while bringing a node up or reading its configuration.
#[derive(Debug, thiserror::Error)]
pub enum CommonError {
    #[error("ROS_DOMAIN_ID={value:?} is not a DDS domain id (0..=232)")]
    BadDomainId { value: String },
    #[error("cannot open DDS domain {domain}: {source}")]
    Context {
        domain: u16,
        #[source]
        source: ros2_client::ros2::CreateError,
    },
    #[error("cannot create ROS 2 entity {what}: {source}")]
    Create {
        what: String,
        #[source]
        source: ros2_client::ros2::CreateError,
    },
    #[error("cannot create DDS entity {what}: {reason}")]
    Dds { what: String, reason: String },
    #[error("bad ROS 2 name {name:?}: {reason}")]
    Name { name: String, reason: String },
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {reason}")]
    Config { path: PathBuf, reason: String },
    #[error(transparent)]
    Param(#[from] crate::params::ParamError),
}
