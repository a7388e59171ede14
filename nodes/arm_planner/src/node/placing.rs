//! Putting a held object down, sans-IO: where (below the hand, a floor point, on top of another object), the ways
//! the holding arm can do it from where the robot stands (scored by manipulability at the place, best first), and,
//! when none can, the nearest stance from which the arm would reach.
//!
//! The arm is the one that holds the object, and the approach keeps the grasp's axis type (a side grasp comes in
//! horizontally, as it was taken), so the ways to place differ in the approach direction. HOAP-3's arms have five
//! joints for the five numbers a place fixes (position and approach axis) and a one-way elbow: at a given place only
//! a few degrees of approach yaw solve, and where they lie moves with the place. So the directions are searched
//! around the grasp's own, in [`YAW_STEP_DEG`] steps out to [`YAW_SPAN_DEG`] either side, and each run of
//! neighbouring directions that solve is one way (its best-scored direction); separate runs are separate ways.
//! A way is named `<arm>_arm_inward_<deg>` (side grasps: the hand moves inward at `<deg>` degrees from straight
//! ahead; `outward` past the side) or `<arm>_arm_down` (top grasps).
use nalgebra::{Point3, Vector2, Vector3};

use crate::chain::ArmChain;
use crate::grasp::{plan_drop_along, GraspType, MotionPlan};
use crate::hoap3::Side;
use crate::manipulability::manipulability;
use crate::node::requests::{PlanContext, RequestError};
use crate::node::world::{base_to_odom, odom_to_base, HeldObject, ObjectError};
use crate::PlanError;

/// A stance this close to the one a place needs counts as that stance: walking to it again would not help.
pub const STANCE_TOLERANCE_M: f64 = 0.03;
/// Spacing of the approach yaws tried.
pub const YAW_STEP_DEG: f64 = 3.0;
/// How far either side of the grasp's own approach yaw the search goes.
pub const YAW_SPAN_DEG: f64 = 45.0;

/// Where a drop is to put the object.
#[derive(Debug, Clone, PartialEq)]
pub enum DropPlace {
    /// Below the hand; failing that, where it was picked up.
    BelowHand,
    /// On the floor at this point (odom frame; z is ignored).
    Floor(Point3<f64>),
    /// On top of this object, where the robot last saw it.
    On(String),
}

/// One way to put the object down from here.
#[derive(Debug, Clone, PartialEq)]
pub struct DropStrategy {
    /// `<arm>_arm_inward_<deg>` or `<arm>_arm_down`.
    pub name: String,
    /// Manipulability at the place posture (the score; higher is better).
    pub manipulability: f64,
    /// The motion.
    pub plan: MotionPlan,
    /// Where the object's base is predicted to land, odom frame.
    pub landing_odom: Point3<f64>,
    /// Horizontal distance between the predicted landing and the place.
    pub landing_error_m: f64,
}

/// A landing this close to the place counts as on it; a way that lands further off comes after those that do not.
pub const LANDING_TOLERANCE_M: f64 = 0.002;

impl DropStrategy {
    /// Whether `self` is the better way: one that lands on the place beats one that does not, then the score.
    fn beats(&self, other: &DropStrategy) -> bool {
        let on = |s: &DropStrategy| s.landing_error_m <= LANDING_TOLERANCE_M;
        match (on(self), on(other)) {
            (true, false) => true,
            (false, true) => false,
            _ => self.manipulability > other.manipulability,
        }
    }
}

/// What a drop can do from where the robot stands.
#[derive(Debug, Clone, PartialEq)]
pub enum DropOptions {
    /// The ways that place it from here, best first (never empty).
    Here {
        /// The place planned for, odom frame.
        place_odom: Point3<f64>,
        /// Best first.
        strategies: Vec<DropStrategy>,
    },
    /// No way reaches the place from here: the arm would from `stand_odom`.
    WalkFirst {
        /// The place, odom frame.
        place_odom: Point3<f64>,
        /// Where the base should stand, odom frame, z 0.
        stand_odom: Point3<f64>,
        /// Why it fails from here (the first approach's reason).
        reason: String,
    },
}

