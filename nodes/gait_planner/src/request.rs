//! Motion requests as the action servers receive them, checked and turned into route primitives
//! before anything moves: the step count, the turn angle, the corridor, the obstacles and, for a
//! GOTO, the target and its route. Sans-IO: the caller passes the robot's estimated pose and what
//! it knows of the world.

use crate::geometry::{wrap_angle, Pose2};
use crate::goto::{check_primitive, plan_goto, GotoError, GotoTarget, Primitive};
use crate::knowledge::{KnownObject, Knowledge, Source};
use crate::params::GaitParams;
use crate::goto::NavParams;

/// What an action goal asks for.
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    /// Positive forward, negative backward.
    Walk { steps: i32 },
    /// Positive left.
    Turn { angle_deg: f64 },
    GoToObject { id: String },
    GoToPoint { x_m: f64, y_m: f64 },
}

/// Why a request is refused before any motion.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RequestError {
    #[error("a walk needs at least one step")]
    ZeroSteps,
    #[error("{requested} steps requested, at most {max} allowed (parameter max_steps)")]
    TooManySteps { requested: u64, max: u32 },
    #[error("a turn needs a finite, non-zero angle (got {angle_deg} deg)")]
    ZeroTurn { angle_deg: f64 },
    #[error("turn of {angle_deg} deg is above the largest of {max_deg:.1} deg (parameter max_turn_rad)")]
    TurnTooLarge { angle_deg: f64, max_deg: f64 },
    #[error("target ({x_m}, {y_m}) is not a finite point")]
    BadPoint { x_m: f64, y_m: f64 },
    #[error("unknown object {id:?}: neither seen by the head camera nor on the scenario map")]
    UnknownObject { id: String },
    #[error("{what} refused: {source}")]
    Corridor {
        what: String,
        #[source]
        source: GotoError,
    },
    #[error("no route to {what}: {source}")]
    Route {
        what: String,
        #[source]
        source: GotoError,
    },
}

/// Where a GOTO goes.
#[derive(Debug, Clone, PartialEq)]
pub struct Target {
    pub x_m: f64,
    pub y_m: f64,
    /// The object, for `GOTO OBJECT(id)`.
    pub object: Option<KnownObject>,
}

impl Target {
    pub fn describe(&self) -> String {
        match &self.object {
            Some(o) => format!("object {} at ({:.3}, {:.3}) {}", o.id, o.x_m, o.y_m, o.source.describe()),
            None => format!("point ({:.3}, {:.3})", self.x_m, self.y_m),
        }
    }

    pub fn source(&self) -> Option<Source> {
        self.object.as_ref().map(|o| o.source)
    }
}

/// A checked request: the primitives to plan, from the body pose it was checked at.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    pub primitives: Vec<Primitive>,
    /// Body pose (between the feet) where the route ends.
    pub final_body: Pose2,
    pub target: Option<Target>,
}

/// What checking and routing a request need of the node's parameters.
#[derive(Debug, Clone, Copy)]
pub struct RouteParams<'a> {
    pub gait: &'a GaitParams,
    pub nav: &'a NavParams,
    /// GOTO stops this much nearer an object than the approach range, so that small pose errors still end
    /// inside it.
    pub approach_margin_m: f64,
    /// GOTO walks are split into legs of at most this many steps (re-planned between legs).
    pub goto_leg_steps: u32,
}

/// Checks `request` from the body pose `body` (odom frame) and returns its primitives.
pub fn prepare(request: &Request, body: &Pose2, knowledge: &Knowledge, p: &RouteParams<'_>) -> Result<Route, RequestError> {
    let here = [body.x_m, body.y_m];
    let corridor = knowledge.corridor();
    match request {
        Request::Walk { steps } => {
            if *steps == 0 {
                return Err(RequestError::ZeroSteps);
            }
            let n = steps.unsigned_abs();
            if n > p.gait.max_steps {
                return Err(RequestError::TooManySteps { requested: u64::from(n), max: p.gait.max_steps });
            }
            let length = p.gait.step_length_m * f64::from(steps.signum());
            let walk = Primitive::Walk { steps: n, step_length_m: length };
            let obstacles = knowledge.obstacles(None, here, p.nav.clearance_m);
            let what = format!("walk of {steps} steps");
            let final_body = check_primitive(body, &walk, corridor, &obstacles, p.nav)
                .map_err(|source| RequestError::Corridor { what, source })?;
            Ok(Route { primitives: vec![walk], final_body, target: None })
        }
        Request::Turn { angle_deg } => {
            if !angle_deg.is_finite() || *angle_deg == 0.0 {
                return Err(RequestError::ZeroTurn { angle_deg: *angle_deg });
            }
            let max_deg = p.gait.max_turn_rad.to_degrees();
            if angle_deg.abs() > max_deg + 1e-9 {
                return Err(RequestError::TurnTooLarge { angle_deg: *angle_deg, max_deg });
            }
            let turn = Primitive::Turn { angle_rad: angle_deg.to_radians() };
            let obstacles = knowledge.obstacles(None, here, p.nav.clearance_m);
            let what = format!("turn of {angle_deg} deg");
            let final_body = check_primitive(body, &turn, corridor, &obstacles, p.nav)
                .map_err(|source| RequestError::Corridor { what, source })?;
            Ok(Route { primitives: vec![turn], final_body, target: None })
        }
        Request::GoToObject { id } => {
            let object = knowledge.object(id).ok_or_else(|| RequestError::UnknownObject { id: id.clone() })?;
            let target = Target { x_m: object.x_m, y_m: object.y_m, object: Some(object) };
            route_to(target, body, knowledge, p)
        }
        Request::GoToPoint { x_m, y_m } => {
            if !(x_m.is_finite() && y_m.is_finite()) {
                return Err(RequestError::BadPoint { x_m: *x_m, y_m: *y_m });
            }
            route_to(Target { x_m: *x_m, y_m: *y_m, object: None }, body, knowledge, p)
        }
    }
}

