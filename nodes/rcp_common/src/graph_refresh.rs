//! Re-announces the node's participant on `ros_discovery_info`, so ROS 2 peers that started first list it.
//!
//! ros2-client publishes the participant's `rmw_dds_common/ParticipantEntitiesInfo` (which nodes live in this
//! DDS participant; `ros2 node list` is built from it) once, when the node is created. The topic is transient
//! local, so a peer that joins later still gets it; but a Fast DDS peer (rclpy, rclcpp, the ros2 daemon) that was
//! running before our process started was seen to miss that one sample now and then and never list the node,
//! although it saw every topic of it. Publishing the same sample again, often at first and then slowly, repairs
//! that; readers keep only the newest sample per participant, so repeats change nothing else.

use std::time::Duration;

use ros2_client::builtin_topics::ros_discovery;
use ros2_client::entities_info::ParticipantEntitiesInfo;
use rustdds::no_key::DataWriter;
use rustdds::{CDRSerializerAdapter, QosPolicies, TopicKind};
use ros2_client::Context;

use crate::CommonError;

/// The repeat schedule: the gap before repeat `n` (0-based). Quick repeats cover peers that started just before
/// us; the slow tail covers a sample lost later.
pub fn repeat_gap(n: u32) -> Duration {
    match n {
        0..=9 => Duration::from_secs(1),
        10..=19 => Duration::from_secs(3),
        _ => Duration::from_secs(15),
    }
}

type InfoWriter = DataWriter<ParticipantEntitiesInfo, CDRSerializerAdapter<ParticipantEntitiesInfo>>;

/// Starts the repeats on the current tokio runtime; abort the task to end them.
///
/// # Errors
/// When the DDS topic or writer cannot be created.
pub fn spawn(context: &Context) -> Result<tokio::task::JoinHandle<()>, CommonError> {
    let participant = context.domain_participant();
    let create = |what: &'static str| {
        move |e: rustdds::dds::CreateError| CommonError::Dds { what: format!("ros_discovery_info {what}"), reason: e.to_string() }
    };
    let qos: QosPolicies = ros_discovery::QOS_PUB.clone();
    let topic = participant
        .create_topic(ros_discovery::TOPIC_NAME.to_string(), ros_discovery::TYPE_NAME.to_string(), &qos, TopicKind::NoKey)
        .map_err(create("topic"))?;
    let publisher = participant.create_publisher(&qos).map_err(create("publisher"))?;
    let writer: InfoWriter = publisher.create_datawriter_no_key_cdr(&topic, None).map_err(create("writer"))?;
    let context = context.clone();
    Ok(tokio::spawn(async move {
        for n in 0u32.. {
            tokio::time::sleep(repeat_gap(n)).await;
            let info = context.participant_entities_info();
            if let Err(e) = writer.write(info, None) {
                tracing::debug!(error = ?e, "ros_discovery_info repeat not written");
            }
        }
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repeats_are_quick_at_first_then_slow_and_never_stop() {
        assert_eq!(repeat_gap(0), Duration::from_secs(1));
        let first_minute: Duration = (0..20).map(repeat_gap).sum();
        assert_eq!(first_minute, Duration::from_secs(40));
        assert_eq!(repeat_gap(1000), Duration::from_secs(15));
    }
}
