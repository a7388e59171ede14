//! The simulator's ROS edge: publishers and subscriptions, and the fixed-rate loop that steps the world.
//!
//! The loop runs on its own OS thread sleeping to absolute deadlines (a tokio interval jitters by about a
//! millisecond at 1 kHz); tick k is simulated time `t0 + k / rate_hz` and wall time `w0 + k / (rate_hz *
//! time_scale)`. Incoming messages are drained without blocking at each tick.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use hoap3_kinematics::Robot;
use rcp_common::clock::{system_now_ns, time_from_ns};
use rcp_common::estimate::covariance_from_sigma;
use rcp_common::heartbeat;
use rcp_common::telemetry::TelemetryPublisher;
use rcp_common::{qos, ParamHandle, RosNode, Scenario, Shutdown};
use rcp_msgs::geometry_msgs::{PoseStamped, PoseWithCovariance, PoseWithCovarianceStamped, TwistWithCovariance};
use rcp_msgs::nav_msgs::Odometry;
use rcp_msgs::rcp::{Heartbeat, ObjectDetection, ObjectDetections, TrajectoryStatus};
use rcp_msgs::rosgraph_msgs::Clock;
use rcp_msgs::sensor_msgs::{CompressedImage, JointState};
use rcp_msgs::std_msgs::String as StringMsg;
use rcp_msgs::tf2_msgs::TFMessage;
use rcp_msgs::trajectory_msgs::JointTrajectory;
use ros2_client::{Publisher, Subscription};

use crate::camera::{self, CameraRenderer};
use crate::convert;
use crate::deadman::SourceWatch;
use crate::params::SimParams;
use crate::topics::*;
use crate::world::{SimEvent, SimWorld};
use crate::SimError;

/// How far along an orphaned trajectory the robot looks for a stance to halt in: longer than a step.
const HALT_SEARCH_S: f64 = 2.0;

struct Endpoints {
    // Periodic telemetry: a writer stalled by a dead subscriber is replaced (rcp_common::telemetry).
    joint_states: TelemetryPublisher<JointState>,
    tf: TelemetryPublisher<TFMessage>,
    odom: TelemetryPublisher<Odometry>,
    clock: Option<TelemetryPublisher<Clock>>,
    detections: TelemetryPublisher<ObjectDetections>,
    ground_truth: TelemetryPublisher<PoseStamped>,
    object_poses: TelemetryPublisher<TFMessage>,
    status: Publisher<TrajectoryStatus>,
    trajectories: Subscription<JointTrajectory>,
    /// Every node's beats: a running trajectory's sender that stops beating is lost ([`SourceWatch`]).
    beats: Subscription<Heartbeat>,
    initial_pose: Subscription<PoseWithCovarianceStamped>,
    // Latched: kept alive so late joiners still get them.
    _tf_static: Publisher<TFMessage>,
    _description: Publisher<StringMsg>,
}

/// Creates every endpoint and publishes the latched ones.
fn endpoints(node: &mut RosNode, robot: &Robot, urdf: &str, world: &SimWorld, with_clock: bool) -> Result<Endpoints, SimError> {
    let description = node.publisher::<StringMsg>(ROBOT_DESCRIPTION, &qos::latched())?;
    publish(&description, StringMsg { data: urdf.to_owned() }, ROBOT_DESCRIPTION);
    let tf_static = node.publisher::<TFMessage>(TF_STATIC, &qos::latched())?;
    publish(&tf_static, static_transforms(robot, world), TF_STATIC);
    Ok(Endpoints {
        joint_states: TelemetryPublisher::new(node, JOINT_STATES, 10)?,
        tf: TelemetryPublisher::new(node, TF, 100)?,
        odom: TelemetryPublisher::new(node, ODOM, 10)?,
        clock: if with_clock { Some(TelemetryPublisher::new(node, CLOCK, 1)?) } else { None },
        detections: TelemetryPublisher::new(node, DETECTIONS, 10)?,
        ground_truth: TelemetryPublisher::new(node, GROUND_TRUTH, 10)?,
        object_poses: TelemetryPublisher::new(node, OBJECT_POSES, 10)?,
        status: node.publisher(TRAJECTORY_STATUS, &qos::reliable(50))?,
        trajectories: node.subscription(JOINT_TRAJECTORY, &qos::reliable(20))?,
        beats: node.subscription(heartbeat::TOPIC, &heartbeat::qos())?,
        initial_pose: node.subscription(INITIAL_POSE, &qos::reliable(10))?,
        _tf_static: tf_static,
        _description: description,
    })
}

