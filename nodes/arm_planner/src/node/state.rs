//! The node's shared state: what the subscriptions last heard, what the hands hold, which goal owns the arms
//! and the head, and the endpoints motions are sent through. Locks are held only to copy or update.
use std::collections::BTreeMap;
use std::sync::{Mutex, MutexGuard};

use hoap3_kinematics::{names, Robot};
use nalgebra::Isometry3;
use rcp_common::clock::Clock;
use rcp_common::heartbeat::{Dependency, Peers};
use rcp_common::{ParamHandle, Shutdown};
use rcp_msgs::rcp::TrajectoryStatus;
use rcp_msgs::trajectory_msgs::JointTrajectory as RosTrajectory;
use ros2_client::Publisher;
use tokio::sync::{broadcast, watch};

use crate::hoap3::{Hoap3Arms, Side};
use crate::node::params::ArmPlannerParams;
use crate::node::requests::{JointPositions, PlanContext, RequestError};
use crate::node::world::{Catalogue, DetectionMemory, Holdings};

/// What the node knows, copied out for planning.
#[derive(Debug, Clone, Default)]
pub struct Snapshot {
    /// Latest `/joint_states`.
    pub joints: JointPositions,
    /// Latest `/odom` pose of `base_link`.
    pub odom: Option<Isometry3<f64>>,
    /// Latest sightings.
    pub memory: DetectionMemory,
    /// What the hands hold.
    pub holdings: Holdings,
    /// Simulator truth: object base poses in the world.
    pub truth_objects: BTreeMap<String, Isometry3<f64>>,
    /// Simulator truth: `base_link` in the world.
    pub truth_base: Option<Isometry3<f64>>,
}

/// A snapshot together with arm chains built for its waist pitch, ready to plan against.
#[derive(Debug)]
pub struct Planning {
    /// The state.
    pub snapshot: Snapshot,
    /// Arms at the snapshot's waist pitch.
    pub arms: Hoap3Arms,
    /// Parameters in force.
    pub params: ArmPlannerParams,
}

impl Planning {
    /// The borrowed view the request planners take.
    #[must_use]
    pub fn ctx<'a>(&'a self, catalogue: &'a Catalogue) -> PlanContext<'a> {
        PlanContext {
            arms: &self.arms,
            params: &self.params,
            catalogue,
            memory: &self.snapshot.memory,
            holdings: &self.snapshot.holdings,
            odom: self.snapshot.odom.as_ref(),
            joints: &self.snapshot.joints,
        }
    }
}

/// Shared by every task of the node.
pub struct Shared {
    state: Mutex<Snapshot>,
    /// Parameters.
    pub params: ParamHandle<ArmPlannerParams>,
    /// The robot model.
    pub robot: Robot,
    /// Object models.
    pub catalogue: Catalogue,
    /// Node clock (sim time when asked).
    pub clock: Clock,
    /// `/joint_trajectory`.
    pub trajectories: Publisher<RosTrajectory>,
    /// `/joint_trajectory_status`, fanned out to running motions.
    pub status_tx: broadcast::Sender<TrajectoryStatus>,
    /// Node shutdown.
    pub shutdown: Shutdown,
    /// Every node that beats on `/rcp/heartbeat`.
    pub peers: watch::Sender<Peers>,
    /// What the hands hold (object id, hand), for `/arm_planner/held_objects`; set by [`Shared::update_holdings`].
    pub held: watch::Sender<Vec<(String, Side)>>,
    /// The node that answers trajectories (the writer of the latest status), once one has.
    executor: Mutex<Option<String>>,
    arm_owner: Mutex<Option<String>>,
    head_owner: Mutex<Option<String>>,
    last_stamp_ns: Mutex<i64>,
}

impl std::fmt::Debug for Shared {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shared").finish_non_exhaustive()
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A poisoned lock only means a task panicked between plain field updates; the data is still whole.
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Which of the two motion resources a goal takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Resource {
    /// Both arms and grippers (one arm motion at a time).
    Arms,
    /// Head pan and tilt (may move alongside the arms).
    Head,
}

/// Holds a resource until dropped.
#[derive(Debug)]
pub struct Claim<'a> {
    slot: &'a Mutex<Option<String>>,
}

impl Drop for Claim<'_> {
    fn drop(&mut self) {
        *lock(self.slot) = None;
    }
}

