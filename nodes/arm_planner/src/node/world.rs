//! What the arm planner node knows of the world, sans-IO: the scenario's object models, where the robot last saw
//! each object (odom frame, from `/detections`), its own pose estimate (`/odom`), and which hand holds what.
//!
//! Frames: `/detections` gives positions in the odom frame as the robot believes them (its drifting estimate
//! composed with what the camera sees), so the inverse of the `/odom` pose turns them into `base_link`
//! coordinates, the frame the arm chains are rooted at. The drift cancels as long as the estimate did not move
//! between the sighting and the grasp, which is what makes the relative position right.
use std::collections::BTreeMap;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rcp_common::scenario::{ObjectKind, Scenario, WorldObject};
use thiserror::Error;

use crate::grasp::GraspType;
use crate::hoap3::Side;

/// Why an object cannot be used for what was asked.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ObjectError {
    /// Not an object of the scenario.
    #[error("unknown object {id:?} (known: {known:?})")]
    Unknown {
        /// Requested id.
        id: String,
        /// Ids the scenario defines.
        known: Vec<String>,
    },
    /// A site or an obstacle.
    #[error("object {id:?} is a {kind}, not something a hand can hold")]
    NotGraspable {
        /// Requested id.
        id: String,
        /// Its kind.
        kind: &'static str,
    },
    /// Never detected by the head camera.
    #[error("object {id:?} has not been seen by the head camera: look at it (MOVE HEAD, GOTO) first")]
    NotSeen {
        /// Requested id.
        id: String,
    },
    /// No `/odom` estimate yet, so detections cannot be brought into the body frame.
    #[error("no /odom pose estimate received yet")]
    NoOdometry,
}

/// The scenario's object models by id: the robot knows what an antenna looks like, not where it is.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Catalogue {
    objects: BTreeMap<String, WorldObject>,
}

impl Catalogue {
    /// The objects of `scenario`.
    #[must_use]
    pub fn from_scenario(scenario: &Scenario) -> Self {
        Self { objects: scenario.world.objects.iter().map(|o| (o.id.clone(), o.clone())).collect() }
    }

    /// The model of `id`, of any kind.
    ///
    /// # Errors
    /// [`ObjectError::Unknown`].
    pub fn model(&self, id: &str) -> Result<&WorldObject, ObjectError> {
        self.objects
            .get(id)
            .ok_or_else(|| ObjectError::Unknown { id: id.to_owned(), known: self.objects.keys().cloned().collect() })
    }

    /// The model of `id`, which must be graspable.
    ///
    /// # Errors
    /// [`ObjectError::Unknown`] or [`ObjectError::NotGraspable`].
    pub fn graspable(&self, id: &str) -> Result<&WorldObject, ObjectError> {
        let o = self.model(id)?;
        match o.kind {
            ObjectKind::Graspable => Ok(o),
            ObjectKind::Site => Err(ObjectError::NotGraspable { id: id.to_owned(), kind: "site" }),
            ObjectKind::Obstacle => Err(ObjectError::NotGraspable { id: id.to_owned(), kind: "obstacle" }),
        }
    }
}

/// Offset from the point `/detections` reports (the middle of the object's box, as the simulator's camera
/// localises it) up to the object's grasp point.
#[must_use]
pub fn detection_to_grasp_offset(model: &WorldObject) -> Vector3<f64> {
    Vector3::new(0.0, 0.0, model.grasp_height_m - model.size_m[2] / 2.0)
}

/// Where the robot believes an object is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sighting {
    /// Detected point (box middle), odom frame.
    pub position_odom: Point3<f64>,
    /// When (node clock, ns).
    pub stamp_ns: i64,
    /// Whether this came from the camera or from where the robot itself put the object down.
    pub source: SightingSource,
}

/// Origin of a [`Sighting`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SightingSource {
    /// `/detections`.
    Camera,
    /// The planned landing point of a drop.
    Placed,
}

/// The latest sighting of every object ever detected. An object out of view keeps its last position: the
/// camera cannot see the antenna once the robot stands in front of it, so the grasp uses the sighting from the
/// approach, in the odom frame, which a static object keeps.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DetectionMemory {
    seen: BTreeMap<String, Sighting>,
}

