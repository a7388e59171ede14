//! The shipped HOAP-3 model: names, masses, limits, hand-derived poses and Jacobians against finite differences.

use hoap3_kinematics::nalgebra::{Point3, Vector3};
use hoap3_kinematics::{names, Robot, HOAP3_URDF};

use crate::common::{numeric_jacobian, random_q, rng};

fn hoap3() -> Robot {
    Robot::hoap3().expect("the embedded URDF builds")
}

fn assert_close(actual: Vector3<f64>, expected: [f64; 3], what: &str) {
    let expected = Vector3::from(expected);
    assert!(
        (actual - expected).norm() < 1e-12,
        "{what}: got {actual:?}, expected {expected:?}"
    );
}

#[test]
fn joints_are_in_the_canonical_order() {
    let robot = hoap3();
    let names: Vec<&str> = robot.joint_names().collect();
    assert_eq!(names, names::ALL_JOINTS);
    for (i, name) in names::ALL_JOINTS.iter().enumerate() {
        assert_eq!(robot.joint_index(name).expect("joint").get(), i);
    }
    let legs = robot.joint_indices(&names::LEFT_LEG).expect("left leg");
    assert_eq!(legs.map(|j| j.get()), [0, 1, 2, 3, 4, 5]);
    let arm = robot.joint_indices(&names::RIGHT_ARM).expect("right arm");
    assert_eq!(arm.map(|j| j.get()), [19, 20, 21, 22, 23]);
}

#[test]
fn the_file_on_disk_is_the_embedded_text() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/hoap3.urdf");
    let text = std::fs::read_to_string(path).expect("config/hoap3.urdf");
    assert_eq!(text, HOAP3_URDF);
    let from_file = Robot::from_urdf_file(path).expect("file builds");
    assert_eq!(from_file.dof(), 28);
}

#[test]
fn named_frames_exist_and_the_root_is_the_pelvis() {
    let robot = hoap3();
    assert_eq!(robot.frames()[0].name(), names::BASE_LINK);
    for name in names::TOOL_FRAMES.iter().chain(&[
        names::CHEST_LINK,
        names::L_FOOT_LINK,
        names::R_FOOT_LINK,
        names::L_HAND_LINK,
        names::R_HAND_LINK,
        names::HEAD_LINK,
    ]) {
        robot.frame_index(name).expect(name);
    }
    // Tree order: every frame's parent comes before it.
    for (i, frame) in robot.frames().iter().enumerate().skip(1) {
        assert!(frame.parent().expect("non-root has a parent").get() < i);
    }
}

#[test]
fn masses_sum_as_the_reference_says() {
    let robot = hoap3();
    assert!(
        (robot.total_mass_kg() - 8.804).abs() < 1e-9,
        "{}",
        robot.total_mass_kg()
    );
    let group = |prefix: &str| -> f64 {
        robot
            .frames()
            .iter()
            .filter(|f| f.name().starts_with(prefix))
            .map(|f| f.mass_kg())
            .sum()
    };
    for (side, leg_prefix) in [
        ("l_", ["l_hip", "l_thigh", "l_shin", "l_ankle", "l_foot"]),
        ("r_", ["r_hip", "r_thigh", "r_shin", "r_ankle", "r_foot"]),
    ] {
        let leg: f64 = leg_prefix.iter().map(|p| group(p)).sum();
        assert!((leg - 1.465).abs() < 1e-9, "{side} leg {leg}");
        let arm: f64 = [
            &format!("{side}shoulder"),
            &format!("{side}upper_arm"),
            &format!("{side}forearm"),
            &format!("{side}hand"),
            &format!("{side}gripper"),
        ]
        .iter()
        .map(|p| group(p))
        .sum();
        assert!((arm - 0.857).abs() < 1e-9, "{side} arm {arm}");
    }
}

#[test]
fn zero_is_within_every_limit_and_the_knee_uses_the_wider_column() {
    let robot = hoap3();
    robot
        .check_limits(&robot.zero_configuration())
        .expect("q = 0 in limits");
    for joint in robot.joints() {
        let l = joint.limits();
        assert!(
            l.lower_rad < 0.0 && l.upper_rad > 0.0,
            "{} has 0 on or outside its limits",
            joint.name()
        );
        assert!((l.velocity_rad_s - 5.8).abs() < 1e-12);
        assert!(l.effort_nm > 0.0);
    }
    let knee = robot.joints()[robot.joint_index(names::L_KNEE).expect("knee").get()].limits();
    assert!((knee.lower_rad - (-1f64).to_radians()).abs() < 1e-6);
    assert!((knee.upper_rad - 130f64.to_radians()).abs() < 1e-6);
}

