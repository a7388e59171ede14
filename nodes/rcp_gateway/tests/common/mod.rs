//! Shared test code: a scripted robot double behind `RobotPort`, a raw-TCP client, and a gateway on port 0.

#![allow(dead_code, unreachable_pub)]

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use rcp_gateway::{
    motion_channel, DropOffer, Gateway, GatewayConfig, MotionGoal, MotionHandle, ParamTarget, ParamValue, PoseEstimate, RobotError,
    RobotEvent, RobotPort, RobotView, Strategy, TranscriptSink,
};
use rcp_protocol::{decode_server_line, CommandId, DropTarget, ObjectId, ReplyBody, ServerLine};
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::tcp::{OwnedReadHalf, OwnedWriteHalf};
use tokio::net::TcpStream;
use tokio::sync::{broadcast, mpsc, oneshot};
use tokio::time::timeout;

/// How long any single expected thing may take before the test fails naming it.
pub const WAIT: Duration = Duration::from_secs(10);

/// A robot double: motions run until the test finishes them or the gateway cancels them (then they end
/// `Cancelled`, as a planner does after reaching a stable posture).
pub struct TestRobot {
    /// The gateway's `robot_timeout_s`: the double keeps the port's contract that every call resolves within it.
    robot_timeout: Duration,
    state: Mutex<State>,
    goals: mpsc::Sender<MotionGoal>,
    goal_rx: tokio::sync::Mutex<mpsc::Receiver<MotionGoal>>,
    events: broadcast::Sender<RobotEvent>,
}

struct State {
    finishers: HashMap<CommandId, oneshot::Sender<Result<Option<String>, RobotError>>>,
    /// A planner that is not running: goals are never answered, and the port gives up after the robot timeout.
    silent_planner: bool,
    strategies: Vec<Strategy>,
    pose: Option<PoseEstimate>,
    sensors: Vec<(String, String)>,
    params: HashMap<ParamTarget, ParamValue>,
    /// How many times the gateway asked the robot to stop everything.
    stop_alls: usize,
}

impl TestRobot {
    pub fn new(robot_timeout: Duration) -> Arc<Self> {
        let (goals, goal_rx) = mpsc::channel(256);
        let (events, _) = broadcast::channel(64);
        Arc::new(TestRobot {
            robot_timeout,
            state: Mutex::new(State {
                finishers: HashMap::new(),
                silent_planner: false,
                strategies: vec![Strategy::new("right_arm", 0.0021), Strategy::new("left_arm", 0.0017)],
                pose: Some(PoseEstimate { x_m: 1.5, y_m: -0.25, confidence: 0.9 }),
                sensors: vec![("imu".into(), "0.00 0.00 9.81".into()), ("l_foot_force".into(), "14.2".into())],
                params: HashMap::new(),
                stop_alls: 0,
            }),
            goals,
            goal_rx: tokio::sync::Mutex::new(goal_rx),
            events,
        })
    }

    fn with<T>(&self, f: impl FnOnce(&mut State) -> T) -> T {
        let mut state = self.state.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        f(&mut state)
    }

    pub fn set_silent_planner(&self, silent: bool) {
        self.with(|s| s.silent_planner = silent);
    }

    pub fn set_sensors(&self, sensors: Vec<(String, String)>) {
        self.with(|s| s.sensors = sensors);
    }

    /// The next goal a planner received.
    pub async fn next_goal(&self) -> MotionGoal {
        let mut rx = self.goal_rx.lock().await;
        match timeout(WAIT, rx.recv()).await {
            Ok(Some(goal)) => goal,
            _ => panic!("no motion goal reached the robot within {WAIT:?}"),
        }
    }

    /// Ends a running motion the way the planner would.
    pub fn finish(&self, id: CommandId, outcome: Result<Option<String>, RobotError>) {
        let finisher = self.with(|s| s.finishers.remove(&id));
        finisher.expect("finish() of a motion that is not running").send(outcome).expect("motion task alive");
    }

    /// How many times the gateway asked the robot to stop everything.
    pub fn stop_alls(&self) -> usize {
        self.with(|s| s.stop_alls)
    }

    pub fn emit(&self, event: RobotEvent) {
        let _ = self.events.send(event);
    }
}

