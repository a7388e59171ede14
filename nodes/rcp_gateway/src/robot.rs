//! The robot as the gateway sees it: the traits a ROS implementation (action clients, parameter services, topic
//! caches) or a test double provides, and the values that cross them.

use std::fmt;
use std::future::Future;
use std::sync::Arc;

use rcp_protocol::encode::LinkStatus;
use rcp_protocol::{CommandId, DropTarget, Motion, ObjectId};
use tokio::sync::{broadcast, mpsc, oneshot};

/// A motion goal as the gateway sends it to a planner.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionGoal {
    /// The RCP command id, e.g. for the goal's log line or the action goal's tag.
    pub id: CommandId,
    /// What to do.
    pub motion: Motion,
    /// GRAB and DROP: the strategy chosen (the operator's, or the best when only one is feasible).
    pub strategy: Option<String>,
    /// DROP with a target: where the robot planned to put the object, metres in the odom (= scenario) frame.
    pub place: Option<[f64; 3]>,
}

impl MotionGoal {
    /// A goal with nothing chosen beyond the motion itself.
    pub fn plain(id: CommandId, motion: Motion) -> Self {
        MotionGoal { id, motion, strategy: None, place: None }
    }
}

/// What the robot can do about a DROP with a target from where it stands.
#[derive(Debug, Clone, PartialEq)]
pub enum DropOffer {
    /// The ways to put it down from here, best first, and the place they put it at (odom frame, metres).
    Here {
        /// Best first.
        strategies: Vec<Strategy>,
        /// On the floor, or on the top of the object it goes on.
        place: [f64; 3],
    },
    /// The place is out of the holding arm's reach from here; standing at `stand` (odom frame, metres) it is not.
    WalkFirst {
        /// Where the base should stand.
        stand: [f64; 2],
        /// Where the object is to go.
        place: [f64; 3],
    },
}

/// Why the robot side could not do something. The text reaches the operator in the `KO` line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RobotError {
    /// The planner refused the goal (ROS: goal rejected).
    #[error("{planner} rejected the goal: {reason}")]
    Rejected {
        /// Node or action name.
        planner: String,
        /// The planner's words.
        reason: String,
    },
    /// The middleware did not carry a request or its answer (ROS: a DDS write or read failed).
    #[error("{endpoint} failed: {step}{source:?}")]
    Middleware {
        /// The action, service or topic.
        endpoint: String,
        /// What was being done, as the start of the text (`sending the goal: `), or nothing.
        step: &'static str,
        /// The middleware's error; the text shows its debug form, which names the DDS cause.
        #[source]
        source: MiddlewareError,
    },
    /// The planner accepted and then failed (ROS: aborted).
    #[error("{planner} failed: {reason}")]
    Failed {
        /// Node or action name.
        planner: String,
        /// The planner's words.
        reason: String,
    },
    /// Nobody answered in time: server not running, or no discovery yet.
    #[error("{service} did not answer within {timeout_s} s")]
    Unavailable {
        /// Action, service or node.
        service: String,
        /// How long was waited.
        timeout_s: f64,
    },
    /// A running goal's planner stopped talking: no feedback and no result for this long. The planners send
    /// feedback several times a second while a goal runs, so this is a planner that died or hangs.
    #[error("{planner} went silent: no feedback and no result for {timeout_s} s (the planner stopped or hangs)")]
    Silent {
        /// Action name.
        planner: String,
        /// How long it was silent.
        timeout_s: f64,
    },
    /// A node the motion depends on (its planner, or the simulator that executes it) stopped beating while the
    /// motion ran: it died or hangs. Noticed within the heartbeat's `lost_after`, not the DDS lease.
    #[error("{node} stopped: no heartbeat for {silent_s:.1} s (the node died or hangs); the motion was given up")]
    Lost {
        /// Fully qualified node name.
        node: String,
        /// How long it had been silent.
        silent_s: f64,
    },
    /// A node the motion depends on was replaced by a new process while the motion ran (restarted faster than
    /// its silence could be noticed): the new one knows nothing of the motion.
    #[error("{node} restarted (pid {pid}) while the motion ran; the motion was given up")]
    Restarted {
        /// Fully qualified node name.
        node: String,
        /// The new process.
        pid: u32,
    },
    /// A node the request needs has never been seen since the gateway started: no heartbeat, and not the
    /// action or service it serves. Answered at once, not after the robot timeout: the gateway runs alone.
    #[error("{node} is not running: no heartbeat from it and no {endpoint} in the graph for {waited_s:.0} s")]
    NotRunning {
        /// Fully qualified node name.
        node: String,
        /// The action or service that is missing.
        endpoint: String,
        /// How long the gateway has been looking.
        waited_s: f64,
    },
    /// STOP could not confirm that the robot stands still.
    #[error("cannot confirm the robot is still: {reason}")]
    NotStill {
        /// What was seen, or not.
        reason: String,
    },
    /// The motion ended because it was cancelled (ROS: canceled).
    #[error("cancelled")]
    Cancelled,
    /// A node refused a parameter value (ROS: SetParametersResult.successful = false).
    #[error("{node} refused {parameter}: {reason}")]
    ParamRefused {
        /// Node.
        node: String,
        /// ROS parameter.
        parameter: String,
        /// The node's reason.
        reason: String,
    },
    /// The parameter service answered with a value of another type than the name map says.
    #[error("{node} {parameter} has type {found}, the name map says {expected}")]
    ParamType {
        /// Node.
        node: String,
        /// ROS parameter.
        parameter: String,
        /// The map's type.
        expected: ParamKind,
        /// What arrived.
        found: ParamKind,
    },
}