fn publish<T: serde::Serialize + std::fmt::Debug>(p: &Publisher<T>, msg: T, topic: &str) {
    if let Err(e) = p.publish(msg) {
        tracing::debug!(topic, error = ?e, "publish failed");
    }
}

/// Fixed joints never move: their transforms go to `/tf_static` once.
fn static_transforms(robot: &Robot, world: &SimWorld) -> TFMessage {
    let poses = world.frame_poses();
    let stamp = time_from_ns(world.now_ns());
    let transforms = robot
        .frames()
        .iter()
        .enumerate()
        .filter_map(|(i, f)| {
            let parent = f.parent()?;
            if f.joint().is_some() {
                return None;
            }
            let child = robot.frame_index(f.name()).ok()?;
            debug_assert_eq!(child.get(), i);
            let rel = poses[parent].inverse() * poses[child];
            Some(convert::transform(stamp, robot.frame(parent)?.name(), f.name(), &rel))
        })
        .collect();
    TFMessage { transforms }
}

/// Runs the simulation until `shutdown`.
pub(crate) fn run_loop(mut node: RosNode, params: ParamHandle<SimParams>, scenario: Scenario, shutdown: Shutdown) -> Result<RosNode, SimError> {
    let p = params.current();
    let (robot, urdf) = load_robot(&p.urdf_path)?;
    let sim_time = (p.time_scale - 1.0).abs() > 1e-9 || node.use_sim_time();
    let t0_ns = system_now_ns();
    let mut world = SimWorld::new(robot.clone(), &scenario, p.drift(), p.camera(), p.grasp_capture_radius_m, t0_ns)?;
    let mut ep = endpoints(&mut node, &robot, &urdf, &world, sim_time)?;
    let joint_names: Vec<String> = robot.joint_names().map(str::to_owned).collect();
    let moving: Vec<_> = robot.frames().iter().enumerate().filter(|(_, f)| f.joint().is_some() && f.parent().is_some()).map(|(i, _)| i).collect();
    let mut changes = params.subscribe();
    let mut camera = CameraFeed::start(&mut node, &p, scenario.world.corridor)?;

    let dt_ns = (1e9 / p.rate_hz).round() as i64;
    let every = |rate: f64| ((p.rate_hz / rate).round() as u64).max(1);
    let (tf_every, odom_every, det_every) = (every(p.tf_rate_hz), every(p.odom_rate_hz), every(p.detection_rate_hz));
    let camera_every = (p.camera_rate_hz > 0.0).then(|| every(p.camera_rate_hz));
    let wall_period = Duration::from_secs_f64(1.0 / (p.rate_hz * p.time_scale));
    let wall0 = Instant::now();
    let mut ids: BTreeMap<u64, String> = BTreeMap::new();
    let mut senders = SourceWatch::new(heartbeat::LOST_AFTER);
    let mut last_base = world.base_truth();
    let mut last_odom_ns = t0_ns;
    tracing::info!(rate_hz = p.rate_hz, time_scale = p.time_scale, sim_time, joints = joint_names.len(), "simulation running");

    let mut k: u64 = 0;
    while !shutdown.is_triggered() {
        k += 1;
        let deadline = wall0 + wall_period.mul_f64(k as f64);
        let now = Instant::now();
        if deadline > now {
            std::thread::sleep(deadline - now);
        }
        let t_ns = t0_ns + dt_ns * k as i64;
        let stamp = time_from_ns(t_ns);
        if let Some(c) = &mut ep.clock {
            c.publish(&mut node, Clock { clock: stamp });
        }
        if changes.has_changed().unwrap_or(false) {
            let np = changes.borrow_and_update().clone();
            world.set_drift(np.drift());
            world.set_camera(np.camera());
            camera.set_params(&np);
        }

        while let Ok(Some((msg, info))) = ep.trajectories.take() {
            let tid = convert::trajectory_id(&msg);
            match world.command(&convert::trajectory_request(&msg)) {
                Ok((id, preempted)) => {
                    for old in preempted {
                        senders.ended(old);
                        let old_tid = ids.remove(&old).unwrap_or_default();
                        status(&ep, stamp, &old_tid, TrajectoryStatus::PREEMPTED, &format!("replaced by {tid}"));
                    }
                    match id {
                        Some(id) => {
                            ids.insert(id, tid.clone());
                            senders.started(id, heartbeat::incarnation_of_writer(info.publisher_gid()));
                            tracing::info!(trajectory = %tid, joints = msg.joint_names.len(), points = msg.points.len(), "trajectory accepted");
                            status(&ep, stamp, &tid, TrajectoryStatus::ACCEPTED, "");
                        }
                        None => {
                            tracing::info!(trajectory = %tid, "empty trajectory: holding still");
                            status(&ep, stamp, &tid, TrajectoryStatus::SUCCEEDED, "empty trajectory: holding");
                        }
                    }
                }
                Err(reason) => {
                    tracing::warn!(trajectory = %tid, %reason, "trajectory rejected");
                    status(&ep, stamp, &tid, TrajectoryStatus::REJECTED, &reason.to_string());
                }
            }
        }
        let mut orphans = vec![];
        while let Ok(Some((beat, _))) = ep.beats.take() {
            orphans.extend(senders.on_beat(&beat, Instant::now()));
        }
        orphans.extend(senders.expire(Instant::now()));
        for orphan in orphans {
            let Some(halt) = world.halt(orphan.id, HALT_SEARCH_S) else { continue };
            let tid = ids.remove(&orphan.id).unwrap_or_default();
            let rest = if halt.stable { "at rest with both soles on the floor" } else { "held where it was: no stance in reach" };
            let after_s = (halt.at_ns - world.now_ns()) as f64 * 1e-9;
            let reason = format!("{}; the robot halted it {rest}, {after_s:.2} s later", orphan.why);
            tracing::warn!(trajectory = %tid, node = %orphan.node, stable = halt.stable, after_s, "trajectory orphaned: halting");
            status(&ep, stamp, &tid, TrajectoryStatus::ABORTED, &reason);
        }
        while let Ok(Some((fix, _))) = ep.initial_pose.take() {
            let pose = &fix.pose.pose;
            let sigma = rcp_common::estimate::sigma_from_covariance(&fix.pose.covariance);
            world.fix_estimate(pose.position.x, pose.position.y, convert::yaw(&pose.orientation), sigma);
            tracing::info!(x = pose.position.x, y = pose.position.y, sigma_m = sigma, "position estimate corrected");
        }

        for ev in world.step(t_ns) {
            match ev {
                SimEvent::TrajectoryDone { id } => {
                    senders.ended(id);
                    let Some(tid) = ids.remove(&id) else { continue };
                    status(&ep, stamp, &tid, TrajectoryStatus::SUCCEEDED, "");
                }
                SimEvent::Grasped { object, side } => tracing::info!(%object, hand = side.name(), "object grasped"),
                SimEvent::Released { object, side, at } => {
                    tracing::info!(%object, hand = side.name(), x = at.x, y = at.y, "object released")
                }
            }
        }

        ep.joint_states.publish(
            &mut node,
            JointState {
                header: convert::header(stamp, ""),
                name: joint_names.clone(),
                position: world.positions().to_vec(),
                velocity: world.velocities().to_vec(),
                effort: vec![],
            },
        );
        if k.is_multiple_of(tf_every) {
            let poses = world.frame_poses();
            let mut transforms = Vec::with_capacity(moving.len() + 1);
            transforms.push(convert::transform(stamp, ODOM_FRAME, BASE_FRAME, &world.base_estimate()));
            for &i in &moving {
                let f = &robot.frames()[i];
                if let Some(parent) = f.parent() {
                    let rel = poses.as_slice()[parent.get()].inverse() * poses.as_slice()[i];
                    transforms.push(convert::transform(stamp, robot.frames()[parent.get()].name(), f.name(), &rel));
                }
            }
            ep.tf.publish(&mut node, TFMessage { transforms });
            let objects = world
                .objects()
                .iter()
                .map(|o| convert::transform(stamp, WORLD_FRAME, &o.spec.id, &o.pose))
                .collect();
            ep.object_poses.publish(&mut node, TFMessage { transforms: objects });
        }
        if k.is_multiple_of(odom_every) {
            let est = world.estimate();
            let truth = world.base_truth();
            let dt = ((t_ns - last_odom_ns) as f64 * 1e-9).max(1e-9);
            let v = (truth.translation.vector - last_base.translation.vector) / dt;
            let (_, _, yaw_now) = truth.rotation.euler_angles();
            let (_, _, yaw_before) = last_base.rotation.euler_angles();
            let local_vx = v.x * yaw_now.cos() + v.y * yaw_now.sin();
            let local_vy = -v.x * yaw_now.sin() + v.y * yaw_now.cos();
            let wz = crate::world::wrap(yaw_now - yaw_before) / dt;
            last_base = truth;
            last_odom_ns = t_ns;
            let mut twist = TwistWithCovariance::default();
            twist.twist.linear.x = local_vx;
            twist.twist.linear.y = local_vy;
            twist.twist.angular.z = wz;
            ep.odom.publish(
                &mut node,
                Odometry {
                    header: convert::header(stamp, ODOM_FRAME),
                    child_frame_id: BASE_FRAME.into(),
                    pose: PoseWithCovariance { pose: convert::pose(&world.base_estimate()), covariance: covariance_from_sigma(est.sigma_m, 0.05 + est.sigma_m) },
                    twist,
                },
            );
            ep.ground_truth.publish(&mut node, PoseStamped { header: convert::header(stamp, WORLD_FRAME), pose: convert::pose(&truth) });
        }
        if k.is_multiple_of(det_every) {
            let detections = world
                .detections()
                .into_iter()
                .map(|d| ObjectDetection {
                    object_id: d.object_id,
                    visible: true,
                    position: rcp_msgs::geometry_msgs::Point { x: d.position_odom.x, y: d.position_odom.y, z: d.position_odom.z },
                    distance_m: d.distance_m,
                    bearing_rad: d.bearing_rad,
                    bbox_x: d.bbox[0],
                    bbox_y: d.bbox[1],
                    bbox_width: d.bbox[2],
                    bbox_height: d.bbox[3],
                })
                .collect();
            ep.detections.publish(&mut node, ObjectDetections { header: convert::header(stamp, "head_camera"), detections });
        }
        if camera_every.is_some_and(|n| k.is_multiple_of(n)) {
            camera.request(&world, stamp);
        }
    }
    tracing::info!(ticks = k, "simulation stopped");
    camera.finish();
    drop(ep);
    Ok(node)
}

