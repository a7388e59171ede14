//! The simulated world, sans-IO: the HOAP-3's joints and floating base, the scenario's objects, the robot's
//! own (drifting) position estimate, and what the head camera sees. [`SimWorld::step`] advances it to a time;
//! the node only feeds it messages and publishes what it reports.
//!
//! Base motion is not commanded: it follows from the joints, by pinning the support foot to the floor. The
//! support is the foot whose sole is lower; when the current support sole rises above the other by
//! [`SUPPORT_SWITCH_M`], support passes to the other foot, whose pose is pinned where it touched down
//! (levelled onto the floor). So a gait whose joint angles are wrong makes the robot go wrong, as a real one
//! would, and walking odometry is a consequence of the plan, not a copy of it.

use hoap3_kinematics::nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
use hoap3_kinematics::names::{LEFT_LEG, RIGHT_LEG};
use hoap3_kinematics::{FrameIndex, FramePoses, Robot};
use rcp_common::scenario::{ObjectKind, Scenario, WorldObject};

use crate::trajectory::{ActiveTrajectory, JointSpec, Rejection, TrajectoryRequest};

/// A support sole this much higher than the other has left the floor.
pub const SUPPORT_SWITCH_M: f64 = 0.002;
/// A gripper below this angle is closed (0 = closed on the URDF's convention).
pub const GRIPPER_CLOSED_RAD: f64 = 0.15;
/// A gripper above this angle is open.
pub const GRIPPER_OPEN_RAD: f64 = 0.5;
/// A halted robot stands with both soles within this height of each other: half the gait planner's own start
/// tolerance, so the planner's next plan can start from there.
pub const STABLE_LEVEL_M: f64 = 0.001;
/// ... and with each sole's normal within about this angle of the pelvis's z axis.
pub const STABLE_TILT_RAD: f64 = 0.001;
/// A halted robot's centre of mass is at most this far from the middle of its feet, where a stance allows.
pub const CENTRED_M: f64 = 0.01;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
}

impl Side {
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

/// How the robot's own position estimate drifts from the truth (the paper's dead reckoning going wrong).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriftModel {
    /// Relative error on distance walked (0.03 = the estimate overshoots by 3 %).
    pub scale_error: f64,
    /// Heading error accumulated per metre walked.
    pub yaw_drift_rad_per_m: f64,
    /// Standard deviation of the estimate growing per metre walked (reported in the covariance).
    pub sigma_per_m: f64,
    /// Standard deviation right after a fix or at start.
    pub sigma_initial_m: f64,
}

/// The head camera, as a pinhole.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    pub hfov_rad: f64,
    pub vfov_rad: f64,
    pub range_m: f64,
    pub width_px: u32,
    pub height_px: u32,
}

/// An object of the scenario as the simulator keeps it.
#[derive(Debug, Clone, PartialEq)]
pub struct SimObject {
    pub spec: WorldObject,
    /// Pose of the object's base (floor contact centre) in the world.
    pub pose: Isometry3<f64>,
    /// Held in a hand, with the object's pose in the grasp frame.
    pub held: Option<(Side, Isometry3<f64>)>,
}

impl SimObject {
    /// The point a hand closes on.
    pub fn grasp_point(&self) -> Point3<f64> {
        self.pose * Point3::new(0.0, 0.0, self.spec.grasp_height_m)
    }

    /// Where the camera looks for it: the middle of its box.
    pub fn centre(&self) -> Point3<f64> {
        self.pose * Point3::new(0.0, 0.0, self.spec.size_m[2] / 2.0)
    }
}

/// What the camera reports about one object.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    pub object_id: String,
    /// Where the robot thinks the object is: its estimate of itself composed with what it sees.
    pub position_odom: Point3<f64>,
    pub distance_m: f64,
    /// Bearing from the robot's heading (left positive).
    pub bearing_rad: f64,
    /// Bounding box in the image: x, y, width, height (pixels).
    pub bbox: [u32; 4],
}

/// Something that happened during a step, for the status topic and the log.
#[derive(Debug, Clone, PartialEq)]
pub enum SimEvent {
    TrajectoryDone { id: u64 },
    Grasped { object: String, side: Side },
    Released { object: String, side: Side, at: Point3<f64> },
}

