//! The ROS edge of `/gait_planner`: the walk, turn and GOTO action servers, the robot's state from
//! `/joint_states`, `/odom`, `/detections` and what the hands hold (`/arm_planner/held_objects`), and the
//! streaming of plans on `/joint_trajectory`.
//!
//! One motion at a time. A goal is checked and planned whole (every primitive, every sample) before it is
//! accepted for motion ([`state::prepare_motion`]); the action servers ([`actions`]) answer goals and cancels;
//! a running motion ([`execute`]) follows its plans on the node's clock (`/clock` with `use_sim_time`) through
//! [`drive::Drive`], whose timeline rules are the pure [`crate::stream::Streamer`], and its end is confirmed by
//! the measured joints.

mod actions;
mod drive;
mod error;
mod execute;
mod state;

use std::sync::Arc;
use std::time::{Duration, Instant};

use hoap3_kinematics::Robot;
use rcp_common::clock::{ns_from_time, Clock};
use rcp_common::heartbeat::{self, LivenessTracker, Peers};
use rcp_common::{qos, read, RosNodeBuilder, Scenario, Shutdown};
use rcp_msgs::nav_msgs::Odometry;
use rcp_msgs::rcp::{GoToAction, HeldObjects, ObjectDetections, TrajectoryStatus, TurnAction, WalkAction};
use rcp_msgs::sensor_msgs::JointState;
use rcp_msgs::trajectory_msgs::JointTrajectory;
use tokio::sync::{broadcast, watch};
use tokio::task::JoinSet;

pub use actions::{Outcome, Progress};
pub use error::{GoalFailure, NodeError};

use crate::convert;
use crate::knowledge::Knowledge;
use crate::node_params::GaitNodeParams;
use crate::robot_model;
use crate::stream::MeasuredJoints;
use crate::topics;
use actions::{action_server, serve};
use state::{lock, Inputs, Measured, Shared};

/// The ROS node name.
pub const NODE_NAME: &str = "gait_planner";

/// How long the node's tasks get to end (each motion sends its stop) after the shutdown.
const DRAIN: Duration = Duration::from_secs(3);

/// What the node needs to run.
#[derive(Debug, Clone)]
pub struct NodeConfig {
    pub scenario: Scenario,
    pub node: RosNodeBuilder,
}

