//! The latest robot data as QUERY SENSOR and QUERY POSITION see it: pure conversions from `/joint_states`,
//! `/odom`, `/detections`, `/joint_trajectory_status` and `/link_state` to labels and one-line values.
//!
//! Labels (in this order, which QUERY SENSOR lists):
//! - `odom`: `<x_m> <y_m> <yaw_deg> <sigma_m>`, the robot's own estimate and its position uncertainty;
//! - `imu`: `<roll_deg> <pitch_deg> <yaw_deg> <yaw_rate_deg_s>`, the base orientation and turn rate (derived from
//!   `/odom`: the simulator has no IMU topic, and its base stays level);
//! - `velocity`: `<vx_m_s> <vy_m_s> <wz_deg_s>` in the robot frame;
//! - `detections`: `<n> [<id> ...]`, the objects in the camera's view now;
//! - `trajectory`: `<STATE> <trajectory_id> [<reason>]`, the last joint trajectory's fate;
//! - `link`: `UP|DOWN <uplink_delay_s> <downlink_delay_s> <queued> <dropped>`;
//! - `joint.<name>`: `<position_deg> <velocity_deg_s>`, one per HOAP-3 joint (the fixed names first, in the
//!   canonical order, then any other name `/joint_states` carries);
//! - `object.<id>`: `VISIBLE|LOST <x_m> <y_m> <distance_m> <bearing_deg>`, each object seen so far (last sighting).

use rcp_common::estimate::{confidence_from_sigma, covariance_from_sigma, sigma_from_confidence, sigma_from_covariance};
use rcp_msgs::geometry_msgs::Quaternion;
use rcp_msgs::nav_msgs::Odometry;
use rcp_msgs::rcp::{LinkState, ObjectDetections, TrajectoryStatus};
use rcp_msgs::sensor_msgs::JointState;

use crate::robot::PoseEstimate;

/// The HOAP-3 joints in their canonical order (those of config/hoap3.urdf, fixed: bags and tools outside the project use them), so the labels exist and keep
/// their order before the first `/joint_states` arrives.
pub const HOAP3_JOINTS: [&str; 28] = [
    "l_hip_yaw", "l_hip_roll", "l_hip_pitch", "l_knee", "l_ankle_pitch", "l_ankle_roll",
    "r_hip_yaw", "r_hip_roll", "r_hip_pitch", "r_knee", "r_ankle_pitch", "r_ankle_roll",
    "waist_pitch",
    "l_shoulder_pitch", "l_shoulder_roll", "l_shoulder_yaw", "l_elbow", "l_wrist", "l_gripper",
    "r_shoulder_pitch", "r_shoulder_roll", "r_shoulder_yaw", "r_elbow", "r_wrist", "r_gripper",
    "head_pan", "head_tilt", "head_roll",
];

/// Labels that do not depend on the robot's joints or the scenario's objects.
pub const FIXED_LABELS: [&str; 6] = ["odom", "imu", "velocity", "detections", "trajectory", "link"];

/// Yaw deviation given to an operator's fix: the operator gives no heading, so the fix keeps the estimate's and
/// says it is known about as well as before.
pub const DEFAULT_YAW_SIGMA_RAD: f64 = 0.05;

/// One odometry sample, reduced to what the gateway reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdomSample {
    pub x_m: f64,
    pub y_m: f64,
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub yaw_rad: f64,
    /// Position standard deviation from the covariance.
    pub sigma_m: f64,
    /// Yaw standard deviation from the covariance.
    pub yaw_sigma_rad: f64,
    pub vx_m_s: f64,
    pub vy_m_s: f64,
    pub wz_rad_s: f64,
}

/// Roll, pitch, yaw (ZYX) of a quaternion; an unnormalised or zero one is treated as its normalised self or the
/// identity.
pub fn euler(q: &Quaternion) -> (f64, f64, f64) {
    let n = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
    if !n.is_finite() || n <= 1e-9 {
        return (0.0, 0.0, 0.0);
    }
    let (x, y, z, w) = (q.x / n, q.y / n, q.z / n, q.w / n);
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    (roll, pitch, yaw)
}

impl OdomSample {
    /// From a `/odom` message.
    pub fn from_msg(msg: &Odometry) -> Self {
        let p = &msg.pose.pose;
        let (roll_rad, pitch_rad, yaw_rad) = euler(&p.orientation);
        let t = &msg.twist.twist;
        OdomSample {
            x_m: p.position.x,
            y_m: p.position.y,
            roll_rad,
            pitch_rad,
            yaw_rad,
            sigma_m: sigma_from_covariance(&msg.pose.covariance),
            yaw_sigma_rad: msg.pose.covariance[35].max(0.0).sqrt(),
            vx_m_s: t.linear.x,
            vy_m_s: t.linear.y,
            wz_rad_s: t.angular.z,
        }
    }