/// Where the robot itself ended a trajectory ([`SimWorld::halt`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Halt {
    /// When the joints come to rest.
    pub at_ns: i64,
    /// Whether they rest with both soles flat at one height (else: held where they were, none was in reach).
    pub stable: bool,
}

/// The planar estimate `/odom` reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    /// Standard deviation of the position, metres.
    pub sigma_m: f64,
}

#[derive(Debug)]
pub struct SimWorld {
    robot: Robot,
    specs: Vec<JointSpec>,
    q: Vec<f64>,
    qd: Vec<f64>,
    poses: FramePoses,
    sole: [FrameIndex; 2],
    grasp: [FrameIndex; 2],
    gripper: [usize; 2],
    /// The leg joints' indices: a trajectory driving none of them cannot leave the robot off its feet.
    legs: Vec<usize>,
    camera_frame: FrameIndex,
    base: Isometry3<f64>,
    support: Side,
    support_world: Isometry3<f64>,
    estimate: Isometry3<f64>,
    sigma_m: f64,
    walked_since_fix_m: f64,
    drift: DriftModel,
    camera: CameraModel,
    capture_radius_m: f64,
    objects: Vec<SimObject>,
    trajectories: Vec<(u64, ActiveTrajectory)>,
    next_id: u64,
    now_ns: i64,
}

/// Errors building the world.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error("robot model: {0}")]
    Model(#[from] hoap3_kinematics::KinematicsError),
}

fn planar(iso: &Isometry3<f64>) -> (f64, f64, f64) {
    let (_, _, yaw) = iso.rotation.euler_angles();
    (iso.translation.x, iso.translation.y, yaw)
}

fn planar_iso(x: f64, y: f64, z: f64, yaw: f64) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(0.0, 0.0, yaw))
}

/// Keeps only the yaw of an orientation and puts the frame on the floor (z = 0).
fn level_on_floor(iso: &Isometry3<f64>) -> Isometry3<f64> {
    let (x, y, yaw) = planar(iso);
    planar_iso(x, y, 0.0, yaw)
}

impl SimWorld {
    /// The robot standing with all joints at zero on the scenario's start pose, and the scenario's objects.
    pub fn new(robot: Robot, scenario: &Scenario, drift: DriftModel, camera: CameraModel, capture_radius_m: f64, now_ns: i64) -> Result<Self, WorldError> {
        let specs = robot
            .joints()
            .iter()
            .map(|j| JointSpec {
                name: j.name().to_owned(),
                lower: j.limits().lower_rad,
                upper: j.limits().upper_rad,
                max_velocity: j.limits().velocity_rad_s,
            })
            .collect::<Vec<_>>();
        let sole = [robot.frame_index("l_sole")?, robot.frame_index("r_sole")?];
        let grasp = [robot.frame_index("l_grasp")?, robot.frame_index("r_grasp")?];
        let gripper = [robot.joint_index("l_gripper")?.get(), robot.joint_index("r_gripper")?.get()];
        let camera_frame = robot.frame_index("head_camera")?;
        let legs = LEFT_LEG.iter().chain(&RIGHT_LEG).map(|n| robot.joint_index(n).map(|i| i.get())).collect::<Result<Vec<_>, _>>()?;
        let q = robot.zero_configuration();
        let poses = robot.forward_kinematics(&q)?;
        let start = scenario.world.start;
        // Stand the robot so that its soles touch the floor at the start pose.
        let sole_l = poses[sole[0]];
        let base = planar_iso(start.x_m, start.y_m, 0.0, start.yaw_rad) * Translation3::new(0.0, 0.0, -sole_l.translation.z);
        let support_world = level_on_floor(&(base * sole_l));
        let objects = scenario
            .world
            .objects
            .iter()
            .map(|o| SimObject {
                spec: o.clone(),
                pose: planar_iso(o.position_m[0], o.position_m[1], o.position_m[2], o.yaw_rad),
                held: None,
            })
            .collect();
        let n = q.len();
        Ok(Self {
            estimate: planar_iso(start.x_m, start.y_m, base.translation.z, start.yaw_rad),
            robot,
            specs,
            qd: vec![0.0; n],
            q,
            poses,
            sole,
            grasp,
            gripper,
            legs,
            camera_frame,
            base,
            support: Side::Left,
            support_world,
            sigma_m: drift.sigma_initial_m,
            walked_since_fix_m: 0.0,
            drift,
            camera,
            capture_radius_m,
            objects,
            trajectories: vec![],
            next_id: 1,
            now_ns,
        })
    }

    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    pub fn joint_specs(&self) -> &[JointSpec] {
        &self.specs
    }

