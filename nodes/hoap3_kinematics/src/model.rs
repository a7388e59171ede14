//! The robot model built from URDF: joints in declaration order, links as frames in tree order, validated once.
//!
//! Building does all the work the hot path would otherwise repeat: the tree order (every frame after its
//! parent), each frame's joint origin as an isometry, each frame's path from the root and the list of joints
//! that move it.

use std::collections::{HashMap, HashSet};
use std::path::Path;

use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use regex::Regex;

use crate::error::{KinematicsError, LinkRole, ModelError};

/// Index of a joint in the configuration vector (the URDF's declaration order of its revolute joints).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct JointIndex(pub(crate) usize);

impl JointIndex {
    /// Position of this joint in the configuration vector `q`.
    pub fn get(self) -> usize {
        self.0
    }
}

/// Index of a frame (one per URDF link, fixed frames included), in tree order: a frame's parent has a smaller
/// index, the root is 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FrameIndex(pub(crate) usize);

impl FrameIndex {
    /// Position of this frame in [`crate::FramePoses`] and [`Robot::frames`].
    pub fn get(self) -> usize {
        self.0
    }
}

/// Limits of one revolute joint, as declared in the URDF.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    pub lower_rad: f64,
    pub upper_rad: f64,
    pub effort_nm: f64,
    pub velocity_rad_s: f64,
}

impl JointLimits {
    /// True when `position_rad` is within `[lower_rad, upper_rad]` (bounds included).
    pub fn contains(&self, position_rad: f64) -> bool {
        position_rad >= self.lower_rad && position_rad <= self.upper_rad
    }
}

/// One revolute joint of the model.
#[derive(Debug, Clone)]
pub struct Joint {
    pub(crate) name: String,
    pub(crate) axis: Unit<Vector3<f64>>,
    pub(crate) limits: JointLimits,
    pub(crate) frame: FrameIndex,
    pub(crate) parent_frame: FrameIndex,
}

impl Joint {
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Rotation axis, unit length, in the joint's own frame (which is its child link's frame).
    pub fn axis(&self) -> Unit<Vector3<f64>> {
        self.axis
    }
    pub fn limits(&self) -> JointLimits {
        self.limits
    }
    /// The child link, whose frame is the joint frame.
    pub fn frame(&self) -> FrameIndex {
        self.frame
    }
    /// The parent link.
    pub fn parent_frame(&self) -> FrameIndex {
        self.parent_frame
    }
}

/// One frame of the model: a URDF link (fixed frames such as `l_sole` are links on fixed joints).
#[derive(Debug, Clone)]
pub struct Frame {
    pub(crate) name: String,
    pub(crate) parent: Option<FrameIndex>,
    /// Name of the URDF joint that attaches this link to its parent (revolute or fixed).
    pub(crate) parent_joint_name: Option<String>,
    /// The revolute joint that moves this frame relative to its parent, if any.
    pub(crate) joint: Option<JointIndex>,
    pub(crate) mass_kg: f64,
    pub(crate) com_local: Vector3<f64>,
}

impl Frame {
    pub fn name(&self) -> &str {
        &self.name
    }
    /// `None` for the root.
    pub fn parent(&self) -> Option<FrameIndex> {
        self.parent
    }
    /// The URDF joint (revolute or fixed) that attaches this link to its parent; `None` for the root.
    pub fn parent_joint_name(&self) -> Option<&str> {
        self.parent_joint_name.as_deref()
    }
    /// The revolute joint between this frame and its parent; `None` for the root and for fixed frames.
    pub fn joint(&self) -> Option<JointIndex> {
        self.joint
    }
    /// Mass of the link's inertial (0 for a frame without one).
    pub fn mass_kg(&self) -> f64 {
        self.mass_kg
    }
    /// Centre of mass of the link in its own frame.
    pub fn com_local(&self) -> Vector3<f64> {
        self.com_local
    }
}

