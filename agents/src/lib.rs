//! teleswarm-agents: the UAV peer.
//!
//! - [`quadrotor`], [`motor`], [`mixer`]: the 6-DOF airframe (Appendix B) in X layout, integrated by RK4.
//! - [`attitude`]: the inner geometric SO(3) loop that realises the force the formation asks for.
//! - [`obstacles`]: parry3d obstacles, the flux-conserved field (eqs 46-47, ERRATA) and Khatib's baseline.
//! - [`peer`]: the UAV peer behind the deterministic `Peer` interface.
//! - [`command`]: the leader's end of the master-leader channel (`operator.channel`: local damping or wave variables).
//! - [`topology`]: rigidity, minimum-weight rigid graphs, persistent orientations (section 4).
//! - [`formation`]: the consensus formation controller, eq. (19) as corrected in ERRATA.
//! - [`yaw`]: the yaw consensus, eqs (20)-(21) as corrected in ERRATA.
//! - [`avoidance`]: a short-range repulsion between UAVs (beyond the paper) and its beacons.
pub mod attitude;
pub mod avoidance;
pub mod command;
pub mod formation;
pub mod mixer;
pub mod motor;
pub mod negotiation;
pub mod obstacles;
pub mod peer;
pub mod quadrotor;
pub mod topology;
pub mod yaw;

pub use peer::{AgentError, AgentPeer, SwarmSetup};