    pub fn positions(&self) -> &[f64] {
        &self.q
    }

    pub fn velocities(&self) -> &[f64] {
        &self.qd
    }

    /// Frame poses in the base frame, at the current joints.
    pub fn frame_poses(&self) -> &FramePoses {
        &self.poses
    }

    /// True pose of `base_link` in the world.
    pub fn base_truth(&self) -> Isometry3<f64> {
        self.base
    }

    /// The robot's estimate of its `base_link` pose in `odom` (planar, at the true height).
    pub fn base_estimate(&self) -> Isometry3<f64> {
        let (x, y, yaw) = planar(&self.estimate);
        planar_iso(x, y, self.base.translation.z, yaw)
    }

    pub fn estimate(&self) -> Estimate {
        let (x, y, yaw) = planar(&self.estimate);
        Estimate { x, y, yaw, sigma_m: self.sigma_m }
    }

    pub fn support(&self) -> Side {
        self.support
    }

    pub fn objects(&self) -> &[SimObject] {
        &self.objects
    }

    pub fn now_ns(&self) -> i64 {
        self.now_ns
    }

    pub fn set_drift(&mut self, drift: DriftModel) {
        self.drift = drift;
    }

    pub fn set_camera(&mut self, camera: CameraModel) {
        self.camera = camera;
    }

    /// Whether any trajectory is still running.
    pub fn is_moving(&self) -> bool {
        !self.trajectories.is_empty()
    }

    /// Accepts a trajectory (taking the joints it names from the running ones) or says why not. An empty
    /// trajectory stops every running one where it is. Returns the new trajectory's id (none for an empty
    /// one) and the ids of the trajectories it preempted (left with no joint).
    pub fn command(&mut self, req: &TrajectoryRequest) -> Result<(Option<u64>, Vec<u64>), Rejection> {
        match ActiveTrajectory::accept(req, &self.specs, &self.q, self.now_ns)? {
            None => {
                let stopped = self.trajectories.drain(..).map(|(id, _)| id).collect();
                self.qd.iter_mut().for_each(|v| *v = 0.0);
                Ok((None, stopped))
            }
            Some(t) => {
                let id = self.next_id;
                self.next_id += 1;
                // Joints the new trajectory drives are taken from the older ones, which go on with the joints
                // they keep; one left with none is preempted.
                let taken = t.joints.clone();
                let mut preempted = vec![];
                let mut kept = Vec::with_capacity(self.trajectories.len() + 1);
                for (old_id, old) in self.trajectories.drain(..) {
                    if !old.joints.iter().any(|j| taken.contains(j)) {
                        kept.push((old_id, old));
                    } else {
                        match old.without_joints(&taken) {
                            Some(rest) => kept.push((old_id, rest)),
                            None => preempted.push(old_id),
                        }
                    }
                }
                kept.push((id, t));
                self.trajectories = kept;
                Ok((Some(id), preempted))
            }
        }
    }