/// A drop ready to execute.
#[derive(Debug, Clone, PartialEq)]
pub struct DropPlan {
    /// The held object.
    pub held: HeldObject,
    /// The strategy's name.
    pub strategy: String,
    /// The motion.
    pub plan: MotionPlan,
    /// Where the object's base is predicted to land, odom frame (on the surface asked for).
    pub landing_odom: Point3<f64>,
    /// Horizontal distance between the predicted landing and the place asked for.
    pub landing_error_m: f64,
}

/// The name of the drop whose approach has `yaw_deg` in the root frame (side grasps) for the arm on `side`.
#[must_use]
pub fn drop_strategy_name(side: Side, grasp: GraspType, yaw_deg: f64) -> String {
    match grasp {
        GraspType::Top => format!("{}_arm_down", side.as_str()),
        GraspType::Side => {
            // In the left arm's terms (the right mirrors it): -90 is straight inward, a positive yaw points outward.
            let yaw = if side == Side::Left { yaw_deg } else { -yaw_deg };
            let (way, deg) = if yaw <= 0.0 { ("inward", -yaw) } else { ("outward", yaw) };
            format!("{}_arm_{way}_{}", side.as_str(), deg.round())
        }
    }
}

/// The approach directions to try, root frame, with their yaws: straight down for a top grasp; for a side grasp,
/// horizontal ones in rings around the yaw the hand approached with when it grasped, nearest first.
fn candidate_yaws(held: &HeldObject, tool_axis: &Vector3<f64>) -> Vec<Vec<f64>> {
    if held.grasp == GraspType::Top {
        return vec![vec![f64::NAN]];
    }
    // The object stood upright in base_link when grasped, so the tool's rotation then undoes base_in_tool's.
    let approach = held.base_in_tool.rotation.inverse() * tool_axis;
    let centre = approach.y.atan2(approach.x).to_degrees();
    let rings = (YAW_SPAN_DEG / YAW_STEP_DEG).round() as i32;
    (0..=rings)
        .map(|k| {
            let d = f64::from(k) * YAW_STEP_DEG;
            if k == 0 { vec![centre] } else { vec![centre - d, centre + d] }
        })
        .collect()
}

fn direction(yaw_deg: f64) -> Vector3<f64> {
    if yaw_deg.is_nan() {
        return -Vector3::z();
    }
    let y = yaw_deg.to_radians();
    Vector3::new(y.cos(), y.sin(), 0.0)
}