impl RobotView for TestRobot {
    fn pose_estimate(&self) -> Option<PoseEstimate> {
        self.with(|s| s.pose)
    }
    fn sensor_labels(&self) -> Vec<String> {
        self.with(|s| s.sensors.iter().map(|(l, _)| l.clone()).collect())
    }
    fn sensor_value(&self, label: &str) -> Option<String> {
        self.with(|s| s.sensors.iter().find(|(l, _)| l == label).map(|(_, v)| v.clone()))
    }
}

impl RobotPort for TestRobot {
    async fn start_motion(&self, goal: MotionGoal) -> Result<MotionHandle, RobotError> {
        if self.with(|s| s.silent_planner) {
            tokio::time::sleep(self.robot_timeout).await;
            let service = format!("the {} planner", goal.motion.name());
            return Err(RobotError::Unavailable { service, timeout_s: self.robot_timeout.as_secs_f64() });
        }
        let id = goal.id;
        let (handle, mut driver) = motion_channel(8);
        let (finish_tx, finish_rx) = oneshot::channel();
        self.with(|s| s.finishers.insert(id, finish_tx));
        let _ = self.goals.send(goal).await;
        tokio::spawn(async move {
            tokio::select! {
                () = driver.cancelled() => driver.finish(Err(RobotError::Cancelled)),
                outcome = finish_rx => if let Ok(outcome) = outcome { driver.finish(outcome) },
            }
        });
        Ok(handle)
    }

    async fn grab_strategies(&self, _object: ObjectId) -> Result<Vec<Strategy>, RobotError> {
        Ok(self.with(|s| s.strategies.clone()))
    }

    /// The grab strategies again, every target within reach: a point where it is, an object where the robot stands.
    async fn drop_strategies(&self, _object: ObjectId, target: DropTarget) -> Result<DropOffer, RobotError> {
        self.with(|s| {
            let place = match target {
                DropTarget::At { x_m, y_m } => [x_m, y_m, 0.0],
                DropTarget::On(_) => s.pose.map_or([0.0; 3], |p| [p.x_m, p.y_m, 0.0]),
            };
            Ok(DropOffer::Here { strategies: s.strategies.clone(), place })
        })
    }

    async fn get_param(&self, target: ParamTarget) -> Result<ParamValue, RobotError> {
        self.with(|s| s.params.get(&target).cloned()).ok_or(RobotError::Unavailable { service: target.node, timeout_s: 0.0 })
    }

    async fn set_param(&self, target: ParamTarget, value: ParamValue) -> Result<(), RobotError> {
        self.with(|s| s.params.insert(target, value));
        Ok(())
    }

    /// Like a cancel of all goals: every running motion ends `Cancelled`, and the robot is still at once.
    async fn stop_all(&self) -> Result<(), RobotError> {
        let finishers: Vec<_> = self.with(|s| {
            s.stop_alls += 1;
            s.finishers.drain().map(|(_, f)| f).collect()
        });
        for finisher in finishers {
            let _ = finisher.send(Err(RobotError::Cancelled));
        }
        Ok(())
    }

    async fn set_pose(&self, fix: PoseEstimate) -> Result<(), RobotError> {
        self.with(|s| s.pose = Some(fix));
        Ok(())
    }

    fn events(&self) -> broadcast::Receiver<RobotEvent> {
        self.events.subscribe()
    }
}

/// A running gateway on an ephemeral port; dropping `stop` shuts it down.
pub struct Running {
    pub addr: SocketAddr,
    pub robot: Arc<TestRobot>,
    pub stop: Option<oneshot::Sender<()>>,
    pub task: tokio::task::JoinHandle<Result<(), rcp_gateway::GatewayError>>,
}

pub fn test_config() -> GatewayConfig {
    GatewayConfig { listen: SocketAddr::from(([127, 0, 0, 1], 0)), ..GatewayConfig::default() }
}

pub async fn start(config: GatewayConfig, transcript: Arc<dyn TranscriptSink>) -> Running {
    let robot = TestRobot::new(config.robot_timeout());
    let gateway = Gateway::bind(config, robot.clone(), transcript).await.expect("gateway binds port 0");
    let addr = gateway.local_addr();
    let (stop, stopped) = oneshot::channel::<()>();
    let task = tokio::spawn(gateway.run(async move {
        let _ = stopped.await;
    }));
    Running { addr, robot, stop: Some(stop), task }
}