    /// Ends trajectory `id` in the first stance on it from now (both soles flat on the floor: the step under
    /// way is finished, the next one not begun), looking at most `search_s` ahead; with none in reach, the
    /// joints are held where they are now. `None` when `id` is not running.
    pub fn halt(&mut self, id: u64, search_s: f64) -> Option<Halt> {
        let k = self.trajectories.iter().position(|(i, _)| *i == id)?;
        let now_ns = self.now_ns;
        let horizon_ns = now_ns + (search_s * 1e9) as i64;
        let traj = &self.trajectories[k].1;
        if !traj.joints.iter().any(|j| self.legs.contains(j)) {
            // An arm or the head: stopped where it is.
            let halt = Halt { at_ns: now_ns, stable: self.is_stable(&self.poses) };
            self.trajectories[k].1.end_at(now_ns);
            return Some(halt);
        }
        // The stances ahead (runs of stable knots, now included). The robot stops where the centre of mass is
        // over the middle of the feet, in the first stance that has such a knot: at touchdown it is still over
        // the foot behind, at lift-off already over the one ahead, both on the edge of the support.
        let mut q = self.q.clone();
        let mut poses = self.poses.clone();
        let mut stances: Vec<Vec<(i64, f64)>> = vec![];
        let mut in_stance = false;
        let now = self.is_stable(&self.poses).then(|| (now_ns, self.com_offset(&self.poses)));
        let ahead = traj.knots_from(now_ns).take_while(|(t, _)| *t <= horizon_ns).map(|(t, knot)| {
            for (&j, &v) in traj.joints.iter().zip(knot) {
                q[j] = v;
            }
            let stable = self.robot.forward_kinematics_into(&q, &mut poses).is_ok() && self.is_stable(&poses);
            stable.then(|| (t, self.com_offset(&poses)))
        });
        for knot in now.into_iter().map(Some).chain(ahead) {
            match (knot, stances.last_mut()) {
                (Some(k), Some(stance)) if in_stance => stance.push(k),
                (Some(k), _) => stances.push(vec![k]),
                (None, _) => {}
            }
            in_stance = knot.is_some();
        }
        // The best knot of each stance, in order.
        let bests: Vec<(i64, f64)> = stances.iter().filter_map(|s| s.iter().copied().min_by(|a, b| a.1.total_cmp(&b.1))).collect();
        let at = bests
            .iter()
            .find(|(_, offset)| *offset <= CENTRED_M)
            .or_else(|| bests.iter().min_by(|a, b| a.1.total_cmp(&b.1)))
            .map(|&(t, _)| t);
        let halt = Halt { at_ns: at.unwrap_or(now_ns), stable: at.is_some() };
        self.trajectories[k].1.end_at(halt.at_ns);
        Some(halt)
    }

    /// Horizontal distance (base frame) from the centre of mass to the middle of the soles.
    fn com_offset(&self, poses: &FramePoses) -> f64 {
        let com = self.robot.center_of_mass_from_poses(poses).unwrap_or_else(|_| Point3::origin());
        let [l, r] = self.sole.map(|s| poses[s].translation.vector);
        let mid = 0.5 * (l + r);
        (com.x - mid.x).hypot(com.y - mid.y)
    }

    /// Whether `poses` (base frame) have both soles flat and level with each other.
    fn is_stable(&self, poses: &FramePoses) -> bool {
        let [l, r] = self.sole.map(|s| poses[s]);
        let flat = |iso: &Isometry3<f64>| 1.0 - (iso.rotation * hoap3_kinematics::nalgebra::Vector3::z()).z <= STABLE_TILT_RAD * STABLE_TILT_RAD;
        (l.translation.z - r.translation.z).abs() <= STABLE_LEVEL_M && flat(&l) && flat(&r)
    }

    /// Resets the estimate to an operator's fix.
    pub fn fix_estimate(&mut self, x: f64, y: f64, yaw: f64, sigma_m: f64) {
        self.estimate = planar_iso(x, y, 0.0, yaw);
        self.sigma_m = sigma_m.max(0.0);
        self.walked_since_fix_m = 0.0;
    }

    /// Advances the world to `now_ns`: joints from the running trajectories, base from the support foot,
    /// the estimate from the base motion (with drift), held objects with their hands.
    pub fn step(&mut self, now_ns: i64) -> Vec<SimEvent> {
        let dt = ((now_ns - self.now_ns) as f64 * 1e-9).max(0.0);
        self.now_ns = now_ns;
        let mut events = vec![];
        let before = self.q.clone();
        let mut done = vec![];
        let mut buf = vec![];
        for (id, t) in &self.trajectories {
            buf.resize(t.joints.len(), 0.0);
            if t.sample(now_ns, &mut buf) {
                done.push(*id);
            }
            for (k, &j) in t.joints.iter().enumerate() {
                self.q[j] = buf[k];
            }
        }
        self.trajectories.retain(|(id, _)| !done.contains(id));
        events.extend(done.into_iter().map(|id| SimEvent::TrajectoryDone { id }));
        for ((qd, q), q0) in self.qd.iter_mut().zip(&self.q).zip(&before) {
            *qd = if dt > 0.0 { (q - q0) / dt } else { 0.0 };
        }
        if let Err(e) = self.robot.forward_kinematics_into(&self.q, &mut self.poses) {
            // Cannot happen: q always has the model's length.
            tracing::error!(error = %e, "forward kinematics failed");
            return events;
        }
        let previous_base = self.base;
        self.update_base();
        self.update_estimate(&previous_base);
        self.update_grasps(&mut events);
        events
    }

