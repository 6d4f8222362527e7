//! The instants of the swarm: each peer publishes its observations on its own, and out of step
//! with the others (in virtual time a peer may run a window ahead), so the scene and the energy of
//! an instant wait until every peer has reported it, has passed it (a sample the stream lost), or
//! has gone quiet (killed or frozen: it is drawn again once it reports again).

use std::collections::BTreeMap;
use teleswarm_proto::{PeerId, SimTime};

/// A peer this far (ns of simulated time) behind the newest report is not waited for.
pub const QUIET_NS: u64 = 500_000_000;
/// At most this many instants wait; past that the oldest is let out as it is.
pub const MAX_WAITING: usize = 1024;

/// One instant's reports so far: each UAV's position, each peer's energy.
#[derive(Default)]
struct Waiting {
    positions: BTreeMap<u16, [f64; 3]>,
    energy_j: BTreeMap<PeerId, f64>,
}

/// A whole instant: every UAV's position reported at it, and the radio energy every peer had
/// spent so far (its report at the instant, or its last one before).
#[derive(Clone, Debug, PartialEq)]
pub struct Instant {
    pub t: SimTime,
    pub positions: BTreeMap<u16, [f64; 3]>,
    pub energy_j: f64,
}

/// Gathers reports into whole instants, in time order.
#[derive(Default)]
pub struct Assembler {
    /// Each peer's latest report.
    latest: BTreeMap<PeerId, SimTime>,
    waiting: BTreeMap<SimTime, Waiting>,
    /// Each peer's energy as of the last instant let out.
    energy_j: BTreeMap<PeerId, f64>,
    /// The last instant let out: later reports of it or before are too late.
    done_up_to: Option<SimTime>,
    newest: SimTime,
}

impl Assembler {
    /// Waits for `peer` from the start, before it is first heard (the scenario's peers).
    pub fn expect(&mut self, peer: PeerId) {
        self.latest.entry(peer).or_insert(SimTime::ZERO);
    }

    /// Peer `peer`'s report at `t`: its position if it is a UAV, and its radio energy so far.
    pub fn add(&mut self, t: SimTime, peer: PeerId, position: Option<[f64; 3]>, energy_j: f64) {
        let latest = self.latest.entry(peer).or_insert(t);
        *latest = (*latest).max(t);
        self.newest = self.newest.max(t);
        if self.done_up_to.is_some_and(|d| t <= d) {
            return;
        }
        let w = self.waiting.entry(t).or_default();
        if let (PeerId::Uav(id), Some(p)) = (peer, position) {
            w.positions.insert(id, p);
        }
        w.energy_j.insert(peer, energy_j);
    }

    /// Whether peer `p` has nothing more to say about `t`.
    fn settled(&self, p: PeerId, t: SimTime, w: &Waiting) -> bool {
        let latest = self.latest[&p];
        w.energy_j.contains_key(&p) || latest > t || self.newest.as_nanos() - latest.as_nanos() > QUIET_NS
    }

    /// The instants that are whole now, oldest first (`all`: every one waiting, at the end).
    pub fn take_ready(&mut self, all: bool) -> Vec<Instant> {
        let mut out = Vec::new();
        while let Some((&t, w)) = self.waiting.first_key_value() {
            let whole = all || self.waiting.len() > MAX_WAITING || self.latest.keys().all(|&p| self.settled(p, t, w));
            if !whole {
                break;
            }
            let (t, w) = self.waiting.pop_first().expect("checked");
            self.energy_j.extend(w.energy_j);
            self.done_up_to = Some(t);
            out.push(Instant { t, positions: w.positions, energy_j: self.energy_j.values().sum() });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(v: u64) -> SimTime {
        SimTime::from_nanos(v * 1_000_000)
    }

    #[test]
    fn an_instant_waits_for_every_peer_and_comes_out_in_order() {
        let mut a = Assembler::default();
        let (u1, u2) = (PeerId::Uav(1), PeerId::Uav(2));
        a.expect(u2);
        // uav1 runs ahead of uav2.
        a.add(ms(0), u1, Some([1.0; 3]), 1.0);
        a.add(ms(20), u1, Some([2.0; 3]), 2.0);
        a.add(ms(0), PeerId::Operator, None, 10.0);
        a.add(ms(20), PeerId::Operator, None, 11.0);
        assert!(a.take_ready(false).is_empty(), "uav2 has not reported 0 yet");
        a.add(ms(0), u2, Some([3.0; 3]), 4.0);
        let got = a.take_ready(false);
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].t, ms(0));
        assert_eq!(got[0].positions, BTreeMap::from([(1, [1.0; 3]), (2, [3.0; 3])]));
        assert_eq!(got[0].energy_j, 15.0);
        // uav2's sample of 20 ms was lost: its report of 40 ms settles 20 ms, its energy the last.
        a.add(ms(40), u2, Some([5.0; 3]), 6.0);
        let got = a.take_ready(false);
        assert_eq!(got.iter().map(|i| i.t).collect::<Vec<_>>(), [ms(20)]);
        assert_eq!(got[0].positions.keys().copied().collect::<Vec<_>>(), [1]);
        assert_eq!(got[0].energy_j, 2.0 + 11.0 + 4.0);
        // Too late: already let out.
        a.add(ms(20), u2, Some([9.0; 3]), 9.0);
        assert_eq!(a.take_ready(true).iter().map(|i| i.t).collect::<Vec<_>>(), [ms(40)]);
    }

    #[test]
    fn a_quiet_peer_is_not_waited_for() {
        let mut a = Assembler::default();
        a.add(ms(0), PeerId::Uav(1), Some([0.0; 3]), 0.0);
        a.add(ms(0), PeerId::Uav(2), Some([0.0; 3]), 0.0);
        assert_eq!(a.take_ready(false).len(), 1);
        // uav2 is killed; uav1 goes on, and is waited for until uav2 is QUIET_NS behind.
        for k in 1..=25 {
            a.add(ms(20 * k), PeerId::Uav(1), Some([k as f64; 3]), 0.0);
        }
        assert!(a.take_ready(false).is_empty(), "500 ms behind is not yet quiet");
        a.add(ms(520), PeerId::Uav(1), Some([26.0; 3]), 0.0);
        let got = a.take_ready(false);
        assert_eq!(got.iter().map(|i| i.t).collect::<Vec<_>>(), (1..=26).map(|k| ms(20 * k)).collect::<Vec<_>>());
        assert!(got.iter().all(|i| !i.positions.contains_key(&2)));
        // uav2 comes back (it was frozen): it is waited for again.
        a.add(ms(540), PeerId::Uav(2), Some([0.0; 3]), 0.0);
        a.add(ms(560), PeerId::Uav(1), Some([0.0; 3]), 0.0);
        assert_eq!(a.take_ready(false).iter().map(|i| i.t).collect::<Vec<_>>(), [ms(540)]);
    }
}
