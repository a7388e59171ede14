//! A scriptable client of `/arm_planner` for tests and for trying the node by hand: reads one JSON command per
//! line on stdin, drives the service and actions, and prints JSON lines (feedback, then one final line per
//! command). Also prints the simulator's object truth (`/sim/object_poses`), which rclpy cannot decode.
//!
//! ```text
//! {"cmd": "strategies", "object_id": "antenna"}
//! {"cmd": "grab", "object_id": "antenna", "strategy": "", "cancel_after_s": null}
//! {"cmd": "drop", "object_id": "antenna", "place": [0.09, 0.0, 0.0]}
//! {"cmd": "head", "relative": false, "pan_deg": 10.0, "tilt_deg": 5.0}
//! {"cmd": "truth"}
//! {"cmd": "quit"}
//! ```
//! Final lines: `{"event": "response", ...}`, `{"event": "result", "status": ..., "result": {...}}`,
//! `{"event": "truth", "objects": {...}, "base": {...} or null}` (base: `/sim/ground_truth`) or `{"event": "error", "reason": ...}`. The first line is
//! `{"event": "ready"}` once the node's service and actions are discovered. A goal command with
//! `"background": true` runs alongside the next commands (the gateway's COMBINE); give it a `"tag"`, which every
//! line about it carries.
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use futures::StreamExt;
use rcp_msgs::geometry_msgs::{Point, PoseStamped};
use rcp_msgs::rcp::{DropAction, DropGoal, GrabAction, GrabGoal, ListGrabStrategiesRequest, ListGrabStrategiesService, MoveHeadAction, MoveHeadGoal};
use rcp_msgs::tf2_msgs::TFMessage;
use rcp_common::matching::{wait_for_action_server, wait_for_service};
use rcp_msgs::RosAction;
use ros2_client::action::{ActionClientQosPolicies, GoalStatusEnum};
use ros2_client::qos::{Durability, History, QosProfile};
use ros2_client::{ActionClient, Message, Name, Node, NodeName, NodeOptions};
use serde::Deserialize;
use serde_json::{json, Value};

/// A goal that gets no result in this long has failed.
const GOAL_TIMEOUT: Duration = Duration::from_secs(120);
/// Discovery of the node's endpoints.
const DISCOVERY_TIMEOUT: Duration = Duration::from_secs(30);

