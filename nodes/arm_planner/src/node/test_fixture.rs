//! The planning context the sans-IO tests plan against: the lunar scenario's catalogue, the robot at the odom
//! origin, every joint at zero, the antenna seen where a test puts it.
use hoap3_kinematics::names;
use nalgebra::{Isometry3, Point3};
use rcp_common::Scenario;

use crate::hoap3::Hoap3Arms;
use crate::node::params::ArmPlannerParams;
use crate::node::requests::{JointPositions, PlanContext};
use crate::node::world::{base_to_odom, detection_to_grasp_offset, Catalogue, DetectionMemory, Holdings};

/// What a [`PlanContext`] borrows.
pub(crate) struct Fixture {
    pub(crate) arms: Hoap3Arms,
    pub(crate) params: ArmPlannerParams,
    pub(crate) catalogue: Catalogue,
    pub(crate) memory: DetectionMemory,
    pub(crate) holdings: Holdings,
    pub(crate) odom: Isometry3<f64>,
    pub(crate) joints: JointPositions,
}

/// The robot at the odom origin with the pelvis 0.27 m up (so the lunar antenna's grasp point, 0.36 m above
/// the floor, is 0.09 m above the pelvis), everything at zero, and the antenna seen so that its grasp point is
/// at `grasp_base` in `base_link`.
pub(crate) fn fixture(grasp_base: [f64; 3]) -> Fixture {
    let scenario = Scenario::lunar().expect("embedded scenario");
    let catalogue = Catalogue::from_scenario(&scenario);
    let model = catalogue.graspable("antenna").expect("antenna").clone();
    let odom = Isometry3::translation(0.0, 0.0, 0.27);
    let grasp_odom = base_to_odom(&odom, &Point3::from(grasp_base));
    let mut memory = DetectionMemory::default();
    memory.detected("antenna", grasp_odom - detection_to_grasp_offset(&model), 1);
    let mut joints = JointPositions::default();
    let all: Vec<String> = names::ALL_JOINTS.iter().map(|s| (*s).to_owned()).collect();
    joints.update(&all, &vec![0.0; all.len()]);
    Fixture {
        arms: Hoap3Arms::hoap3().expect("model"),
        params: ArmPlannerParams::default(),
        catalogue,
        memory,
        holdings: Holdings::default(),
        odom,
        joints,
    }
}

impl Fixture {
    pub(crate) fn ctx(&self) -> PlanContext<'_> {
        PlanContext {
            arms: &self.arms,
            params: &self.params,
            catalogue: &self.catalogue,
            memory: &self.memory,
            holdings: &self.holdings,
            odom: Some(&self.odom),
            joints: &self.joints,
        }
    }
}
