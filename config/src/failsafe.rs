//! The failsafes of DESIGN.md ("When things fail"): what a UAV does when the messages it flies by
//! stop coming.

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Failsafe {
    /// The leader holds still (commanded velocity zero) when its newest operator command was sent
    /// longer ago than this, s. Must exceed the operator -> leader delay bound plus one command
    /// period, or a healthy link would trip it.
    pub command_timeout_s: f64,
    /// A UAV stops steering by a neighbour's sample older than this (by send time), s; a UAV with
    /// no fresh neighbour hovers (its damping brings it to rest). Must exceed every UAV link's
    /// delay bound plus one control period.
    pub neighbour_timeout_s: f64,
}

impl Default for Failsafe {
    fn default() -> Self {
        Failsafe { command_timeout_s: 1.0, neighbour_timeout_s: 1.5 }
    }
}