impl DetectionMemory {
    /// Records one detection.
    pub fn detected(&mut self, id: &str, position_odom: Point3<f64>, stamp_ns: i64) {
        if !position_odom.coords.iter().all(|v| v.is_finite()) {
            return;
        }
        self.seen
            .insert(id.to_owned(), Sighting { position_odom, stamp_ns, source: SightingSource::Camera });
    }

    /// Records where a drop left the object (until the camera sees it again).
    pub fn placed(&mut self, id: &str, position_odom: Point3<f64>, stamp_ns: i64) {
        self.seen
            .insert(id.to_owned(), Sighting { position_odom, stamp_ns, source: SightingSource::Placed });
    }

    /// The latest sighting of `id`.
    #[must_use]
    pub fn get(&self, id: &str) -> Option<&Sighting> {
        self.seen.get(id)
    }
}

/// A `geometry_msgs/Pose`-like pose (position, quaternion x y z w) as an isometry; a zero quaternion, as some
/// tools send, counts as the identity.
#[must_use]
pub fn isometry(position: [f64; 3], quaternion_xyzw: [f64; 4]) -> Isometry3<f64> {
    let [x, y, z, w] = quaternion_xyzw;
    let norm = (x * x + y * y + z * z + w * w).sqrt();
    let rotation = if norm > 1e-9 && norm.is_finite() {
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z))
    } else {
        UnitQuaternion::identity()
    };
    Isometry3::from_parts(Translation3::from(Vector3::from(position)), rotation)
}

/// A point of the odom frame in `base_link`, given the `/odom` pose of `base_link`.
#[must_use]
pub fn odom_to_base(odom_pose: &Isometry3<f64>, p_odom: &Point3<f64>) -> Point3<f64> {
    odom_pose.inverse_transform_point(p_odom)
}

/// A point of `base_link` in the odom frame.
#[must_use]
pub fn base_to_odom(odom_pose: &Isometry3<f64>, p_base: &Point3<f64>) -> Point3<f64> {
    odom_pose.transform_point(p_base)
}

/// The grasp point of `model` in `base_link`, from its latest sighting and the current `/odom` pose.
///
/// # Errors
/// [`ObjectError::NotSeen`] or [`ObjectError::NoOdometry`].
pub fn grasp_point_base(
    memory: &DetectionMemory,
    model: &WorldObject,
    odom_pose: Option<&Isometry3<f64>>,
) -> Result<(Point3<f64>, Sighting), ObjectError> {
    let seen = memory.get(&model.id).ok_or_else(|| ObjectError::NotSeen { id: model.id.clone() })?;
    let odom = odom_pose.ok_or(ObjectError::NoOdometry)?;
    let grasp_odom = seen.position_odom + detection_to_grasp_offset(model);
    Ok((odom_to_base(odom, &grasp_odom), *seen))
}

/// An object in a hand.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldObject {
    /// Object id.
    pub object_id: String,
    /// The hand.
    pub side: Side,
    /// How it was grasped (the drop approaches the same way).
    pub grasp: GraspType,
    /// Strategy name used for the grasp.
    pub strategy: String,
    /// The object's base pose (floor contact centre, z up) in the tool frame, as the grasp plan left it.
    pub base_in_tool: Isometry3<f64>,
    /// Grasp point in `base_link` at the moment of contact (a place this arm is known to reach).
    pub contact_base: Point3<f64>,
}

/// Why a change to what is held is refused.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum HoldError {
    /// The object is already in a hand.
    #[error("object {id:?} is already held in the {side} hand")]
    AlreadyHeld {
        /// Object.
        id: String,
        /// Hand holding it.
        side: &'static str,
    },
    /// The hand is busy with something else.
    #[error("the {side} hand already holds {other:?}")]
    HandFull {
        /// Hand.
        side: &'static str,
        /// What it holds.
        other: String,
    },
    /// A drop of something no hand holds.
    #[error("object {id:?} is not held{}", held_list(.held))]
    NotHeld {
        /// Object asked for.
        id: String,
        /// What the hands do hold.
        held: Vec<String>,
    },
}

