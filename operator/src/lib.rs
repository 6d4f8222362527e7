//! teleswarm-operator: the operator peer.
//!
//! A simulated PHANTOM Omni (Appendix A: kinematics eq. 51, Jacobian eq. 53, dynamics eqs 54-61
//! with ERRATA's c31 fix) held by a scripted hand, the workspace mapping of eqs 13-17 and the
//! master controller of eq. (18), or the master's end of a wave-variable channel. The peer is a
//! deterministic state machine (DESIGN.md, "One behaviour, three drivers"): no clocks, threads or
//! randomness.
//!
//! | file | what |
//! |---|---|
//! | `kinematics.rs` | eq. 51, eq. 53, singularity guard, inverse kinematics |
//! | `dynamics.rs` | M (eq. 57), C (eq. 59, ERRATA), g (eq. 60) |
//! | `limits.rs` | joint stops |
//! | `device.rs` | the device: RK4, gravity compensation, joint friction |
//! | `mapping.rs` | q_m and the device-to-world axis convention ([`stylus_to_world`]) |
//! | `controller.rs` | eq. 18 and its saturation |
//! | `wave.rs` | the master's end of the wave-variable channel (`operator.channel = "wave"`) |
//! | `swarm_force.rs` | the swarm's reported environment force, for `operator.feedback = "swarm-force"` |
//! | `channel.rs` | [`MasterChannel`]: eq. 18 or the wave master, as the scenario says |
//! | `script.rs`, `hand.rs` | the scripted reference and the hand that follows it |
//! | `live.rs` | the live target (`operator.input = "zenoh"`) and its hold at home |
//! | `peer.rs` | [`OperatorPeer`], the `teleswarm_proto::Peer` |

pub mod channel;
pub mod controller;
pub mod device;
pub mod dynamics;
mod error;
pub mod hand;
pub mod kinematics;
pub mod limits;
pub mod live;
pub mod mapping;
pub mod peer;
pub mod script;
pub mod swarm_force;
pub mod wave;

pub use channel::MasterChannel;
pub use controller::MasterController;
pub use device::Omni;
pub use error::OperatorError;
pub use hand::ScriptedHand;
pub use limits::JointLimits;
pub use live::LiveTarget;
pub use mapping::{StylusFrame, WorkspaceSurvey, stylus_to_world, survey_workspace, world_to_stylus};
pub use peer::{OperatorPeer, TRACE_COLUMNS};
pub use script::StylusReference;
pub use swarm_force::SwarmForce;
pub use wave::WaveMaster;
