//! What the robot knows of its surroundings when it plans a route: the corridor and the named
//! objects of the scenario map, and where its head camera last saw each object.
//!
//! A real robot only knows what it has seen or been told. The camera's last detection is
//! preferred (it is in the odom frame the robot navigates in, so it carries the same drift as the
//! robot's own estimate and largely cancels it); the map position of the scenario file is the
//! fallback for an object not seen yet. An object the robot holds (the arm planner's
//! `/arm_planner/held_objects`) moves with it, and a site is a marked patch of floor: neither is an
//! obstacle to walk around (a site is still approached as a GOTO target).

use std::collections::{BTreeMap, BTreeSet};

use rcp_common::scenario::{Corridor as ScenarioCorridor, ObjectKind, Scenario};
use rcp_msgs::rcp::{HeldObjects, ObjectDetections};

use crate::goto::{Corridor, Obstacle};

/// Where a position came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// The head camera saw it (position as the robot estimates it, odom frame).
    Detection,
    /// The scenario map (the scenario frame is the odom frame at start).
    Map,
}

impl Source {
    pub fn describe(self) -> &'static str {
        match self {
            Source::Detection => "from the head camera's last detection",
            Source::Map => "from the scenario map (not seen yet)",
        }
    }
}

/// An object as the planner sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct KnownObject {
    pub id: String,
    pub x_m: f64,
    pub y_m: f64,
    /// Radius of the circle around its footprint.
    pub radius_m: f64,
    pub source: Source,
}

/// Radius for an object the camera reports that the map does not size.
pub const UNSIZED_OBJECT_RADIUS_M: f64 = 0.05;

/// The map, and the latest detection of each object.
#[derive(Debug, Clone)]
pub struct Knowledge {
    corridor: Corridor,
    /// id -> (x, y, radius) from the scenario.
    map: BTreeMap<String, (f64, f64, f64)>,
    /// id -> (x, y) of the latest detection.
    seen: BTreeMap<String, (f64, f64)>,
    held: BTreeSet<String>,
    /// Sites: floor markings, walked over.
    walkable: BTreeSet<String>,
}

/// The scenario's corridor as the route planner's: its rectangle (the cliffs); the lunar
/// scenario has no walls inside it.
pub fn corridor(c: &ScenarioCorridor) -> Corridor {
    Corridor { x_min_m: c.x_min_m, x_max_m: c.x_max_m, y_min_m: c.y_min_m, y_max_m: c.y_max_m, walls: Vec::new() }
}

impl Knowledge {
    pub fn from_scenario(scenario: &Scenario) -> Self {
        let map = scenario
            .world
            .objects
            .iter()
            .map(|o| {
                let radius = 0.5 * o.size_m[0].hypot(o.size_m[1]);
                (o.id.clone(), (o.position_m[0], o.position_m[1], radius))
            })
            .collect();
        let walkable =
            scenario.world.objects.iter().filter(|o| o.kind == ObjectKind::Site).map(|o| o.id.clone()).collect();
        Knowledge { corridor: corridor(&scenario.world.corridor), map, seen: BTreeMap::new(), held: BTreeSet::new(), walkable }
    }

    pub fn corridor(&self) -> &Corridor {
        &self.corridor
    }

    /// Remembers what one camera frame shows.
    pub fn observe(&mut self, msg: &ObjectDetections) {
        for d in &msg.detections {
            if d.visible && d.position.x.is_finite() && d.position.y.is_finite() && !d.object_id.is_empty() {
                self.seen.insert(d.object_id.clone(), (d.position.x, d.position.y));
            }
        }
    }

    pub fn object(&self, id: &str) -> Option<KnownObject> {
        let sized = self.map.get(id).map(|&(_, _, r)| r);
        if let Some(&(x, y)) = self.seen.get(id) {
            let radius_m = sized.unwrap_or(UNSIZED_OBJECT_RADIUS_M);
            return Some(KnownObject { id: id.to_owned(), x_m: x, y_m: y, radius_m, source: Source::Detection });
        }
        self.map
            .get(id)
            .map(|&(x, y, r)| KnownObject { id: id.to_owned(), x_m: x, y_m: y, radius_m: r, source: Source::Map })
    }

    /// Every object known, by id.
    pub fn objects(&self) -> Vec<KnownObject> {
        let mut ids: Vec<&String> = self.map.keys().chain(self.seen.keys()).collect();
        ids.sort();
        ids.dedup();
        ids.into_iter().filter_map(|id| self.object(id)).collect()
    }

