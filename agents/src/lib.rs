//! teleswarm-agents: the UAV peer.
//!
//! - [`quadrotor`], [`motor`], [`mixer`]: the 6-DOF airframe (Appendix B) in X layout, integrated by RK4.
//! - [`attitude`]: the inner geometric SO(3) loop that realises the force the formation asks for.
//! - [`formation`]: the consensus formation controller, eq. (19) as corrected in ERRATA.
pub mod attitude;
pub mod formation;
pub mod mixer;
pub mod motor;
pub mod quadrotor;
