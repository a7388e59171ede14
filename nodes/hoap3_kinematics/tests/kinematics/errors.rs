//! Every way a URDF or a query can be wrong gives its own error, naming the source and the problem.

use std::io::Write;

use hoap3_kinematics::{FrameIndex, KinematicsError, LinkRole, ModelError, Robot};

use crate::toy::TWO_LINK;

const LINK: &str = r#"<inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>"#;
const LIMIT: &str = r#"<limit lower="-1" upper="1" effort="1" velocity="1"/>"#;

/// A robot from link names and joint snippets (`name type parent child extra`).
fn robot(version: &str, links: &[&str], joints: &[(&str, &str, &str, &str, &str)]) -> String {
    let mut s = format!(r#"<?xml version="1.0"?><robot name="t"{version}>"#);
    for l in links {
        s += &format!(r#"<link name="{l}">{LINK}</link>"#);
    }
    for (name, kind, parent, child, extra) in joints {
        s += &format!(
            r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/><axis xyz="0 0 1"/>{extra}</joint>"#
        );
    }
    s + "</robot>"
}

fn err(text: &str) -> ModelError {
    match Robot::from_urdf_str_named(text, "test.urdf") {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => {
            assert!(
                e.to_string().starts_with("test.urdf: "),
                "the message names the source: {e}"
            );
            e
        }
    }
}

#[test]
fn unreadable_file_names_the_path() {
    let e = Robot::from_urdf_file("/nonexistent/robot.urdf").expect_err("no file");
    assert!(matches!(e, ModelError::Read { .. }));
    assert!(e.to_string().contains("/nonexistent/robot.urdf"), "{e}");
}

#[test]
fn malformed_file_names_the_path() {
    let mut file = tempfile::NamedTempFile::new().expect("temp file");
    file.write_all(b"<robot name='x'><link name='a'></robot>")
        .expect("write");
    let e = Robot::from_urdf_file(file.path()).expect_err("malformed");
    assert!(matches!(e, ModelError::Parse { .. }), "{e:?}");
    assert!(
        e.to_string().contains(&file.path().display().to_string()),
        "{e}"
    );
}

#[test]
fn not_xml() {
    assert!(matches!(
        err("this is not a robot"),
        ModelError::Parse { .. }
    ));
}

#[test]
fn unknown_joint_type() {
    let e = err(&robot("", &["a", "b"], &[("j", "hinge", "a", "b", LIMIT)]));
    match e {
        ModelError::UnknownJointType {
            joint, joint_type, ..
        } => assert_eq!((joint.as_str(), joint_type.as_str()), ("j", "hinge")),
        other => panic!("{other:?}"),
    }
}

#[test]
fn continuous_and_other_unsupported_types() {
    for kind in ["continuous", "prismatic", "floating", "planar"] {
        match err(&robot("", &["a", "b"], &[("j", kind, "a", "b", LIMIT)])) {
            ModelError::UnsupportedJointType {
                joint, joint_type, ..
            } => {
                assert_eq!(joint, "j");
                assert_eq!(joint_type, kind);
            }
            other => panic!("{kind}: {other:?}"),
        }
    }
}

#[test]
fn mimic_joint() {
    let mimic = format!(r#"{LIMIT}<mimic joint="j1"/>"#);
    let e = err(&robot(
        "",
        &["a", "b", "c"],
        &[
            ("j1", "revolute", "a", "b", LIMIT),
            ("j2", "revolute", "b", "c", &mimic),
        ],
    ));
    assert!(
        matches!(e, ModelError::MimicJoint { ref joint, .. } if joint == "j2"),
        "{e:?}"
    );
}

#[test]
fn missing_limits() {
    let e = err(&robot("", &["a", "b"], &[("j", "revolute", "a", "b", "")]));
    assert!(
        matches!(e, ModelError::MissingLimits { ref joint, .. } if joint == "j"),
        "{e:?}"
    );
    // URDF 1.2 reads an absent lower bound as minus infinity: still no usable limits.
    let only_upper = r#"<limit upper="1" effort="1" velocity="1"/>"#;
    let e = err(&robot(
        r#" version="1.2""#,
        &["a", "b"],
        &[("j", "revolute", "a", "b", only_upper)],
    ));
    assert!(matches!(e, ModelError::MissingLimits { .. }), "{e:?}");
}

#[test]
fn invalid_limits() {
    for (limit, reason) in [
        (
            r#"<limit lower="1" upper="-1" effort="1" velocity="1"/>"#,
            "lower is above upper",
        ),
        (
            r#"<limit lower="-1" upper="1" effort="1" velocity="0"/>"#,
            "velocity must be positive and finite",
        ),
        (
            r#"<limit lower="-1" upper="1" effort="-1" velocity="1"/>"#,
            "effort must be non-negative and finite",
        ),
    ] {
        match err(&robot(
            "",
            &["a", "b"],
            &[("j", "revolute", "a", "b", limit)],
        )) {
            ModelError::InvalidLimits { reason: r, .. } => assert_eq!(r, reason),
            other => panic!("{limit}: {other:?}"),
        }
    }
}

#[test]
fn zero_axis() {
    let text = robot("", &["a", "b"], &[("j", "revolute", "a", "b", LIMIT)])
        .replace(r#"xyz="0 0 1""#, r#"xyz="0 0 0""#);
    assert!(matches!(err(&text), ModelError::InvalidAxis { .. }));
}

#[test]
fn negative_mass() {
    let text = robot("", &["a", "b"], &[("j", "revolute", "a", "b", LIMIT)]).replacen(
        r#"value="1""#,
        r#"value="-1""#,
        1,
    );
    assert!(matches!(err(&text), ModelError::InvalidInertial { ref link, .. } if link == "a"));
}

#[test]
fn missing_parent_and_child_links() {
    let e = err(&robot(
        "",
        &["a", "b"],
        &[("j", "revolute", "ghost", "b", LIMIT)],
    ));
    assert!(
        matches!(e, ModelError::MissingLink { role: LinkRole::Parent, ref link, .. } if link == "ghost"),
        "{e:?}"
    );
    assert!(e.to_string().contains("parent link `ghost`"), "{e}");
    let e = err(&robot(
        "",
        &["a", "b"],
        &[("j", "revolute", "a", "ghost", LIMIT)],
    ));
    assert!(
        matches!(
            e,
            ModelError::MissingLink {
                role: LinkRole::Child,
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn duplicates() {
    let e = err(&robot("", &["a", "a"], &[]));
    assert!(
        matches!(e, ModelError::DuplicateLink { ref name, .. } if name == "a"),
        "{e:?}"
    );
    let e = err(&robot(
        "",
        &["a", "b", "c"],
        &[
            ("j", "revolute", "a", "b", LIMIT),
            ("j", "revolute", "a", "c", LIMIT),
        ],
    ));
    assert!(
        matches!(e, ModelError::DuplicateJoint { ref name, .. } if name == "j"),
        "{e:?}"
    );
}

#[test]
fn two_parents() {
    let e = err(&robot(
        "",
        &["a", "b", "c"],
        &[
            ("j1", "revolute", "a", "c", LIMIT),
            ("j2", "fixed", "b", "c", ""),
        ],
    ));
    match e {
        ModelError::MultipleParents {
            link,
            first_joint,
            second_joint,
            ..
        } => {
            assert_eq!(
                (link.as_str(), first_joint.as_str(), second_joint.as_str()),
                ("c", "j1", "j2")
            )
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn cycles() {
    // A loop hanging off nowhere beside a proper root.
    let e = err(&robot(
        "",
        &["root", "a", "b"],
        &[
            ("j1", "revolute", "a", "b", LIMIT),
            ("j2", "revolute", "b", "a", LIMIT),
        ],
    ));
    assert!(matches!(e, ModelError::Cycle { .. }), "{e:?}");
    // Every link has a parent.
    let e = err(&robot(
        "",
        &["a", "b"],
        &[
            ("j1", "revolute", "a", "b", LIMIT),
            ("j2", "revolute", "b", "a", LIMIT),
        ],
    ));
    assert!(matches!(e, ModelError::Cycle { .. }), "{e:?}");
    // A joint from a link to itself.
    let e = err(&robot(
        "",
        &["root", "a"],
        &[("j1", "revolute", "a", "a", LIMIT)],
    ));
    assert!(
        matches!(e, ModelError::Cycle { ref link, .. } if link == "a"),
        "{e:?}"
    );
}

#[test]
fn several_roots() {
    let e = err(&robot(
        "",
        &["a", "b", "c"],
        &[("j", "revolute", "a", "b", LIMIT)],
    ));
    assert!(
        matches!(e, ModelError::RootCount { ref roots, .. } if roots == &["a".to_owned(), "c".to_owned()]),
        "{e:?}"
    );
}

#[test]
fn query_errors() {
    let toy = Robot::from_urdf_str(TWO_LINK).expect("toy");
    let hoap3 = Robot::hoap3().expect("hoap3");
    assert_eq!(
        toy.forward_kinematics(&[0.0, 0.0]).expect_err("length"),
        KinematicsError::ConfigurationLength {
            expected: 1,
            actual: 2
        }
    );
    assert!(matches!(
        toy.frame_jacobian(&[], toy.root_frame()),
        Err(KinematicsError::ConfigurationLength { .. })
    ));
    let foreign: FrameIndex = hoap3.frame_index("head_camera").expect("camera");
    assert!(matches!(
        toy.frame_pose(&[0.0], foreign),
        Err(KinematicsError::FrameIndex { count: 3, .. })
    ));
    assert!(matches!(
        toy.chain(foreign),
        Err(KinematicsError::FrameIndex { .. })
    ));
    assert!(toy
        .joint(hoap3.joint_index("head_roll").expect("roll"))
        .is_none());
    assert_eq!(
        toy.joint_index("elbow"),
        Err(KinematicsError::UnknownJoint {
            name: "elbow".into()
        })
    );
    assert_eq!(
        toy.frame_index("hand"),
        Err(KinematicsError::UnknownFrame {
            name: "hand".into()
        })
    );
    let hoap3_poses = hoap3
        .forward_kinematics(&hoap3.zero_configuration())
        .expect("fk");
    assert!(matches!(
        toy.center_of_mass_from_poses(&hoap3_poses),
        Err(KinematicsError::PosesLength { expected: 3, .. })
    ));
    let mut jacobian = hoap3_kinematics::nalgebra::Matrix6xX::zeros(1);
    assert!(matches!(
        toy.frame_jacobian_from_poses(&hoap3_poses, toy.root_frame(), &mut jacobian),
        Err(KinematicsError::PosesLength { .. })
    ));
    match toy.check_limits(&[2.5]) {
        Err(KinematicsError::JointLimit {
            joint,
            position_rad,
            upper_rad,
            ..
        }) => {
            assert_eq!(
                (joint.as_str(), position_rad, upper_rad),
                ("pitch", 2.5, 2.0)
            )
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        toy.check_limits(&[f64::NAN]),
        Err(KinematicsError::NonFinite { .. })
    ));
    let massless =
        Robot::from_urdf_str(r#"<robot name="m"><link name="a"/></robot>"#).expect("massless");
    assert_eq!(massless.center_of_mass(&[]), Err(KinematicsError::NoMass));
}