/// Per-frame data the kinematics loops read, kept apart from names so that it packs tightly.
#[derive(Debug, Clone)]
pub(crate) struct Body {
    /// Parent body index (always smaller than this body's); `usize::MAX` for the root.
    pub(crate) parent: usize,
    /// Joint origin in the parent frame: translation, and rotation unless it is the identity (the common case,
    /// which then costs nothing).
    pub(crate) origin_translation: Vector3<f64>,
    pub(crate) origin_rotation: Option<UnitQuaternion<f64>>,
    /// Configuration index and axis of the revolute joint moving this body; `None` when fixed to its parent.
    pub(crate) joint: Option<(usize, JointAxis)>,
}

/// A joint axis, with the axis-aligned cases (every HOAP-3 joint) apart because they compose in half the work.
#[derive(Debug, Clone, Copy)]
pub(crate) enum JointAxis {
    /// +-x, +-y, +-z: the sign is +1 or -1.
    X(f64),
    Y(f64),
    Z(f64),
    General(Unit<Vector3<f64>>),
}

impl JointAxis {
    fn new(axis: Unit<Vector3<f64>>) -> Self {
        let [x, y, z] = [axis.x, axis.y, axis.z];
        match (x, y, z) {
            (_, 0.0, 0.0) if x.abs() == 1.0 => JointAxis::X(x),
            (0.0, _, 0.0) if y.abs() == 1.0 => JointAxis::Y(y),
            (0.0, 0.0, _) if z.abs() == 1.0 => JointAxis::Z(z),
            _ => JointAxis::General(axis),
        }
    }
}

/// A kinematic tree of revolute and fixed joints, built from URDF and immutable afterwards.
#[derive(Debug, Clone)]
pub struct Robot {
    pub(crate) name: String,
    pub(crate) joints: Vec<Joint>,
    pub(crate) frames: Vec<Frame>,
    pub(crate) bodies: Vec<Body>,
    /// For each frame, the bodies from the root's first child down to the frame itself.
    pub(crate) paths: Vec<Vec<usize>>,
    /// For each frame, the joints that move it, root first.
    pub(crate) chains: Vec<Vec<JointIndex>>,
    pub(crate) total_mass_kg: f64,
    joint_by_name: HashMap<String, JointIndex>,
    frame_by_name: HashMap<String, FrameIndex>,
}

/// The project's HOAP-3 URDF, embedded at build time (the text `/robot_description` publishes).
pub const HOAP3_URDF: &str = include_str!("../../../config/hoap3.urdf");

/// The name the embedded URDF goes by in error messages.
pub const HOAP3_URDF_SOURCE: &str = "config/hoap3.urdf (embedded)";

impl Robot {
    /// The HOAP-3 model from the embedded `config/hoap3.urdf`; joints in the canonical order of
    /// [`crate::names::ALL_JOINTS`].
    pub fn hoap3() -> Result<Self, ModelError> {
        Self::from_urdf_str_named(HOAP3_URDF, HOAP3_URDF_SOURCE)
    }

    /// Builds a model from URDF text; errors name the source as `<string>`.
    pub fn from_urdf_str(text: &str) -> Result<Self, ModelError> {
        Self::from_urdf_str_named(text, "<string>")
    }

