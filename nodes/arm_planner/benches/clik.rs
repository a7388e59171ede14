//! CLIK solve time on the HOAP-3 arms: 10k random reachable targets (median, p99, success rate), then criterion
//! timing of solves cycling over a fixed set of targets.
use arm_planner::clik::{solve, ClikConfig};
use arm_planner::hoap3::Hoap3Arms;
use arm_planner::{ArmVector, TaskSpace};
use criterion::{criterion_group, criterion_main, Criterion};

#[path = "clik_targets.rs"]
mod clik_targets;

fn report(arms: &Hoap3Arms, cfg: &ClikConfig) {
    let targets = clik_targets::targets(arms, 10_000, 7, cfg.limit_margin_rad);
    for (name, task) in [("position+approach axis", clik_targets::grasp_task()), ("full pose", TaskSpace::Pose)] {
        let s = clik_targets::run(arms, &targets, &task, cfg);
        println!(
            "CLIK {name}: {} targets, success {:.2} %, median {:.1} us, p99 {:.1} us, mean {:.1} us, {:.1} iterations",
            s.n,
            100.0 * s.success as f64 / s.n as f64,
            s.median_us,
            s.p99_us,
            s.mean_us,
            s.mean_iterations
        );
    }
}

fn bench(c: &mut Criterion) {
    let arms = Hoap3Arms::hoap3().expect("embedded model");
    let cfg = ClikConfig::default();
    report(&arms, &cfg);
    let targets = clik_targets::targets(&arms, 256, 11, cfg.limit_margin_rad);
    let task = clik_targets::grasp_task();
    let mut i = 0;
    c.bench_function("clik_solve_position_axis", |b| {
        b.iter(|| {
            let t = &targets[i % targets.len()];
            i += 1;
            solve(&arms.arm(t.side).chain, t.side.as_str(), &task, &t.pose, &ArmVector::zeros(), &cfg).is_ok()
        });
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
