//! Messages per fault window, for summary.json (`faults[].messages_*`).
//!
//! Fault `i`'s window runs from its `at_s` to the next fault's start (or the end of the run), the
//! same window src/fault_report.rs gives its other figures. Every message the relay is handed is
//! counted in the window of its **send time**, with its fate: delivered later, lost by the link's
//! loss model, dropped by a link fault in force (any fault, not only fault `i`: two faults can
//! overlap), or dropped because its source or destination was lost (a killed peer). Messages
//! outside every window are not counted.

use serde::{Deserialize, Serialize};
use teleswarm_config::Fault;
use teleswarm_proto::SimTime;

/// What happened to the messages sent within one fault's window.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct WindowMessages {
    /// Messages handed to the relay on a known link (or to or from a lost peer).
    pub sent: u64,
    /// Lost by the link's loss model (Bernoulli or Gilbert-Elliott).
    pub lost: u64,
    /// Dropped by a link fault in force at the send time.
    pub dropped_by_fault: u64,
    /// Dropped because the source or the destination was lost, including what was queued for a
    /// peer when it was lost.
    pub to_lost_peer: u64,
}

impl WindowMessages {
    /// Every message of the window that never arrived.
    pub fn undelivered(&self) -> u64 {
        self.lost + self.dropped_by_fault + self.to_lost_peer
    }
}

/// How a counted message ended (or, for `Sent`, that it was handed over).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tally {
    Sent,
    Lost,
    DroppedByFault,
    ToLostPeer,
}

/// One counter set per fault, in scenario order.
#[derive(Clone, Debug, Default)]
pub struct FaultTally {
    /// `[start, end)` of each fault's window in ns, `end` = `u64::MAX` for the last.
    windows: Vec<(u64, u64)>,
    counts: Vec<WindowMessages>,
}

impl FaultTally {
    pub fn new(faults: &[Fault]) -> Self {
        let starts: Vec<u64> = faults.iter().map(|f| SimTime::from_secs_f64(f.at_s()).as_nanos()).collect();
        let windows: Vec<(u64, u64)> = starts
            .iter()
            .map(|&at| (at, starts.iter().copied().filter(|&t| t > at).min().unwrap_or(u64::MAX)))
            .collect();
        FaultTally { counts: vec![WindowMessages::default(); windows.len()], windows }
    }

    /// Counts a message sent at `sent_at` in every window that holds it (one, unless two faults
    /// start at the same instant).
    pub fn count(&mut self, sent_at: SimTime, what: Tally) {
        let t = sent_at.as_nanos();
        for (c, _) in self.counts.iter_mut().zip(&self.windows).filter(|(_, (a, b))| t >= *a && t < *b) {
            match what {
                Tally::Sent => c.sent += 1,
                Tally::Lost => c.lost += 1,
                Tally::DroppedByFault => c.dropped_by_fault += 1,
                Tally::ToLostPeer => c.to_lost_peer += 1,
            }
        }
    }

    /// The counters, one per fault in scenario order.
    pub fn per_fault(&self) -> &[WindowMessages] {
        &self.counts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fault(at: f64) -> Fault {
        serde_json::from_value(serde_json::json!({"kind": "kill", "peer": "uav3", "at_s": at})).unwrap()
    }

    #[test]
    fn a_message_lands_in_the_window_of_its_send_time_and_the_windows_follow_the_starts() {
        // Scenario order is not time order: fault 0 starts last.
        let mut t = FaultTally::new(&[fault(20.0), fault(5.0)]);
        let s = SimTime::from_secs_f64;
        t.count(s(4.999), Tally::Sent); // before every window
        t.count(s(5.0), Tally::Sent);
        t.count(s(19.999), Tally::Lost);
        t.count(s(20.0), Tally::Sent);
        t.count(s(1e6), Tally::ToLostPeer); // the last window is open
        let [late, early] = t.per_fault() else { panic!() };
        assert_eq!(*early, WindowMessages { sent: 1, lost: 1, dropped_by_fault: 0, to_lost_peer: 0 });
        assert_eq!(*late, WindowMessages { sent: 1, lost: 0, dropped_by_fault: 0, to_lost_peer: 1 });
        assert_eq!(late.undelivered(), 1);
    }
}