/// An error of the middleware under the port, kept whole as the source of [`RobotError::Middleware`]. Shared, so
/// that a [`RobotError`] can still be cloned into replies; equal only to itself.
#[derive(Clone)]
pub struct MiddlewareError(Arc<dyn std::error::Error + Send + Sync>);

impl MiddlewareError {
    /// Wraps the middleware's error.
    pub fn new(error: impl std::error::Error + Send + Sync + 'static) -> Self {
        MiddlewareError(Arc::new(error))
    }
}

impl fmt::Debug for MiddlewareError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(&*self.0, f)
    }
}

impl fmt::Display for MiddlewareError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&*self.0, f)
    }
}

impl std::error::Error for MiddlewareError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.0.source()
    }
}

impl PartialEq for MiddlewareError {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

/// What a running motion reports besides its end.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionFeedback {
    /// Done so far, 0..1.
    pub fraction: f64,
    /// The planner's words, e.g. `step 3 of 8`.
    pub text: String,
}

/// How a motion ended: `Ok` with an optional result text for the COMPLETED line, or the reason it did not.
pub type MotionOutcome = Result<Option<String>, RobotError>;

/// The gateway's end of one accepted motion goal (ROS: a goal handle).
///
/// Made with [`motion_channel`]; the implementation keeps the [`MotionDriver`].
#[derive(Debug)]
pub struct MotionHandle {
    feedback: mpsc::Receiver<MotionFeedback>,
    result: oneshot::Receiver<MotionOutcome>,
    cancel: Option<oneshot::Sender<()>>,
}

/// The implementation's end of one accepted motion goal: report feedback, wait for a cancel request, finish.
#[derive(Debug)]
pub struct MotionDriver {
    feedback: mpsc::Sender<MotionFeedback>,
    result: oneshot::Sender<MotionOutcome>,
    cancel: oneshot::Receiver<()>,
}

/// A connected pair for one goal. Feedback is bounded by `feedback_capacity`; feedback that finds it full is dropped
/// (the next one carries newer progress anyway), the result never is.
pub fn motion_channel(feedback_capacity: usize) -> (MotionHandle, MotionDriver) {
    let (feedback_tx, feedback_rx) = mpsc::channel(feedback_capacity.max(1));
    let (result_tx, result_rx) = oneshot::channel();
    let (cancel_tx, cancel_rx) = oneshot::channel();
    (
        MotionHandle { feedback: feedback_rx, result: result_rx, cancel: Some(cancel_tx) },
        MotionDriver { feedback: feedback_tx, result: result_tx, cancel: cancel_rx },
    )
}

/// One event from a [`MotionHandle`].
#[derive(Debug, Clone, PartialEq)]
pub enum MotionEvent {
    /// Progress.
    Feedback(MotionFeedback),
    /// The end. A driver dropped without finishing reads as [`RobotError::Unavailable`].
    Finished(MotionOutcome),
}

impl MotionHandle {
    /// Asks the planner to stop at the nearest stable posture; the end still arrives through [`next`](Self::next).
    pub fn cancel(&mut self) {
        if let Some(cancel) = self.cancel.take() {
            // The driver may already be gone, which means the motion has ended: nothing left to cancel.
            let _ = cancel.send(());
        }
    }