#[derive(Debug, Deserialize)]
// (serde cannot deny unknown fields together with `flatten`.)
#[serde(tag = "cmd", rename_all = "snake_case")]
enum Command {
    Strategies { object_id: String },
    Grab { object_id: String, #[serde(default)] strategy: String, #[serde(flatten)] run: Run },
    Drop {
        object_id: String,
        #[serde(default)]
        place: Option<[f64; 3]>,
        #[serde(default)]
        strategy: String,
        #[serde(flatten)]
        run: Run,
    },
    Head { #[serde(default)] relative: bool, pan_deg: f64, tilt_deg: f64, #[serde(flatten)] run: Run },
    Truth,
    Quit,
}

/// How a goal command runs.
#[derive(Debug, Clone, Default, Deserialize)]
struct Run {
    /// Cancel the goal this long after sending it.
    #[serde(default)]
    cancel_after_s: Option<f64>,
    /// Do not wait for the result before reading the next command.
    #[serde(default)]
    background: bool,
    /// Carried by every line about this goal.
    #[serde(default)]
    tag: String,
}

fn emit(v: Value) {
    println!("{v}");
}

fn emit_tagged(tag: &str, mut v: Value) {
    if let Value::Object(m) = &mut v {
        m.insert("tag".into(), Value::String(tag.to_owned()));
    }
    emit(v);
}

/// ROS 2's service default (reliable, volatile), as the gateway and rclpy use.
fn service_qos() -> QosProfile {
    reliable()
}

fn reliable() -> QosProfile {
    QosProfile::publisher_default().durability(Durability::Volatile).history(History::KeepLast { depth: 10 })
}

fn client_qos() -> ActionClientQosPolicies {
    ActionClientQosPolicies {
        goal_service: service_qos(),
        result_service: service_qos(),
        cancel_service: service_qos(),
        feedback_subscription: reliable(),
        status_subscription: reliable().durability(Durability::TransientLocal),
    }
}

type Client<A> = ActionClient<<A as RosAction>::Goal, <A as RosAction>::Result, <A as RosAction>::Feedback>;

fn status_name(s: GoalStatusEnum) -> &'static str {
    match s {
        GoalStatusEnum::Succeeded => "succeeded",
        GoalStatusEnum::Canceled => "canceled",
        GoalStatusEnum::Aborted => "aborted",
        _ => "other",
    }
}

/// Sends one goal, prints its feedback, cancels it after `cancel_after_s` if asked, prints the result.
async fn run_goal<A>(client: Arc<Client<A>>, goal: A::Goal, run: Run)
where
    A: RosAction,
    A::Goal: Message + Clone + Send + Sync + 'static,
    A::Result: Message + Clone + serde::Serialize + Send + Sync + 'static,
    A::Feedback: Message + serde::Serialize + Send + Sync + 'static,
{
    let work = async {
        let (goal_id, response) = client.async_send_goal(goal).await.map_err(|e| format!("send goal: {e:?}"))?;
        if !response.accepted {
            return Err("goal rejected".to_owned());
        }
        let feedback = async {
            let stream = client.feedback_stream(goal_id);
            futures::pin_mut!(stream);
            while let Some(f) = stream.next().await {
                if let Ok(f) = f {
                    emit_tagged(&run.tag, json!({"event": "feedback", "feedback": f}));
                }
            }
        };
        let cancel = async {
            if let Some(s) = run.cancel_after_s {
                tokio::time::sleep(Duration::from_secs_f64(s)).await;
                let r = client.async_cancel_goal(goal_id, ros2_client::builtin_interfaces::Time::ZERO).await;
                let accepted = r.map(|c| !c.goals_canceling.is_empty()).unwrap_or(false);
                emit_tagged(&run.tag, json!({"event": "cancel_sent", "accepted": accepted}));
            }
            futures::future::pending::<()>().await;
        };
        let result = client.async_request_result(goal_id);
        tokio::select! {
            r = result => r.map_err(|e| format!("result: {e:?}")),
            () = feedback => Err("feedback stream ended".to_owned()),
            () = cancel => Err("unreachable".to_owned()),
        }
    };
    match tokio::time::timeout(GOAL_TIMEOUT, work).await {
        Ok(Ok((status, result))) => {
            emit_tagged(&run.tag, json!({"event": "result", "status": status_name(status), "result": result}));
        }
        Ok(Err(reason)) => emit_tagged(&run.tag, json!({"event": "error", "reason": reason})),
        Err(_) => emit_tagged(&run.tag, json!({"event": "error", "reason": "no result in time"})),
    }
}

async fn spawn_or_wait(background: bool, f: impl std::future::Future<Output = ()> + Send + 'static) {
    if background {
        tokio::spawn(f);
    } else {
        f.await;
    }
}

fn node(domain: u16) -> Result<Node, Box<dyn std::error::Error>> {
    let context = rcp_common::open_context(domain)?;
    let mut node = context.new_node(NodeName::new("/", &format!("arm_client_{}", std::process::id()))?, NodeOptions::new())?;
    let spinner = node.spinner()?;
    tokio::spawn(async move {
        let _ = spinner.spin().await;
    });
    Ok(node)
}

#[tokio::main]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut node = node(rcp_common::domain_from_env()?)?;
    let ns = "/arm_planner";
    let grab: Arc<Client<GrabAction>> =
        Arc::new(rcp_msgs::ros::create_action_client::<GrabAction>(&mut node, &Name::new(ns, "grab")?, client_qos())?);
    let drop: Arc<Client<DropAction>> =
        Arc::new(rcp_msgs::ros::create_action_client::<DropAction>(&mut node, &Name::new(ns, "drop")?, client_qos())?);
    let head: Arc<Client<MoveHeadAction>> = Arc::new(rcp_msgs::ros::create_action_client::<MoveHeadAction>(
        &mut node,
        &Name::new(ns, "move_head")?,
        client_qos(),
    )?);
    let strategies = rcp_msgs::ros::create_client::<ListGrabStrategiesService>(
        &mut node,
        &Name::new(ns, "list_grab_strategies")?,
        service_qos(),
        service_qos(),
    )?;
    let truth_topic = rcp_msgs::ros::create_topic::<TFMessage>(&node, &Name::new("/sim", "object_poses")?, &reliable())?;
    let truth_sub = node.create_subscription::<TFMessage>(&truth_topic, Some(reliable()))?;
    let truth: Arc<Mutex<Option<BTreeMap<String, Value>>>> = Arc::default();
    tokio::spawn({
        let truth = Arc::clone(&truth);
        async move {
            let stream = truth_sub.async_stream();
            futures::pin_mut!(stream);
            while let Some(Ok((m, _))) = stream.next().await {
                let objects = m
                    .transforms
                    .iter()
                    .map(|t| {
                        let (v, r) = (&t.transform.translation, &t.transform.rotation);
                        (t.child_frame_id.clone(), json!({"position": [v.x, v.y, v.z], "quaternion_xyzw": [r.x, r.y, r.z, r.w]}))
                    })
                    .collect();
                *truth.lock().unwrap_or_else(std::sync::PoisonError::into_inner) = Some(objects);
            }
        }
    });