/// Every way the holding arm can put `object_id` down at `place` from where the robot stands, best first; or,
/// for a floor point or an object out of reach, where to stand instead.
///
/// # Errors
/// Not held, unknown or unseen support, no odometry or joint states, a non-finite place; no way from here when
/// walking would not help (below the hand, or the robot already stands where it should), with the first reason.
pub fn list_drop_strategies(
    ctx: &PlanContext<'_>,
    object_id: &str,
    place: &DropPlace,
) -> Result<DropOptions, RequestError> {
    let held = ctx.holdings.for_drop(object_id)?.clone();
    let model = ctx.catalogue.graspable(object_id)?;
    let odom = ctx.odom.ok_or(ObjectError::NoOdometry)?;
    let state = ctx.joints.arms_state()?;
    let (q, gripper) = state.of(held.side);
    let arm = ctx.arms.arm(held.side);
    // Where this arm is known to put its hand: the grasp point at the moment of contact, on the floor below it.
    let reach_here = floor(&base_to_odom(odom, &held.contact_base));
    let candidates: Vec<Point3<f64>> = match place {
        DropPlace::BelowHand => {
            let hand = arm.chain.forward(&q).0.translation.vector;
            vec![floor(&base_to_odom(odom, &Point3::from(hand))), reach_here]
        }
        DropPlace::Floor(p) => {
            if !(p.x.is_finite() && p.y.is_finite()) {
                return Err(RequestError::NonFinite { what: "place_position" });
            }
            vec![floor(p)]
        }
        DropPlace::On(support) => vec![on_top_of(ctx, support, model.size_m, &reach_here)?],
    };
    let up = odom.rotation.inverse() * Vector3::z();
    let tool_axis = Vector3::from(ctx.params.grasp.approach_axis_tool).normalize();
    let rings = candidate_yaws(&held, &tool_axis);
    let mut first_error: Option<String> = None;
    for place_odom in &candidates {
        let desired = odom_to_base(odom, place_odom);
        // Beyond the arm's length no direction can solve: say so at once rather than search.
        let grasp_point = desired + up * model.grasp_height_m;
        let excess = (grasp_point.coords - arm.chain.shoulder()).norm() - arm.chain.reach_m();
        if excess > 0.0 {
            first_error.get_or_insert_with(|| format!("{excess:.3} m beyond the {} arm's length", held.side.as_str()));
            continue;
        }
        // Every yaw that solves, by yaw; the search ends two empty rings after the last one that solved.
        let mut solved: Vec<(f64, DropStrategy)> = Vec::new();
        let mut empty_rings = 0;
        for ring in &rings {
            let before = solved.len();
            for &yaw in ring {
                match place_for_base(ctx, &held, model.grasp_height_m, &up, &desired, &direction(yaw), &q, gripper) {
                    Ok((plan, landing_base)) => {
                        let landing_odom = base_to_odom(odom, &landing_base);
                        solved.push((yaw, DropStrategy {
                            name: drop_strategy_name(held.side, held.grasp, yaw),
                            manipulability: manipulability(&arm.chain, &plan.contact_q, &ctx.params.grasp.task()),
                            plan,
                            landing_odom,
                            landing_error_m: (landing_odom - place_odom).xy().norm(),
                        }));
                    }
                    Err(e) => {
                        first_error.get_or_insert_with(|| e.to_string());
                    }
                }
            }
            empty_rings = if solved.len() > before { 0 } else { empty_rings + 1 };
            if !solved.is_empty() && empty_rings >= 2 {
                break;
            }
        }
        let strategies = best_of_each_run(solved);
        if !strategies.is_empty() {
            return Ok(DropOptions::Here { place_odom: *place_odom, strategies });
        }
    }
    let reason = first_error.unwrap_or_else(|| "no approach direction solves".to_owned());
    let place_odom = candidates[0];
    let here = Vector2::new(odom.translation.x, odom.translation.y);
    let stand = match place {
        DropPlace::BelowHand => None,
        DropPlace::Floor(_) | DropPlace::On(_) => {
            Some(stance_for(&place_odom.xy().coords, &here, &held.contact_base.xy().coords))
        }
    };
    match stand {
        Some(s) if (s - here).norm() > STANCE_TOLERANCE_M => {
            Ok(DropOptions::WalkFirst { place_odom, stand_odom: Point3::new(s.x, s.y, 0.0), reason })
        }
        _ => Err(RequestError::PlaceOutOfReach {
            place: format!("({:.3}, {:.3})", place_odom.x, place_odom.y),
            arm: held.side.as_str(),
            reason,
        }),
    }
}

/// Plans the drop of `object_id` at `place` with the named strategy (`None`: the best).
///
/// # Errors
/// As [`list_drop_strategies`]; the place out of reach from here (with the stance that would reach it); a name
/// not among the ways that work (listing them).
pub fn plan_drop_request(
    ctx: &PlanContext<'_>,
    object_id: &str,
    place: &DropPlace,
    strategy: Option<&str>,
) -> Result<DropPlan, RequestError> {
    let held = ctx.holdings.for_drop(object_id)?.clone();
    match list_drop_strategies(ctx, object_id, place)? {
        DropOptions::WalkFirst { place_odom, stand_odom, reason } => Err(RequestError::PlaceOutOfReach {
            place: format!("({:.3}, {:.3})", place_odom.x, place_odom.y),
            arm: held.side.as_str(),
            reason: format!("{reason}; it would be reached standing at ({:.3}, {:.3})", stand_odom.x, stand_odom.y),
        }),
        DropOptions::Here { mut strategies, .. } => {
            let index = match strategy {
                None => 0,
                Some(n) => strategies.iter().position(|s| s.name.eq_ignore_ascii_case(n)).ok_or_else(|| {
                    let feasible = strategies.iter().map(|s| s.name.clone()).collect();
                    PlanError::UnknownStrategy { name: n.to_owned(), feasible }
                })?,
            };
            let chosen = strategies.swap_remove(index);
            let DropStrategy { name, plan, landing_odom, landing_error_m, .. } = chosen;
            Ok(DropPlan { held, strategy: name, plan, landing_odom, landing_error_m })
        }
    }
}