fn held_list(held: &[String]) -> String {
    if held.is_empty() {
        " (both hands are empty)".to_owned()
    } else {
        format!(" (held: {})", held.join(", "))
    }
}

/// What each hand holds.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Holdings {
    left: Option<HeldObject>,
    right: Option<HeldObject>,
}

impl Holdings {
    fn slot(&self, side: Side) -> &Option<HeldObject> {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }

    fn slot_mut(&mut self, side: Side) -> &mut Option<HeldObject> {
        match side {
            Side::Left => &mut self.left,
            Side::Right => &mut self.right,
        }
    }

    /// What `side` holds.
    #[must_use]
    pub fn in_hand(&self, side: Side) -> Option<&HeldObject> {
        self.slot(side).as_ref()
    }

    /// The hand holding `id`.
    #[must_use]
    pub fn holding(&self, id: &str) -> Option<&HeldObject> {
        Side::BOTH.iter().filter_map(|&s| self.in_hand(s)).find(|h| h.object_id == id)
    }

    /// Ids held, left hand first.
    #[must_use]
    pub fn held_ids(&self) -> Vec<String> {
        Side::BOTH.iter().filter_map(|&s| self.in_hand(s)).map(|h| h.object_id.clone()).collect()
    }

    /// Whether a grab of `id` may start at all (not already held); which hands are free is the caller's filter.
    ///
    /// # Errors
    /// [`HoldError::AlreadyHeld`].
    pub fn check_grab(&self, id: &str) -> Result<(), HoldError> {
        match self.holding(id) {
            Some(h) => Err(HoldError::AlreadyHeld { id: id.to_owned(), side: h.side.as_str() }),
            None => Ok(()),
        }
    }

    /// Why `side` cannot take a new object, if it cannot.
    #[must_use]
    pub fn hand_busy(&self, side: Side) -> Option<HoldError> {
        self.in_hand(side).map(|h| HoldError::HandFull { side: side.as_str(), other: h.object_id.clone() })
    }

    /// Records a completed grasp.
    ///
    /// # Errors
    /// [`HoldError::AlreadyHeld`] or [`HoldError::HandFull`]; nothing changes then.
    pub fn grasped(&mut self, held: HeldObject) -> Result<(), HoldError> {
        self.check_grab(&held.object_id)?;
        if let Some(e) = self.hand_busy(held.side) {
            return Err(e);
        }
        let side = held.side;
        *self.slot_mut(side) = Some(held);
        Ok(())
    }

    /// The held object a drop of `id` is about.
    ///
    /// # Errors
    /// [`HoldError::NotHeld`].
    pub fn for_drop(&self, id: &str) -> Result<&HeldObject, HoldError> {
        self.holding(id).ok_or_else(|| HoldError::NotHeld { id: id.to_owned(), held: self.held_ids() })
    }

