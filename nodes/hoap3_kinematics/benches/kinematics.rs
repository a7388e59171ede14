//! Per-call cost of FK (every frame, one frame), a frame Jacobian and the CoM on the HOAP-3 model, with
//! Pinocchio's figures for the same operations measured in the same run (benches/pinocchio_bench.py, when the
//! project's Python venv is there) and the ratio.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use criterion::Criterion;
use hoap3_kinematics::nalgebra::Matrix6xX;
use hoap3_kinematics::{names, Robot};
use rand::{rngs::StdRng, Rng, SeedableRng};

const FRAME: &str = names::L_SOLE;

fn configurations(robot: &Robot) -> Vec<Vec<f64>> {
    let mut rng = StdRng::seed_from_u64(1);
    (0..256)
        .map(|_| {
            robot
                .joints()
                .iter()
                .map(|j| rng.random_range(j.limits().lower_rad..=j.limits().upper_rad))
                .collect()
        })
        .collect()
}

/// The operations, each one call on configuration `q`; shared by criterion and the summary table.
struct Ops {
    robot: Robot,
    qs: Vec<Vec<f64>>,
    frame: hoap3_kinematics::FrameIndex,
}

type Op = fn(&Ops, &[f64], &mut Scratch);

struct Scratch {
    poses: hoap3_kinematics::FramePoses,
    jacobian: Matrix6xX<f64>,
}

const OPS: [(&str, &str, Op); 5] = [
    ("fk_all_frames", "fk_all_frames_ns", |o, q, s| {
        o.robot
            .forward_kinematics_into(q, &mut s.poses)
            .expect("fk");
    }),
    ("fk_one_frame", "fk_one_frame_ns", |o, q, _| {
        black_box(o.robot.frame_pose(q, o.frame()).expect("pose"));
    }),
    ("frame_jacobian", "frame_jacobian_ns", |o, q, s| {
        o.robot
            .frame_jacobian_into(q, o.frame(), &mut s.jacobian)
            .expect("jacobian");
    }),
    ("center_of_mass", "center_of_mass_ns", |o, q, s| {
        o.robot
            .forward_kinematics_into(q, &mut s.poses)
            .expect("fk");
        black_box(o.robot.center_of_mass_from_poses(&s.poses).expect("com"));
    }),
    ("fk_all_then_jacobian_from_poses", "", |o, q, s| {
        o.robot
            .forward_kinematics_into(q, &mut s.poses)
            .expect("fk");
        o.robot
            .frame_jacobian_from_poses(&s.poses, o.frame(), &mut s.jacobian)
            .expect("jacobian");
    }),
];

impl Ops {
    fn frame(&self) -> hoap3_kinematics::FrameIndex {
        self.frame
    }
    fn scratch(&self) -> Scratch {
        Scratch {
            poses: self.robot.new_frame_poses(),
            jacobian: Matrix6xX::zeros(self.robot.dof()),
        }
    }
}

/// Best of several batches, ns per call: the summary's own figure, comparable with the Python script's method.
fn per_call_ns(ops: &Ops, op: Op) -> f64 {
    let mut scratch = ops.scratch();
    let n = ops.qs.len();
    let calls = 200_000;
    (0..7)
        .map(|_| {
            let t0 = Instant::now();
            for i in 0..calls {
                op(ops, black_box(&ops.qs[i % n]), &mut scratch);
            }
            t0.elapsed().as_secs_f64() / calls as f64 * 1e9
        })
        .fold(f64::INFINITY, f64::min)
}

fn pinocchio_figures() -> Result<serde_json::Value, String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let python = std::env::var_os("RCP_VENV")
        .map(|v| PathBuf::from(v).join("bin/python"))
        .unwrap_or_else(|| root.join(".venv/bin/python"));
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/pinocchio_bench.py");
    let out = Command::new(&python)
        .arg(&script)
        .output()
        .map_err(|e| format!("cannot run {}: {e}", python.display()))?;
    if !out.status.success() {
        return Err(format!(
            "{} failed: {}",
            script.display(),
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    serde_json::from_slice(&out.stdout)
        .map_err(|e| format!("{} printed no JSON: {e}", script.display()))
}

fn main() {
    let robot = Robot::hoap3().expect("the embedded URDF builds");
    let qs = configurations(&robot);
    let frame = robot.frame_index(FRAME).expect("the bench frame exists");
    let ops = Ops { robot, qs, frame };

    let mut criterion = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .configure_from_args();
    {
        let mut group = criterion.benchmark_group("hoap3");
        for (name, _, op) in OPS {
            let mut scratch = ops.scratch();
            let mut i = 0;
            group.bench_function(name, |b| {
                b.iter(|| {
                    i = (i + 1) % ops.qs.len();
                    op(&ops, black_box(&ops.qs[i]), &mut scratch)
                })
            });
        }
        group.finish();
    }
    criterion.final_summary();

    // `cargo test --benches` runs this binary in test mode, and `--profile-time` is for profiling one
    // benchmark: no summary then.
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|a| a == "--bench") && !args.iter().any(|a| a == "--profile-time") {
        let pinocchio = pinocchio_figures();
        if let Err(why) = &pinocchio {
            eprintln!("Pinocchio figures unavailable: {why}");
        }
        println!(
            "\nper call, HOAP-3 ({} joints, {} frames), frame {FRAME}:",
            ops.robot.dof(),
            ops.robot.frames().len()
        );
        println!(
            "{:<34} {:>12} {:>22} {:>8}",
            "operation", "this crate", "Pinocchio (Python)", "ratio"
        );
        for (name, key, op) in OPS {
            let ours = per_call_ns(&ops, op);
            let theirs = pinocchio
                .as_ref()
                .ok()
                .and_then(|p| p.get(key))
                .and_then(serde_json::Value::as_f64);
            match theirs {
                Some(t) => println!("{name:<34} {ours:>9.0} ns {t:>19.0} ns {:>7.1}x", t / ours),
                None => println!("{name:<34} {ours:>9.0} ns {:>22} {:>8}", "-", "-"),
            }
        }
        if let Some(overhead) = pinocchio
            .as_ref()
            .ok()
            .and_then(|p| p.get("python_call_overhead_ns"))
            .and_then(serde_json::Value::as_f64)
        {
            println!(
                "(a bare Python function call costs {overhead:.0} ns of each Pinocchio figure)"
            );
        }
    }
}
