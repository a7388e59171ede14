//! Footstep planning: N steps forward or backward, or a turn split into steps within the hip-yaw
//! limits, always ending with a step that brings the feet together in double support, and beginning with one
//! when they are apart.

use crate::error::PlanError;
use crate::geometry::{mean_angle, sole_corners, Pose2};
use crate::leg_ik::{LegGeometry, Side};
use crate::params::GaitParams;

/// A motion request in body terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    /// `steps` steps, each advancing the body by `step_length_m` (negative walks backward).
    Walk { steps: u32, step_length_m: f64 },
    /// Turn in place by `angle_rad` (positive to the left, counter-clockwise seen from above).
    Turn { angle_rad: f64 },
}

impl Motion {
    /// `steps` steps forward with the configured step length.
    pub fn forward(steps: u32, params: &GaitParams) -> Self {
        Motion::Walk { steps, step_length_m: params.step_length_m }
    }

    /// `steps` steps backward with the configured step length.
    pub fn backward(steps: u32, params: &GaitParams) -> Self {
        Motion::Walk { steps, step_length_m: -params.step_length_m }
    }

    /// Turn by `degrees` (positive left).
    pub fn turn_degrees(degrees: f64) -> Self {
        Motion::Turn { angle_rad: degrees.to_radians() }
    }

    /// Check the request against the limits in `params`.
    pub fn validate(&self, params: &GaitParams) -> Result<(), PlanError> {
        match *self {
            Motion::Walk { steps, step_length_m } => {
                if steps == 0 {
                    return Err(PlanError::ZeroSteps);
                }
                if steps > params.max_steps {
                    return Err(PlanError::TooManySteps { requested: steps, max: params.max_steps });
                }
                if !(step_length_m.abs() > 0.0 && step_length_m.abs() <= params.max_step_length_m) {
                    return Err(PlanError::StepLength { value_m: step_length_m, max_m: params.max_step_length_m });
                }
            }
            Motion::Turn { angle_rad } => {
                if !(angle_rad.abs() > 0.0 && angle_rad.abs() <= params.max_turn_rad + 1e-12) {
                    return Err(PlanError::TurnAngle { value_rad: angle_rad, max_rad: params.max_turn_rad });
                }
            }
        }
        Ok(())
    }
}

/// Where one sole lands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footstep {
    pub side: Side,
    /// Sole frame on the floor, in the plan frame.
    pub pose: Pose2,
}

/// Both soles on the floor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feet {
    pub left: Pose2,
    pub right: Pose2,
}

impl Feet {
    pub fn get(&self, side: Side) -> Pose2 {
        match side {
            Side::Left => self.left,
            Side::Right => self.right,
        }
    }

    pub fn set(&mut self, side: Side, pose: Pose2) {
        match side {
            Side::Left => self.left = pose,
            Side::Right => self.right = pose,
        }
    }

    /// The body frame between the feet: midpoint, mean heading.
    pub fn centre(&self) -> Pose2 {
        Pose2 {
            x_m: 0.5 * (self.left.x_m + self.right.x_m),
            y_m: 0.5 * (self.left.y_m + self.right.y_m),
            yaw_rad: mean_angle(self.left.yaw_rad, self.right.yaw_rad),
        }
    }
}

/// Sole pose of `side` for a body frame `frame`.
fn foot_in_frame(frame: &Pose2, side: Side, spacing_m: f64) -> Pose2 {
    frame.compose(&Pose2::new(0.0, side.sign() * spacing_m / 2.0, 0.0))
}

/// The step that brings the foot that did not move last beside the one that did.
pub fn closing_step(last: &Footstep, spacing_m: f64) -> Footstep {
    let frame = last.pose.compose(&Pose2::new(0.0, -last.side.sign() * spacing_m / 2.0, 0.0));
    let side = last.side.other();
    Footstep { side, pose: foot_in_frame(&frame, side, spacing_m) }
}