    /// Builds a model from a URDF file; errors name the file.
    pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<Self, ModelError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_urdf_str_named(&text, &path.display().to_string())
    }

    /// Builds a model from URDF text; errors name the source as `source_name`.
    pub fn from_urdf_str_named(text: &str, source_name: &str) -> Result<Self, ModelError> {
        let urdf =
            urdf_rs::read_from_string(text).map_err(|e| parse_error(text, source_name, &e))?;
        build(&urdf, source_name)
    }

    /// The URDF robot name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Number of revolute joints, the length of every configuration vector.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Revolute joints in configuration order.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// The joint at `index`; `None` if the index comes from another model.
    pub fn joint(&self, index: JointIndex) -> Option<&Joint> {
        self.joints.get(index.0)
    }

    /// Joint names in configuration order.
    pub fn joint_names(&self) -> impl ExactSizeIterator<Item = &str> + '_ {
        self.joints.iter().map(|j| j.name.as_str())
    }

    pub fn joint_index(&self, name: &str) -> Result<JointIndex, KinematicsError> {
        self.joint_by_name
            .get(name)
            .copied()
            .ok_or_else(|| KinematicsError::UnknownJoint {
                name: name.to_owned(),
            })
    }

    /// Looks up several joints at once, e.g. `robot.joint_indices(&names::LEFT_LEG)`.
    pub fn joint_indices<const N: usize>(
        &self,
        names: &[&str; N],
    ) -> Result<[JointIndex; N], KinematicsError> {
        let mut out = [JointIndex(0); N];
        for (slot, name) in out.iter_mut().zip(names) {
            *slot = self.joint_index(name)?;
        }
        Ok(out)
    }

    /// Every frame (one per URDF link) in tree order; `frames()[i]` is the frame of `FrameIndex` i.
    pub fn frames(&self) -> &[Frame] {
        &self.frames
    }

    /// The frame at `index`; `None` if the index comes from another model.
    pub fn frame(&self, index: FrameIndex) -> Option<&Frame> {
        self.frames.get(index.0)
    }

    pub fn frame_index(&self, name: &str) -> Result<FrameIndex, KinematicsError> {
        self.frame_by_name
            .get(name)
            .copied()
            .ok_or_else(|| KinematicsError::UnknownFrame {
                name: name.to_owned(),
            })
    }

    /// The root link's frame (index 0), the frame every pose and Jacobian is expressed in.
    pub fn root_frame(&self) -> FrameIndex {
        FrameIndex(0)
    }

    /// The joints that move `frame`, from the root outwards. Empty for the root and frames fixed to it.
    pub fn chain(&self, frame: FrameIndex) -> Result<&[JointIndex], KinematicsError> {
        self.chains
            .get(frame.0)
            .map(Vec::as_slice)
            .ok_or(KinematicsError::FrameIndex {
                index: frame.0,
                count: self.frames.len(),
            })
    }

    /// Sum of all link masses.
    pub fn total_mass_kg(&self) -> f64 {
        self.total_mass_kg
    }

    /// All joints at zero (for HOAP-3: standing straight, arms down).
    pub fn zero_configuration(&self) -> Vec<f64> {
        vec![0.0; self.joints.len()]
    }

    /// Checks length, finiteness and position limits of `q`; the first offending joint is named.
    pub fn check_limits(&self, q: &[f64]) -> Result<(), KinematicsError> {
        self.check_len(q)?;
        for (joint, &position_rad) in self.joints.iter().zip(q) {
            if !position_rad.is_finite() {
                return Err(KinematicsError::NonFinite {
                    joint: joint.name.clone(),
                    position_rad,
                });
            }
            if !joint.limits.contains(position_rad) {
                return Err(KinematicsError::JointLimit {
                    joint: joint.name.clone(),
                    position_rad,
                    lower_rad: joint.limits.lower_rad,
                    upper_rad: joint.limits.upper_rad,
                });
            }
        }
        Ok(())
    }

    pub(crate) fn check_len(&self, q: &[f64]) -> Result<(), KinematicsError> {
        if q.len() == self.joints.len() {
            Ok(())
        } else {
            Err(KinematicsError::ConfigurationLength {
                expected: self.joints.len(),
                actual: q.len(),
            })
        }
    }

    pub(crate) fn check_frame(&self, frame: FrameIndex) -> Result<(), KinematicsError> {
        if frame.0 < self.frames.len() {
            Ok(())
        } else {
            Err(KinematicsError::FrameIndex {
                index: frame.0,
                count: self.frames.len(),
            })
        }
    }
}

