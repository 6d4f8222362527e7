//! What a UAV is built from: the parts every UAV of a process shares, and its airframe at rest.

use super::AgentError;
use crate::obstacles::AvoidanceField;
use crate::quadrotor::{QuadState, Quadrotor};
use nalgebra::{UnitQuaternion, Vector3};
use std::collections::BTreeSet;
use teleswarm_config::{Scenario, TopologyMode};
use teleswarm_proto::Arc;

/// What every UAV of a run builds alike from the scenario: built once and shared by the UAVs of
/// one process (in process, a swarm of N would otherwise sample the obstacles' surfaces and
/// compute the bootstrap graph N times).
pub struct SwarmSetup {
    pub(super) field: std::sync::Arc<AvoidanceField>,
    /// Epoch 0's arcs, flown until the first commit (config's bootstrap.rs); with topology
    /// `full`, every UAV hears every other for the whole run.
    pub(super) bootstrap: BTreeSet<Arc>,
}

impl SwarmSetup {
    pub fn new(scenario: &Scenario) -> Result<Self, AgentError> {
        let field =
            AvoidanceField::from_config(&scenario.obstacles).map_err(|e| AgentError::Obstacles(e.to_string()))?;
        let ids = scenario.uav_ids();
        let bootstrap = if scenario.formation.topology != TopologyMode::Full {
            teleswarm_config::bootstrap_arcs(scenario)
        } else {
            ids.iter()
                .flat_map(|&l| ids.iter().filter(move |&&s| s != l).map(move |&s| Arc { listener: l, source: s }))
                .collect()
        };
        Ok(SwarmSetup { field: std::sync::Arc::new(field), bootstrap })
    }
}

/// UAV `spec` at rest and level at its initial position, yawed to its initial yaw.
pub(super) fn initial_quadrotor(scenario: &Scenario, spec: &teleswarm_config::UavSpec) -> Quadrotor {
    let level = Quadrotor::new(&scenario.airframe, Vector3::from(spec.initial_position_m));
    if spec.initial_yaw_rad == 0.0 {
        return level;
    }
    let state =
        QuadState { attitude: UnitQuaternion::from_euler_angles(0.0, 0.0, spec.initial_yaw_rad), ..*level.state() };
    Quadrotor::with_state(&scenario.airframe, state)
}