    fn sole_world(&self, side: Side, base: &Isometry3<f64>) -> Isometry3<f64> {
        base * self.poses[self.sole[side as usize]]
    }

    fn update_base(&mut self) {
        let s = self.support as usize;
        let base = self.support_world * self.poses[self.sole[s]].inverse();
        let other = match self.support {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        };
        let z_support = self.sole_world(self.support, &base).translation.z;
        let z_other = self.sole_world(other, &base).translation.z;
        if z_support - z_other > SUPPORT_SWITCH_M {
            // The support foot is lifting: the other foot carries the robot from here, where it touched down.
            self.support = other;
            self.support_world = level_on_floor(&self.sole_world(other, &base));
            self.base = self.support_world * self.poses[self.sole[other as usize]].inverse();
        } else {
            self.base = base;
        }
    }

    fn update_estimate(&mut self, previous_base: &Isometry3<f64>) {
        let (px, py, pyaw) = planar(previous_base);
        let (x, y, yaw) = planar(&self.base);
        // The step in the robot's own frame, as its dead reckoning measures it.
        let (c, s) = (pyaw.cos(), pyaw.sin());
        let (dx, dy) = (x - px, y - py);
        let local = (c * dx + s * dy, -s * dx + c * dy);
        let dist = local.0.hypot(local.1);
        let dyaw = wrap(yaw - pyaw);
        let d = self.drift;
        let (ex, ey, eyaw) = planar(&self.estimate);
        let eyaw_new = eyaw + dyaw + d.yaw_drift_rad_per_m * dist;
        let (ec, es) = (eyaw.cos(), eyaw.sin());
        let sx = local.0 * (1.0 + d.scale_error);
        let sy = local.1 * (1.0 + d.scale_error);
        self.estimate = planar_iso(ex + ec * sx - es * sy, ey + es * sx + ec * sy, 0.0, wrap(eyaw_new));
        self.walked_since_fix_m += dist;
        self.sigma_m += d.sigma_per_m * dist;
    }

    fn update_grasps(&mut self, events: &mut Vec<SimEvent>) {
        for side in [Side::Left, Side::Right] {
            let g = self.q[self.gripper[side as usize]];
            let hand = self.base * self.poses[self.grasp[side as usize]];
            let holding = self.objects.iter().position(|o| matches!(o.held, Some((s, _)) if s == side));
            match holding {
                Some(i) if g > GRIPPER_OPEN_RAD => {
                    // Let go: the object stands where the hand put it, on the floor.
                    let o = &mut self.objects[i];
                    o.held = None;
                    let (x, y, yaw) = planar(&o.pose);
                    o.pose = planar_iso(x, y, 0.0, yaw);
                    events.push(SimEvent::Released { object: o.spec.id.clone(), side, at: Point3::new(x, y, 0.0) });
                }
                Some(i) => {
                    let offset = self.objects[i].held.map(|(_, off)| off).unwrap_or_else(Isometry3::identity);
                    self.objects[i].pose = hand * offset;
                }
                None if g < GRIPPER_CLOSED_RAD => {
                    // A closed hand holds the nearest graspable object within reach of its fingers. Closing
                    // far from anything holds nothing.
                    let near = self
                        .objects
                        .iter()
                        .enumerate()
                        .filter(|(_, o)| o.spec.kind == ObjectKind::Graspable && o.held.is_none())
                        .map(|(i, o)| (i, (o.grasp_point() - hand.translation.vector).coords.norm()))
                        .filter(|(_, d)| *d <= self.capture_radius_m)
                        .min_by(|a, b| a.1.total_cmp(&b.1));
                    if let Some((i, _)) = near {
                        if self.gripper_was_open(side) {
                            let o = &mut self.objects[i];
                            o.held = Some((side, hand.inverse() * o.pose));
                            events.push(SimEvent::Grasped { object: o.spec.id.clone(), side });
                        }
                    }
                }
                None => {}
            }
        }
    }

