//! Integration tests of the kinematics crate: the shipped HOAP-3 model, FK and Jacobians against hand-derived
//! poses and finite differences, the centre of mass of a toy model, and every error path.

mod common;
mod errors;
mod hoap3;
mod toy;