    /// The objects a route must keep clear of: all but `target`, and none that already lies
    /// within `clearance_m` of the robot at `here` (one it stands at, or carries: it cannot be
    /// walked away from by keeping clear of it).
    /// What the hands hold now (the arm planner's latest message replaces the last).
    pub fn holding(&mut self, msg: &HeldObjects) {
        self.held = msg.object_ids.iter().cloned().collect();
    }

    pub fn obstacles(&self, target: Option<&str>, here: [f64; 2], clearance_m: f64) -> Vec<Obstacle> {
        self.objects()
            .into_iter()
            .filter(|o| Some(o.id.as_str()) != target && !self.held.contains(&o.id) && !self.walkable.contains(&o.id))
            .filter(|o| (o.x_m - here[0]).hypot(o.y_m - here[1]) - o.radius_m >= clearance_m)
            .map(|o| Obstacle { id: o.id.clone(), x_m: o.x_m, y_m: o.y_m, radius_m: o.radius_m })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rcp_msgs::geometry_msgs::Point;
    use rcp_msgs::rcp::ObjectDetection;

    fn detections(id: &str, x: f64, y: f64) -> ObjectDetections {
        ObjectDetections {
            detections: vec![ObjectDetection {
                object_id: id.into(),
                visible: true,
                position: Point { x, y, z: 0.2 },
                ..ObjectDetection::default()
            }],
            ..ObjectDetections::default()
        }
    }

    #[test]
    fn an_object_in_the_hand_is_no_obstacle_until_it_is_put_down() {
        let scenario = Scenario::lunar().expect("lunar scenario");
        let mut k = Knowledge::from_scenario(&scenario);
        let ids = |k: &Knowledge| k.obstacles(None, [0.0, 0.0], 0.1).into_iter().map(|o| o.id).collect::<Vec<_>>();
        assert!(ids(&k).contains(&"antenna".to_owned()));
        k.holding(&HeldObjects { object_ids: vec!["antenna".into()], hands: vec!["right".into()], ..Default::default() });
        assert!(!ids(&k).contains(&"antenna".to_owned()), "{:?}", ids(&k));
        k.holding(&HeldObjects::default());
        assert!(ids(&k).contains(&"antenna".to_owned()));
    }

    #[test]
    fn the_map_is_the_fallback_and_a_detection_wins() {
        let scenario = Scenario::lunar().expect("lunar scenario");
        let mut k = Knowledge::from_scenario(&scenario);
        let antenna = k.object("antenna").expect("on the map");
        assert_eq!((antenna.x_m, antenna.y_m, antenna.source), (2.2, 0.10, Source::Map));
        assert!((antenna.radius_m - 0.5 * 0.05f64.hypot(0.05)).abs() < 1e-12);
        k.observe(&detections("antenna", 2.25, 0.12));
        let seen = k.object("antenna").expect("seen");
        assert_eq!((seen.x_m, seen.y_m, seen.source), (2.25, 0.12, Source::Detection));
        assert_eq!(seen.radius_m, antenna.radius_m);
        assert!(k.object("rover").is_none());
        k.observe(&detections("rover", 1.0, 0.0));
        assert_eq!(k.object("rover").map(|o| o.radius_m), Some(UNSIZED_OBJECT_RADIUS_M));
    }

    #[test]
    fn obstacles_leave_out_the_target_the_sites_and_what_the_robot_stands_at() {
        let scenario = Scenario::lunar().expect("lunar scenario");
        let k = Knowledge::from_scenario(&scenario);
        // The drop site is a patch of floor: walked over.
        let all: Vec<String> = k.obstacles(None, [0.0, 0.0], 0.12).into_iter().map(|o| o.id).collect();
        assert_eq!(all, vec!["antenna".to_owned()]);
        assert!(k.object("drop_site").is_some(), "still a GOTO target");
        let without = k.obstacles(Some("antenna"), [0.0, 0.0], 0.12);
        assert!(without.is_empty());
        assert!(without.iter().all(|o| o.x_m != 2.2));
        // Standing 0.15 m from the antenna: it is not an obstacle of the next move.
        let near = k.obstacles(None, [2.05, 0.10], 0.12);
        assert!(near.iter().all(|o| o.x_m != 2.2));
        let c = k.corridor();
        assert_eq!((c.x_min_m, c.x_max_m, c.y_min_m, c.y_max_m), (-0.5, 4.0, -0.6, 0.6));
    }
}