    /// QUERY POSITION's answer: the estimate with its confidence.
    pub fn estimate(&self) -> PoseEstimate {
        PoseEstimate { x_m: self.x_m, y_m: self.y_m, confidence: confidence_from_sigma(self.sigma_m) }
    }
}

/// The covariance `/initialpose` carries for an operator's `POSITION x y confidence`.
pub fn fix_covariance(confidence: f64, yaw_sigma_rad: f64) -> [f64; 36] {
    let yaw_sigma = if yaw_sigma_rad.is_finite() && yaw_sigma_rad > 0.0 { yaw_sigma_rad } else { DEFAULT_YAW_SIGMA_RAD };
    covariance_from_sigma(sigma_from_confidence(confidence), yaw_sigma)
}

/// The last sighting of one object.
#[derive(Debug, Clone, PartialEq)]
struct Sighting {
    id: String,
    visible: bool,
    x_m: f64,
    y_m: f64,
    distance_m: f64,
    bearing_rad: f64,
}

/// A joint's latest reading.
#[derive(Debug, Clone, PartialEq)]
struct JointReading {
    name: String,
    position_rad: Option<f64>,
    velocity_rad_s: Option<f64>,
}

/// Everything QUERY SENSOR and QUERY POSITION answer from. Updated by the subscription tasks, read by the state
/// task; all methods are cheap and never block.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorState {
    odom: Option<OdomSample>,
    joints: Vec<JointReading>,
    visible: Option<Vec<String>>,
    objects: Vec<Sighting>,
    trajectory: Option<String>,
    link: Option<String>,
}

impl Default for SensorState {
    fn default() -> Self {
        let joints = HOAP3_JOINTS
            .iter()
            .map(|n| JointReading { name: (*n).to_owned(), position_rad: None, velocity_rad_s: None })
            .collect();
        SensorState { odom: None, joints, visible: None, objects: Vec::new(), trajectory: None, link: None }
    }
}

fn state_name(state: u8) -> &'static str {
    match state {
        TrajectoryStatus::ACCEPTED => "ACCEPTED",
        TrajectoryStatus::REJECTED => "REJECTED",
        TrajectoryStatus::EXECUTING => "EXECUTING",
        TrajectoryStatus::SUCCEEDED => "SUCCEEDED",
        TrajectoryStatus::PREEMPTED => "PREEMPTED",
        TrajectoryStatus::ABORTED => "ABORTED",
        _ => "UNKNOWN",
    }
}

/// Keeps a value on one line without the `;` that separates readings in the reply.
fn one_line(text: &str) -> String {
    text.chars().map(|c| if c.is_control() || c == ';' { ' ' } else { c }).collect::<String>().trim().to_owned()
}

impl SensorState {
    pub fn on_odom(&mut self, sample: OdomSample) {
        self.odom = Some(sample);
    }

    pub fn on_joint_states(&mut self, msg: &JointState) {
        for (i, name) in msg.name.iter().enumerate() {
            let position_rad = msg.position.get(i).copied();
            let velocity_rad_s = msg.velocity.get(i).copied();
            match self.joints.iter_mut().find(|j| j.name == *name) {
                Some(j) => {
                    j.position_rad = position_rad;
                    j.velocity_rad_s = velocity_rad_s;
                }
                None => self.joints.push(JointReading { name: name.clone(), position_rad, velocity_rad_s }),
            }
        }
    }

    pub fn on_detections(&mut self, msg: &ObjectDetections) {
        let mut visible = Vec::new();
        for o in &mut self.objects {
            o.visible = false;
        }
        for d in msg.detections.iter().filter(|d| d.visible && !d.object_id.is_empty()) {
            let id = one_line(&d.object_id).replace(' ', "_");
            let sighting = Sighting {
                id: id.clone(),
                visible: true,
                x_m: d.position.x,
                y_m: d.position.y,
                distance_m: d.distance_m,
                bearing_rad: d.bearing_rad,
            };
            match self.objects.iter_mut().find(|o| o.id == id) {
                Some(o) => *o = sighting,
                None => self.objects.push(sighting),
            }
            visible.push(id);
        }
        self.visible = Some(visible);
    }

    pub fn on_trajectory_status(&mut self, msg: &TrajectoryStatus) {
        let mut text = format!("{} {}", state_name(msg.state), if msg.trajectory_id.is_empty() { "-" } else { &msg.trajectory_id });
        if !msg.reason.is_empty() {
            text.push(' ');
            text.push_str(&msg.reason);
        }
        self.trajectory = Some(one_line(&text));
    }