/// urdf-rs reports an unknown joint type as a generic deserialisation error; when that is the cause, say so with
/// the joint's name.
fn parse_error(text: &str, source_name: &str, error: &urdf_rs::UrdfError) -> ModelError {
    const KNOWN: [&str; 7] = [
        "revolute",
        "continuous",
        "prismatic",
        "fixed",
        "floating",
        "planar",
        "spherical",
    ];
    // The patterns are constants; failing to compile them would be a bug caught by the unknown-type test.
    if let (Ok(tag), Ok(name_attr), Ok(type_attr)) = (
        Regex::new(r"<joint\b([^>]*)>"),
        Regex::new(r#"\bname\s*=\s*["']([^"']*)["']"#),
        Regex::new(r#"\btype\s*=\s*["']([^"']*)["']"#),
    ) {
        for attrs in tag.captures_iter(text).filter_map(|c| c.get(1)) {
            let attrs = attrs.as_str();
            // Joints inside <transmission> have no type attribute and are skipped.
            let Some(joint_type) = type_attr.captures(attrs).and_then(|c| c.get(1)) else {
                continue;
            };
            if !KNOWN.contains(&joint_type.as_str()) {
                let joint = name_attr
                    .captures(attrs)
                    .and_then(|c| c.get(1))
                    .map_or("", |m| m.as_str());
                return ModelError::UnknownJointType {
                    source_name: source_name.to_owned(),
                    joint: joint.to_owned(),
                    joint_type: joint_type.as_str().to_owned(),
                };
            }
        }
    }
    ModelError::Parse {
        source_name: source_name.to_owned(),
        message: error.to_string(),
    }
}

fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn pose_to_isometry(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = *pose.xyz;
    let [roll, pitch, yaw] = *pose.rpy;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    )
}

/// A validated URDF joint, before the tree is ordered.
struct ParsedJoint<'a> {
    name: &'a str,
    parent: &'a str,
    child: &'a str,
    origin: Isometry3<f64>,
    /// Axis and limits for a revolute joint, `None` for a fixed one.
    revolute: Option<(Unit<Vector3<f64>>, JointLimits)>,
}

fn validate_joint<'a>(
    joint: &'a urdf_rs::Joint,
    source_name: &str,
) -> Result<ParsedJoint<'a>, ModelError> {
    let src = || source_name.to_owned();
    let name = joint.name.as_str();
    let unsupported = |joint_type| ModelError::UnsupportedJointType {
        source_name: src(),
        joint: name.to_owned(),
        joint_type,
    };
    let revolute = match joint.joint_type {
        urdf_rs::JointType::Fixed => false,
        urdf_rs::JointType::Revolute => true,
        urdf_rs::JointType::Continuous => return Err(unsupported("continuous")),
        urdf_rs::JointType::Prismatic => return Err(unsupported("prismatic")),
        urdf_rs::JointType::Floating => return Err(unsupported("floating")),
        urdf_rs::JointType::Planar => return Err(unsupported("planar")),
        urdf_rs::JointType::Spherical => return Err(unsupported("spherical")),
    };
    if joint.mimic.is_some() {
        return Err(ModelError::MimicJoint {
            source_name: src(),
            joint: name.to_owned(),
        });
    }
    if !finite3(&joint.origin.xyz) || !finite3(&joint.origin.rpy) {
        return Err(ModelError::InvalidOrigin {
            source_name: src(),
            joint: name.to_owned(),
        });
    }
    let revolute = if revolute {
        let axis = *joint.axis.xyz;
        let v = Vector3::from(axis);
        let norm = v.norm();
        if !norm.is_finite() || norm < 1e-9 {
            return Err(ModelError::InvalidAxis {
                source_name: src(),
                joint: name.to_owned(),
                axis,
            });
        }
        let l = &joint.limit;
        // urdf-rs fills an absent <limit> with zeros (URDF 1.0) or infinities (URDF 1.2).
        let absent = l.lower == 0.0 && l.upper == 0.0 && l.effort == 0.0 && l.velocity == 0.0;
        if absent || !l.lower.is_finite() || !l.upper.is_finite() {
            return Err(ModelError::MissingLimits {
                source_name: src(),
                joint: name.to_owned(),
            });
        }
        let invalid = |reason| ModelError::InvalidLimits {
            source_name: src(),
            joint: name.to_owned(),
            lower_rad: l.lower,
            upper_rad: l.upper,
            effort: l.effort,
            velocity_rad_s: l.velocity,
            reason,
        };
        if l.lower > l.upper {
            return Err(invalid("lower is above upper"));
        }
        if !(l.velocity.is_finite() && l.velocity > 0.0) {
            return Err(invalid("velocity must be positive and finite"));
        }
        if !(l.effort.is_finite() && l.effort >= 0.0) {
            return Err(invalid("effort must be non-negative and finite"));
        }
        let limits = JointLimits {
            lower_rad: l.lower,
            upper_rad: l.upper,
            effort_nm: l.effort,
            velocity_rad_s: l.velocity,
        };
        Some((Unit::new_normalize(v), limits))
    } else {
        None
    };
    Ok(ParsedJoint {
        name,
        parent: joint.parent.link.as_str(),
        child: joint.child.link.as_str(),
        origin: pose_to_isometry(&joint.origin),
        revolute,
    })
}

