//! What the node's tasks share: the robot's latest state (joints, pose, what it has seen), the planner, the
//! trajectory publisher, and the single motion slot.

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Instant;

use hoap3_kinematics::Robot;
use rcp_common::clock::Clock;
use rcp_common::heartbeat::{Dependency, Peers};
use rcp_common::ros2_client::action_msgs::GoalId;
use rcp_common::ros2_client::Publisher;
use rcp_common::{ParamHandle, Shutdown};
use rcp_msgs::rcp::TrajectoryStatus;
use rcp_msgs::trajectory_msgs::JointTrajectory;
use tokio::sync::{broadcast, watch};

use super::GoalFailure;
use crate::geometry::Pose2;
use crate::joints::JointVector;
use crate::knowledge::Knowledge;
use crate::node_params::GaitNodeParams;
use crate::plan::{GaitPlanner, Plan, StartState};
use crate::request::{self, Request, Route};
use crate::robot_model;
use crate::session::{body_from_pelvis, Session};
use crate::stream::MeasuredJoints;

/// The last joint state: the joints, the robot's stamp on them, and when it arrived (wall clock, for its age).
#[derive(Debug, Clone, Copy)]
pub(super) struct Measured {
    pub joints: MeasuredJoints,
    pub arrived: Instant,
}

/// The motion holding the slot, and how to ask it to stop.
struct Active {
    goal: GoalId,
    cancel: watch::Sender<bool>,
}

pub(super) struct Shared {
    pub clock: Clock,
    pub params: ParamHandle<GaitNodeParams>,
    pub robot: Robot,
    pub planner: Mutex<GaitPlanner>,
    pub joints: watch::Receiver<Option<Measured>>,
    pub odom: watch::Receiver<Option<Pose2>>,
    pub knowledge: Mutex<Knowledge>,
    pub status: broadcast::Sender<TrajectoryStatus>,
    /// Every node that beats on `/rcp/heartbeat`.
    pub peers: watch::Receiver<Peers>,
    /// The node that answers trajectories (the writer of the latest status), once one has.
    pub executor: watch::Receiver<Option<String>>,
    pub trajectories: Publisher<JointTrajectory>,
    active: Mutex<Option<Active>>,
    pub shutdown: Shutdown,
}

pub(super) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A poisoned lock only means a panic elsewhere mid-update of plain data.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// The single motion slot, held by the goal that moves the robot; dropping it frees the slot.
pub(super) struct Claim {
    shared: Arc<Shared>,
    goal: GoalId,
}

impl Drop for Claim {
    fn drop(&mut self) {
        let mut active = lock(&self.shared.active);
        if active.as_ref().is_some_and(|a| a.goal == self.goal) {
            *active = None;
        }
    }
}

/// The robot's topics as the node reads them, for [`Shared::new`].
pub(super) struct Inputs {
    pub joints: watch::Receiver<Option<Measured>>,
    pub odom: watch::Receiver<Option<Pose2>>,
    pub status: broadcast::Sender<TrajectoryStatus>,
    pub peers: watch::Receiver<Peers>,
    pub executor: watch::Receiver<Option<String>>,
}



