//! GOTO navigation, sans-IO: from the estimated pose to a point or an object inside the corridor,
//! as a sequence of turn and walk primitives for the gait planner.
//!
//! The corridor is an axis-aligned rectangle (`x_min_m..x_max_m`, `y_min_m..y_max_m`, the cliffs
//! of the lunar scenario) plus optional wall segments inside it. Routes are straight lines: turn
//! towards the goal, walk, turn to face the target. A wall across the line of sight means the
//! target is behind it; there is no search around walls.

use serde::{Deserialize, Serialize};

use crate::footsteps::Motion;
use crate::geometry::{point_segment_distance, segment_segment_distance, wrap_angle, Pose2};
use crate::params::GaitParams;

/// A wall segment from `(x1, y1)` to `(x2, y2)`, in the scenario frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wall {
    pub x1_m: f64,
    pub y1_m: f64,
    pub x2_m: f64,
    pub y2_m: f64,
}

/// Where the robot may walk: an axis-aligned rectangle and walls inside it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Corridor {
    pub x_min_m: f64,
    pub x_max_m: f64,
    pub y_min_m: f64,
    pub y_max_m: f64,
    #[serde(default)]
    pub walls: Vec<Wall>,
}

impl Corridor {
    /// Whether `p` is inside the rectangle shrunk by `margin_m` on every side.
    pub fn contains(&self, p: [f64; 2], margin_m: f64) -> bool {
        p[0] >= self.x_min_m + margin_m
            && p[0] <= self.x_max_m - margin_m
            && p[1] >= self.y_min_m + margin_m
            && p[1] <= self.y_max_m - margin_m
    }
}

/// Something standing on the floor that the robot must not walk into.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    /// The object's id (`antenna`), which a refusal names; empty for an unnamed one.
    #[serde(default)]
    pub id: String,
    pub x_m: f64,
    pub y_m: f64,
    pub radius_m: f64,
}

/// Where to go.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GotoTarget {
    /// A floor point (`GOTO x y`): the robot ends on it, or, when an obstacle occupies it, stops
    /// short of it facing it.
    Point { x_m: f64, y_m: f64 },
    /// An object (`GOTO OBJECT(id)`): the robot stops within the approach range, facing it.
    Object { x_m: f64, y_m: f64, radius_m: f64 },
}

/// Navigation settings; each is a node parameter of the same name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NavParams {
    /// Distance from the target centre at which an approach ends.
    pub approach_range_m: f64,
    /// Closest the body centre may come to an obstacle's surface or the toe to the object:
    /// the stop distance is at least the object's radius plus this.
    pub min_standoff_m: f64,
    /// Radius around the body centre that must stay inside the corridor and off the walls
    /// (covers the feet while turning in place).
    pub clearance_m: f64,
    /// Walks and turns shorter than these are left out.
    pub position_tolerance_m: f64,
    pub heading_tolerance_rad: f64,
}

impl Default for NavParams {
    fn default() -> Self {
        Self {
            approach_range_m: 0.15,
            min_standoff_m: 0.08,
            clearance_m: 0.12,
            position_tolerance_m: 0.005,
            heading_tolerance_rad: 0.01,
        }
    }
}

impl NavParams {
    pub fn validate(&self) -> Result<(), GotoError> {
        for (name, value, min, max) in [
            ("approach_range_m", self.approach_range_m, 0.0, 2.0),
            ("min_standoff_m", self.min_standoff_m, 0.0, 0.5),
            ("clearance_m", self.clearance_m, 0.05, 0.5),
            ("position_tolerance_m", self.position_tolerance_m, 1e-4, 0.05),
            ("heading_tolerance_rad", self.heading_tolerance_rad, 1e-4, 0.2),
        ] {
            if !(value >= min && value <= max) {
                return Err(GotoError::BadParameter { name, value, min, max });
            }
        }
        Ok(())
    }
}

/// One motion of a route.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Primitive {
    Turn { angle_rad: f64 },
    Walk { steps: u32, step_length_m: f64 },
}

impl Primitive {
    /// The gait request that performs it.
    pub fn motion(&self) -> Motion {
        match *self {
            Primitive::Turn { angle_rad } => Motion::Turn { angle_rad },
            Primitive::Walk { steps, step_length_m } => Motion::Walk { steps, step_length_m },
        }
    }