/// The GOTO route from `body` to `target` with what is known now (used again when the target
/// has been seen elsewhere on the way).
pub fn route_to(target: Target, body: &Pose2, knowledge: &Knowledge, p: &RouteParams<'_>) -> Result<Route, RequestError> {
    let here = [body.x_m, body.y_m];
    let (goal, obstacles) = match &target.object {
        Some(o) => (
            GotoTarget::Object { x_m: o.x_m, y_m: o.y_m, radius_m: o.radius_m },
            knowledge.obstacles(Some(&o.id), here, p.nav.clearance_m),
        ),
        None => (GotoTarget::Point { x_m: target.x_m, y_m: target.y_m }, knowledge.obstacles(None, here, p.nav.clearance_m)),
    };
    let mut nav = p.nav.clone();
    nav.approach_range_m = (nav.approach_range_m - p.approach_margin_m).max(0.0);
    let plan = plan_goto(body, &goal, knowledge.corridor(), &obstacles, &nav, p.gait)
        .map_err(|source| RequestError::Route { what: target.describe(), source })?;
    let primitives = split_walks(&plan.primitives, p.goto_leg_steps);
    Ok(Route { primitives, final_body: plan.final_pose, target: Some(target) })
}

/// Walks of more than `leg_steps` steps cut into legs of at most that many (the robot stands
/// between legs, where the route may be re-planned).
pub fn split_walks(primitives: &[Primitive], leg_steps: u32) -> Vec<Primitive> {
    let leg = leg_steps.max(1);
    let mut out = Vec::with_capacity(primitives.len());
    for p in primitives {
        match *p {
            Primitive::Walk { steps, step_length_m } => {
                let mut left = steps;
                while left > 0 {
                    let n = left.min(leg);
                    out.push(Primitive::Walk { steps: n, step_length_m });
                    left -= n;
                }
            }
            turn => out.push(turn),
        }
    }
    out
}