#[test]
fn poses_at_zero_match_the_reference_dimensions() {
    let robot = hoap3();
    let q = robot.zero_configuration();
    let poses = robot.forward_kinematics(&q).expect("fk");
    let at = |name: &str| poses[robot.frame_index(name).expect(name)];
    assert_close(
        at(names::L_SOLE).translation.vector,
        [-0.021, 0.044, -0.305],
        "l_sole",
    );
    assert_close(
        at(names::R_SOLE).translation.vector,
        [-0.021, -0.044, -0.305],
        "r_sole",
    );
    // Shoulder (-0.035, +-0.111, 0.125), grasp point 0.111 + 0.171 below it.
    assert_close(
        at(names::L_GRASP).translation.vector,
        [-0.035, 0.111, -0.157],
        "l_grasp",
    );
    assert_close(
        at(names::R_GRASP).translation.vector,
        [-0.035, -0.111, -0.157],
        "r_grasp",
    );
    assert_close(
        at(names::HEAD_CAMERA).translation.vector,
        [0.035, 0.0, 0.273],
        "head_camera",
    );
    assert_close(
        at(names::IMU_LINK).translation.vector,
        [-0.0325, 0.0, 0.1095],
        "imu_link",
    );
    for pose in poses.as_slice() {
        assert!(
            pose.rotation.angle() < 1e-15,
            "every frame is aligned with the base at q = 0"
        );
    }
}

#[test]
fn hand_derived_poses_away_from_zero() {
    let robot = hoap3();
    let set = |pairs: &[(&str, f64)]| {
        let mut q = robot.zero_configuration();
        for (name, deg) in pairs {
            q[robot.joint_index(name).expect(name).get()] = deg.to_radians();
        }
        q
    };
    // Knee flexed 90 deg: the shin points backward from the knee at (-0.035, 0.039, -0.160), the sole offset
    // (0.014, 0.005, -0.040) turns into (-0.040, 0.005, -0.014).
    let q = set(&[(names::L_KNEE, 90.0)]);
    let sole = robot
        .frame_pose(&q, robot.frame_index(names::L_SOLE).expect("sole"))
        .expect("pose");
    assert_close(
        sole.translation.vector,
        [-0.035 - 0.105 - 0.040, 0.044, -0.160 - 0.014],
        "l_sole, knee 90",
    );
    // Elbow flexed 90 deg: the forearm points forward from the elbow at (-0.035, 0.111, 0.014).
    let q = set(&[(names::L_ELBOW, -90.0)]);
    let grasp = robot
        .frame_pose(&q, robot.frame_index(names::L_GRASP).expect("grasp"))
        .expect("pose");
    assert_close(
        grasp.translation.vector,
        [-0.035 + 0.171, 0.111, 0.014],
        "l_grasp, elbow -90",
    );
    // Head panned 90 deg left: the camera's forward offset (0.070) now points along +y.
    let q = set(&[(names::HEAD_PAN, 90.0)]);
    let camera = robot
        .frame_pose(&q, robot.frame_index(names::HEAD_CAMERA).expect("camera"))
        .expect("pose");
    assert_close(
        camera.translation.vector,
        [-0.035, 0.070, 0.273],
        "head_camera, pan 90",
    );
    assert_close(
        camera.rotation * Vector3::x(),
        [0.0, 1.0, 0.0],
        "camera x axis, pan 90",
    );
    // Waist bent 90 deg forward: the head points along +x.
    let q = set(&[(names::WAIST_PITCH, 90.0)]);
    let camera = robot
        .frame_pose(&q, robot.frame_index(names::HEAD_CAMERA).expect("camera"))
        .expect("pose");
    assert_close(
        camera.translation.vector,
        [0.273, 0.0, -0.035],
        "head_camera, waist 90",
    );
}

