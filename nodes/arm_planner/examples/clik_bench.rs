//! Solves N random reachable targets and prints the timing as JSON; with `--targets FILE` also writes the targets
//! (side, posture, pose) so that another solver can be timed on the very same ones
//! (`benches/clik_pinocchio.py` does).
use std::io::Write;

use arm_planner::clik::ClikConfig;
use arm_planner::hoap3::Hoap3Arms;
use arm_planner::TaskSpace;

#[path = "../benches/clik_targets.rs"]
mod clik_targets;

fn main() -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let mut n = 10_000usize;
    let mut seed = 7u64;
    let mut targets_out = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--n" => n = args.next().ok_or("--n needs a value")?.parse()?,
            "--seed" => seed = args.next().ok_or("--seed needs a value")?.parse()?,
            "--targets" => targets_out = Some(args.next().ok_or("--targets needs a file")?),
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let arms = Hoap3Arms::hoap3()?;
    let cfg = ClikConfig::default();
    let targets = clik_targets::targets(&arms, n, seed, cfg.limit_margin_rad);
    if let Some(path) = targets_out {
        let rows: Vec<serde_json::Value> = targets
            .iter()
            .map(|t| {
                serde_json::json!({
                    "side": t.side.as_str(),
                    "q": t.q_true.as_slice(),
                    "position": t.pose.translation.vector.as_slice(),
                    "quaternion_xyzw": t.pose.rotation.coords.as_slice(),
                })
            })
            .collect();
        std::fs::write(&path, serde_json::to_string(&rows)?)?;
    }
    let mut out = serde_json::Map::new();
    for (name, task) in [("position_axis", clik_targets::grasp_task()), ("pose", TaskSpace::Pose)] {
        let s = clik_targets::run(&arms, &targets, &task, &cfg);
        out.insert(
            name.to_owned(),
            serde_json::json!({
                "n": s.n, "success": s.success, "median_us": s.median_us, "p99_us": s.p99_us,
                "mean_us": s.mean_us, "mean_iterations": s.mean_iterations,
            }),
        );
    }
    let cfg_json = serde_json::json!({
        "position_gain_dt": cfg.position_gain_dt, "orientation_gain_dt": cfg.orientation_gain_dt,
        "max_iterations": cfg.max_iterations, "restarts": cfg.restarts,
        "position_tolerance_m": cfg.position_tolerance_m, "orientation_tolerance_rad": cfg.orientation_tolerance_rad,
        "limit_margin_rad": cfg.limit_margin_rad, "max_step_rad": cfg.max_step_rad,
        "singular_value_threshold": cfg.dls.singular_value_threshold, "max_damping": cfg.dls.max_damping,
    });
    out.insert("config".to_owned(), cfg_json);
    writeln!(std::io::stdout(), "{}", serde_json::Value::Object(out))?;
    Ok(())
}
