//! Sensors and position: `QUERY SENSOR` and `QUERY POSITION` answer at once from the robot's caches, `POSITION`
//! (the operator's fix, fused with the robot's estimate) is a round trip, and the robot asks the controlling
//! session for a fix by itself (a robot-initiated `QUERY POSITION <x> <y> <confidence>`) while its estimate's
//! confidence is below `position_query_below`, at most once per `position_query_interval_s`.

use std::time::{Duration, Instant};

use rcp_protocol::encode::{self, Reply};
use rcp_protocol::{CommandId, KoCode};

use super::{ko_body, Action, GatewayCore, PendingOp, Refusal, RobotRequest, SessionId};
use crate::robot::{PoseEstimate, RobotError, RobotView};
use rcp_common::estimate::fuse;

/// How often the robot looks at its estimate's confidence while a session holds control.
const POSITION_CHECK: Duration = Duration::from_secs(1);

impl GatewayCore {
    /// The robot's side of the positioning dialogue: while a session holds control and the estimate's confidence
    /// is below `position_query_below`, it asks that session for a fix, at most once per
    /// `position_query_interval_s`. The question has no id (docs/rcp-protocol.md, "Positioning"): its answer is the
    /// operator's `POSITION`, numbered as every command is by its receiver. Called when [`next_deadline`] is due.
    ///
    /// [`next_deadline`]: GatewayCore::next_deadline
    pub fn check_position(&mut self, view: &dyn RobotView, now: Instant, out: &mut Vec<Action>) {
        let Some(due) = self.position_check_due else { return };
        if now < due {
            return;
        }
        let Some(controller) = self.sessions.controller() else {
            self.position_check_due = None;
            return;
        };
        self.position_check_due = Some(now + POSITION_CHECK);
        let Some(pose) = view.pose_estimate() else { return };
        if pose.confidence >= self.config.position_query_below {
            return;
        }
        let interval = Duration::from_secs_f64(self.config.position_query_interval_s.max(0.0));
        if self.position_asked.is_some_and(|asked| now < asked + interval) {
            return;
        }
        self.position_asked = Some(now);
        self.sessions.send(out, controller, None, encode::position_query(pose.x_m, pose.y_m, pose.confidence));
    }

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
