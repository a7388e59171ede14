//! The ROS 2 node `/arm_planner`: the strategy service, the grab, drop and head actions, on top of the sans-IO
//! library. [`run`] brings it up and serves until shutdown.
//!
//! Pure parts, tested without DDS: [`world`] (object models, sightings, odom to body frame, holdings),
//! [`requests`] (requests to plans or refusals), [`placing`] (where and how a drop puts the object down),
//! [`motion`] (trajectory messages, phases, arrival), [`params`].
//! IO: [`state`] (shared state), [`executor`] (one motion on the simulator), [`goals`] (one handler per action),
//! and `ros` (endpoints and the serving loops).
pub mod executor;
pub mod goals;
pub mod motion;
pub mod params;
pub mod placing;
pub mod requests;
mod ros;
pub mod state;
#[cfg(test)]
mod test_fixture;
pub mod world;

pub use params::ArmPlannerParams;
pub use ros::{run, ArmNodeConfig, NodeError, NODE_NAME};