/// A raw TCP client that reads line by line.
pub struct Client {
    pub reader: BufReader<OwnedReadHalf>,
    pub writer: OwnedWriteHalf,
    pub greeting: String,
}

impl Client {
    pub async fn open(addr: SocketAddr) -> Self {
        let stream = timeout(WAIT, TcpStream::connect(addr)).await.expect("connect in time").expect("connects");
        Self::over(stream).await
    }

    pub async fn over(stream: TcpStream) -> Self {
        let (reader, writer) = stream.into_split();
        let mut client = Client { reader: BufReader::new(reader), writer, greeting: String::new() };
        client.greeting = client.line("the greeting").await;
        assert!(client.greeting.starts_with("OK RCP "), "greeting {:?}", client.greeting);
        client
    }

    /// Opens and CONNECTs with a profile (`operator` uses the default secret).
    pub async fn connected(addr: SocketAddr, profile: &str) -> Self {
        let mut client = Self::open(addr).await;
        let line = if profile == "operator" { "CONNECT operator hoap3".to_owned() } else { format!("CONNECT {profile}") };
        let reply = client.ask(&line).await;
        assert!(reply.contains("COMPLETED SESSION"), "{line} -> {reply}");
        client
    }

    pub async fn send(&mut self, line: &str) {
        self.send_raw(format!("{line}\n").as_bytes()).await;
    }

    pub async fn send_raw(&mut self, bytes: &[u8]) {
        timeout(WAIT, self.writer.write_all(bytes)).await.expect("write in time").expect("write succeeds");
    }

    /// The next line, or a failure naming `what` never arrived.
    pub async fn line(&mut self, what: &str) -> String {
        let mut text = String::new();
        match timeout(WAIT, self.reader.read_line(&mut text)).await {
            Ok(Ok(0)) => panic!("connection closed while waiting for {what}"),
            Ok(Ok(_)) => text.trim_end_matches(['\r', '\n']).to_owned(),
            Ok(Err(e)) => panic!("read error while waiting for {what}: {e}"),
            Err(_) => panic!("{what} never arrived within {WAIT:?}"),
        }
    }

    /// Sends a line and returns the next line (the reply, for immediate commands with nothing else pending).
    pub async fn ask(&mut self, line: &str) -> String {
        self.send(line).await;
        self.line(&format!("the reply to {line:?}")).await
    }

    /// The next reply line, skipping notifications.
    pub async fn next_reply(&mut self, what: &str) -> String {
        loop {
            let line = self.line(what).await;
            if !line.starts_with("NOTIFY ") {
                return line;
            }
        }
    }

    /// Reads until a reply to `id`, skipping notifications; returns its body.
    pub async fn reply_for(&mut self, id: CommandId, what: &str) -> ReplyBody {
        loop {
            let line = self.line(what).await;
            if let Ok(ServerLine::Reply(reply)) = decode_server_line(&line) {
                if reply.id == id {
                    return reply.body;
                }
                panic!("while waiting for {what} (command {id}), got {line:?}");
            }
        }
    }

    /// Waits for the peer to close, failing if it does not within the wait.
    pub async fn closed(&mut self, what: &str) -> Vec<String> {
        let mut seen = Vec::new();
        loop {
            let mut text = String::new();
            match timeout(WAIT, self.reader.read_line(&mut text)).await {
                Ok(Ok(0)) | Ok(Err(_)) => return seen,
                Ok(Ok(_)) => seen.push(text.trim_end().to_owned()),
                Err(_) => panic!("{what}: connection still open after {WAIT:?}"),
            }
        }
    }
}

/// The id of a reply line such as `OK COMMAND 12 QUEUED`.
pub fn id_of(line: &str) -> CommandId {
    match decode_server_line(line) {
        Ok(ServerLine::Reply(reply)) => reply.id,
        other => panic!("{line:?} is not a reply: {other:?}"),
    }
}

pub fn body_of(line: &str) -> ReplyBody {
    match decode_server_line(line) {
        Ok(ServerLine::Reply(reply)) => reply.body,
        other => panic!("{line:?} is not a reply: {other:?}"),
    }
}
