//! Ground-domain telemetry for the page: ROS messages turned into the small JSON the page draws (pure functions,
//! tested), a throttle for the 200 Hz joint states, and the hub that fans messages out to every open page and
//! keeps the latest of each kind for pages that open later.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use rcp_common::estimate::{confidence_from_sigma, sigma_from_covariance};
use rcp_common::Scenario;
use rcp_msgs::nav_msgs::Odometry;
use rcp_msgs::rcp::{LinkState, ObjectDetections};
use rcp_msgs::sensor_msgs::JointState;
use serde_json::{json, Value};
use tokio::sync::broadcast;

/// Topics the HMI reads on the ground domain, named once.
pub mod topics {
    pub const CAMERA: &str = "/camera/image/compressed";
    pub const DETECTIONS: &str = "/detections";
    pub const ODOM: &str = "/odom";
    pub const JOINT_STATES: &str = "/joint_states";
    pub const LINK_STATE: &str = "/link_state";
}

/// Joint states reach the page at most this often (the page draws them, it does not control with them).
pub const JOINTS_PERIOD: Duration = Duration::from_millis(100);
/// Messages waiting for one page; a page that falls further behind skips to the newest.
pub const FANOUT_DEPTH: usize = 64;

/// One message for the pages.
#[derive(Debug, Clone)]
pub enum Telemetry {
    Json(Arc<str>),
    /// A binary camera frame (see [`crate::protocol::encode_frame`]).
    Frame(Arc<[u8]>),
}

/// Fan-out to every page, with the latest message of each kind kept for newcomers.
#[derive(Debug)]
pub struct Hub {
    tx: broadcast::Sender<Telemetry>,
    latest: Mutex<BTreeMap<&'static str, Telemetry>>,
}

impl Default for Hub {
    fn default() -> Self {
        Self::new()
    }
}

impl Hub {
    pub fn new() -> Self {
        Self { tx: broadcast::channel(FANOUT_DEPTH).0, latest: Mutex::new(BTreeMap::new()) }
    }

    pub fn publish(&self, kind: &'static str, t: Telemetry) {
        if let Ok(mut l) = self.latest.lock() {
            l.insert(kind, t.clone());
        }
        // No page open is no error.
        let _ = self.tx.send(t);
    }

    pub fn publish_json(&self, kind: &'static str, v: &Value) {
        self.publish(kind, Telemetry::Json(Arc::from(v.to_string())));
    }

    /// The latest of each kind, then everything new.
    pub fn subscribe(&self) -> (Vec<Telemetry>, broadcast::Receiver<Telemetry>) {
        let rx = self.tx.subscribe();
        let latest = self.latest.lock().map(|l| l.values().cloned().collect()).unwrap_or_default();
        (latest, rx)
    }
}

/// Lets one message through per period.
#[derive(Debug, Clone)]
pub struct Throttle {
    period: Duration,
    last: Option<Instant>,
}

impl Throttle {
    pub fn new(period: Duration) -> Self {
        Self { period, last: None }
    }

    pub fn admit(&mut self, now: Instant) -> bool {
        match self.last {
            Some(t) if now.duration_since(t) < self.period => false,
            _ => {
                self.last = Some(now);
                true
            }
        }
    }
}

pub fn stamp_ns(t: &rcp_msgs::builtin_interfaces::Time) -> i64 {
    i64::from(t.sec) * 1_000_000_000 + i64::from(t.nanosec)
}

pub fn detections_json(d: &ObjectDetections) -> Value {
    let items: Vec<Value> = d
        .detections
        .iter()
        .map(|o| {
            json!({
                "id": o.object_id, "visible": o.visible, "x": o.position.x, "y": o.position.y,
                "distance_m": o.distance_m, "bearing_rad": o.bearing_rad,
                "bbox": [o.bbox_x, o.bbox_y, o.bbox_width, o.bbox_height],
            })
        })
        .collect();
    json!({ "type": "detections", "stamp_ns": stamp_ns(&d.header.stamp), "items": items })
}

pub fn odom_json(o: &Odometry) -> Value {
    let q = &o.pose.pose.orientation;
    let yaw = (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z));
    let sigma = sigma_from_covariance(&o.pose.covariance);
    json!({
        "type": "odom", "stamp_ns": stamp_ns(&o.header.stamp),
        "x": o.pose.pose.position.x, "y": o.pose.pose.position.y, "yaw": yaw,
        "sigma_m": sigma, "confidence": confidence_from_sigma(sigma),
    })
}

