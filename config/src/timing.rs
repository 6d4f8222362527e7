//! The timing a peer process takes from its scenario.

use crate::Scenario;
use teleswarm_proto::SimTime;

/// The timing a peer runner needs from the scenario.
#[derive(Clone, Copy, Debug)]
pub struct Timing {
    pub step: SimTime,
    pub end: SimTime,
    pub control_rate_hz: u32,
    pub trace_rate_hz: u32,
}

impl Scenario {
    pub fn physics_step(&self) -> SimTime {
        SimTime::from_millis(self.time.physics_step_ms as u64)
    }

    pub fn end_time(&self) -> SimTime {
        SimTime::from_secs_f64(self.duration_s)
    }

    pub fn timing(&self) -> Timing {
        Timing {
            step: self.physics_step(),
            end: self.end_time(),
            control_rate_hz: self.time.control_rate_hz,
            trace_rate_hz: self.time.trace_rate_hz,
        }
    }
}
