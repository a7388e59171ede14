//! Sends one goal to `/gait_planner` (walk, turn or GOTO) and prints what happens as JSON lines on
//! stdout: `goal` (accepted or rejected), each `feedback`, `cancel` when it asks to stop, and the
//! `result` with its status. The interop tests drive the node with it, since rclpy has no Python
//! types for the project's actions.
//!
//! `cargo run --release -p gait_planner --example gait_goal -- walk --steps 4`

use std::time::Duration;

use clap::{Parser, Subcommand};
use futures::StreamExt;
use rcp_common::ros2_client::action::ActionClientQosPolicies;
use rcp_common::ros2_client::{Name, NodeName, NodeOptions};
use rcp_common::qos;
use rcp_msgs::rcp::{GoToAction, GoToGoal, TurnAction, TurnGoal, WalkAction, WalkGoal};
use rcp_msgs::RosAction;
use serde_json::{json, Value};

#[derive(Debug, Parser)]
#[command(about = "Send one goal to /gait_planner and print feedback and result as JSON lines")]
struct Args {
    /// DDS domain (default: ROS_DOMAIN_ID, else 0).
    #[arg(long)]
    domain: Option<u16>,
    /// Cancel the goal once feedback reports this many steps done.
    #[arg(long, value_name = "N")]
    cancel_after_steps: Option<i64>,
    /// Give up (exit 2) if no result comes within this many seconds.
    #[arg(long, default_value_t = 300.0)]
    timeout_s: f64,
    #[command(subcommand)]
    goal: Goal,
}

#[derive(Debug, Subcommand)]
enum Goal {
    /// Walk N steps (negative: backward).
    Walk {
        #[arg(long, allow_hyphen_values = true)]
        steps: i32,
    },
    /// Turn in place (positive: left).
    Turn {
        #[arg(long, allow_hyphen_values = true)]
        angle_deg: f64,
    },
    /// Go to an object or a point of the odom frame.
    Goto {
        #[arg(long, default_value = "")]
        object: String,
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        x: f64,
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        y: f64,
    },
}

fn print(v: Value) {
    println!("{v}");
}

fn qos_policies() -> ActionClientQosPolicies {
    let service = qos::reliable(10);
    ActionClientQosPolicies {
        goal_service: service.clone(),
        result_service: service.clone(),
        cancel_service: service,
        feedback_subscription: qos::reliable(10),
        status_subscription: gait_planner::topics::status_qos(),
    }
}

async fn drive<A: RosAction>(
    node: &mut rcp_common::ros2_client::Node,
    name: &str,
    goal: A::Goal,
    args: &Args,
) -> anyhow::Result<i32> {
    let name = Name::parse(name).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let client = rcp_msgs::ros::create_action_client::<A>(node, &name, qos_policies())
        .map_err(|e| anyhow::anyhow!("action client: {e:?}"))?;
    rcp_common::matching::wait_for_action_server(&client, node).await;
    // The server's response writers may match this client a moment after it sees the server.
    tokio::time::sleep(Duration::from_millis(1000)).await;

    let (goal_id, response) = client.async_send_goal(goal).await.map_err(|e| anyhow::anyhow!("send goal: {e:?}"))?;
    print(json!({"event": "goal", "accepted": response.accepted}));
    if !response.accepted {
        return Ok(0);
    }
    let mut feedback = Box::pin(client.feedback_stream(goal_id));
    let result = client.async_request_result(goal_id);
    tokio::pin!(result);
    let mut cancel_sent = false;
    let deadline = tokio::time::sleep(Duration::from_secs_f64(args.timeout_s));
    tokio::pin!(deadline);
    loop {
        tokio::select! {
            r = &mut result => {
                let (status, result) = r.map_err(|e| anyhow::anyhow!("result: {e:?}"))?;
                let status = format!("{status:?}").to_lowercase();
                print(json!({"event": "result", "status": status, "result": serde_json::to_value(&result)?}));
                return Ok(0);
            }
            Some(f) = feedback.next() => {
                let Ok(f) = f else { continue };
                let v = serde_json::to_value(&f)?;
                let done = v.get("steps_done").and_then(Value::as_i64).unwrap_or(0);
                print(json!({"event": "feedback", "feedback": v}));
                if let Some(n) = args.cancel_after_steps {
                    if !cancel_sent && done >= n {
                        cancel_sent = true;
                        let r = client
                            .async_cancel_goal(goal_id, rcp_common::ros2_client::builtin_interfaces::Time::ZERO)
                            .await
                            .map_err(|e| anyhow::anyhow!("cancel: {e:?}"))?;
                        print(json!({"event": "cancel", "at_steps_done": done, "goals_canceling": r.goals_canceling.len()}));
                    }
                }
            }
            _ = &mut deadline => {
                print(json!({"event": "timeout", "after_s": args.timeout_s}));
                return Ok(2);
            }
        }
    }
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let domain = match args.domain {
        Some(d) => d,
        None => rcp_common::domain_from_env()?,
    };
    let context = rcp_common::open_context(domain)?;
    let node_name = NodeName::new("/", &format!("gait_goal_{}", std::process::id())).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let mut node = context.new_node(node_name, NodeOptions::new().enable_rosout(false)).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let spinner = node.spinner().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    tokio::spawn(async move { spinner.spin().await });
    let code = match &args.goal {
        Goal::Walk { steps } => drive::<WalkAction>(&mut node, gait_planner::topics::WALK_ACTION, WalkGoal { steps: *steps }, &args).await?,
        Goal::Turn { angle_deg } => {
            drive::<TurnAction>(&mut node, gait_planner::topics::TURN_ACTION, TurnGoal { angle_deg: *angle_deg }, &args).await?
        }
        Goal::Goto { object, x, y } => {
            let goal = GoToGoal { object_id: object.clone(), x_m: *x, y_m: *y };
            drive::<GoToAction>(&mut node, gait_planner::topics::GOTO_ACTION, goal, &args).await?
        }
    };
    std::process::exit(code);
}