#[test]
fn single_frame_pose_equals_full_forward_kinematics() {
    let robot = hoap3();
    let mut rng = rng(7);
    let mut poses = robot.new_frame_poses();
    for _ in 0..50 {
        let q = random_q(&robot, &mut rng);
        robot.forward_kinematics_into(&q, &mut poses).expect("fk");
        for (i, frame) in robot.frames().iter().enumerate() {
            let index = robot.frame_index(frame.name()).expect("frame");
            assert_eq!(index.get(), i);
            let single = robot.frame_pose(&q, index).expect("pose");
            let err = (single.translation.vector - poses[index].translation.vector).norm()
                + single.rotation.angle_to(&poses[index].rotation);
            assert!(err < 1e-14, "{}: {err}", frame.name());
        }
    }
}

#[test]
fn jacobians_match_finite_differences_for_every_frame() {
    let robot = hoap3();
    let mut rng = rng(11);
    let mut from_q = hoap3_kinematics::nalgebra::Matrix6xX::zeros(0);
    let mut from_poses = hoap3_kinematics::nalgebra::Matrix6xX::zeros(0);
    let mut poses = robot.new_frame_poses();
    for _ in 0..20 {
        let q = random_q(&robot, &mut rng);
        robot.forward_kinematics_into(&q, &mut poses).expect("fk");
        for (i, frame) in robot.frames().iter().enumerate() {
            let index = robot.frame_index(frame.name()).expect("frame");
            robot
                .frame_jacobian_into(&q, index, &mut from_q)
                .expect("jacobian");
            robot
                .frame_jacobian_from_poses(&poses, index, &mut from_poses)
                .expect("jacobian");
            let numeric = numeric_jacobian(&robot, &q, index);
            assert!(
                (&from_q - &numeric).amax() < 1e-8,
                "frame {i} {}:\n{from_q}\n{numeric}",
                frame.name()
            );
            assert!(
                (&from_q - &from_poses).amax() < 1e-14,
                "frame {}",
                frame.name()
            );
            // Columns outside the chain are zero, and the chain lists exactly the non-zero ones.
            let chain: Vec<usize> = robot
                .chain(index)
                .expect("chain")
                .iter()
                .map(|j| j.get())
                .collect();
            for c in 0..robot.dof() {
                if !chain.contains(&c) {
                    assert_eq!(from_q.column(c).amax(), 0.0);
                }
            }
        }
    }
}

#[test]
fn chains_run_from_the_root_to_the_frame() {
    let robot = hoap3();
    let sole = robot.frame_index(names::L_SOLE).expect("sole");
    let chain: Vec<&str> = robot
        .chain(sole)
        .expect("chain")
        .iter()
        .map(|&j| robot.joint(j).expect("joint").name())
        .collect();
    assert_eq!(chain, names::LEFT_LEG);
    let grasp = robot.frame_index(names::R_GRASP).expect("grasp");
    let chain: Vec<&str> = robot
        .chain(grasp)
        .expect("chain")
        .iter()
        .map(|&j| robot.joint(j).expect("joint").name())
        .collect();
    let mut expected = vec![names::WAIST_PITCH];
    expected.extend(names::RIGHT_ARM);
    assert_eq!(chain, expected);
    assert!(robot
        .chain(robot.frame_index(names::IMU_LINK).expect("imu"))
        .expect("chain")
        .is_empty());
}

#[test]
fn centre_of_mass_is_plausible_and_its_jacobian_matches_finite_differences() {
    let robot = hoap3();
    let q = robot.zero_configuration();
    let com = robot.center_of_mass(&q).expect("com");
    // Standing straight: on the sagittal plane, between the hips and the chest.
    assert!(com.y.abs() < 1e-12);
    assert!(com.z > -0.06 && com.z < 0.06, "{com:?}");
    let mut rng = rng(3);
    for _ in 0..10 {
        let q = random_q(&robot, &mut rng);
        let poses = robot.forward_kinematics(&q).expect("fk");
        let jacobian = robot
            .center_of_mass_jacobian_from_poses(&poses)
            .expect("com jacobian");
        let h = 1e-6;
        for i in 0..q.len() {
            let (mut plus, mut minus) = (q.clone(), q.clone());
            plus[i] += h;
            minus[i] -= h;
            let d: Point3<f64> = Point3::from(
                (robot.center_of_mass(&plus).expect("com").coords
                    - robot.center_of_mass(&minus).expect("com").coords)
                    / (2.0 * h),
            );
            assert!((jacobian.column(i) - d.coords).amax() < 1e-8, "column {i}");
        }
    }
}