    // The robot's true base pose (`/sim/ground_truth`), reported with the object truth as the `"base"` entry.
    let base_topic = rcp_msgs::ros::create_topic::<PoseStamped>(&node, &Name::new("/sim", "ground_truth")?, &reliable())?;
    let base_sub = node.create_subscription::<PoseStamped>(&base_topic, Some(reliable()))?;
    let base: Arc<Mutex<Option<Value>>> = Arc::default();
    tokio::spawn({
        let base = Arc::clone(&base);
        async move {
            let stream = base_sub.async_stream();
            futures::pin_mut!(stream);
            while let Some(Ok((m, _))) = stream.next().await {
                let (p, q) = (&m.pose.position, &m.pose.orientation);
                *base.lock().unwrap_or_else(std::sync::PoisonError::into_inner) =
                    Some(json!({"position": [p.x, p.y, p.z], "quaternion_xyzw": [q.x, q.y, q.z, q.w]}));
            }
        }
    });

    let discovered = tokio::time::timeout(DISCOVERY_TIMEOUT, async {
        wait_for_action_server(&grab, &node).await;
        wait_for_action_server(&drop, &node).await;
        wait_for_action_server(&head, &node).await;
        wait_for_service(&strategies, &node).await;
    })
    .await;
    if discovered.is_err() {
        emit(json!({"event": "error", "reason": "arm planner not discovered"}));
        return Ok(());
    }
    emit(json!({"event": "ready"}));

    // Stdin on a thread: tokio's stdin needs a feature the workspace does not enable.
    let (tx, mut rx) = tokio::sync::mpsc::channel::<String>(16);
    std::thread::spawn(move || {
        for line in std::io::stdin().lines() {
            let Ok(line) = line else { break };
            if tx.blocking_send(line).is_err() {
                break;
            }
        }
    });
    while let Some(line) = rx.recv().await {
        if line.trim().is_empty() {
            continue;
        }
        let cmd: Command = match serde_json::from_str(&line) {
            Ok(c) => c,
            Err(e) => {
                emit(json!({"event": "error", "reason": format!("bad command: {e}")}));
                continue;
            }
        };
        match cmd {
            Command::Strategies { object_id } => {
                match tokio::time::timeout(GOAL_TIMEOUT, strategies.async_call_service(ListGrabStrategiesRequest { object_id })).await {
                    Ok(Ok(r)) => emit(json!({"event": "response", "response": r})),
                    Ok(Err(e)) => emit(json!({"event": "error", "reason": format!("{e:?}")})),
                    Err(_) => emit(json!({"event": "error", "reason": "no response in time"})),
                }
            }
            Command::Grab { object_id, strategy, run } => {
                spawn_or_wait(run.background, run_goal::<GrabAction>(Arc::clone(&grab), GrabGoal { object_id, strategy }, run)).await;
            }
            Command::Drop { object_id, place, strategy, run } => {
                let goal = DropGoal {
                    object_id,
                    use_place_position: place.is_some(),
                    place_position: place.map(|[x, y, z]| Point { x, y, z }).unwrap_or_default(),
                    strategy,
                };
                spawn_or_wait(run.background, run_goal::<DropAction>(Arc::clone(&drop), goal, run)).await;
            }
            Command::Head { relative, pan_deg, tilt_deg, run } => {
                let goal = MoveHeadGoal { relative, pan_deg, tilt_deg };
                spawn_or_wait(run.background, run_goal::<MoveHeadAction>(Arc::clone(&head), goal, run)).await;
            }
            Command::Truth => {
                let got = tokio::time::timeout(DISCOVERY_TIMEOUT, async {
                    loop {
                        if let Some(t) = truth.lock().unwrap_or_else(std::sync::PoisonError::into_inner).clone() {
                            return t;
                        }
                        tokio::time::sleep(Duration::from_millis(20)).await;
                    }
                })
                .await;
                match got {
                    Ok(objects) => {
                        let base = base.lock().unwrap_or_else(std::sync::PoisonError::into_inner).clone();
                        emit(json!({"event": "truth", "objects": objects, "base": base}));
                    }
                    Err(_) => emit(json!({"event": "error", "reason": "no /sim/object_poses"})),
                }
            }
            Command::Quit => break,
        }
    }
    Ok(())
}
