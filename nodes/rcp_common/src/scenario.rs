//! The scenario file (`config/lunar.yaml`): the world the simulator builds and the planners respect, and the
//! node set the launcher starts. Strict: unknown keys are errors, units are in the field names.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::CommonError;

/// The default scenario, embedded so every binary runs without a path.
pub const LUNAR_YAML: &str = include_str!("../../../config/lunar.yaml");

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    pub world: World,
    pub launch: Launch,
}

/// The corridor, the robot's start and the named objects.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct World {
    pub corridor: Corridor,
    pub start: Pose2,
    pub objects: Vec<WorldObject>,
}

/// An axis-aligned corridor in the scenario frame (x forward from the start, y left): walls at `y = ±half_width`
/// beyond which are cliffs, closed at both ends.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Corridor {
    pub x_min_m: f64,
    pub x_max_m: f64,
    pub y_min_m: f64,
    pub y_max_m: f64,
    pub wall_height_m: f64,
}

impl Corridor {
    /// Whether `(x, y)` is inside the corridor with `margin` to every wall.
    pub fn contains(&self, x: f64, y: f64, margin: f64) -> bool {
        x >= self.x_min_m + margin && x <= self.x_max_m - margin && y >= self.y_min_m + margin && y <= self.y_max_m - margin
    }
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct Pose2 {
    pub x_m: f64,
    pub y_m: f64,
    pub yaw_rad: f64,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ObjectKind {
    /// Something the robot can grasp and carry.
    Graspable,
    /// A place to put things (a flat top at `size_m[2]` height).
    Site,
    /// An obstacle: neither grasped nor walked through.
    Obstacle,
}

/// A named object. `position_m` is the centre of its base on the floor; `grasp_height_m` is where a hand holds it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WorldObject {
    pub id: String,
    pub kind: ObjectKind,
    pub position_m: [f64; 3],
    pub yaw_rad: f64,
    /// Bounding box (x, y, z extents).
    pub size_m: [f64; 3],
    /// Height above the floor of the grasp point (graspable objects) or the top surface (sites).
    pub grasp_height_m: f64,
    /// Colour for the camera, `[r, g, b]` in 0..=255.
    pub colour_rgb: [u8; 3],
}

/// The node set and how the launcher runs it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Launch {
    /// ROS 2 params file with every node's section, relative to the scenario file.
    pub params_file: String,
    /// Record the robot domain to `bags/`.
    pub record: bool,
    /// The ground station's DDS domain (the relay's far side) is the robot's plus this.
    pub ground_domain_offset: u16,
    /// Simulated seconds per real second; above 1 the simulator publishes `/clock` and nodes use sim time.
    pub time_scale: f64,
    pub restart_initial_backoff_s: f64,
    pub restart_max_backoff_s: f64,
    /// At launch, nodes start one at a time: the next once the one before is on the DDS graph, or after this
    /// long; 0 starts them all at once.
    #[serde(default = "default_start_wait_s")]
    pub start_wait_s: f64,
    /// A node restarted this many times within `restart_window_s` that ends again is given up.
    #[serde(default = "default_max_restarts")]
    pub max_restarts: u32,
    #[serde(default = "default_restart_window_s")]
    pub restart_window_s: f64,
    /// A node whose heartbeat stops this long is killed and restarted.
    #[serde(default = "default_liveness_timeout_s")]
    pub liveness_timeout_s: f64,
    pub nodes: Vec<LaunchNode>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LaunchNode {
    /// Binary name, which is also the ROS node name.
    pub name: String,
    /// Extra arguments.
    #[serde(default)]
    pub args: Vec<String>,
    /// Whether the launcher starts it (a node can be listed and switched off).
    #[serde(default = "yes")]
    pub enabled: bool,
}

fn yes() -> bool {
    true
}

fn default_start_wait_s() -> f64 {
    10.0
}

fn default_max_restarts() -> u32 {
    5
}

fn default_restart_window_s() -> f64 {
    60.0
}

fn default_liveness_timeout_s() -> f64 {
    3.0
}

/// The shortest `liveness_timeout_s`: five heartbeat periods, so a busy machine's scheduling hiccup is no kill.
pub const MIN_LIVENESS_TIMEOUT_S: f64 = 0.5;

impl Scenario {
    /// The embedded default scenario.
    pub fn lunar() -> Result<Self, CommonError> {
        Self::parse(LUNAR_YAML, Path::new("config/lunar.yaml"))
    }

    pub fn load(path: &Path) -> Result<Self, CommonError> {
        let text = std::fs::read_to_string(path).map_err(|source| CommonError::Read { path: path.to_owned(), source })?;
        Self::parse(&text, path)
    }

    pub fn parse(text: &str, path: &Path) -> Result<Self, CommonError> {
        let s: Scenario = serde_yaml::from_str(text)
            .map_err(|e| CommonError::Config { path: path.to_owned(), reason: e.to_string() })?;
        s.check().map_err(|reason| CommonError::Config { path: path.to_owned(), reason })?;
        Ok(s)
    }

    /// Loads `path`, or the embedded default when `None`.
    pub fn load_or_default(path: Option<&Path>) -> Result<Self, CommonError> {
        match path {
            Some(p) => Self::load(p),
            None => Self::lunar(),
        }
    }

    pub fn object(&self, id: &str) -> Option<&WorldObject> {
        self.world.objects.iter().find(|o| o.id == id)
    }

    /// The params file named by the scenario, resolved against the scenario file's folder.
    pub fn params_path(&self, scenario_path: &Path) -> PathBuf {
        scenario_path.parent().unwrap_or(Path::new(".")).join(&self.launch.params_file)
    }

