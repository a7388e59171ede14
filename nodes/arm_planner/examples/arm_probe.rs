//! Prints, as JSON, the arm planner's view of random HOAP-3 arm postures (tool pose, Jacobian, manipulability over
//! the position task and the position + approach-axis task) and the strategies it ranks for a few object points,
//! so that an independent model (Pinocchio, in tests/interop/test_arm.py) can check them.
use arm_planner::grasp::{GraspConfig, GraspType};
use arm_planner::hoap3::{Hoap3Arms, Side};
use arm_planner::manipulability::manipulability;
use arm_planner::selection::{rank_strategies, ArmsState};
use arm_planner::{ArmChain, ArmVector, TaskSpace};
use nalgebra::Vector3;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn main() -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
    let n: usize = std::env::args().nth(1).map_or(Ok(200), |a| a.parse())?;
    let arms = Hoap3Arms::hoap3()?;
    let cfg = GraspConfig::default();
    let task = cfg.task();
    let mut rng = StdRng::seed_from_u64(3);
    let mut postures = Vec::new();
    for i in 0..n {
        let side = Side::BOTH[i % 2];
        let chain = &arms.arm(side).chain;
        let l = chain.limits();
        let q = ArmVector::from_fn(|k, _| rng.random_range(l[k].lower_rad..l[k].upper_rad));
        let (pose, jac) = chain.forward(&q);
        postures.push(serde_json::json!({
            "side": side.as_str(),
            "joints": chain.joint_names(),
            "tool_frame": side.tool_frame(),
            "q": q.as_slice(),
            "position": pose.translation.vector.as_slice(),
            "quaternion_xyzw": pose.rotation.coords.as_slice(),
            "jacobian_rows": (0..6).map(|r| jac.row(r).iter().copied().collect::<Vec<f64>>()).collect::<Vec<_>>(),
            "w_position": manipulability(chain, &q, &TaskSpace::Position),
            "w_position_axis": manipulability(chain, &q, &task),
        }));
    }
    // Points in the side-grasp workspace: straight ahead of the chest (both arms), far left, far right.
    let objects = [
        Vector3::new(0.09, 0.0, 0.09),
        Vector3::new(0.06, 0.24, 0.06),
        Vector3::new(0.06, -0.24, 0.06),
        Vector3::new(0.15, 0.08, 0.12),
        Vector3::new(0.6, 0.0, 0.0),
    ];
    let mut rankings = Vec::new();
    for o in objects {
        let ranked = rank_strategies(&arms, &o, &ArmsState::zero(), &[GraspType::Side], &cfg);
        let entry = match ranked {
            Ok(list) => serde_json::json!({
                "object": o.as_slice(),
                "strategies": list.iter().map(|s| serde_json::json!({
                    "name": s.name, "side": s.side.as_str(), "manipulability": s.manipulability,
                    "contact_q": s.plan.contact_q.as_slice(),
                })).collect::<Vec<_>>(),
            }),
            Err(e) => serde_json::json!({ "object": o.as_slice(), "error": e.to_string() }),
        };
        rankings.push(entry);
    }
    let out = serde_json::json!({
        "approach_axis_tool": cfg.approach_axis_tool,
        "postures": postures,
        "rankings": rankings,
    });
    println!("{out}");
    Ok(())
}