pub fn joints_json(j: &JointState) -> Value {
    json!({ "type": "joints", "stamp_ns": stamp_ns(&j.header.stamp), "names": j.name, "positions": j.position })
}

pub fn link_state_json(l: &LinkState) -> Value {
    json!({
        "type": "link_state", "stamp_ns": stamp_ns(&l.header.stamp), "up": l.up,
        "uplink_delay_s": l.uplink_delay_s, "downlink_delay_s": l.downlink_delay_s,
        "queued": l.queued, "dropped": l.dropped,
    })
}

/// The corridor and the objects' starting places, for the map.
pub fn scenario_json(s: &Scenario) -> Value {
    let c = &s.world.corridor;
    let objects: Vec<Value> = s
        .world
        .objects
        .iter()
        .map(|o| {
            json!({
                "id": o.id, "kind": o.kind, "x": o.position_m[0], "y": o.position_m[1],
                "size_m": o.size_m, "colour_rgb": o.colour_rgb,
            })
        })
        .collect();
    json!({
        "type": "scenario", "name": s.name, "description": s.description,
        "corridor": { "x_min_m": c.x_min_m, "x_max_m": c.x_max_m, "y_min_m": c.y_min_m, "y_max_m": c.y_max_m },
        "start": { "x_m": s.world.start.x_m, "y_m": s.world.start.y_m, "yaw_rad": s.world.start.yaw_rad },
        "objects": objects,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rcp_msgs::rcp::ObjectDetection;

    #[test]
    fn messages_become_the_page_json() {
        let mut d = ObjectDetections::default();
        d.header.stamp.sec = 2;
        d.header.stamp.nanosec = 5;
        d.detections.push(ObjectDetection { object_id: "antenna".into(), visible: true, bbox_x: 10, bbox_y: 20, bbox_width: 30, bbox_height: 40, ..Default::default() });
        let v = detections_json(&d);
        assert_eq!(v["stamp_ns"], 2_000_000_005i64);
        assert_eq!(v["items"][0]["id"], "antenna");
        assert_eq!(v["items"][0]["bbox"], json!([10, 20, 30, 40]));

        let mut o = Odometry::default();
        o.pose.pose.position.x = 1.5;
        // A quarter turn left.
        o.pose.pose.orientation.z = std::f64::consts::FRAC_1_SQRT_2;
        o.pose.pose.orientation.w = std::f64::consts::FRAC_1_SQRT_2;
        o.pose.covariance = rcp_common::estimate::covariance_from_sigma(0.2, 0.1);
        let v = odom_json(&o);
        assert!((v["yaw"].as_f64().expect("yaw") - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        assert!((v["sigma_m"].as_f64().expect("sigma") - 0.2).abs() < 1e-9, "{v}");
        assert_eq!(v["x"], 1.5);

        let s = scenario_json(&Scenario::lunar().expect("scenario"));
        assert_eq!(s["objects"][0]["id"], "antenna");
        assert_eq!(s["objects"][0]["kind"], "graspable");
        assert_eq!(s["corridor"]["x_max_m"], 4.0);
    }

    #[test]
    fn throttle_and_hub_keep_the_latest() {
        let t0 = Instant::now();
        let mut th = Throttle::new(Duration::from_millis(100));
        assert!(th.admit(t0));
        assert!(!th.admit(t0 + Duration::from_millis(50)));
        assert!(th.admit(t0 + Duration::from_millis(100)));

        let hub = Hub::new();
        hub.publish_json("odom", &json!({"x": 1}));
        hub.publish_json("odom", &json!({"x": 2}));
        hub.publish_json("link_state", &json!({"up": true}));
        let (latest, mut rx) = hub.subscribe();
        let texts: Vec<String> = latest.iter().map(|t| if let Telemetry::Json(s) = t { s.to_string() } else { String::new() }).collect();
        assert_eq!(texts, vec![r#"{"up":true}"#, r#"{"x":2}"#]);
        hub.publish_json("odom", &json!({"x": 3}));
        assert!(matches!(rx.try_recv(), Ok(Telemetry::Json(s)) if &*s == r#"{"x":3}"#));
    }
}