impl Shared {
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        clock: Clock,
        params: ParamHandle<GaitNodeParams>,
        robot: Robot,
        planner: GaitPlanner,
        knowledge: Knowledge,
        inputs: Inputs,
        trajectories: Publisher<JointTrajectory>,
        shutdown: Shutdown,
    ) -> Self {
        Shared {
            clock,
            params,
            robot,
            planner: Mutex::new(planner),
            joints: inputs.joints,
            odom: inputs.odom,
            knowledge: Mutex::new(knowledge),
            status: inputs.status,
            peers: inputs.peers,
            executor: inputs.executor,
            trajectories,
            active: Mutex::new(None),
            shutdown,
        }
    }

    /// Takes the motion slot for `goal`, with the receiver its cancel comes on; `None` while another motion runs.
    pub(super) fn claim(self: &Arc<Self>, goal: GoalId) -> Option<(Claim, watch::Receiver<bool>)> {
        let mut active = lock(&self.active);
        if active.is_some() {
            return None;
        }
        let (tx, rx) = watch::channel(false);
        *active = Some(Active { goal, cancel: tx });
        Some((Claim { shared: self.clone(), goal }, rx))
    }

    /// Asks the running motion to stop, if it is `goal`'s.
    pub(super) fn request_cancel(&self, goal: &GoalId) -> bool {
        let active = lock(&self.active);
        match active.as_ref() {
            Some(a) if &a.goal == goal => {
                a.cancel.send_replace(true);
                true
            }
            _ => false,
        }
    }

    /// The latest joint state, if it is recent enough to plan from.
    pub(super) fn measured(&self) -> Result<MeasuredJoints, GoalFailure> {
        let max_age_s = self.params.current().stream.joint_state_max_age_s;
        match *self.joints.borrow() {
            Some(m) if m.arrived.elapsed().as_secs_f64() <= max_age_s => Ok(m.joints),
            _ => Err(GoalFailure::NoJointStates { max_age_s }),
        }
    }

    /// The executor's current incarnation (a silent one too: a motion sent to it then fails at once); `None`
    /// before any trajectory was answered by a node that beats (the motion then goes by the acknowledgement and
    /// the joint states alone).
    pub(super) fn executor(&self) -> Option<Dependency> {
        let node = self.executor.borrow().clone()?;
        Dependency::of(&self.peers.borrow(), &node)
    }

    pub(super) fn pelvis_pose(&self) -> Result<Pose2, GoalFailure> {
        (*self.odom.borrow()).ok_or(GoalFailure::NoOdometry)
    }

    /// The planner for the current parameters (rebuilt when they changed since the last goal).
    pub(super) fn planner(&self, p: &GaitNodeParams) -> Result<GaitPlanner, GoalFailure> {
        let mut planner = lock(&self.planner);
        if planner.params() != &p.gait {
            *planner = robot_model::planner(p.gait.clone(), &self.robot).map_err(GoalFailure::Planner)?;
            tracing::info!("gait parameters changed: planner rebuilt");
        }
        Ok(planner.clone())
    }

    pub(super) fn publish(&self, msg: JointTrajectory) {
        if let Err(e) = self.trajectories.publish(msg) {
            tracing::warn!(error = %e, "publishing /joint_trajectory failed");
        }
    }
}

/// A goal checked and planned whole, ready to move the robot.
pub(super) struct PreparedMotion {
    pub params: GaitNodeParams,
    pub planner: GaitPlanner,
    pub route: Route,
    /// `None` when the route is empty (already there).
    pub session: Option<(Session, Plan)>,
}

/// Checks and plans `request` from the robot's current state.
pub(super) fn prepare_motion(shared: &Shared, request: &Request) -> Result<PreparedMotion, GoalFailure> {
    let params = shared.params.current();
    if shared.clock.now_ns() <= 0 {
        return Err(GoalFailure::NoClock);
    }
    let q = shared.measured()?.q;
    let pelvis = shared.pelvis_pose()?;
    let body = body_from_pelvis(&params.gait, &pelvis);
    let route = {
        let knowledge = lock(&shared.knowledge);
        request::prepare(request, &body, &knowledge, &params.route())?
    };
    let planner = shared.planner(&params)?;
    let session = start_session(&planner, &route, &q, pelvis)?;
    Ok(PreparedMotion { params, planner, route, session })
}

/// The session of `route` from the posture `q` and the pelvis pose `pelvis`; `None` for an empty route.
pub(super) fn start_session(
    planner: &GaitPlanner,
    route: &Route,
    q: &JointVector,
    pelvis: Pose2,
) -> Result<Option<(Session, Plan)>, GoalFailure> {
    if route.primitives.is_empty() {
        return Ok(None);
    }
    let start = StartState::from_joints(planner.geometry(), q)?;
    Ok(Some(Session::start(planner, &route.primitives, &start, q, pelvis, 0.0)?))
}
