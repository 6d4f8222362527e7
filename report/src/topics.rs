//! The channels a run is shown on, by topic and schema name: `run.mcap` and the live view
//! (teleswarm-live) both name them from here, so that the two show the same channels.

/// The obstacles, once (foxglove.SceneUpdate).
pub const OBSTACLES: &str = "/obstacles";
/// The UAVs, their forces and links at each instant (foxglove.SceneUpdate).
pub const SCENE: &str = "/scene";
/// The run's events (foxglove.Log).
pub const EVENTS: &str = "/events";
/// The radio energy of every peer so far (teleswarm.RadioEnergy).
pub const ENERGY: &str = "/energy";
/// The operator's stylus, forces and joints (teleswarm.OperatorState).
pub const OPERATOR_STATE: &str = "/operator/state";

/// Schema of [`OBSTACLES`] and [`SCENE`].
pub const SCENE_UPDATE: &str = "foxglove.SceneUpdate";
/// Schema of [`uav_tf`].
pub const FRAME_TRANSFORM: &str = "foxglove.FrameTransform";
/// Schema of [`EVENTS`].
pub const LOG: &str = "foxglove.Log";
/// Schema of [`uav_state`].
pub const UAV_STATE: &str = "teleswarm.UavState";
/// Schema of [`OPERATOR_STATE`].
pub const OPERATOR_STATE_SCHEMA: &str = "teleswarm.OperatorState";
/// Schema of [`ENERGY`].
pub const RADIO_ENERGY: &str = "teleswarm.RadioEnergy";

/// `world` -> `uav<id>` (foxglove.FrameTransform).
pub fn uav_tf(id: u16) -> String {
    format!("/uav{id}/tf")
}

/// A UAV's state but its pose (teleswarm.UavState).
pub fn uav_state(id: u16) -> String {
    format!("/uav{id}/state")
}
