//! CPU time (not wall time) of planning a 10-step walk and of one leg IK solve, read from the
//! thread's scheduler statistics so that the figure holds on a loaded machine.

use std::hint::black_box;

use gait_planner::leg_ik::{leg_fk, leg_ik, Transform};
use gait_planner::{GaitParams, LegGeometry, Motion, Side, StartState};

/// Nanoseconds this thread has run on a CPU (Linux `/proc/thread-self/schedstat`, first field).
fn thread_cpu_ns() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    text.split_whitespace().next()?.parse().ok()
}

fn per_call_ns(n: u32, mut f: impl FnMut()) -> Option<f64> {
    let t0 = thread_cpu_ns()?;
    for _ in 0..n {
        f();
    }
    Some((thread_cpu_ns()? - t0) as f64 / f64::from(n))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let robot = hoap3_kinematics::Robot::hoap3()?;
    let params = GaitParams::default();
    let planner = gait_planner::robot_model::planner(params.clone(), &robot)?;
    let start = StartState::nominal(&params);
    let hold = [0.0; gait_planner::JOINT_COUNT];
    let walk = Motion::forward(10, &params);
    let plan = planner.plan(&walk, &start, &hold)?;
    let samples = plan.samples.len();
    let checked = per_call_ns(200, || {
        black_box(planner.plan(black_box(&walk), &start, &hold).ok());
    });
    let unchecked = per_call_ns(200, || {
        black_box(planner.plan_unchecked(black_box(&walk), &start, &hold).ok());
    });
    let g = LegGeometry::hoap3();
    let q = [0.1, 0.05, -0.6, 1.2, -0.6, -0.05];
    let sole = leg_fk(&g, Side::Left, &q);
    let pelvis = Transform::identity();
    let ik = per_call_ns(1_000_000, || {
        black_box(leg_ik(black_box(&g), Side::Left, black_box(&pelvis), black_box(&sole)).ok());
    });
    let model_q = robot.zero_configuration();
    let fk = per_call_ns(100_000, || {
        black_box(robot.forward_kinematics(black_box(&model_q)).ok());
    });
    let show = |v: Option<f64>| v.map_or("n/a".to_string(), |ns| format!("{:.3} us", ns / 1000.0));
    println!("10-step walk, {samples} samples at {} Hz", params.sample_rate_hz);
    println!("plan (checked):   {}", show(checked));
    println!("plan (unchecked): {}", show(unchecked));
    println!("leg IK, one leg:  {}", show(ik));
    println!("model FK, all 28 joints (hoap3_kinematics): {}", show(fk));
    match pinocchio_fk_ns() {
        Some((all, one)) => println!(
            "Pinocchio from Python, same run (wall time): FK all frames {:.3} us, FK to one sole {:.3} us",
            all / 1000.0,
            one / 1000.0
        ),
        None => println!("Pinocchio: not measured (no .venv with pin, or its bench script failed)"),
    }
    Ok(())
}

/// Pinocchio's FK figures from the kinematics crate's bench script, run with the project venv.
fn pinocchio_fk_ns() -> Option<(f64, f64)> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let python = std::env::var_os("RCP_VENV")
        .map(|v| std::path::PathBuf::from(v).join("bin/python"))
        .unwrap_or_else(|| root.join(".venv/bin/python"));
    let script = root.join("nodes/hoap3_kinematics/benches/pinocchio_bench.py");
    let out = std::process::Command::new(python).arg(script).output().ok()?;
    if !out.status.success() {
        return None;
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).ok()?;
    Some((v.get("fk_all_frames_ns")?.as_f64()?, v.get("fk_one_frame_ns")?.as_f64()?))
}