    fn check(&self) -> Result<(), String> {
        let c = &self.world.corridor;
        if !(c.x_min_m < c.x_max_m && c.y_min_m < c.y_max_m) {
            return Err("world.corridor: x_min_m < x_max_m and y_min_m < y_max_m are required".into());
        }
        if !c.contains(self.world.start.x_m, self.world.start.y_m, 0.0) {
            return Err("world.start is outside the corridor".into());
        }
        let mut seen = std::collections::BTreeSet::new();
        for o in &self.world.objects {
            if o.id.is_empty() || !o.id.chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-') {
                return Err(format!("object id {:?}: use letters, digits, '_' or '-'", o.id));
            }
            if !seen.insert(o.id.as_str()) {
                return Err(format!("object id {:?} appears twice", o.id));
            }
            if !c.contains(o.position_m[0], o.position_m[1], 0.0) {
                return Err(format!("object {:?} is outside the corridor", o.id));
            }
        }
        if !(self.launch.time_scale > 0.0 && self.launch.time_scale.is_finite()) {
            return Err("launch.time_scale must be positive".into());
        }
        if !(self.launch.start_wait_s >= 0.0 && self.launch.start_wait_s <= 600.0) {
            return Err("launch.start_wait_s must be between 0 and 600".into());
        }
        let l = &self.launch;
        if l.max_restarts == 0 {
            return Err("launch.max_restarts must be at least 1".into());
        }
        if !(l.restart_window_s > 0.0 && l.restart_window_s <= 86_400.0) {
            return Err(format!("launch.restart_window_s must be above 0 and at most 86400 s, got {}", l.restart_window_s));
        }
        if !(l.liveness_timeout_s >= MIN_LIVENESS_TIMEOUT_S && l.liveness_timeout_s <= 3600.0) {
            return Err(format!(
                "launch.liveness_timeout_s must be between {MIN_LIVENESS_TIMEOUT_S} and 3600 s, got {}",
                l.liveness_timeout_s
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_lunar_scenario_parses() {
        let s = Scenario::lunar().expect("config/lunar.yaml parses");
        assert_eq!(s.name, "lunar");
        assert!(s.object("antenna").is_some());
        assert!(s.object("drop_site").is_some());
    }

    #[test]
    fn unknown_keys_and_bad_worlds_are_errors() {
        let extra = LUNAR_YAML.replacen("name: lunar", "name: lunar\ncolour: grey", 1);
        let e = Scenario::parse(&extra, Path::new("x.yaml")).expect_err("unknown key accepted");
        assert!(e.to_string().contains("x.yaml") && e.to_string().contains("colour"), "{e}");
        let dup = LUNAR_YAML.replace("id: drop_site", "id: antenna");
        assert!(Scenario::parse(&dup, Path::new("x.yaml")).expect_err("duplicate id").to_string().contains("twice"));
        let wait = LUNAR_YAML.replace("start_wait_s: 10.0", "start_wait_s: -1.0");
        assert!(Scenario::parse(&wait, Path::new("x.yaml")).expect_err("negative wait").to_string().contains("start_wait_s"));
    }

    #[test]
    fn bad_supervisor_settings_are_errors_naming_the_key() {
        for (from, to, key) in [
            ("start_wait_s: 10.0", "start_wait_s: 10.0\n  max_restarts: 0", "max_restarts"),
            ("start_wait_s: 10.0", "start_wait_s: 10.0\n  max_restarts: -1", "max_restarts"),
            ("start_wait_s: 10.0", "start_wait_s: 10.0\n  max_restarts: many", "max_restarts"),
            ("start_wait_s: 10.0", "start_wait_s: 10.0\n  restart_window_s: 0", "restart_window_s"),
            ("start_wait_s: 10.0", "start_wait_s: 10.0\n  restart_window_s: .nan", "restart_window_s"),
            ("start_wait_s: 10.0", "start_wait_s: 10.0\n  liveness_timeout_s: 0.1", "liveness_timeout_s"),
            ("start_wait_s: 10.0", "start_wait_s: 10.0\n  liveness_timeout_s: -3", "liveness_timeout_s"),
        ] {
            let text = strip_supervisor_keys(LUNAR_YAML).replacen(from, to, 1);
            let e = Scenario::parse(&text, Path::new("x.yaml")).expect_err(to);
            assert!(e.to_string().contains(key), "{to}: {e}");
        }
    }

    #[test]
    fn supervisor_settings_default_when_absent() {
        let l = Scenario::parse(&strip_supervisor_keys(LUNAR_YAML), Path::new("x.yaml")).expect("parses").launch;
        assert_eq!((l.max_restarts, l.restart_window_s, l.liveness_timeout_s), (5, 60.0, 3.0));
    }

    fn strip_supervisor_keys(text: &str) -> String {
        let keys = ["max_restarts:", "restart_window_s:", "liveness_timeout_s:"];
        text.lines().filter(|l| !keys.iter().any(|k| l.trim_start().starts_with(k))).collect::<Vec<_>>().join("\n")
    }

    #[test]
    fn start_wait_defaults_to_ten_seconds_when_absent() {
        let old = LUNAR_YAML.lines().filter(|l| !l.trim_start().starts_with("start_wait_s:")).collect::<Vec<_>>().join("\n");
        assert_eq!(Scenario::parse(&old, Path::new("x.yaml")).expect("parses").launch.start_wait_s, 10.0);
    }
}
