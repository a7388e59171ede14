//! GOTO routes expanded into real footsteps: every sole corner stays inside the corridor, the
//! route ends where it says, and each primitive is a plan the gait planner accepts.

mod common;

use gait_planner::footsteps::plan_footsteps;
use gait_planner::geometry::{sole_corners, wrap_angle};
use gait_planner::goto::{plan_goto, Corridor, GotoTarget, NavParams, Obstacle, Primitive, Wall};
use gait_planner::{Feet, GaitParams, LegGeometry, Pose2, StartState};

fn feet_at(body: &Pose2, spacing_m: f64) -> Feet {
    Feet {
        left: body.compose(&Pose2::new(0.0, spacing_m / 2.0, 0.0)),
        right: body.compose(&Pose2::new(0.0, -spacing_m / 2.0, 0.0)),
    }
}

/// All footsteps of a route, from the start feet on.
fn footprints(start: &Pose2, primitives: &[Primitive], params: &GaitParams) -> (Vec<Pose2>, Feet) {
    let g = LegGeometry::hoap3();
    let mut feet = feet_at(start, params.foot_spacing_m);
    let mut all = vec![feet.left, feet.right];
    for p in primitives {
        let steps = plan_footsteps(params, &g, &p.motion(), &feet).expect("footsteps");
        for s in steps {
            feet.set(s.side, s.pose);
            all.push(s.pose);
        }
    }
    (all, feet)
}

fn lunar_corridor() -> Corridor {
    Corridor {
        x_min_m: -0.5,
        x_max_m: 8.0,
        y_min_m: -0.75,
        y_max_m: 0.75,
        walls: vec![Wall { x1_m: 4.0, y1_m: 0.2, x2_m: 4.0, y2_m: 0.75 }],
    }
}

#[test]
fn routes_keep_every_sole_inside_the_corridor() {
    let params = GaitParams::default();
    let nav = NavParams::default();
    let g = LegGeometry::hoap3();
    let corridor = lunar_corridor();
    let antenna = Obstacle { id: "antenna".into(), x_m: 6.0, y_m: -0.3, radius_m: 0.04 };
    let cases = [
        (Pose2::new(0.0, 0.0, 0.0), GotoTarget::Point { x_m: 3.0, y_m: 0.5 }),
        (Pose2::new(0.0, -0.5, 2.0), GotoTarget::Point { x_m: 2.0, y_m: -0.6 }),
        (Pose2::new(1.0, 0.3, -3.0), GotoTarget::Object { x_m: 6.0, y_m: -0.3, radius_m: 0.04 }),
        (Pose2::new(5.0, 0.0, 1.5), GotoTarget::Point { x_m: 0.0, y_m: 0.0 }),
        (Pose2::new(7.0, 0.0, 0.0), GotoTarget::Point { x_m: 6.0, y_m: -0.3 }),
    ];
    for (start, target) in cases {
        let route = plan_goto(&start, &target, &corridor, std::slice::from_ref(&antenna), &nav, &params)
            .unwrap_or_else(|e| panic!("{target:?}: {e}"));
        let (soles, feet) = footprints(&start, &route.primitives, &params);
        for s in &soles {
            for c in sole_corners(s, g.sole_half_length_m, g.sole_half_width_m) {
                assert!(corridor.contains(c, 0.0), "{target:?}: sole corner {c:?} outside");
            }
        }
        // The feet end where the route says the body ends.
        let end = feet.centre();
        assert!(end.distance_to(&route.final_pose) < 1e-9, "{target:?}: feet end at {end:?}");
        assert!(wrap_angle(end.yaw_rad - route.final_pose.yaw_rad).abs() < 1e-9);
        if let GotoTarget::Object { x_m, y_m, .. } = target {
            let d = (x_m - end.x_m).hypot(y_m - end.y_m);
            assert!(d <= nav.approach_range_m + 1e-9, "ends {d} m from the object");
        }
        if let GotoTarget::Point { x_m, y_m } = target {
            let occupied = (x_m - antenna.x_m).hypot(y_m - antenna.y_m) < antenna.radius_m + nav.clearance_m;
            let d = (x_m - end.x_m).hypot(y_m - end.y_m);
            if occupied {
                assert!(d >= antenna.radius_m + nav.min_standoff_m - 1e-9, "walked into the object");
            } else {
                assert!(d < 1e-9, "{target:?}: ended {d} m away");
            }
        }
    }
}

#[test]
fn every_primitive_of_a_route_is_a_checked_gait_plan() {
    let params = GaitParams::default();
    let planner = common::planner();
    let route = plan_goto(
        &Pose2::new(0.0, 0.0, 0.0),
        &GotoTarget::Object { x_m: 1.2, y_m: -0.5, radius_m: 0.04 },
        &lunar_corridor(),
        &[],
        &NavParams::default(),
        &params,
    )
    .expect("route");
    assert!(route.primitives.len() >= 2);
    for p in &route.primitives {
        planner
            .plan(&p.motion(), &StartState::nominal(&params), &common::hold())
            .unwrap_or_else(|e| panic!("{p:?}: {e}"));
    }
}