/// One strategy per run of neighbouring yaws that solved (the best of the run, [`DropStrategy::beats`]), best first.
fn best_of_each_run(mut solved: Vec<(f64, DropStrategy)>) -> Vec<DropStrategy> {
    solved.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut runs: Vec<DropStrategy> = Vec::new();
    let mut last_yaw: Option<f64> = None;
    for (yaw, s) in solved {
        let continues = last_yaw.is_some_and(|l| (yaw - l) <= YAW_STEP_DEG * 1.5);
        last_yaw = Some(yaw);
        match runs.last_mut() {
            Some(best) if continues => {
                if s.beats(best) {
                    *best = s;
                }
            }
            _ => runs.push(s),
        }
    }
    runs.sort_by(|a, b| {
        use std::cmp::Ordering;
        if a.beats(b) {
            Ordering::Less
        } else if b.beats(a) {
            Ordering::Greater
        } else {
            Ordering::Equal
        }
    });
    runs
}

fn floor(p: &Point3<f64>) -> Point3<f64> {
    Point3::new(p.x, p.y, 0.0)
}

/// The point of `support`'s top nearest to `reach` that keeps an object of `size_m` wholly on it: the top is
/// taken as the disc the support's footprint surely covers, around where the robot last saw it.
fn on_top_of(
    ctx: &PlanContext<'_>,
    support: &str,
    size_m: [f64; 3],
    reach: &Point3<f64>,
) -> Result<Point3<f64>, RequestError> {
    let model = ctx.catalogue.model(support)?;
    let seen = ctx.memory.get(support).ok_or_else(|| ObjectError::NotSeen { id: support.to_owned() })?;
    // Sightings are the middle of the object's box; a site's "grasp height" is its top surface.
    let bottom = seen.position_odom.z - model.size_m[2] / 2.0;
    let is_site = model.kind == rcp_common::scenario::ObjectKind::Site;
    let top = bottom + if is_site { model.grasp_height_m } else { model.size_m[2] };
    let centre = Vector2::new(seen.position_odom.x, seen.position_odom.y);
    let room = (0.5 * model.size_m[0].min(model.size_m[1]) - 0.5 * size_m[0].max(size_m[1])).max(0.0);
    let offset = reach.xy().coords - centre;
    let at = if offset.norm() > room { centre + offset * (room / offset.norm()) } else { reach.xy().coords };
    Ok(Point3::new(at.x, at.y, top))
}

/// Where the base should stand (odom, xy) for its arm to reach `place` at `reach_base` (the arm's known place in
/// `base_link`, xy), facing the way it walks there from `here`: the walk ends facing along it, so the heading is
/// the direction of the walk, found by a few fixed-point steps.
fn stance_for(place: &Vector2<f64>, here: &Vector2<f64>, reach_base: &Vector2<f64>) -> Vector2<f64> {
    let mut heading = (place - here).y.atan2((place - here).x);
    let mut stand = *place;
    for _ in 0..8 {
        let (s, c) = heading.sin_cos();
        stand = place - Vector2::new(c * reach_base.x - s * reach_base.y, s * reach_base.x + c * reach_base.y);
        let walk = stand - here;
        if walk.norm() < 1e-6 {
            break;
        }
        heading = walk.y.atan2(walk.x);
    }
    stand
}