fn status(ep: &Endpoints, stamp: rcp_msgs::builtin_interfaces::Time, id: &str, state: u8, reason: &str) {
    publish(
        &ep.status,
        TrajectoryStatus { header: convert::header(stamp, ""), trajectory_id: id.to_owned(), state, reason: reason.to_owned() },
        TRAJECTORY_STATUS,
    );
}

/// The robot model and its URDF text: the embedded HOAP-3, or a file.
pub fn load_robot(path: &str) -> Result<(Robot, String), SimError> {
    if path.is_empty() {
        return Ok((Robot::hoap3()?, hoap3_kinematics::HOAP3_URDF.to_owned()));
    }
    let text = std::fs::read_to_string(path).map_err(|source| SimError::Urdf { path: path.into(), source })?;
    let robot = Robot::from_urdf_str_named(&text, path)?;
    Ok((robot, text))
}

// ---- head camera ----

/// What the camera thread needs for one picture: a snapshot of the scene at a tick.
struct CameraJob {
    stamp: rcp_msgs::builtin_interfaces::Time,
    pose: hoap3_kinematics::nalgebra::Isometry3<f64>,
    objects: Vec<crate::world::SimObject>,
    camera: crate::world::CameraModel,
    quality: u8,
}

/// The picture is rendered and encoded on its own thread, so the few milliseconds a frame takes never delay a
/// physics tick; a tick that finds the thread still busy skips its frame (the channel holds one job).
struct CameraFeed {
    jobs: Option<std::sync::mpsc::SyncSender<CameraJob>>,
    thread: Option<std::thread::JoinHandle<()>>,
    camera: crate::world::CameraModel,
    quality: u8,
    skipped: u64,
}