    /// A grasp needs the hand to close on the object, not to be moved into it closed: the gripper must have
    /// been closing during this step (velocity towards closed).
    fn gripper_was_open(&self, side: Side) -> bool {
        self.qd[self.gripper[side as usize]] < 0.0
    }

    /// Objects within the head camera's range of which some part is in its field of view.
    pub fn detections(&self) -> Vec<Detection> {
        const NEAR_PLANE_M: f64 = 0.05;
        const MIN_BOX_PX: u32 = 3;
        let cam = self.base * self.poses[self.camera_frame];
        let cam_inv = cam.inverse();
        let truth_to_estimate = self.base_estimate() * self.base.inverse();
        let c = self.camera;
        let fx = (c.width_px as f64 / 2.0) / (c.hfov_rad / 2.0).tan();
        let fy = (c.height_px as f64 / 2.0) / (c.vfov_rad / 2.0).tan();
        let mut out = vec![];
        for o in &self.objects {
            // In range by its middle; in view when any part of its box projects into the picture, so the mast
            // of the antenna stays detected at grasp range, where its middle is below the camera's view.
            if (cam_inv * o.centre()).coords.norm() > c.range_m {
                continue;
            }
            // Project the box corners in front of the camera (camera x forward, y left, z up; image u right,
            // v down). A corner behind the near plane is taken on it, which only widens the box.
            let (hx, hy, h) = (o.spec.size_m[0] / 2.0, o.spec.size_m[1] / 2.0, o.spec.size_m[2]);
            let (mut u0, mut v0, mut u1, mut v1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
            let mut in_front = 0;
            for (dx, dy, dz) in [(-hx, -hy, 0.0), (hx, -hy, 0.0), (-hx, hy, 0.0), (hx, hy, 0.0), (-hx, -hy, h), (hx, -hy, h), (-hx, hy, h), (hx, hy, h)] {
                let pc = cam_inv * (o.pose * Point3::new(dx, dy, dz));
                if pc.x > NEAR_PLANE_M {
                    in_front += 1;
                }
                let depth = pc.x.max(NEAR_PLANE_M);
                let u = c.width_px as f64 / 2.0 - fx * pc.y / depth;
                let v = c.height_px as f64 / 2.0 - fy * pc.z / depth;
                u0 = u0.min(u);
                u1 = u1.max(u);
                v0 = v0.min(v);
                v1 = v1.max(v);
            }
            if in_front == 0 {
                continue;
            }
            let clamp_u = |u: f64| u.clamp(0.0, c.width_px as f64) as u32;
            let clamp_v = |v: f64| v.clamp(0.0, c.height_px as f64) as u32;
            let (bx, by) = (clamp_u(u0), clamp_v(v0));
            let bbox = [bx, by, clamp_u(u1).saturating_sub(bx), clamp_v(v1).saturating_sub(by)];
            if bbox[2] < MIN_BOX_PX || bbox[3] < MIN_BOX_PX {
                continue;
            }
            let seen = truth_to_estimate * o.centre();
            let rel = self.base.inverse() * o.centre();
            out.push(Detection {
                object_id: o.spec.id.clone(),
                position_odom: Point3::new(seen.x, seen.y, o.centre().z),
                distance_m: rel.x.hypot(rel.y),
                bearing_rad: rel.y.atan2(rel.x),
                bbox,
            });
        }
        out
    }

    /// The whole-body centre of mass in the world (for tests and diagnostics).
    pub fn com_world(&self) -> Point3<f64> {
        let com = self.robot.center_of_mass_from_poses(&self.poses).unwrap_or_else(|_| Point3::origin());
        self.base * com
    }
}

/// Wraps an angle into (-pi, pi].
pub fn wrap(a: f64) -> f64 {
    let mut a = a % std::f64::consts::TAU;
    if a > std::f64::consts::PI {
        a -= std::f64::consts::TAU;
    } else if a <= -std::f64::consts::PI {
        a += std::f64::consts::TAU;
    }
    a
}