impl Shared {
    /// A status was written by the participant `incarnation`: the node beating with it executes the trajectories.
    pub fn answered_by(&self, incarnation: &str) {
        let peers = self.peers.borrow();
        let Some(node) = peers.node_of(incarnation) else { return };
        let mut executor = lock(&self.executor);
        if executor.as_deref() != Some(node) {
            tracing::info!(node, "trajectories are executed by this node: motions end when it stops beating");
            *executor = Some(node.to_owned());
        }
    }

    /// The executor as it beats now; `None` before a node that beats answered a trajectory.
    #[must_use]
    pub fn executor(&self) -> Option<Dependency> {
        let node = lock(&self.executor).clone()?;
        Dependency::of(&self.peers.borrow(), &node)
    }

    /// The shared state around the endpoints.
    #[must_use]
    pub fn new(
        params: ParamHandle<ArmPlannerParams>,
        robot: Robot,
        catalogue: Catalogue,
        clock: Clock,
        trajectories: Publisher<RosTrajectory>,
        shutdown: Shutdown,
    ) -> Self {
        let (status_tx, _) = broadcast::channel(64);
        Self {
            state: Mutex::new(Snapshot::default()),
            params,
            robot,
            catalogue,
            clock,
            trajectories,
            status_tx,
            shutdown,
            peers: watch::channel(Peers::new()).0,
            held: watch::channel(Vec::new()).0,
            executor: Mutex::new(None),
            arm_owner: Mutex::new(None),
            head_owner: Mutex::new(None),
            last_stamp_ns: Mutex::new(0),
        }
    }

    /// Updates the state.
    pub fn update(&self, f: impl FnOnce(&mut Snapshot)) {
        f(&mut lock(&self.state));
    }

    /// Changes what the hands hold (and the rest of the state with it), and tells [`Shared::held`]'s watchers.
    pub fn update_holdings<T>(&self, f: impl FnOnce(&mut Snapshot) -> T) -> T {
        let mut state = lock(&self.state);
        let out = f(&mut state);
        let held: Vec<(String, Side)> =
            Side::BOTH.iter().filter_map(|&side| state.holdings.in_hand(side).map(|h| (h.object_id.clone(), side))).collect();
        drop(state);
        self.held.send_if_modified(|now| {
            let changed = *now != held;
            if changed {
                *now = held;
            }
            changed
        });
        out
    }

    /// A copy of the state.
    #[must_use]
    pub fn snapshot(&self) -> Snapshot {
        lock(&self.state).clone()
    }

    /// The latest joint positions.
    #[must_use]
    pub fn joints(&self) -> JointPositions {
        lock(&self.state).joints.clone()
    }

    /// A snapshot with arms built for its waist pitch.
    ///
    /// # Errors
    /// No joint states yet, or a waist pitch the model refuses.
    pub fn planning(&self) -> Result<Planning, RequestError> {
        let snapshot = self.snapshot();
        let waist = snapshot.joints.get(names::WAIST_PITCH)?;
        let arms =
            Hoap3Arms::from_robot(&self.robot, waist).map_err(|e| RequestError::Config { reason: e.to_string() })?;
        Ok(Planning { snapshot, arms, params: self.params.current() })
    }

    /// Takes `resource` for `what`, or says who has it.
    ///
    /// # Errors
    /// The description of the goal holding it.
    pub fn claim(&self, resource: Resource, what: &str) -> Result<Claim<'_>, String> {
        let slot = match resource {
            Resource::Arms => &self.arm_owner,
            Resource::Head => &self.head_owner,
        };
        let mut owner = lock(slot);
        if let Some(busy) = owner.as_ref() {
            let name = match resource {
                Resource::Arms => "the arms are",
                Resource::Head => "the head is",
            };
            return Err(format!("{name} busy with {busy}"));
        }
        *owner = Some(what.to_owned());
        Ok(Claim { slot })
    }

    /// A start stamp `lead_ns` from now, strictly later than every stamp given before: stamps are the
    /// trajectories' ids in `/joint_trajectory_status`.
    pub fn next_stamp_ns(&self, lead_ns: i64) -> i64 {
        let mut last = lock(&self.last_stamp_ns);
        let stamp = (self.clock.now_ns() + lead_ns).max(*last + 1);
        *last = stamp;
        stamp
    }
}