/// Finds the grasp-point target whose plan along the approach `a` puts the object's base at `desired`
/// (`base_link`), correcting for the hand's tilt at the place pose (the arm has five joints, so the object need not
/// hang straight).
#[allow(clippy::too_many_arguments)]
fn place_for_base(
    ctx: &PlanContext<'_>,
    held: &HeldObject,
    grasp_height_m: f64,
    up: &Vector3<f64>,
    desired: &Point3<f64>,
    a: &Vector3<f64>,
    q: &crate::chain::ArmVector,
    gripper: f64,
) -> Result<(MotionPlan, Point3<f64>), RequestError> {
    let arm = ctx.arms.arm(held.side);
    let cfg = &ctx.params.grasp;
    let mut target = desired + up * grasp_height_m;
    let mut best: Option<(f64, MotionPlan, Point3<f64>)> = None;
    let iterations = usize::try_from(ctx.params.place_iterations).unwrap_or(0);
    for _ in 0..=iterations {
        let plan = match plan_drop_along(arm, a, &target.coords, q, gripper, cfg) {
            Ok(p) => p,
            // A correction that leaves the reachable region keeps the best plan so far.
            Err(e) if best.is_some() => {
                tracing::debug!(error = %e, "place correction left the reachable region");
                break;
            }
            Err(e) => return Err(e.into()),
        };
        let predicted = Point3::from((plan.contact_pose * held.base_in_tool).translation.vector);
        // Only the horizontal miss matters: the object falls onto the surface below the hand.
        let miss = desired - predicted;
        let horizontal = miss - up * up.dot(&miss);
        let landing = predicted + up * up.dot(&miss);
        if best.as_ref().is_none_or(|(e, _, _)| horizontal.norm() < *e) {
            best = Some((horizontal.norm(), plan, landing));
        }
        if horizontal.norm() < 1e-4 {
            break;
        }
        target += horizontal;
    }
    best.map(|(_, p, l)| (p, l)).ok_or(RequestError::NonFinite { what: "place plan" })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node::requests::plan_grab;
    use crate::node::test_fixture::{fixture, Fixture};
    use crate::node::world::HoldError;

    /// The fixture with the antenna grabbed and the arm where the grab left it.
    fn holding() -> (Fixture, Side) {
        let mut f = fixture([0.09, 0.0, 0.09]);
        let grab = plan_grab(&f.ctx(), "antenna", None).expect("plans");
        let side = grab.held.side;
        f.holdings.grasped(grab.held.clone()).expect("free hand");
        let plan = &grab.strategy.plan;
        let mut names: Vec<String> = side.arm_joints().iter().map(|s| (*s).to_owned()).collect();
        names.push(side.gripper_joint().to_owned());
        let mut final_pos: Vec<f64> = plan.final_q.iter().copied().collect();
        final_pos.push(plan.final_gripper_rad);
        f.joints.update(&names, &final_pos);
        (f, side)
    }

    #[test]
    fn a_reachable_floor_point_has_its_one_way_found_and_scored() {
        let (f, side) = holding();
        // Where it was picked up, on the floor.
        let place = DropPlace::Floor(Point3::new(0.09, 0.0, 0.7));
        let DropOptions::Here { place_odom, strategies } = list_drop_strategies(&f.ctx(), "antenna", &place).expect("lists")
        else {
            panic!("asked to walk to a place the arm just left")
        };
        assert_eq!(place_odom, Point3::new(0.09, 0.0, 0.0), "z is the floor's");
        // HOAP-3's arm solves a place for a few degrees of approach only: one way.
        assert_eq!(strategies.len(), 1, "{:?}", strategies.iter().map(|s| &s.name).collect::<Vec<_>>());
        let prefix = format!("{}_arm_inward_", side.as_str());
        assert!(strategies.iter().all(|s| s.name.starts_with(&prefix) && s.manipulability > 0.0), "{:?}", strategies[0].name);
        // Each lands where asked; the named one is the one planned.
        for s in &strategies {
            assert!((s.landing_odom - place_odom).xy().norm() < 2e-3, "{} lands {:?}", s.name, s.landing_odom);
        }
        let last = strategies.last().expect("some").name.clone();
        let plan = plan_drop_request(&f.ctx(), "antenna", &place, Some(&last)).expect("plans");
        assert_eq!(plan.strategy, last);
        assert!(plan.landing_error_m < 2e-3 && plan.plan.phase("open").is_some());
        let e = plan_drop_request(&f.ctx(), "antenna", &place, Some("left_foot")).expect_err("unknown way");
        assert!(e.to_string().contains(&strategies[0].name), "{e}");
        // Another pocket the holding arm reaches, 9 cm away: in front and out to that arm's side.
        let side_sign = if side == Side::Left { 1.0 } else { -1.0 };
        let elsewhere = DropPlace::Floor(Point3::new(0.13, 0.08 * side_sign, 0.0));
        let plan = plan_drop_request(&f.ctx(), "antenna", &elsewhere, None).expect("plans");
        assert!(plan.landing_error_m < 2e-3, "landing off by {} m", plan.landing_error_m);
    }

    #[test]
    fn a_floor_point_out_of_reach_asks_to_stand_where_the_arm_reaches_it() {
        let (f, _) = holding();
        let DropOptions::WalkFirst { place_odom, stand_odom, reason } =
            list_drop_strategies(&f.ctx(), "antenna", &DropPlace::Floor(Point3::new(1.0, 0.3, 0.0))).expect("lists")
        else {
            panic!("a place 1 m away planned from here")
        };
        assert!(!reason.is_empty());
        // The stance puts the place where the arm once grasped, and lies on the way there.
        let held = f.holdings.for_drop("antenna").expect("held");
        let reach = held.contact_base.xy().coords.norm();
        let d = (place_odom - stand_odom).xy().norm();
        assert!((d - reach).abs() < 1e-6, "stands {d} m from the place, reach {reach}");
        assert!(stand_odom.x > 0.5 && stand_odom.x < 1.0, "{stand_odom:?}");
        // Planning the drop from here names the stance.
        let e = plan_drop_request(&f.ctx(), "antenna", &DropPlace::Floor(Point3::new(1.0, 0.3, 0.0)), None).expect_err("far");
        assert!(matches!(e, RequestError::PlaceOutOfReach { .. }) && e.to_string().contains("standing at"), "{e}");
        let e = plan_drop_request(&f.ctx(), "antenna", &DropPlace::Floor(Point3::new(f64::NAN, 0.0, 0.0)), None)
            .expect_err("NaN place");
        assert!(matches!(e, RequestError::NonFinite { .. }));
    }

    #[test]
    fn on_an_object_puts_it_on_the_part_of_the_top_nearest_the_hand() {
        let (mut f, _) = holding();
        // The drop site (0.30 m square, on the floor) seen with its middle 0.15 m ahead of the arm's place.
        f.memory.detected("drop_site", Point3::new(0.24, 0.0, 0.0025), 2);
        let DropOptions::Here { place_odom, strategies } =
            list_drop_strategies(&f.ctx(), "antenna", &DropPlace::On("drop_site".into())).expect("lists")
        else {
            panic!("the site's near edge is within reach")
        };
        // The antenna (0.05 m wide) stays wholly on the site: 0.125 m from its middle at most, towards the hand.
        assert!(((place_odom.x - 0.24).abs() - 0.125).abs() < 1e-9 && place_odom.y.abs() < 1e-9, "{place_odom:?}");
        assert!(place_odom.z.abs() < 1e-9);
        assert!(!strategies.is_empty());
        // Far away: walk first.
        f.memory.detected("drop_site", Point3::new(1.5, -0.3, 0.0025), 3);
        assert!(matches!(
            list_drop_strategies(&f.ctx(), "antenna", &DropPlace::On("drop_site".into())),
            Ok(DropOptions::WalkFirst { .. })
        ));
        // Never seen, or no such object: refused with the reason.
        let e = list_drop_strategies(&f.ctx(), "antenna", &DropPlace::On("rock".into())).expect_err("unknown");
        assert!(matches!(e, RequestError::Object(ObjectError::Unknown { .. })), "{e}");
        let mut unseen = holding().0;
        unseen.memory = Default::default();
        let e = list_drop_strategies(&unseen.ctx(), "antenna", &DropPlace::On("drop_site".into())).expect_err("unseen");
        assert!(matches!(e, RequestError::Object(ObjectError::NotSeen { .. })), "{e}");
    }

    #[test]
    fn below_the_hand_never_walks_and_nothing_held_is_refused() {
        let (f, _) = holding();
        let DropOptions::Here { place_odom, .. } = list_drop_strategies(&f.ctx(), "antenna", &DropPlace::BelowHand).expect("lists")
        else {
            panic!("below the hand needs no walk")
        };
        assert!(place_odom.z.abs() < 1e-9);
        let plan = plan_drop_request(&f.ctx(), "antenna", &DropPlace::BelowHand, None).expect("plans");
        assert!(plan.landing_odom.z.abs() < 1e-9);
        let e = plan_drop_request(&f.ctx(), "drop_site", &DropPlace::BelowHand, None).expect_err("site dropped");
        assert!(matches!(e, RequestError::Hold(HoldError::NotHeld { .. })), "{e}");
    }

    #[test]
    fn the_stance_faces_the_way_it_walks_and_puts_the_place_at_the_arms_reach() {
        let reach = Vector2::new(0.1, -0.05);
        let place = Vector2::new(2.0, 1.0);
        let here = Vector2::zeros();
        let stand = stance_for(&place, &here, &reach);
        let heading = (stand - here).y.atan2((stand - here).x);
        let (s, c) = heading.sin_cos();
        let in_base = Vector2::new(c * (place - stand).x + s * (place - stand).y, -s * (place - stand).x + c * (place - stand).y);
        assert!((in_base - reach).norm() < 1e-6, "{in_base:?}");
    }

    #[test]
    fn drop_strategies_are_named_by_arm_and_approach() {
        assert_eq!(drop_strategy_name(Side::Left, GraspType::Side, -90.0), "left_arm_inward_90");
        assert_eq!(drop_strategy_name(Side::Right, GraspType::Side, 120.4), "right_arm_inward_120");
        assert_eq!(drop_strategy_name(Side::Right, GraspType::Side, -30.0), "right_arm_outward_30");
        assert_eq!(drop_strategy_name(Side::Left, GraspType::Top, f64::NAN), "left_arm_down");
    }

    #[test]
    fn places_away_from_the_pick_up_point_are_found_though_their_approach_differs() {
        // Measured: at (0.11, 0.04) the left hand solves at yaws -138..-135, at (0.13, 0.08) at -123..-120, none of
        // them the grasp's own; the search finds each.
        let (f, side) = holding();
        let sign = if side == Side::Left { 1.0 } else { -1.0 };
        for (x, y) in [(0.11, 0.04), (0.13, 0.08), (0.12, 0.0)] {
            let place = DropPlace::Floor(Point3::new(x, y * sign, 0.0));
            let plan = plan_drop_request(&f.ctx(), "antenna", &place, None).unwrap_or_else(|e| panic!("({x}, {y}): {e}"));
            // Near the edge of what the arm reaches, the place corrections stop short: within a centimetre.
            assert!(plan.landing_error_m < 0.01, "({x}, {y}) off by {}", plan.landing_error_m);
        }
    }

    #[test]
    fn separate_runs_of_directions_are_separate_ways_best_first() {
        let (f, _) = holding();
        let (_, s) = match list_drop_strategies(&f.ctx(), "antenna", &DropPlace::BelowHand) {
            Ok(DropOptions::Here { strategies, .. }) => ((), strategies[0].clone()),
            other => panic!("{other:?}"),
        };
        let at = |yaw: f64, m: f64, miss: f64| {
            (yaw, DropStrategy { name: format!("{yaw}"), manipulability: m, landing_error_m: miss, ..s.clone() })
        };
        let ways = best_of_each_run(vec![
            at(-150.0, 1.0, 0.0),
            at(-147.0, 3.0, 0.0),
            at(-144.0, 4.0, 0.01),
            at(-120.0, 5.0, 0.0),
            at(-60.0, 9.0, 0.02),
        ]);
        let names: Vec<&str> = ways.iter().map(|w| w.name.as_str()).collect();
        // Within a run and between runs, landing on the place comes before the score.
        assert_eq!(names, vec!["-120", "-147", "-60"]);
    }
}