impl CameraFeed {
    fn start(node: &mut RosNode, p: &SimParams, corridor: rcp_common::scenario::Corridor) -> Result<Self, SimError> {
        // Reliable with a short history: the relay and the recorder get every frame the link can carry, and a
        // slow subscriber costs the two newest frames of memory, not a growing queue.
        let publisher: Publisher<CompressedImage> = node.publisher(CAMERA_IMAGE, &qos::reliable(2))?;
        let (tx, rx) = std::sync::mpsc::sync_channel::<CameraJob>(1);
        let mut renderer = CameraRenderer::new(p.camera(), corridor);
        let thread = std::thread::Builder::new()
            .name("sim-camera".into())
            .spawn(move || {
                let mut frame = renderer.new_frame();
                for job in rx {
                    renderer.set_camera(job.camera);
                    renderer.render(&job.pose, &job.objects, &mut frame);
                    match camera::encode_jpeg(&frame, job.quality) {
                        Ok(data) => publish(
                            &publisher,
                            CompressedImage { header: convert::header(job.stamp, "head_camera"), format: "jpeg".into(), data },
                            CAMERA_IMAGE,
                        ),
                        Err(e) => tracing::warn!(error = %e, "camera frame not encoded"),
                    }
                }
            })
            .map_err(|_| SimError::Panicked)?;
        Ok(Self { jobs: Some(tx), thread: Some(thread), camera: p.camera(), quality: quality(p), skipped: 0 })
    }

    fn set_params(&mut self, p: &SimParams) {
        self.camera = p.camera();
        self.quality = quality(p);
    }

    /// Asks for a picture of the world as it is now.
    fn request(&mut self, world: &SimWorld, stamp: rcp_msgs::builtin_interfaces::Time) {
        let (Some(jobs), Ok(pose)) = (&self.jobs, camera::camera_pose(world)) else { return };
        let job = CameraJob {
            stamp,
            pose,
            objects: world.objects().to_vec(),
            camera: self.camera,
            quality: self.quality,
        };
        if jobs.try_send(job).is_err() {
            self.skipped += 1;
            if self.skipped.is_power_of_two() {
                tracing::debug!(skipped = self.skipped, "camera busy: frame skipped");
            }
        }
    }

    /// Stops the thread after its current frame.
    fn finish(mut self) {
        self.jobs = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn quality(p: &SimParams) -> u8 {
    p.camera_jpeg_quality.clamp(1, 100) as u8
}
