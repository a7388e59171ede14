//! HOAP-3 robot model from URDF: forward kinematics, frame Jacobians, whole-body centre of mass.
