//! Random reachable CLIK targets (forward kinematics of random in-limit postures) and the timing of solving them,
//! shared by the criterion bench and the `clik_bench` example the Python comparison runs.
#![allow(dead_code, unreachable_pub)]

use std::time::Instant;

use arm_planner::clik::{solve, ClikConfig};
use arm_planner::hoap3::{Hoap3Arms, Side};
use arm_planner::{ArmChain, ArmVector, TaskSpace};
use nalgebra::{Isometry3, Unit, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// One target: the arm, the posture it came from, and the tool pose there.
#[derive(Debug)]
pub struct Target {
    pub side: Side,
    pub q_true: ArmVector,
    pub pose: Isometry3<f64>,
}

/// `n` targets alternating between the arms, postures uniform inside the limits shrunk by the solver's margin.
pub fn targets(arms: &Hoap3Arms, n: usize, seed: u64, margin: f64) -> Vec<Target> {
    let mut rng = StdRng::seed_from_u64(seed);
    (0..n)
        .map(|i| {
            let side = Side::BOTH[i % 2];
            let chain = &arms.arm(side).chain;
            let l = chain.limits();
            let q_true = ArmVector::from_fn(|k, _| rng.random_range(l[k].lower_rad + margin..l[k].upper_rad - margin));
            Target { side, q_true, pose: chain.forward(&q_true).0 }
        })
        .collect()
}

/// The grasp task: position plus the hand's approach axis (tool x).
pub fn grasp_task() -> TaskSpace {
    TaskSpace::PositionAxis { tool_axis: Unit::new_normalize(Vector3::x()) }
}

/// Timing of a batch of solves.
#[derive(Debug)]
pub struct Stats {
    pub n: usize,
    pub success: usize,
    pub median_us: f64,
    pub p99_us: f64,
    pub mean_us: f64,
    pub mean_iterations: f64,
}

/// Solves every target from the hanging posture (q = 0), timing each solve alone.
pub fn run(arms: &Hoap3Arms, targets: &[Target], task: &TaskSpace, cfg: &ClikConfig) -> Stats {
    let mut times = Vec::with_capacity(targets.len());
    let (mut success, mut iterations) = (0, 0);
    for t in targets {
        let chain = &arms.arm(t.side).chain;
        let start = Instant::now();
        let r = solve(chain, t.side.as_str(), task, &t.pose, &ArmVector::zeros(), cfg);
        times.push(start.elapsed().as_secs_f64() * 1e6);
        if let Ok(sol) = r {
            success += 1;
            iterations += sol.iterations;
        }
    }
    let mean_us = times.iter().sum::<f64>() / times.len().max(1) as f64;
    times.sort_by(f64::total_cmp);
    let pick = |p: f64| times.get(((times.len() as f64 - 1.0) * p).round() as usize).copied().unwrap_or(f64::NAN);
    Stats {
        n: targets.len(),
        success,
        median_us: pick(0.5),
        p99_us: pick(0.99),
        mean_us,
        mean_iterations: iterations as f64 / success.max(1) as f64,
    }
}
