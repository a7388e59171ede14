//! Sensors and position: `QUERY SENSOR` and `QUERY POSITION` answer at once from the robot's caches, `POSITION`
//! (the operator's fix, fused with the robot's estimate) is a round trip.

use rcp_protocol::encode::{self, Reply};
use rcp_protocol::{CommandId, KoCode};

use super::{ko_body, Action, GatewayCore, PendingOp, Refusal, RobotRequest, SessionId};
use crate::robot::{PoseEstimate, RobotError, RobotView};
use rcp_common::estimate::fuse;

impl GatewayCore {
    /// QUERY SENSOR: the labels, or the latest reading of each label asked for (case aside).
    pub(super) fn query_sensors(
        &mut self,
        session: SessionId,
        id: CommandId,
        labels: &[String],
        view: &dyn RobotView,
        out: &mut Vec<Action>,
    ) -> Result<(), Refusal> {
        let known = view.sensor_labels();
        if labels.is_empty() {
            let result = encode::sensor_list_result(known.iter().map(String::as_str));
            self.sessions.reply(out, session, Reply::completed(id, Some(result)));
            return Ok(());
        }
        let mut readings = Vec::with_capacity(labels.len());
        for label in labels {
            let Some(name) = known.iter().find(|k| k.eq_ignore_ascii_case(label)) else {
                return Err(Refusal::new(KoCode::UnknownSensor, format!("no sensor {label:?}; QUERY SENSOR lists them")));
            };
            let value = view.sensor_value(name).ok_or_else(|| Refusal::new(KoCode::NoData, format!("no sample of {name} yet")))?;
            readings.push((name.clone(), value));
        }
        let result = encode::sensor_values_result(readings.iter().map(|(l, v)| (l.as_str(), v.as_str())));
        self.sessions.reply(out, session, Reply::completed(id, Some(result)));
        Ok(())
    }

    /// QUERY POSITION: the robot's estimate.
    pub(super) fn query_position(
        &mut self,
        session: SessionId,
        id: CommandId,
        view: &dyn RobotView,
        out: &mut Vec<Action>,
    ) -> Result<(), Refusal> {
        let pose = view.pose_estimate().ok_or_else(|| Refusal::new(KoCode::NoData, "no position estimate yet"))?;
        let result = encode::position_result(pose.x_m, pose.y_m, pose.confidence);
        self.sessions.reply(out, session, Reply::completed(id, Some(result)));
        Ok(())
    }

    /// POSITION: the operator's fix is fused with the robot's own estimate by confidence (inverse variance), and
    /// the fused estimate goes to the robot; without an estimate yet, the fix as given.
    pub(super) fn fix_position(
        &mut self,
        session: SessionId,
        id: CommandId,
        fix: PoseEstimate,
        view: &dyn RobotView,
        out: &mut Vec<Action>,
    ) -> Result<(), Refusal> {
        let fused = match view.pose_estimate() {
            Some(e) => {
                let (x_m, y_m, confidence) = fuse((e.x_m, e.y_m, e.confidence), (fix.x_m, fix.y_m, fix.confidence));
                PoseEstimate { x_m, y_m, confidence }
            }
            None => fix,
        };
        self.begin_op(id, PendingOp::SetPose { session, fused })?;
        out.push(Action::Robot(RobotRequest::SetPose { id, fix: fused }));
        Ok(())
    }

    /// The robot's answer to a POSITION: `COMPLETED POSITION <x> <y> <confidence>`, the fused estimate it took.
    pub(super) fn on_pose_set(&mut self, id: CommandId, result: Result<(), RobotError>, out: &mut Vec<Action>) {
        let Some(PendingOp::SetPose { session, fused }) = self.end_op(id) else { return };
        let reply = match result {
            Ok(()) => Reply::completed(id, Some(encode::position_result(fused.x_m, fused.y_m, fused.confidence))),
            Err(e) => Reply { id, body: ko_body(&e) },
        };
        self.sessions.reply(out, session, reply);
    }
}
