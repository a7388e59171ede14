//! The planner's config structs are strict: YAML with every field parses, unknown fields are refused, and
//! partial files take the defaults for what they leave out.
use arm_planner::clik::ClikConfig;
use arm_planner::grasp::GraspConfig;
use arm_planner::head::HeadConfig;

#[test]
fn defaults_round_trip_through_yaml() {
    let text = serde_yaml::to_string(&GraspConfig::default()).expect("serialise");
    let back: GraspConfig = serde_yaml::from_str(&text).expect("parse");
    assert_eq!(back, GraspConfig::default());
    let text = serde_yaml::to_string(&HeadConfig::default()).expect("serialise");
    assert_eq!(serde_yaml::from_str::<HeadConfig>(&text).expect("parse"), HeadConfig::default());
}

#[test]
fn unknown_fields_are_refused() {
    let err = serde_yaml::from_str::<GraspConfig>("lift_height: 0.03\n").expect_err("unit-less name is unknown");
    assert!(err.to_string().contains("lift_height"), "{err}");
    let err = serde_yaml::from_str::<ClikConfig>("dls: {singular_value_threshold: 0.001, lambda: 0.1}\n").expect_err("lambda");
    assert!(err.to_string().contains("lambda"), "{err}");
}

#[test]
fn partial_files_keep_the_defaults_and_are_validated() {
    let cfg: GraspConfig = serde_yaml::from_str("lift_height_m: 0.05\nclik: {position_gain_dt: 0.5}\n").expect("parse");
    assert_eq!(cfg.lift_height_m, 0.05);
    assert_eq!(cfg.clik.position_gain_dt, 0.5);
    assert_eq!(cfg.clik.max_iterations, ClikConfig::default().max_iterations);
    cfg.validate().expect("valid");
    let unstable: GraspConfig = serde_yaml::from_str("clik: {orientation_gain_dt: 2.5}\n").expect("parse");
    assert_eq!(unstable.validate().map_err(|e| e.field), Err("orientation_gain_dt"));
}