    /// Body pose after performing it from `from`.
    pub fn apply(&self, from: &Pose2) -> Pose2 {
        match *self {
            Primitive::Turn { angle_rad } => from.compose(&Pose2::new(0.0, 0.0, angle_rad)),
            Primitive::Walk { steps, step_length_m } => {
                from.compose(&Pose2::new(f64::from(steps) * step_length_m, 0.0, 0.0))
            }
        }
    }
}

/// A route: primitives in order and the body pose after each.
#[derive(Debug, Clone, PartialEq)]
pub struct GotoPlan {
    pub primitives: Vec<Primitive>,
    pub poses: Vec<Pose2>,
    pub final_pose: Pose2,
}

/// Why no route is given.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GotoError {
    #[error("corridor is empty or not finite")]
    BadCorridor,
    #[error("navigation parameter {name} = {value} is outside {min}..={max}")]
    BadParameter { name: &'static str, value: f64, min: f64, max: f64 },
    #[error("start ({x_m:.3}, {y_m:.3}) is outside the corridor")]
    StartOutsideCorridor { x_m: f64, y_m: f64 },
    #[error("target ({x_m:.3}, {y_m:.3}) is outside the corridor")]
    TargetOutsideCorridor { x_m: f64, y_m: f64 },
    #[error("target ({x_m:.3}, {y_m:.3}) is behind wall {wall}")]
    TargetBehindWall { x_m: f64, y_m: f64, wall: usize },
    #[error("stop point ({x_m:.3}, {y_m:.3}) is within {clearance_m} m of the corridor edge")]
    GoalTooNearEdge { x_m: f64, y_m: f64, clearance_m: f64 },
    #[error("route passes within {distance_m:.3} m of wall {wall}, closer than the clearance")]
    WallTooClose { wall: usize, distance_m: f64 },
    #[error("route passes within {distance_m:.3} m of {obstacle}, closer than the clearance of {clearance_m} m")]
    ObstacleInTheWay { obstacle: String, distance_m: f64, clearance_m: f64 },
    #[error("route leaves the corridor")]
    LeavesCorridor,
}

fn corridor_ok(c: &Corridor) -> bool {
    [c.x_min_m, c.x_max_m, c.y_min_m, c.y_max_m].iter().all(|v| v.is_finite())
        && c.x_min_m < c.x_max_m
        && c.y_min_m < c.y_max_m
}

/// Check that the body centre moving straight from `a` to `b` (or turning at `a` when they are
/// equal) keeps `clearance_m` from the corridor edges, the walls and the obstacles (`skip` is
/// the target's own index, if it is one of them).
pub fn check_segment(
    a: [f64; 2],
    b: [f64; 2],
    corridor: &Corridor,
    obstacles: &[Obstacle],
    skip: Option<usize>,
    nav: &NavParams,
) -> Result<(), GotoError> {
    // The rectangle is convex: both ends inside means the whole segment is.
    if !corridor.contains(a, nav.clearance_m) || !corridor.contains(b, nav.clearance_m) {
        return Err(GotoError::LeavesCorridor);
    }
    for (i, w) in corridor.walls.iter().enumerate() {
        let d = segment_segment_distance(a, b, [w.x1_m, w.y1_m], [w.x2_m, w.y2_m]);
        if d < nav.clearance_m {
            return Err(GotoError::WallTooClose { wall: i, distance_m: d });
        }
    }
    for (i, o) in obstacles.iter().enumerate() {
        if Some(i) == skip {
            continue;
        }
        let d = point_segment_distance([o.x_m, o.y_m], a, b) - o.radius_m;
        if d < nav.clearance_m {
            let obstacle = if o.id.is_empty() { format!("obstacle {i}") } else { format!("OBJECT({})", o.id) };
            return Err(GotoError::ObstacleInTheWay { obstacle, distance_m: d, clearance_m: nav.clearance_m });
        }
    }
    Ok(())
}

/// Check a primitive from the body pose `from` against the corridor; returns the pose after it.
/// The node uses this for plain walks and turns too, so that no motion leaves the corridor.
pub fn check_primitive(
    from: &Pose2,
    primitive: &Primitive,
    corridor: &Corridor,
    obstacles: &[Obstacle],
    nav: &NavParams,
) -> Result<Pose2, GotoError> {
    if !corridor_ok(corridor) {
        return Err(GotoError::BadCorridor);
    }
    let to = primitive.apply(from);
    check_segment([from.x_m, from.y_m], [to.x_m, to.y_m], corridor, obstacles, None, nav)?;
    Ok(to)
}

