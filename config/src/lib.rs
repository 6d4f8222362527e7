//! teleswarm-config: the scenario schema (serde + TOML), its validation, the embedded default
//! scenario and the stability check of Theorem 1.
//!
//! A scenario is parsed strictly (unknown keys rejected), checked for non-finite numbers, then
//! validated; the first problem is reported as one [`ConfigError`] naming the file, the key and
//! what is allowed. Nothing downstream ever sees an invalid scenario.
//!
//! A peer process's [`Timing`] and its [`ZenohEndpoints`] are plain data defined here, and
//! [`parse_endpoint`] checks an endpoint string without Zenoh: this crate depends on
//! teleswarm-proto and serde/toml only, never on zenoh, tokio, clap or the runner.

mod airframe;
mod avoidance;
mod bootstrap;
mod channel;
pub mod coverage;
mod delay_trace;
mod endpoints;
mod error;
mod failsafe;
mod faults;
mod feedback;
mod formation;
pub mod limits;
mod load;
mod negotiation;
mod network;
mod obstacles;
mod operator;
mod radio;
mod scenario;
mod security;
pub mod stability;
mod timing;
mod validate;
mod yaw;

pub use airframe::{Airframe, AttitudeLoop};
pub use avoidance::{Avoidance, AvoidanceSensing};
pub use bootstrap::{Bootstrap, bootstrap_arcs};
pub use channel::{Channel, WaveChannel};
pub use delay_trace::{DelayTrace, load_delay_trace};
pub use endpoints::{PeerEndpoints, ZenohEndpoints, parse_endpoint};
pub use error::ConfigError;
pub use failsafe::Failsafe;
pub use faults::Fault;
pub use feedback::{Feedback, SwarmForceFeedback};
pub use formation::{ControllerVariant, Formation, FormationLaw, Gains, StabilityParams, TopologyMode};
pub use load::{
    DEFAULT_SCENARIO_LABEL, DEFAULT_SCENARIO_TOML, default_scenario, load_file, load_file_with, load_str, load_str_with,
};
pub use negotiation::Negotiation;
pub use network::{DelayProcess, LinkOverride, LinkSpec, LossModel, Network};
pub use obstacles::{FieldKind, FluxField, ObstacleSpec, Obstacles, PotentialField, ShapeSpec};
pub use operator::{
    HandParams, Interpolation, LiveInput, OmniParams, OperatorConfig, OperatorInput, StylusScript, Waypoint,
};
pub use radio::RadioConfig;
pub use scenario::{MetricsConfig, Rates, Scenario, UavSpec};
pub use security::{Security, SecurityMode, TlsIdentity, ca_file, identity_files};
pub use timing::Timing;
pub use yaw::YawConsensus;