fn build(urdf: &urdf_rs::Robot, source_name: &str) -> Result<Robot, ModelError> {
    let src = || source_name.to_owned();

    let mut link_index: HashMap<&str, usize> = HashMap::new();
    for (i, link) in urdf.links.iter().enumerate() {
        if link_index.insert(link.name.as_str(), i).is_some() {
            return Err(ModelError::DuplicateLink {
                source_name: src(),
                name: link.name.clone(),
            });
        }
        let inertial = &link.inertial;
        let bad = |reason| ModelError::InvalidInertial {
            source_name: src(),
            link: link.name.clone(),
            reason,
        };
        if !(inertial.mass.value.is_finite() && inertial.mass.value >= 0.0) {
            return Err(bad("mass must be non-negative and finite"));
        }
        if !finite3(&inertial.origin.xyz) {
            return Err(bad("centre of mass is not finite"));
        }
    }

    let mut joint_names = HashSet::new();
    let mut parsed = Vec::with_capacity(urdf.joints.len());
    for joint in &urdf.joints {
        if !joint_names.insert(joint.name.as_str()) {
            return Err(ModelError::DuplicateJoint {
                source_name: src(),
                name: joint.name.clone(),
            });
        }
        let p = validate_joint(joint, source_name)?;
        for (role, link) in [(LinkRole::Parent, p.parent), (LinkRole::Child, p.child)] {
            if !link_index.contains_key(link) {
                return Err(ModelError::MissingLink {
                    source_name: src(),
                    joint: p.name.to_owned(),
                    role,
                    link: link.to_owned(),
                });
            }
        }
        parsed.push(p);
    }

    // Parent joint of every link, and children of every link in joint declaration order.
    let mut parent_joint: Vec<Option<usize>> = vec![None; urdf.links.len()];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); urdf.links.len()];
    for (j, p) in parsed.iter().enumerate() {
        let child = link_index[p.child];
        if let Some(first) = parent_joint[child] {
            return Err(ModelError::MultipleParents {
                source_name: src(),
                link: p.child.to_owned(),
                first_joint: parsed[first].name.to_owned(),
                second_joint: p.name.to_owned(),
            });
        }
        parent_joint[child] = Some(j);
        children[link_index[p.parent]].push(j);
    }
    let roots: Vec<usize> = (0..urdf.links.len())
        .filter(|&l| parent_joint[l].is_none())
        .collect();
    let root = match roots.as_slice() {
        [root] => *root,
        // Every link has a parent: following parents from any link must loop.
        [] => {
            let link = urdf.links.first().map_or(String::new(), |l| l.name.clone());
            return Err(ModelError::Cycle {
                source_name: src(),
                link,
            });
        }
        _ => {
            return Err(ModelError::RootCount {
                source_name: src(),
                roots: roots.iter().map(|&l| urdf.links[l].name.clone()).collect(),
            })
        }
    };

    // Configuration order: revolute joints in declaration order.
    let mut q_index: Vec<Option<usize>> = vec![None; parsed.len()];
    let mut dof = 0;
    for (j, p) in parsed.iter().enumerate() {
        if p.revolute.is_some() {
            q_index[j] = Some(dof);
            dof += 1;
        }
    }

    // Depth-first preorder from the root, children in declaration order: parents always come first.
    let mut order: Vec<usize> = Vec::with_capacity(urdf.links.len());
    let mut body_of_link: Vec<usize> = vec![usize::MAX; urdf.links.len()];
    let mut stack = vec![root];
    while let Some(link) = stack.pop() {
        body_of_link[link] = order.len();
        order.push(link);
        for &j in children[link].iter().rev() {
            stack.push(link_index[parsed[j].child]);
        }
    }
    if order.len() != urdf.links.len() {
        // A link with exactly one parent that the root cannot reach sits on a loop.
        let link = (0..urdf.links.len())
            .find(|&l| body_of_link[l] == usize::MAX)
            .map_or(0, |l| l);
        return Err(ModelError::Cycle {
            source_name: src(),
            link: urdf.links[link].name.clone(),
        });
    }

    let mut joints: Vec<Option<Joint>> = vec![None; dof];
    let mut frames = Vec::with_capacity(order.len());
    let mut bodies = Vec::with_capacity(order.len());
    let mut paths: Vec<Vec<usize>> = Vec::with_capacity(order.len());
    let mut chains: Vec<Vec<JointIndex>> = Vec::with_capacity(order.len());
    let mut total_mass_kg = 0.0;
    for (b, &link) in order.iter().enumerate() {
        let l = &urdf.links[link];
        let mass_kg = l.inertial.mass.value;
        total_mass_kg += mass_kg;
        let com_local = Vector3::from(*l.inertial.origin.xyz);
        match parent_joint[link] {
            None => {
                frames.push(Frame {
                    name: l.name.clone(),
                    parent: None,
                    parent_joint_name: None,
                    joint: None,
                    mass_kg,
                    com_local,
                });
                bodies.push(Body {
                    parent: usize::MAX,
                    origin_translation: Vector3::zeros(),
                    origin_rotation: None,
                    joint: None,
                });
                paths.push(Vec::new());
                chains.push(Vec::new());
            }
            Some(j) => {
                let p = &parsed[j];
                let parent = body_of_link[link_index[p.parent]];
                let mut path = paths[parent].clone();
                path.push(b);
                let mut chain = chains[parent].clone();
                let joint = match (&p.revolute, q_index[j]) {
                    (Some((axis, limits)), Some(qi)) => {
                        joints[qi] = Some(Joint {
                            name: p.name.to_owned(),
                            axis: *axis,
                            limits: *limits,
                            frame: FrameIndex(b),
                            parent_frame: FrameIndex(parent),
                        });
                        chain.push(JointIndex(qi));
                        Some((qi, *axis))
                    }
                    _ => None,
                };
                frames.push(Frame {
                    name: l.name.clone(),
                    parent: Some(FrameIndex(parent)),
                    parent_joint_name: Some(p.name.to_owned()),
                    joint: joint.map(|(qi, _)| JointIndex(qi)),
                    mass_kg,
                    com_local,
                });
                let rotation = p.origin.rotation;
                bodies.push(Body {
                    parent,
                    origin_translation: p.origin.translation.vector,
                    origin_rotation: (rotation != UnitQuaternion::identity()).then_some(rotation),
                    joint: joint.map(|(qi, axis)| (qi, JointAxis::new(axis))),
                });
                paths.push(path);
                chains.push(chain);
            }
        }
    }
    // Every revolute joint has a child link, and every link was visited, so every slot is filled.
    let joints: Vec<Joint> = joints.into_iter().flatten().collect();

    let joint_by_name = joints
        .iter()
        .enumerate()
        .map(|(i, j)| (j.name.clone(), JointIndex(i)))
        .collect();
    let frame_by_name = frames
        .iter()
        .enumerate()
        .map(|(i, f)| (f.name.clone(), FrameIndex(i)))
        .collect();
    Ok(Robot {
        name: urdf.name.clone(),
        joints,
        frames,
        bodies,
        paths,
        chains,
        total_mass_kg,
        joint_by_name,
        frame_by_name,
    })
}

/// Centre of mass of a frame in the root frame, given the frame's pose.
pub(crate) fn world_com(pose: &Isometry3<f64>, com_local: &Vector3<f64>) -> Point3<f64> {
    pose * Point3::from(*com_local)
}