    /// Records a release; returns what was held.
    pub fn released(&mut self, id: &str) -> Option<HeldObject> {
        let side = self.holding(id)?.side;
        self.slot_mut(side).take()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn antenna() -> WorldObject {
        WorldObject {
            id: "antenna".into(),
            kind: ObjectKind::Graspable,
            position_m: [2.2, 0.1, 0.0],
            yaw_rad: 0.0,
            size_m: [0.05, 0.05, 0.45],
            grasp_height_m: 0.36,
            colour_rgb: [0, 0, 0],
        }
    }

    fn held(id: &str, side: Side) -> HeldObject {
        HeldObject {
            object_id: id.into(),
            side,
            grasp: GraspType::Side,
            strategy: format!("{}_arm", side.as_str()),
            base_in_tool: Isometry3::identity(),
            contact_base: Point3::origin(),
        }
    }

    #[test]
    fn odom_detection_becomes_the_body_relative_grasp_point() {
        // The robot believes it stands at (2.0, 0.1) facing +y (yaw 90 degrees), pelvis 0.265 m up; it saw the
        // antenna's middle at (1.9, 0.3, 0.225) in odom: 0.2 m ahead and 0.1 m to its right.
        let odom = isometry([2.0, 0.1, 0.265], [0.0, 0.0, (std::f64::consts::FRAC_PI_4).sin(), std::f64::consts::FRAC_PI_4.cos()]);
        let mut memory = DetectionMemory::default();
        memory.detected("antenna", Point3::new(1.9, 0.3, 0.225), 7);
        let (p, seen) = grasp_point_base(&memory, &antenna(), Some(&odom)).expect("seen");
        assert_eq!(seen.stamp_ns, 7);
        assert!((p - Point3::new(0.2, 0.1, 0.36 - 0.265)).norm() < 1e-12, "{p}");
        // And back.
        let back = base_to_odom(&odom, &p);
        assert!((back - Point3::new(1.9, 0.3, 0.36)).norm() < 1e-12);
    }

    #[test]
    fn unseen_unknown_and_site_objects_are_refused_with_reasons() {
        let mut scenario = Scenario::lunar().expect("embedded scenario");
        scenario.world.objects.retain(|o| o.id == "antenna" || o.id == "drop_site");
        let catalogue = Catalogue::from_scenario(&scenario);
        let e = catalogue.graspable("rock").expect_err("unknown accepted");
        assert!(e.to_string().contains("antenna"), "{e}");
        assert!(matches!(catalogue.graspable("drop_site"), Err(ObjectError::NotGraspable { kind: "site", .. })));
        let model = catalogue.graspable("antenna").expect("graspable");
        let memory = DetectionMemory::default();
        let odom = Isometry3::identity();
        assert!(matches!(grasp_point_base(&memory, model, Some(&odom)), Err(ObjectError::NotSeen { .. })));
        let mut memory = DetectionMemory::default();
        memory.detected("antenna", Point3::new(1.0, 0.0, 0.2), 1);
        assert_eq!(grasp_point_base(&memory, model, None), Err(ObjectError::NoOdometry));
        // A non-finite detection is not a sighting.
        let mut memory = DetectionMemory::default();
        memory.detected("antenna", Point3::new(f64::NAN, 0.0, 0.2), 1);
        assert!(memory.get("antenna").is_none());
    }

    #[test]
    fn a_placed_object_is_remembered_where_it_was_put_until_seen_again() {
        let mut memory = DetectionMemory::default();
        memory.detected("antenna", Point3::new(1.0, 0.0, 0.2), 1);
        memory.placed("antenna", Point3::new(2.0, 0.5, 0.2), 2);
        assert_eq!(memory.get("antenna").map(|s| (s.source, s.position_odom.x)), Some((SightingSource::Placed, 2.0)));
        memory.detected("antenna", Point3::new(2.01, 0.5, 0.2), 3);
        assert_eq!(memory.get("antenna").map(|s| s.source), Some(SightingSource::Camera));
    }

    #[test]
    fn holdings_track_one_object_per_hand() {
        let mut h = Holdings::default();
        let e = h.for_drop("antenna").expect_err("drop of nothing accepted");
        assert!(e.to_string().contains("both hands are empty"), "{e}");
        h.grasped(held("antenna", Side::Left)).expect("free hand");
        assert_eq!(h.holding("antenna").map(|o| o.side), Some(Side::Left));
        assert!(matches!(h.check_grab("antenna"), Err(HoldError::AlreadyHeld { side: "left", .. })));
        assert!(matches!(h.grasped(held("rock", Side::Left)), Err(HoldError::HandFull { .. })));
        assert!(h.hand_busy(Side::Right).is_none());
        h.grasped(held("rock", Side::Right)).expect("other hand free");
        assert_eq!(h.held_ids(), vec!["antenna".to_owned(), "rock".to_owned()]);
        let e = h.for_drop("flag").expect_err("drop of unheld accepted");
        assert!(e.to_string().contains("antenna, rock"), "{e}");
        assert_eq!(h.released("antenna").map(|o| o.side), Some(Side::Left));
        assert!(h.holding("antenna").is_none());
        assert!(h.released("antenna").is_none());
        assert!(h.in_hand(Side::Right).is_some());
    }
}