/// Footsteps for `motion` from the feet `start`, the closing step included.
pub fn plan_footsteps(
    params: &GaitParams,
    geometry: &LegGeometry,
    motion: &Motion,
    start: &Feet,
) -> Result<Vec<Footstep>, PlanError> {
    motion.validate(params)?;
    let w = params.foot_spacing_m;
    let (count, delta, first) = match *motion {
        Motion::Walk { steps, step_length_m } => {
            // From feet apart, the foot ahead (in the walking direction) leads: the squaring step below brings
            // the other beside it, and the walk goes on from there.
            let right_ahead = start.left.relative(&start.right).x_m * step_length_m.signum();
            let first = if right_ahead > SQUARE_TOLERANCE_M { Side::Right } else { Side::Left };
            (steps as usize, Pose2::new(step_length_m, 0.0, 0.0), first)
        }
        Motion::Turn { angle_rad } => {
            let n = (angle_rad.abs() / params.max_turn_per_step_rad - 1e-9).ceil().max(1.0) as usize;
            // Lead with the foot on the side of the turn, so each step opens the feet rather
            // than crossing them.
            let first = if angle_rad > 0.0 { Side::Left } else { Side::Right };
            (n, Pose2::new(0.0, 0.0, angle_rad / n as f64), first)
        }
    };
    let mut steps = Vec::with_capacity(count + 2);
    // Feet apart (a walk ended by the robot itself, mid-way): the foot that does not lead is first put beside
    // the one that does, and the motion starts from feet together, as it would after a planned stop.
    let mut feet = *start;
    // Apart means one foot ahead of the other, or turned from it; a spacing off the nominal one is what every
    // motion's first step corrects anyway.
    let other = start.get(first).relative(&start.get(first.other()));
    if other.x_m.abs() > SQUARE_TOLERANCE_M || other.yaw_rad.abs() > SQUARE_TOLERANCE_RAD {
        let square = closing_step(&Footstep { side: first, pose: start.get(first) }, w);
        feet.set(square.side, square.pose);
        steps.push(square);
    }
    let mut frame = feet.centre();
    let mut side = first;
    for _ in 0..count {
        frame = frame.compose(&delta);
        steps.push(Footstep { side, pose: foot_in_frame(&frame, side, w) });
        side = side.other();
    }
    if let Some(last) = steps.last() {
        steps.push(closing_step(last, w));
    }
    check_footsteps(geometry, start, &steps)?;
    Ok(steps)
}

/// Feet this near to side by side (neither this far ahead of the other nor turned this much from it) count as
/// together: a motion from there needs no squaring step.
const SQUARE_TOLERANCE_M: f64 = 0.005;
const SQUARE_TOLERANCE_RAD: f64 = 0.02;

/// Smallest lateral clearance between the soles, so that a swing foot never brushes the stance foot.
const MIN_SOLE_GAP_M: f64 = 0.005;

/// Each landing keeps the left foot on the left of the right one and the soles apart.
pub fn check_footsteps(geometry: &LegGeometry, start: &Feet, steps: &[Footstep]) -> Result<(), PlanError> {
    let mut feet = *start;
    for (i, step) in steps.iter().enumerate() {
        feet.set(step.side, step.pose);
        let stance = feet.get(step.side.other());
        let gap = lateral_gap(&stance, &step.pose, step.side, geometry.sole_half_length_m, geometry.sole_half_width_m);
        if gap < MIN_SOLE_GAP_M {
            return Err(PlanError::FootstepsCross { step: i, side: step.side.name(), gap_m: gap });
        }
    }
    Ok(())
}