/// Runs `/gait_planner` until `shutdown`, then leaves the ROS graph.
pub async fn run(config: NodeConfig, shutdown: Shutdown) -> Result<(), NodeError> {
    let (mut node, params) = config.node.build::<GaitNodeParams>()?;
    let robot = Robot::hoap3()?;
    let planner = robot_model::planner(params.current().gait, &robot)?;
    let clock = Clock::for_node(&mut node)?;

    let (joints_tx, joints) = watch::channel(None);
    let (odom_tx, odom) = watch::channel(None);
    let (status, _) = broadcast::channel(256);
    let (peers_tx, peers) = watch::channel(Peers::new());
    let (executor_tx, executor) = watch::channel(None);
    let knowledge = Knowledge::from_scenario(&config.scenario);
    // Latest-value telemetry, best effort: a reliable reader that dies without leaving the graph holds the
    // simulator's send window until its lease ends (README, Known issues), stalling these topics for every
    // node; a best-effort one is never waited for. Only the newest joint state and pose are used.
    let joint_sub = node.subscription::<JointState>(topics::JOINT_STATES, &qos::sensor(10))?;
    let odom_sub = node.subscription::<Odometry>(topics::ODOM, &qos::sensor(10))?;
    let detection_sub = node.subscription::<ObjectDetections>(topics::DETECTIONS, &qos::reliable(10))?;
    let held_sub = node.subscription::<HeldObjects>(topics::HELD_OBJECTS, &qos::latched())?;
    let status_sub = node.subscription::<TrajectoryStatus>(topics::TRAJECTORY_STATUS, &qos::reliable(50))?;
    let beats = node.subscription(heartbeat::TOPIC, &heartbeat::qos())?;
    let trajectories = node.publisher::<JointTrajectory>(topics::JOINT_TRAJECTORY, &topics::trajectory_qos())?;

    let walk = Arc::new(action_server::<WalkAction>(&mut node)?);
    let turn = Arc::new(action_server::<TurnAction>(&mut node)?);
    let goto = Arc::new(action_server::<GoToAction>(&mut node)?);

    let inputs = Inputs { joints, odom, status: status.clone(), peers, executor };
    let shared =
        Arc::new(Shared::new(clock, params, robot, planner, knowledge, inputs, trajectories, shutdown.clone()));

    let mut tasks = JoinSet::new();
    tasks.spawn(read::until_shutdown(joint_sub, topics::JOINT_STATES, shutdown.clone(), move |msg: JointState| {
        match convert::joint_vector(&msg) {
            Ok(q) => {
                let joints = MeasuredJoints { q, stamp_ns: ns_from_time(&msg.header.stamp) };
                joints_tx.send_replace(Some(Measured { joints, arrived: Instant::now() }));
            }
            Err(e) => tracing::warn!(error = %e, "unusable /joint_states"),
        }
    }));
    tasks.spawn(read::until_shutdown(odom_sub, topics::ODOM, shutdown.clone(), move |msg: Odometry| {
        odom_tx.send_replace(Some(convert::odom_pose(&msg)));
    }));
    {
        let shared = shared.clone();
        tasks.spawn(read::until_shutdown(detection_sub, topics::DETECTIONS, shutdown.clone(), move |msg| {
            lock(&shared.knowledge).observe(&msg)
        }));
    }
    {
        let shared = shared.clone();
        tasks.spawn(read::until_shutdown(held_sub, topics::HELD_OBJECTS, shutdown.clone(), move |msg| {
            lock(&shared.knowledge).holding(&msg)
        }));
    }
    {
        // The executor is named before its status is passed on, so a motion that reads the status finds it.
        let peers = shared.peers.clone();
        tasks.spawn(read::with_info(status_sub, topics::TRAJECTORY_STATUS, shutdown.clone(), move |msg, info| {
            let incarnation = heartbeat::incarnation_of_writer(info.publisher_gid());
            if let Some(node) = peers.borrow().node_of(&incarnation) {
                if executor_tx.borrow().as_deref() != Some(node) {
                    tracing::info!(node, "trajectories are executed by this node: motions end when it stops beating");
                    executor_tx.send_replace(Some(node.to_owned()));
                }
            }
            // No receiver just means no motion is waiting for statuses now.
            let _ = status.send(msg);
        }));
    }
    {
        let until = shutdown.clone();
        let until = async move { until.wait().await };
        tasks.spawn(heartbeat::watch(beats, LivenessTracker::new(heartbeat::LOST_AFTER), until, move |change, now| {
            peers_tx.send_modify(|p| p.apply(&change, now))
        }));
    }
    serve::<WalkAction>(&mut tasks, walk, shared.clone());
    serve::<TurnAction>(&mut tasks, turn, shared.clone());
    serve::<GoToAction>(&mut tasks, goto, shared.clone());
    tracing::info!(actions = ?[topics::WALK_ACTION, topics::TURN_ACTION, topics::GOTO_ACTION], "gait planner ready");

    shutdown.wait().await;
    // Motions see the shutdown too and send their stop before they end.
    let drained = tokio::time::timeout(DRAIN, async { while tasks.join_next().await.is_some() {} }).await;
    if drained.is_err() {
        tracing::warn!(after_s = DRAIN.as_secs_f64(), "tasks still running at shutdown: ended");
        tasks.shutdown().await;
    }
    // Endpoints owned by the shared state go before the node, so DDS sees them leave.
    drop(shared);
    node.shutdown().await;
    Ok(())
}
