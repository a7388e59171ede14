//! DDS domain selection and context creation.
//!
//! ros2-client's `Context::new()` always joins domain 0 and ignores `ROS_DOMAIN_ID`, so every node goes
//! through [`open_context`], which honours the variable the way rclcpp and rclpy do.

use ros2_client::{Context, ContextOptions};

use crate::CommonError;

/// The highest domain id whose RTPS ports still fit in 16 bits (7400 + 250 * 232 + offsets).
pub const MAX_DOMAIN_ID: u16 = 232;

/// The robot's DDS domain: `ROS_DOMAIN_ID`, or 0 when unset or empty (the ROS 2 default).
pub fn domain_from_env() -> Result<u16, CommonError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if v.trim().is_empty() => Ok(0),
        Ok(v) => parse_domain(&v),
        Err(_) => Ok(0),
    }
}

/// Parses a domain id as ROS 2 does: a decimal integer in `0..=232`.
pub fn parse_domain(value: &str) -> Result<u16, CommonError> {
    value
        .trim()
        .parse::<u16>()
        .ok()
        .filter(|d| *d <= MAX_DOMAIN_ID)
        .ok_or_else(|| CommonError::BadDomainId { value: value.to_owned() })
}

/// A ROS 2 context on the given domain.
pub fn open_context(domain: u16) -> Result<Context, CommonError> {
    Context::with_options(ContextOptions::new().domain_id(domain))
        .map_err(|source| CommonError::Context { domain, source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domain_ids_parse_like_ros() {
        assert_eq!(parse_domain("0").ok(), Some(0));
        assert_eq!(parse_domain(" 42 ").ok(), Some(42));
        assert_eq!(parse_domain("232").ok(), Some(232));
        assert!(parse_domain("233").is_err());
        assert!(parse_domain("-1").is_err());
        assert!(parse_domain("moon").is_err());
    }
}