/// Clearance of the swing sole's nearest corner beyond the stance sole's inner edge, measured
/// in the stance frame on the swing foot's side (negative when they overlap or cross).
fn lateral_gap(stance: &Pose2, swing: &Pose2, swing_side: Side, half_length_m: f64, half_width_m: f64) -> f64 {
    sole_corners(swing, half_length_m, half_width_m)
        .iter()
        .map(|c| swing_side.sign() * stance.inverse_transform_point(*c)[1] - half_width_m)
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feet(w: f64) -> Feet {
        Feet { left: Pose2::new(0.0, w / 2.0, 0.0), right: Pose2::new(0.0, -w / 2.0, 0.0) }
    }

    #[test]
    fn walk_alternates_and_ends_with_feet_together() {
        let p = GaitParams::default();
        let steps = plan_footsteps(&p, &LegGeometry::hoap3(), &Motion::forward(4, &p), &feet(p.foot_spacing_m)).expect("plan");
        assert_eq!(steps.len(), 5);
        for pair in steps.windows(2) {
            assert_ne!(pair[0].side, pair[1].side);
        }
        let a = steps[3].pose;
        let b = steps[4].pose;
        assert!((a.x_m - 4.0 * p.step_length_m).abs() < 1e-12 && (b.x_m - a.x_m).abs() < 1e-12);
        assert!(((a.y_m - b.y_m).abs() - p.foot_spacing_m).abs() < 1e-12);
    }

    #[test]
    fn feet_apart_are_squared_first_and_a_spacing_off_nominal_is_not() {
        let p = GaitParams::default();
        let g = LegGeometry::hoap3();
        let w = p.foot_spacing_m;
        // Halted mid-walk: the right foot a step ahead. It leads; the left comes beside it first.
        let apart = Feet { left: Pose2::new(0.0, w / 2.0, 0.0), right: Pose2::new(p.step_length_m, -w / 2.0, 0.0) };
        let steps = plan_footsteps(&p, &g, &Motion::forward(2, &p), &apart).expect("plan");
        assert_eq!(steps.len(), 4);
        assert_eq!((steps[0].side, steps[1].side), (Side::Left, Side::Right));
        assert!((steps[0].pose.x_m - p.step_length_m).abs() < 1e-12 && (steps[0].pose.y_m - w / 2.0).abs() < 1e-12);
        // Feet side by side but wider than nominal: no extra step.
        let wide = feet(w + 0.01);
        assert_eq!(plan_footsteps(&p, &g, &Motion::forward(2, &p), &wide).expect("plan").len(), 3);
    }

    #[test]
    fn turn_takes_ceil_of_angle_over_cap_steps() {
        let p = GaitParams::default();
        let angle = 90f64.to_radians();
        let steps = plan_footsteps(&p, &LegGeometry::hoap3(), &Motion::Turn { angle_rad: angle }, &feet(p.foot_spacing_m)).expect("plan");
        let expected = (angle / p.max_turn_per_step_rad).ceil() as usize;
        assert_eq!(steps.len(), expected + 1);
        assert_eq!(steps[0].side, Side::Left);
        let right = plan_footsteps(&p, &LegGeometry::hoap3(), &Motion::Turn { angle_rad: -angle }, &feet(p.foot_spacing_m)).expect("plan");
        assert_eq!(right[0].side, Side::Right);
    }

    #[test]
    fn crossing_start_is_rejected() {
        // Feet swapped: the left one on the right.
        let crossed = Feet { left: Pose2::new(0.0, -0.055, 0.0), right: Pose2::new(0.0, 0.055, 0.0) };
        let steps = [Footstep { side: Side::Left, pose: Pose2::new(0.05, -0.02, 0.0) }];
        assert!(matches!(
            check_footsteps(&LegGeometry::hoap3(), &crossed, &steps),
            Err(PlanError::FootstepsCross { step: 0, .. })
        ));
    }

    #[test]
    fn bad_requests_are_rejected_with_reasons() {
        let p = GaitParams::default();
        let f = feet(p.foot_spacing_m);
        assert_eq!(plan_footsteps(&p, &LegGeometry::hoap3(), &Motion::forward(0, &p), &f), Err(PlanError::ZeroSteps));
        assert!(matches!(
            plan_footsteps(&p, &LegGeometry::hoap3(), &Motion::forward(p.max_steps + 1, &p), &f),
            Err(PlanError::TooManySteps { .. })
        ));
        assert!(matches!(
            plan_footsteps(&p, &LegGeometry::hoap3(), &Motion::Walk { steps: 2, step_length_m: 0.5 }, &f),
            Err(PlanError::StepLength { .. })
        ));
        assert!(matches!(plan_footsteps(&p, &LegGeometry::hoap3(), &Motion::Turn { angle_rad: 0.0 }, &f), Err(PlanError::TurnAngle { .. })));
        assert!(matches!(plan_footsteps(&p, &LegGeometry::hoap3(), &Motion::Turn { angle_rad: 7.0 }, &f), Err(PlanError::TurnAngle { .. })));
    }
}
