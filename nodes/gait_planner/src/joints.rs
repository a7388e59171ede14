//! The 28 HOAP-3 joints in canonical order, and their position and velocity limits.

/// Number of joints in a whole-body sample.
pub const JOINT_COUNT: usize = 28;

/// Joint names in the canonical order fixed for the project (`/joint_states`, trajectories).
pub const JOINT_NAMES: [&str; JOINT_COUNT] = [
    "l_hip_yaw",
    "l_hip_roll",
    "l_hip_pitch",
    "l_knee",
    "l_ankle_pitch",
    "l_ankle_roll",
    "r_hip_yaw",
    "r_hip_roll",
    "r_hip_pitch",
    "r_knee",
    "r_ankle_pitch",
    "r_ankle_roll",
    "waist_pitch",
    "l_shoulder_pitch",
    "l_shoulder_roll",
    "l_shoulder_yaw",
    "l_elbow",
    "l_wrist",
    "l_gripper",
    "r_shoulder_pitch",
    "r_shoulder_roll",
    "r_shoulder_yaw",
    "r_elbow",
    "r_wrist",
    "r_gripper",
    "head_pan",
    "head_tilt",
    "head_roll",
];

/// Index of the first left-leg joint (`l_hip_yaw`); the six leg joints follow in chain order.
pub const LEFT_LEG_START: usize = 0;
/// Index of the first right-leg joint (`r_hip_yaw`).
pub const RIGHT_LEG_START: usize = 6;

/// One value per joint, in [`JOINT_NAMES`] order (radians, or radians per second).
pub type JointVector = [f64; JOINT_COUNT];

/// Index of a joint by its canonical name.
pub fn joint_index(name: &str) -> Option<usize> {
    JOINT_NAMES.iter().position(|n| *n == name)
}

/// Position and velocity limits of one joint, as in the URDF `<limit>` element.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimit {
    pub lower_rad: f64,
    pub upper_rad: f64,
    pub velocity_rad_s: f64,
}

/// Limits of all 28 joints in canonical order.
#[derive(Debug, Clone, PartialEq)]
pub struct JointLimits {
    pub joints: [JointLimit; JOINT_COUNT],
}

/// Velocity bound assumed when no robot model gives one; HOAP-3 servos are geared DC motors of
/// roughly this speed, and the kinematics model's URDF value replaces it where available.
const REFERENCE_VELOCITY_RAD_S: f64 = 6.0;

impl JointLimits {
    /// The URDF column of the joint-limit table in the HOAP-3 reference (degrees converted to radians).
    pub fn hoap3_reference() -> Self {
        // (lower, upper) in degrees, canonical order.
        const DEG: [(f64, f64); JOINT_COUNT] = [
            (-30.0, 90.0),  // l_hip_yaw
            (-20.0, 30.0),  // l_hip_roll
            (-80.0, 70.0),  // l_hip_pitch
            (5.0, 130.0),   // l_knee
            (-60.0, 60.0),  // l_ankle_pitch
            (-25.0, 25.0),  // l_ankle_roll
            (-90.0, 30.0),  // r_hip_yaw
            (-30.0, 20.0),  // r_hip_roll
            (-80.0, 70.0),  // r_hip_pitch
            (5.0, 130.0),   // r_knee
            (-60.0, 60.0),  // r_ankle_pitch
            (-25.0, 25.0),  // r_ankle_roll
            (0.0, 35.0),    // waist_pitch
            (-90.0, 140.0), // l_shoulder_pitch
            (0.0, 90.0),    // l_shoulder_roll
            (-90.0, 90.0),  // l_shoulder_yaw
            (-115.0, 0.0),  // l_elbow
            (-90.0, 90.0),  // l_wrist
            (-60.0, 60.0),  // l_gripper
            (-90.0, 140.0), // r_shoulder_pitch
            (-90.0, 0.0),   // r_shoulder_roll
            (-90.0, 90.0),  // r_shoulder_yaw
            (-115.0, 0.0),  // r_elbow
            (-60.0, 60.0),  // r_wrist
            (-60.0, 60.0),  // r_gripper
            (-60.0, 60.0),  // head_pan
            (-45.0, 15.0),  // head_tilt
            (-15.0, 15.0),  // head_roll
        ];
        let joints = DEG.map(|(lo, hi)| JointLimit {
            lower_rad: lo.to_radians(),
            upper_rad: hi.to_radians(),
            velocity_rad_s: REFERENCE_VELOCITY_RAD_S,
        });
        Self { joints }
    }

    /// Limits from `(name, limit)` pairs such as a URDF gives; every canonical joint must be present.
    pub fn from_named<'a, I>(named: I) -> Result<Self, MissingJoint>
    where
        I: IntoIterator<Item = (&'a str, JointLimit)>,
    {
        let mut found: [Option<JointLimit>; JOINT_COUNT] = [None; JOINT_COUNT];
        for (name, limit) in named {
            if let Some(i) = joint_index(name) {
                found[i] = Some(limit);
            }
        }
        let mut joints = [JointLimit { lower_rad: 0.0, upper_rad: 0.0, velocity_rad_s: 0.0 }; JOINT_COUNT];
        for (i, slot) in found.iter().enumerate() {
            joints[i] = slot.ok_or(MissingJoint { joint: JOINT_NAMES[i] })?;
        }
        Ok(Self { joints })
    }
}

/// A canonical joint absent from the limits given to [`JointLimits::from_named`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("no limits given for joint {joint}")]
pub struct MissingJoint {
    pub joint: &'static str,
}