    pub fn on_link_state(&mut self, msg: &LinkState) {
        self.link = Some(format!(
            "{} {:.3} {:.3} {} {}",
            if msg.up { "UP" } else { "DOWN" },
            msg.uplink_delay_s,
            msg.downlink_delay_s,
            msg.queued,
            msg.dropped
        ));
    }

    /// The latest pose estimate.
    pub fn pose_estimate(&self) -> Option<PoseEstimate> {
        self.odom.map(|o| o.estimate())
    }

    /// The latest odometry sample.
    pub fn odom(&self) -> Option<OdomSample> {
        self.odom
    }

    /// Every label, in the order of the module documentation.
    pub fn labels(&self) -> Vec<String> {
        let mut labels: Vec<String> = FIXED_LABELS.iter().map(|l| (*l).to_owned()).collect();
        labels.extend(self.joints.iter().map(|j| format!("joint.{}", j.name)));
        labels.extend(self.objects.iter().map(|o| format!("object.{}", o.id)));
        labels
    }

    /// One label's value, `None` for an unknown label or before its first sample.
    pub fn value(&self, label: &str) -> Option<String> {
        if let Some(name) = label.strip_prefix("joint.") {
            let j = self.joints.iter().find(|j| j.name == name)?;
            let position = j.position_rad?;
            return Some(format!("{:.2} {:.2}", position.to_degrees(), j.velocity_rad_s.unwrap_or(0.0).to_degrees()));
        }
        if let Some(id) = label.strip_prefix("object.") {
            let o = self.objects.iter().find(|o| o.id == id)?;
            return Some(format!(
                "{} {:.3} {:.3} {:.3} {:.1}",
                if o.visible { "VISIBLE" } else { "LOST" },
                o.x_m,
                o.y_m,
                o.distance_m,
                o.bearing_rad.to_degrees()
            ));
        }
        match label {
            "odom" => self.odom.map(|o| format!("{:.3} {:.3} {:.1} {:.3}", o.x_m, o.y_m, o.yaw_rad.to_degrees(), o.sigma_m)),
            "imu" => self.odom.map(|o| {
                format!(
                    "{:.1} {:.1} {:.1} {:.1}",
                    o.roll_rad.to_degrees(),
                    o.pitch_rad.to_degrees(),
                    o.yaw_rad.to_degrees(),
                    o.wz_rad_s.to_degrees()
                )
            }),
            "velocity" => self.odom.map(|o| format!("{:.3} {:.3} {:.1}", o.vx_m_s, o.vy_m_s, o.wz_rad_s.to_degrees())),
            "detections" => self.visible.as_ref().map(|v| {
                let mut text = v.len().to_string();
                for id in v {
                    text.push(' ');
                    text.push_str(id);
                }
                text
            }),
            "trajectory" => self.trajectory.clone(),
            "link" => self.link.clone(),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rcp_msgs::geometry_msgs::Point;
    use rcp_msgs::rcp::ObjectDetection;

    fn odom(x: f64, y: f64, yaw: f64, sigma: f64) -> Odometry {
        let mut m = Odometry::default();
        m.pose.pose.position.x = x;
        m.pose.pose.position.y = y;
        m.pose.pose.orientation = Quaternion::from_yaw(yaw);
        m.pose.covariance = covariance_from_sigma(sigma, 0.1);
        m.twist.twist.linear.x = 0.05;
        m.twist.twist.angular.z = 0.1;
        m
    }

    #[test]
    fn odometry_gives_the_estimate_with_a_confidence_that_falls_with_the_covariance() {
        let near = OdomSample::from_msg(&odom(1.0, -0.5, 0.3, 0.02));
        let far = OdomSample::from_msg(&odom(1.0, -0.5, 0.3, 0.5));
        assert!((near.yaw_rad - 0.3).abs() < 1e-9);
        assert!((near.sigma_m - 0.02).abs() < 1e-9);
        assert!((near.yaw_sigma_rad - 0.1).abs() < 1e-9);
        let (a, b) = (near.estimate(), far.estimate());
        assert_eq!((a.x_m, a.y_m), (1.0, -0.5));
        assert!(a.confidence > b.confidence && b.confidence > 0.0 && a.confidence <= 1.0, "{a:?} {b:?}");
        assert!((a.confidence - confidence_from_sigma(0.02)).abs() < 1e-12);
    }

    #[test]
    fn a_fix_covariance_reads_back_as_the_operators_confidence() {
        for c in [0.95, 0.5, 0.1] {
            let cov = fix_covariance(c, 0.2);
            assert!((confidence_from_sigma(sigma_from_covariance(&cov)) - c).abs() < 1e-9, "{c}");
            assert!((cov[35].sqrt() - 0.2).abs() < 1e-12);
        }
        // No heading uncertainty known: the default, never a zero that would claim a perfect heading.
        assert!((fix_covariance(0.5, 0.0)[35].sqrt() - DEFAULT_YAW_SIGMA_RAD).abs() < 1e-12);
        assert!((fix_covariance(0.5, f64::NAN)[35].sqrt() - DEFAULT_YAW_SIGMA_RAD).abs() < 1e-12);
    }

    #[test]
    fn euler_angles_of_tilted_and_degenerate_quaternions() {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        // 90 degrees about x.
        let (r, p, y) = euler(&Quaternion { x: h, y: 0.0, z: 0.0, w: h });
        assert!((r - std::f64::consts::FRAC_PI_2).abs() < 1e-9 && p.abs() < 1e-9 && y.abs() < 1e-9);
        assert_eq!(euler(&Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 0.0 }), (0.0, 0.0, 0.0));
        let (_, _, y) = euler(&Quaternion { x: 0.0, y: 0.0, z: 2.0 * h, w: 2.0 * h });
        assert!((y - std::f64::consts::FRAC_PI_2).abs() < 1e-9, "unnormalised");
    }

    #[test]
    fn labels_are_stable_before_data_and_values_appear_with_it() {
        let mut s = SensorState::default();
        let labels = s.labels();
        assert_eq!(&labels[..6], &FIXED_LABELS.map(str::to_owned));
        assert_eq!(labels[6], "joint.l_hip_yaw");
        assert_eq!(labels.len(), 6 + 28);
        assert_eq!(s.value("joint.head_pan"), None);
        assert_eq!(s.value("odom"), None);
        assert_eq!(s.value("nonsense"), None);

        s.on_joint_states(&JointState {
            name: vec!["head_pan".into(), "extra_joint".into()],
            position: vec![std::f64::consts::FRAC_PI_6, 0.0],
            velocity: vec![0.0],
            ..Default::default()
        });
        assert_eq!(s.value("joint.head_pan").as_deref(), Some("30.00 0.00"));
        assert_eq!(s.value("joint.extra_joint").as_deref(), Some("0.00 0.00"));
        assert_eq!(s.labels().last().map(String::as_str), Some("joint.extra_joint"));
        assert_eq!(s.value("joint.l_knee"), None, "a joint the message did not carry has no data");

        s.on_odom(OdomSample::from_msg(&odom(0.5, 0.25, 0.0, 0.04)));
        assert_eq!(s.value("odom").as_deref(), Some("0.500 0.250 0.0 0.040"));
        assert_eq!(s.value("velocity").as_deref(), Some("0.050 0.000 5.7"));
        assert_eq!(s.value("imu").as_deref(), Some("0.0 0.0 0.0 5.7"));
    }

    #[test]
    fn detections_keep_the_last_sighting_of_each_object() {
        let mut s = SensorState::default();
        let seen = |ids: &[&str]| ObjectDetections {
            detections: ids
                .iter()
                .map(|id| ObjectDetection {
                    object_id: (*id).into(),
                    visible: true,
                    position: Point { x: 2.2, y: 0.1, z: 0.0 },
                    distance_m: 1.5,
                    bearing_rad: 0.1,
                    ..Default::default()
                })
                .collect(),
            ..Default::default()
        };
        assert_eq!(s.value("detections"), None);
        s.on_detections(&seen(&["antenna", "drop;site"]));
        assert_eq!(s.value("detections").as_deref(), Some("2 antenna drop_site"));
        assert_eq!(s.value("object.antenna").as_deref(), Some("VISIBLE 2.200 0.100 1.500 5.7"));
        s.on_detections(&seen(&[]));
        assert_eq!(s.value("detections").as_deref(), Some("0"));
        assert_eq!(s.value("object.antenna").as_deref(), Some("LOST 2.200 0.100 1.500 5.7"));
        assert!(s.labels().contains(&"object.drop_site".to_owned()));
    }

    #[test]
    fn status_and_link_values_stay_on_one_line() {
        let mut s = SensorState::default();
        s.on_trajectory_status(&TrajectoryStatus {
            trajectory_id: "walk-7".into(),
            state: TrajectoryStatus::REJECTED,
            reason: "l_knee beyond its limit;\nstop".into(),
            ..Default::default()
        });
        assert_eq!(s.value("trajectory").as_deref(), Some("REJECTED walk-7 l_knee beyond its limit  stop"));
        s.on_link_state(&LinkState { up: true, uplink_delay_s: 1.5, downlink_delay_s: 2.0, queued: 3, dropped: 1, ..Default::default() });
        assert_eq!(s.value("link").as_deref(), Some("UP 1.500 2.000 3 1"));
    }
}