    /// The next feedback or the end; after `Finished` it must not be called again.
    pub async fn next(&mut self) -> MotionEvent {
        tokio::select! {
            biased;
            Some(feedback) = self.feedback.recv() => MotionEvent::Feedback(feedback),
            result = &mut self.result => MotionEvent::Finished(result.unwrap_or_else(|_| {
                Err(RobotError::Unavailable { service: "planner".into(), timeout_s: 0.0 })
            })),
        }
    }
}

impl MotionDriver {
    /// Reports progress; dropped when the gateway has not yet read the previous ones.
    pub fn feedback(&self, fraction: f64, text: impl Into<String>) {
        let _ = self.feedback.try_send(MotionFeedback { fraction, text: text.into() });
    }

    /// Resolves when the gateway asks to cancel (or drops the handle, which means the same).
    pub async fn cancelled(&mut self) {
        let _ = (&mut self.cancel).await;
    }

    /// Whether a cancel was asked already, without waiting.
    pub fn is_cancelled(&mut self) -> bool {
        !matches!(self.cancel.try_recv(), Err(oneshot::error::TryRecvError::Empty))
    }

    /// Ends the motion.
    pub fn finish(self, outcome: MotionOutcome) {
        let _ = self.result.send(outcome);
    }
}

/// A parameter's type in the name map and on the parameter service.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ParamKind {
    /// ROS double.
    Float,
    /// ROS integer.
    Integer,
    /// ROS bool.
    Bool,
    /// ROS string.
    String,
}

impl fmt::Display for ParamKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ParamKind::Float => "float",
            ParamKind::Integer => "integer",
            ParamKind::Bool => "bool",
            ParamKind::String => "string",
        })
    }
}

/// A parameter value.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    /// ROS double.
    Float(f64),
    /// ROS integer.
    Integer(i64),
    /// ROS bool.
    Bool(bool),
    /// ROS string.
    String(String),
}

impl ParamValue {
    /// Its type.
    pub fn kind(&self) -> ParamKind {
        match self {
            ParamValue::Float(_) => ParamKind::Float,
            ParamValue::Integer(_) => ParamKind::Integer,
            ParamValue::Bool(_) => ParamKind::Bool,
            ParamValue::String(_) => ParamKind::String,
        }
    }
}

impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamValue::Float(v) => write!(f, "{v}"),
            ParamValue::Integer(v) => write!(f, "{v}"),
            ParamValue::Bool(v) => write!(f, "{v}"),
            ParamValue::String(v) => f.write_str(v),
        }
    }
}

/// Where an RCP parameter name lives on the ROS side.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct ParamTarget {
    /// Fully qualified node name, e.g. `/gait_planner`.
    pub node: String,
    /// ROS parameter name, e.g. `step_length_m`.
    pub parameter: String,
}

/// The robot's position estimate (ROS: from `/odom` and the localisation's covariance).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseEstimate {
    /// Scenario frame, metres.
    pub x_m: f64,
    /// Scenario frame, metres.
    pub y_m: f64,
    /// 0..1: falls as the robot walks, rises after a fix.
    pub confidence: f64,
}

/// Unsolicited robot-side events that become notifications.
///
/// The implementation reports changes, not samples: an object is `ObjectDetected` once when it comes into view,
/// `ObjectLost` once when it leaves.
#[derive(Debug, Clone, PartialEq)]
pub enum RobotEvent {
    /// An object came into view.
    ObjectDetected {
        /// Which.
        object: ObjectId,
        /// Scenario frame, metres.
        x_m: f64,
        /// Scenario frame, metres.
        y_m: f64,
    },
    /// An object left the view.
    ObjectLost {
        /// Which.
        object: ObjectId,
    },
    /// The space link changed state (ROS: `/link_state`).
    Link {
        /// State.
        status: LinkStatus,
        /// Details.
        text: String,
    },
    /// Something went wrong on the robot side (a node died, a joint limit, a fall).
    Fault {
        /// Node or device.
        source: String,
        /// What.
        text: String,
    },
}

