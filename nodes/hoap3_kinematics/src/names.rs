//! HOAP-3 joint, link and frame names as constants, so that other crates never type the strings.
//!
//! The joint order of [`ALL_JOINTS`] is the project's canonical order; `config/hoap3.urdf` declares its joints in
//! this order, so it is also the order of the configuration vector of [`crate::Robot::hoap3`].

pub const L_HIP_YAW: &str = "l_hip_yaw";
pub const L_HIP_ROLL: &str = "l_hip_roll";
pub const L_HIP_PITCH: &str = "l_hip_pitch";
pub const L_KNEE: &str = "l_knee";
pub const L_ANKLE_PITCH: &str = "l_ankle_pitch";
pub const L_ANKLE_ROLL: &str = "l_ankle_roll";
pub const R_HIP_YAW: &str = "r_hip_yaw";
pub const R_HIP_ROLL: &str = "r_hip_roll";
pub const R_HIP_PITCH: &str = "r_hip_pitch";
pub const R_KNEE: &str = "r_knee";
pub const R_ANKLE_PITCH: &str = "r_ankle_pitch";
pub const R_ANKLE_ROLL: &str = "r_ankle_roll";
pub const WAIST_PITCH: &str = "waist_pitch";
pub const L_SHOULDER_PITCH: &str = "l_shoulder_pitch";
pub const L_SHOULDER_ROLL: &str = "l_shoulder_roll";
pub const L_SHOULDER_YAW: &str = "l_shoulder_yaw";
pub const L_ELBOW: &str = "l_elbow";
pub const L_WRIST: &str = "l_wrist";
pub const L_GRIPPER: &str = "l_gripper";
pub const R_SHOULDER_PITCH: &str = "r_shoulder_pitch";
pub const R_SHOULDER_ROLL: &str = "r_shoulder_roll";
pub const R_SHOULDER_YAW: &str = "r_shoulder_yaw";
pub const R_ELBOW: &str = "r_elbow";
pub const R_WRIST: &str = "r_wrist";
pub const R_GRIPPER: &str = "r_gripper";
pub const HEAD_PAN: &str = "head_pan";
pub const HEAD_TILT: &str = "head_tilt";
pub const HEAD_ROLL: &str = "head_roll";

/// Left leg, hip to ankle.
pub const LEFT_LEG: [&str; 6] = [
    L_HIP_YAW,
    L_HIP_ROLL,
    L_HIP_PITCH,
    L_KNEE,
    L_ANKLE_PITCH,
    L_ANKLE_ROLL,
];
/// Right leg, hip to ankle.
pub const RIGHT_LEG: [&str; 6] = [
    R_HIP_YAW,
    R_HIP_ROLL,
    R_HIP_PITCH,
    R_KNEE,
    R_ANKLE_PITCH,
    R_ANKLE_ROLL,
];
/// Left arm, shoulder to wrist, without the gripper.
pub const LEFT_ARM: [&str; 5] = [
    L_SHOULDER_PITCH,
    L_SHOULDER_ROLL,
    L_SHOULDER_YAW,
    L_ELBOW,
    L_WRIST,
];
/// Right arm, shoulder to wrist, without the gripper.
pub const RIGHT_ARM: [&str; 5] = [
    R_SHOULDER_PITCH,
    R_SHOULDER_ROLL,
    R_SHOULDER_YAW,
    R_ELBOW,
    R_WRIST,
];
/// Both grippers, left first.
pub const GRIPPERS: [&str; 2] = [L_GRIPPER, R_GRIPPER];
/// Head pan, tilt, roll.
pub const HEAD: [&str; 3] = [HEAD_PAN, HEAD_TILT, HEAD_ROLL];

/// Every joint, in the canonical order.
pub const ALL_JOINTS: [&str; 28] = [
    L_HIP_YAW,
    L_HIP_ROLL,
    L_HIP_PITCH,
    L_KNEE,
    L_ANKLE_PITCH,
    L_ANKLE_ROLL,
    R_HIP_YAW,
    R_HIP_ROLL,
    R_HIP_PITCH,
    R_KNEE,
    R_ANKLE_PITCH,
    R_ANKLE_ROLL,
    WAIST_PITCH,
    L_SHOULDER_PITCH,
    L_SHOULDER_ROLL,
    L_SHOULDER_YAW,
    L_ELBOW,
    L_WRIST,
    L_GRIPPER,
    R_SHOULDER_PITCH,
    R_SHOULDER_ROLL,
    R_SHOULDER_YAW,
    R_ELBOW,
    R_WRIST,
    R_GRIPPER,
    HEAD_PAN,
    HEAD_TILT,
    HEAD_ROLL,
];

/// Root link: the pelvis, origin on the waist pitch axis.
pub const BASE_LINK: &str = "base_link";
/// Chest, child of the base through `waist_pitch`; arms and head hang off it.
pub const CHEST_LINK: &str = "chest_link";
/// Left sole centre, on the floor plane at q = 0.
pub const L_SOLE: &str = "l_sole";
/// Right sole centre, on the floor plane at q = 0.
pub const R_SOLE: &str = "r_sole";
/// Left grasp point, 0.171 m from the elbow.
pub const L_GRASP: &str = "l_grasp";
/// Right grasp point, 0.171 m from the elbow.
pub const R_GRASP: &str = "r_grasp";
/// Head camera, x forward.
pub const HEAD_CAMERA: &str = "head_camera";
/// IMU on the pelvis.
pub const IMU_LINK: &str = "imu_link";
/// Left foot link (child of `l_ankle_roll`), the sole's parent.
pub const L_FOOT_LINK: &str = "l_foot_link";
/// Right foot link (child of `r_ankle_roll`), the sole's parent.
pub const R_FOOT_LINK: &str = "r_foot_link";
/// Left hand link (child of `l_wrist`), the grasp frame's parent.
pub const L_HAND_LINK: &str = "l_hand_link";
/// Right hand link (child of `r_wrist`), the grasp frame's parent.
pub const R_HAND_LINK: &str = "r_hand_link";
/// Head link (child of `head_roll`), the camera's parent.
pub const HEAD_LINK: &str = "head_link";

/// The fixed frames every node may ask for.
pub const TOOL_FRAMES: [&str; 6] = [L_SOLE, R_SOLE, L_GRASP, R_GRASP, HEAD_CAMERA, IMU_LINK];
