//! Benchmarks: planning a 10-step walk at 200 Hz (footsteps, preview-controlled CoM, swing feet,
//! leg IK and every check), the preview gains, and one leg IK solve.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use gait_planner::leg_ik::{leg_fk, leg_ik, Transform};
use gait_planner::{GaitParams, GaitPlanner, LegGeometry, Motion, Side, StartState, JOINT_COUNT};

fn planning(c: &mut Criterion) {
    let params = GaitParams::default();
    let planner = GaitPlanner::hoap3(params.clone()).expect("planner");
    let start = StartState::nominal(&params);
    let hold = [0.0; JOINT_COUNT];
    let walk = Motion::forward(10, &params);
    // Non-leg joints at zero are inside the limits except the shoulder rolls' bounds with
    // margin; plan_unchecked is timed beside the full plan so that the checks' cost shows.
    let mut hold_ok = hold;
    hold_ok[12] = 0.05;
    hold_ok[14] = 0.1;
    hold_ok[16] = -0.2;
    hold_ok[20] = -0.1;
    hold_ok[22] = -0.2;
    planner.plan(&walk, &start, &hold_ok).expect("benchmark plan is valid");
    c.bench_function("plan_10_steps_200hz_checked", |b| {
        b.iter(|| planner.plan(black_box(&walk), black_box(&start), black_box(&hold_ok)).expect("plan"))
    });
    c.bench_function("plan_10_steps_200hz_unchecked", |b| {
        b.iter(|| planner.plan_unchecked(black_box(&walk), black_box(&start), black_box(&hold_ok)).expect("plan"))
    });
    c.bench_function("plan_turn_90deg_200hz_checked", |b| {
        b.iter(|| planner.plan(black_box(&Motion::turn_degrees(90.0)), &start, &hold_ok).expect("plan"))
    });
    c.bench_function("preview_gains_and_planner_setup", |b| {
        b.iter(|| GaitPlanner::hoap3(black_box(params.clone())).expect("planner"))
    });
}

fn ik(c: &mut Criterion) {
    let g = LegGeometry::hoap3();
    let q = [0.1, 0.05, -0.6, 1.2, -0.6, -0.05];
    let pelvis = Transform::identity();
    let sole = leg_fk(&g, Side::Left, &q);
    c.bench_function("leg_ik_one_leg", |b| {
        b.iter(|| leg_ik(black_box(&g), Side::Left, black_box(&pelvis), black_box(&sole)).expect("ik"))
    });
    c.bench_function("leg_fk_one_leg", |b| b.iter(|| leg_fk(black_box(&g), Side::Left, black_box(&q))));
}

criterion_group!(benches, planning, ik);
criterion_main!(benches);