/// What the gateway reads at once, from the latest data the robot side keeps (ROS: topic caches).
///
/// Called from the gateway's single state task: implementations must answer from memory and never block.
pub trait RobotView: Send + Sync + 'static {
    /// Current pose estimate, `None` before the first one.
    fn pose_estimate(&self) -> Option<PoseEstimate>;
    /// The heading of the current estimate, radians counter-clockwise from the corridor's axis; `None` before the
    /// first one.
    fn heading_rad(&self) -> Option<f64> {
        None
    }
    /// The robot's clock, nanoseconds since the Unix epoch (simulated time, from `/clock`, when the simulation
    /// runs scaled); `None` while it is not known yet.
    fn robot_time_ns(&self) -> Option<i64> {
        None
    }
    /// Every sensor label, in a stable order.
    fn sensor_labels(&self) -> Vec<String>;
    /// The latest reading of one label (one line of text), `None` before the first sample or for an unknown label.
    fn sensor_value(&self, label: &str) -> Option<String>;
}

/// A way to grab (or put down) an object that the robot found feasible, and how good it is: the arm's
/// manipulability at contact (higher is better), or NaN when the robot did not say.
#[derive(Debug, Clone, PartialEq)]
pub struct Strategy {
    pub name: String,
    pub score: f64,
}

impl Strategy {
    pub fn new(name: impl Into<String>, score: f64) -> Self {
        Strategy { name: name.into(), score }
    }
}

/// A strategy by name alone, its score unknown.
impl From<&str> for Strategy {
    fn from(name: &str) -> Self {
        Strategy::new(name, f64::NAN)
    }
}

/// What the gateway asks of the robot with a round trip (ROS: actions and services).
///
/// # Every call resolves within its limit
///
/// The implementation bounds each call by the gateway's limits (its `robot_timeout_s` and `cancel_timeout_s`,
/// which it is configured with) and the gateway keeps no timer of its own over them:
/// - [`start_motion`](Self::start_motion), [`grab_strategies`](Self::grab_strategies),
///   [`drop_strategies`](Self::drop_strategies),
///   [`get_param`](Self::get_param), [`set_param`](Self::set_param) and [`set_pose`](Self::set_pose) resolve
///   within `robot_timeout_s`;
/// - [`stop_all`](Self::stop_all) resolves within `cancel_timeout_s`;
/// - after [`MotionHandle::cancel`], the handle's [`MotionEvent::Finished`] comes within `cancel_timeout_s`.
///
/// A call nobody answers in time resolves to [`RobotError::Unavailable`] naming what did not answer (the
/// action, service or topic, e.g. `/gait_planner/walk`), which the operator reads as `KO ... UNAVAILABLE`: a
/// planner that is not running never hangs a command. Only the implementation can name the endpoint, which is
/// why the bound is kept there, once; a second timer of the same length in the gateway would race it.
pub trait RobotPort: RobotView {
    /// Sends a motion goal. Resolves when the planner has accepted it (`Ok`, the motion is running) or rejected it.
    fn start_motion(&self, goal: MotionGoal) -> impl Future<Output = Result<MotionHandle, RobotError>> + Send;
    /// The feasible grab strategies for an object, best first, with their scores (ROS:
    /// `/arm_planner/list_grab_strategies`).
    fn grab_strategies(&self, object: ObjectId) -> impl Future<Output = Result<Vec<Strategy>, RobotError>> + Send;
    /// The ways to put the held `object` down at `target` from where the robot stands, best first, with their
    /// scores, or the stance to walk to first (ROS: `/arm_planner/list_drop_strategies`).
    fn drop_strategies(
        &self,
        object: ObjectId,
        target: DropTarget,
    ) -> impl Future<Output = Result<DropOffer, RobotError>> + Send;
    /// Reads a node's parameter.
    fn get_param(&self, target: ParamTarget) -> impl Future<Output = Result<ParamValue, RobotError>> + Send;
    /// Sets a node's parameter; the value's type already matches the name map.
    fn set_param(&self, target: ParamTarget, value: ParamValue) -> impl Future<Output = Result<(), RobotError>> + Send;
    /// Ends every motion the robot executes, whoever started it (ROS: a cancel of all goals on every action
    /// server, zero goal id and zero stamp), and resolves once the robot is still: its joint velocities have
    /// stayed below a threshold for a moment. A gateway that restarted thus stops goals its predecessor left.
    fn stop_all(&self) -> impl Future<Output = Result<(), RobotError>> + Send;
    /// The operator's position fix (ROS: publish `/initialpose`).
    fn set_pose(&self, fix: PoseEstimate) -> impl Future<Output = Result<(), RobotError>> + Send;
    /// Unsolicited events. Called once when the gateway starts; a lagging gateway loses the oldest events.
    fn events(&self) -> broadcast::Receiver<RobotEvent>;
}
