//! A two-link toy model whose centre of mass and poses can be computed by hand.

use hoap3_kinematics::Robot;

/// Base (2 kg, CoM 0.1 up), a pitch joint 0.2 up, an arm (1 kg, CoM 0.3 along it), a tip 0.5 along it.
pub(crate) const TWO_LINK: &str = r#"<?xml version="1.0"?>
<robot name="two_link">
  <link name="base">
    <inertial><origin xyz="0 0 0.1"/><mass value="2"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="arm">
    <inertial><origin xyz="0 0 0.3"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="tip"/>
  <joint name="pitch" type="revolute">
    <parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="arm"/><child link="tip"/><origin xyz="0 0 0.5"/>
  </joint>
</robot>
"#;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

#[test]
fn centre_of_mass_of_two_links() {
    let robot = Robot::from_urdf_str(TWO_LINK).expect("toy builds");
    assert_eq!(robot.dof(), 1);
    assert!(close(robot.total_mass_kg(), 3.0));
    let upright = robot.center_of_mass(&[0.0]).expect("com");
    // (2 * 0.1 + 1 * (0.2 + 0.3)) / 3
    assert!(
        close(upright.x, 0.0) && close(upright.z, 0.7 / 3.0),
        "{upright:?}"
    );
    let bent = robot
        .center_of_mass(&[std::f64::consts::FRAC_PI_2])
        .expect("com");
    // The arm's CoM swings to (0.3, 0, 0.2): (2 * (0, 0, 0.1) + (0.3, 0, 0.2)) / 3.
    assert!(
        close(bent.x, 0.1) && close(bent.y, 0.0) && close(bent.z, 0.4 / 3.0),
        "{bent:?}"
    );
    let poses = robot
        .forward_kinematics(&[std::f64::consts::FRAC_PI_2])
        .expect("fk");
    let jacobian = robot
        .center_of_mass_jacobian_from_poses(&poses)
        .expect("com jacobian");
    // d/dq of (0.3 sin q, 0, 0.2 + 0.3 cos q) / 3 at q = pi/2.
    assert!(
        close(jacobian[(0, 0)], 0.0) && close(jacobian[(2, 0)], -0.1),
        "{jacobian}"
    );
}

#[test]
fn tip_pose_and_jacobian_of_two_links() {
    let robot = Robot::from_urdf_str(TWO_LINK).expect("toy builds");
    let tip = robot.frame_index("tip").expect("tip");
    let q = [0.5];
    let pose = robot.frame_pose(&q, tip).expect("pose");
    assert!(
        close(pose.translation.x, 0.5 * 0.5f64.sin())
            && close(pose.translation.z, 0.2 + 0.5 * 0.5f64.cos())
    );
    let jacobian = robot.frame_jacobian(&q, tip).expect("jacobian");
    let expected = [0.5 * 0.5f64.cos(), 0.0, -0.5 * 0.5f64.sin(), 0.0, 1.0, 0.0];
    for (row, e) in expected.iter().enumerate() {
        assert!(close(jacobian[(row, 0)], *e), "row {row}: {jacobian}");
    }
}