/// Route from `start` to `target`.
pub fn plan_goto(
    start: &Pose2,
    target: &GotoTarget,
    corridor: &Corridor,
    obstacles: &[Obstacle],
    nav: &NavParams,
    gait: &GaitParams,
) -> Result<GotoPlan, GotoError> {
    nav.validate()?;
    if !corridor_ok(corridor) {
        return Err(GotoError::BadCorridor);
    }
    let here = [start.x_m, start.y_m];
    if !corridor.contains(here, 0.0) {
        return Err(GotoError::StartOutsideCorridor { x_m: start.x_m, y_m: start.y_m });
    }
    let (tx, ty) = match *target {
        GotoTarget::Point { x_m, y_m } | GotoTarget::Object { x_m, y_m, .. } => (x_m, y_m),
    };
    if !corridor.contains([tx, ty], 0.0) {
        return Err(GotoError::TargetOutsideCorridor { x_m: tx, y_m: ty });
    }
    for (i, w) in corridor.walls.iter().enumerate() {
        if segment_segment_distance(here, [tx, ty], [w.x1_m, w.y1_m], [w.x2_m, w.y2_m]) == 0.0 {
            return Err(GotoError::TargetBehindWall { x_m: tx, y_m: ty, wall: i });
        }
    }

    // What occupies the target: the object itself, or an obstacle standing on the point.
    let occupant = match *target {
        // The object may also be in the obstacle list: it is approached, not avoided.
        GotoTarget::Object { radius_m, .. } => {
            let same = obstacles.iter().position(|o| (o.x_m - tx).hypot(o.y_m - ty) <= o.radius_m.max(radius_m));
            Some((same, radius_m))
        }
        GotoTarget::Point { .. } => obstacles
            .iter()
            .enumerate()
            .find(|(_, o)| (o.x_m - tx).hypot(o.y_m - ty) < o.radius_m + nav.clearance_m)
            .map(|(i, o)| (Some(i), o.radius_m + (o.x_m - tx).hypot(o.y_m - ty))),
    };
    let dx = tx - start.x_m;
    let dy = ty - start.y_m;
    let distance = dx.hypot(dy);
    let stop = occupant.map_or(0.0, |(_, r)| nav.approach_range_m.max(r + nav.min_standoff_m));
    let travel = (distance - stop).max(0.0);
    let heading = if distance > nav.position_tolerance_m { dy.atan2(dx) } else { start.yaw_rad };

    let mut primitives = Vec::new();
    let mut poses = Vec::new();
    let mut pose = *start;
    let mut push = |p: Primitive, pose: &mut Pose2| {
        *pose = p.apply(pose);
        primitives.push(p);
        poses.push(*pose);
    };
    if travel > nav.position_tolerance_m {
        let turn = wrap_angle(heading - pose.yaw_rad);
        if turn.abs() > nav.heading_tolerance_rad {
            push(Primitive::Turn { angle_rad: turn }, &mut pose);
        }
        let steps_total = (travel / gait.step_length_m - 1e-9).ceil().max(1.0) as u32;
        let length = travel / f64::from(steps_total);
        let mut left = steps_total;
        while left > 0 {
            let n = left.min(gait.max_steps);
            push(Primitive::Walk { steps: n, step_length_m: length }, &mut pose);
            left -= n;
        }
    }
    if occupant.is_some() {
        let face = wrap_angle((ty - pose.y_m).atan2(tx - pose.x_m) - pose.yaw_rad);
        if face.abs() > nav.heading_tolerance_rad {
            push(Primitive::Turn { angle_rad: face }, &mut pose);
        }
    }
    let goal = [pose.x_m, pose.y_m];
    if !corridor.contains(goal, nav.clearance_m) {
        return Err(GotoError::GoalTooNearEdge { x_m: goal[0], y_m: goal[1], clearance_m: nav.clearance_m });
    }
    let skip = occupant.and_then(|(i, _)| i);
    check_segment(here, goal, corridor, obstacles, skip, nav)?;
    Ok(GotoPlan { primitives, poses, final_pose: pose })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn corridor() -> Corridor {
        Corridor { x_min_m: -0.5, x_max_m: 10.0, y_min_m: -1.0, y_max_m: 1.0, walls: Vec::new() }
    }

    #[test]
    fn point_goal_is_reached_exactly() {
        let g = GaitParams::default();
        let plan = plan_goto(
            &Pose2::default(),
            &GotoTarget::Point { x_m: 1.0, y_m: 0.5 },
            &corridor(),
            &[],
            &NavParams::default(),
            &g,
        )
        .expect("route");
        assert!((plan.final_pose.x_m - 1.0).abs() < 1e-9 && (plan.final_pose.y_m - 0.5).abs() < 1e-9);
        assert!(matches!(plan.primitives[0], Primitive::Turn { .. }));
        for p in &plan.primitives {
            if let Primitive::Walk { step_length_m, .. } = p {
                assert!(*step_length_m <= g.step_length_m + 1e-12);
            }
        }
    }

    #[test]
    fn object_approach_stops_in_range_facing_it() {
        let nav = NavParams::default();
        let plan = plan_goto(
            &Pose2::new(0.0, 0.0, 0.3),
            &GotoTarget::Object { x_m: 2.0, y_m: -0.4, radius_m: 0.03 },
            &corridor(),
            &[],
            &nav,
            &GaitParams::default(),
        )
        .expect("route");
        let f = plan.final_pose;
        let d = (2.0 - f.x_m).hypot(-0.4 - f.y_m);
        assert!(d <= nav.approach_range_m + 1e-9 && d > 0.03, "ends {d} m away");
        let bearing = (-0.4 - f.y_m).atan2(2.0 - f.x_m);
        assert!(wrap_angle(bearing - f.yaw_rad).abs() <= nav.heading_tolerance_rad);
    }

    #[test]
    fn occupied_point_stops_short() {
        let nav = NavParams::default();
        let rock = Obstacle { id: "rock".into(), x_m: 1.5, y_m: 0.0, radius_m: 0.1 };
        let plan = plan_goto(
            &Pose2::default(),
            &GotoTarget::Point { x_m: 1.5, y_m: 0.0 },
            &corridor(),
            std::slice::from_ref(&rock),
            &nav,
            &GaitParams::default(),
        )
        .expect("route");
        let gap = 1.5 - plan.final_pose.x_m;
        assert!(gap >= rock.radius_m + nav.min_standoff_m - 1e-9, "stopped {gap} m short");
    }

    #[test]
    fn rejections_name_their_reason() {
        let nav = NavParams::default();
        let g = GaitParams::default();
        let mut c = corridor();
        let err = plan_goto(&Pose2::default(), &GotoTarget::Point { x_m: 3.0, y_m: 2.0 }, &c, &[], &nav, &g);
        assert!(matches!(err, Err(GotoError::TargetOutsideCorridor { .. })));
        c.walls.push(Wall { x1_m: 1.0, y1_m: -1.0, x2_m: 1.0, y2_m: 0.5 });
        let err = plan_goto(&Pose2::default(), &GotoTarget::Point { x_m: 3.0, y_m: 0.0 }, &c, &[], &nav, &g);
        assert!(matches!(err, Err(GotoError::TargetBehindWall { wall: 0, .. })));
        let err = plan_goto(&Pose2::default(), &GotoTarget::Point { x_m: 3.0, y_m: 0.95 }, &corridor(), &[], &nav, &g);
        assert!(matches!(err, Err(GotoError::GoalTooNearEdge { .. })));
        let rock = Obstacle { id: "rock".into(), x_m: 1.0, y_m: 0.0, radius_m: 0.1 };
        let err = plan_goto(&Pose2::default(), &GotoTarget::Point { x_m: 3.0, y_m: 0.0 }, &corridor(), &[rock], &nav, &g);
        assert!(matches!(&err, Err(GotoError::ObstacleInTheWay { obstacle, .. }) if obstacle == "OBJECT(rock)"), "{err:?}");
        let text = err.expect_err("refused").to_string();
        assert!(text.starts_with("route passes within ") && text.contains(" m of OBJECT(rock), closer than the clearance of "), "{text}");
        let err = plan_goto(&Pose2::new(0.0, 5.0, 0.0), &GotoTarget::Point { x_m: 3.0, y_m: 0.0 }, &corridor(), &[], &nav, &g);
        assert!(matches!(err, Err(GotoError::StartOutsideCorridor { .. })));
    }

    #[test]
    fn a_walk_off_the_end_of_the_corridor_is_refused() {
        let nav = NavParams::default();
        let walk = Primitive::Walk { steps: 40, step_length_m: 0.05 };
        let err = check_primitive(&Pose2::new(9.0, 0.0, 0.0), &walk, &corridor(), &[], &nav);
        assert_eq!(err, Err(GotoError::LeavesCorridor));
        assert!(check_primitive(&Pose2::new(1.0, 0.0, 0.0), &walk, &corridor(), &[], &nav).is_ok());
    }
}