/// How far the body pose `body` is from the target, and the bearing of the target from its
/// heading (positive left).
pub fn range_and_bearing(body: &Pose2, target: &Target) -> (f64, f64) {
    let dx = target.x_m - body.x_m;
    let dy = target.y_m - body.y_m;
    (dx.hypot(dy), wrap_angle(dy.atan2(dx) - body.yaw_rad))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node_params::GaitNodeParams;
    use rcp_common::Scenario;

    fn knowledge() -> Knowledge {
        Knowledge::from_scenario(&Scenario::lunar().expect("lunar"))
    }

    fn steps_of(route: &Route) -> u32 {
        route
            .primitives
            .iter()
            .map(|p| match p {
                Primitive::Walk { steps, .. } => *steps,
                Primitive::Turn { .. } => 0,
            })
            .sum()
    }

    #[test]
    fn walks_are_checked_for_count_and_corridor() {
        let node_params = GaitNodeParams::default();
        let p = node_params.route();
        let k = knowledge();
        let start = Pose2::default();
        assert_eq!(prepare(&Request::Walk { steps: 0 }, &start, &k, &p), Err(RequestError::ZeroSteps));
        assert!(matches!(
            prepare(&Request::Walk { steps: 41 }, &start, &k, &p),
            Err(RequestError::TooManySteps { requested: 41, max: 40 })
        ));
        let r = prepare(&Request::Walk { steps: -4 }, &start, &k, &p).expect("4 back fits");
        assert!((r.final_body.x_m + 0.2).abs() < 1e-12);
        // 0.5 m of corridor behind the start, less the clearance: 20 steps back would leave it.
        let e = prepare(&Request::Walk { steps: -20 }, &start, &k, &p).expect_err("off the end");
        assert!(e.to_string().contains("walk of -20 steps") && e.to_string().contains("corridor"), "{e}");
        let near_edge = Pose2::new(1.0, 0.4, std::f64::consts::FRAC_PI_2);
        assert!(matches!(
            prepare(&Request::Walk { steps: 3 }, &near_edge, &k, &p),
            Err(RequestError::Corridor { source: GotoError::LeavesCorridor, .. })
        ));
    }

    #[test]
    fn turns_are_checked_for_angle() {
        let node_params = GaitNodeParams::default();
        let p = node_params.route();
        let k = knowledge();
        assert!(matches!(prepare(&Request::Turn { angle_deg: 0.0 }, &Pose2::default(), &k, &p), Err(RequestError::ZeroTurn { .. })));
        assert!(matches!(
            prepare(&Request::Turn { angle_deg: 270.0 }, &Pose2::default(), &k, &p),
            Err(RequestError::TurnTooLarge { .. })
        ));
        let r = prepare(&Request::Turn { angle_deg: -90.0 }, &Pose2::default(), &k, &p).expect("turn");
        assert!((r.final_body.yaw_rad + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn goto_object_stops_inside_the_range_facing_it_in_legs() {
        let node_params = GaitNodeParams::default();
        let p = node_params.route();
        let k = knowledge();
        let r = prepare(&Request::GoToObject { id: "antenna".into() }, &Pose2::default(), &k, &p).expect("route");
        let target = r.target.clone().expect("target");
        assert_eq!(target.source(), Some(Source::Map));
        let (range, bearing) = range_and_bearing(&r.final_body, &target);
        assert!(range <= p.nav.approach_range_m - p.approach_margin_m + 1e-9, "{range}");
        assert!(bearing.abs() <= p.nav.heading_tolerance_rad, "{bearing}");
        assert!(r.primitives.iter().all(|q| match q {
            Primitive::Walk { steps, .. } => *steps <= p.goto_leg_steps,
            Primitive::Turn { .. } => true,
        }));
        let travel = 2.2f64.hypot(0.1) - (p.nav.approach_range_m - p.approach_margin_m);
        assert_eq!(steps_of(&r), (travel / p.gait.step_length_m).ceil() as u32);
    }

    #[test]
    fn goto_refusals_name_the_reason() {
        let node_params = GaitNodeParams::default();
        let p = node_params.route();
        let k = knowledge();
        let e = prepare(&Request::GoToObject { id: "rover".into() }, &Pose2::default(), &k, &p).expect_err("unknown");
        assert_eq!(e, RequestError::UnknownObject { id: "rover".into() });
        let e = prepare(&Request::GoToPoint { x_m: 1.0, y_m: 2.0 }, &Pose2::default(), &k, &p).expect_err("cliff");
        assert!(matches!(e, RequestError::Route { source: GotoError::TargetOutsideCorridor { .. }, .. }), "{e}");
        assert!(e.to_string().contains("outside the corridor"), "{e}");
        let e = prepare(&Request::GoToPoint { x_m: f64::NAN, y_m: 0.0 }, &Pose2::default(), &k, &p).expect_err("nan");
        assert!(matches!(e, RequestError::BadPoint { .. }));
        // Straight through the antenna: it is an obstacle unless it is the target; the refusal names it.
        let e = prepare(&Request::GoToPoint { x_m: 3.0, y_m: 0.10 }, &Pose2::new(1.4, 0.10, 0.0), &k, &p);
        assert!(matches!(e, Err(RequestError::Route { source: GotoError::ObstacleInTheWay { .. }, .. })), "{e:?}");
        assert!(e.is_err_and(|e| e.to_string().contains("OBJECT(antenna)")));
        // Over the drop site, a patch of floor: walked over.
        let r = prepare(&Request::GoToPoint { x_m: 3.0, y_m: -0.35 }, &Pose2::new(2.2, -0.35, 0.0), &k, &p);
        assert!(r.is_ok(), "{r:?}");
    }

    #[test]
    fn long_walks_are_cut_into_legs() {
        let legs = split_walks(&[Primitive::Turn { angle_rad: 0.1 }, Primitive::Walk { steps: 23, step_length_m: 0.05 }], 10);
        let steps: Vec<u32> = legs
            .iter()
            .filter_map(|p| match p {
                Primitive::Walk { steps, .. } => Some(*steps),
                Primitive::Turn { .. } => None,
            })
            .collect();
        assert_eq!(steps, vec![10, 10, 3]);
        assert_eq!(legs.len(), 4);
    }
}
