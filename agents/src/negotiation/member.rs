//! The member side of the negotiation, run by every UAV (the coordinator too): it reports, votes,
//! and switches to a committed graph at the agreed instant.

use std::collections::{BTreeMap, BTreeSet};
use teleswarm_proto::{Arc, SimTime, TopologyCommit, TopologyPrepare, TopologyReport, TopologyVote};

/// The graph a UAV flies in: who it hears and who hears it.
#[derive(Clone, Debug, PartialEq)]
pub struct Epoch {
    /// 0 is the bootstrap graph (config's `bootstrap_arcs`: the nearest UAVs, or everyone) flown until the first commit.
    pub number: u64,
    pub arcs: BTreeSet<Arc>,
    /// When this UAV switched to it.
    pub since: SimTime,
}

pub struct Member {
    id: u16,
    current: Epoch,
    /// A committed epoch waiting for its switch time.
    pending: Option<(u64, SimTime, BTreeSet<Arc>)>,
    /// Its listeners and sources, kept with it (asked at every control instant and message).
    pending_listeners: Vec<u16>,
    pending_sources: Vec<u16>,
    /// The highest epoch this member voted on: a late or repeated prepare of an older epoch is refused.
    voted: u64,
    /// The answer given on epoch `voted`: a prepare sent again (the vote was lost) gets it again.
    last_accept: bool,
    /// When the newest sample of each source arrived (kept by the caller: only newer samples count).
    last_heard: BTreeMap<u16, SimTime>,
    silent_timeout: SimTime,
}

impl Member {
    /// `bootstrap`: the arcs of epoch 0.
    pub fn new(id: u16, bootstrap: BTreeSet<Arc>, silent_timeout: SimTime) -> Self {
        Member {
            id,
            current: Epoch { number: 0, arcs: bootstrap, since: SimTime::ZERO },
            pending: None,
            pending_listeners: Vec::new(),
            pending_sources: Vec::new(),
            voted: 0,
            last_accept: false,
            last_heard: BTreeMap::new(),
            silent_timeout,
        }
    }

    pub fn epoch(&self) -> &Epoch {
        &self.current
    }

    /// The UAVs this one hears in its current epoch, ascending.
    pub fn sources(&self) -> Vec<u16> {
        self.current.arcs.iter().filter(|a| a.listener == self.id).map(|a| a.source).collect()
    }

    /// The UAVs that hear this one (it transmits its state to each), ascending.
    pub fn listeners(&self) -> Vec<u16> {
        self.current.arcs.iter().filter(|a| a.source == self.id).map(|a| a.listener).collect()
    }

    /// Make-before-break: the listeners and sources of a committed epoch not yet in force. A member
    /// transmits to its pending listeners from the commit on, so that at the switch every listener
    /// already holds a fresh sample of each new source instead of flying blind for a link delay.
    pub fn pending_listeners(&self) -> &[u16] {
        &self.pending_listeners
    }

    pub fn pending_sources(&self) -> &[u16] {
        &self.pending_sources
    }

    /// A newer sample of `source` arrived at `now`.
    pub fn heard(&mut self, source: u16, now: SimTime) {
        self.last_heard.insert(source, now);
    }

    /// Sources of the current epoch with no newer sample for longer than the silent-link timeout
    /// (counted from the switch for a source never heard since).
    pub fn silent(&self, now: SimTime) -> Vec<u16> {
        self.sources()
            .into_iter()
            .filter(|s| {
                let last = self.last_heard.get(s).copied().unwrap_or(SimTime::ZERO).max(self.current.since);
                now.saturating_sub(last) > self.silent_timeout
            })
            .collect()
    }

    pub fn report(&self, now: SimTime, position_m: [f64; 3]) -> TopologyReport {
        TopologyReport { id: self.id, epoch: self.current.number, position_m, silent: self.silent(now) }
    }

    /// Votes yes on a newer epoch unless it makes this UAV listen to a source it finds silent. A
    /// prepare of the epoch it last voted on (sent again: the vote or the prepare was lost) gets
    /// the same answer again.
    pub fn on_prepare(&mut self, p: &TopologyPrepare, now: SimTime) -> TopologyVote {
        if p.epoch == self.voted && p.epoch > self.current.number {
            return TopologyVote { epoch: p.epoch, id: self.id, accept: self.last_accept };
        }
        let silent = self.silent(now);
        let newer = p.epoch > self.current.number && p.epoch > self.voted;
        // A member that missed a round (a partition, lost prepares) judges silence against a graph
        // the others have left: its sources may have been told to stop. It takes the new graph.
        let missed_a_round = p.epoch > self.current.number.max(self.voted) + 1;
        let hears_silent =
            !missed_a_round && p.arcs.iter().any(|a| a.listener == self.id && silent.contains(&a.source));
        let accept = newer && !hears_silent;
        if newer {
            self.voted = p.epoch;
            self.last_accept = accept;
        }
        TopologyVote { epoch: p.epoch, id: self.id, accept }
    }

    /// The highest epoch this member has flown, voted on or holds pending: a coordinator that
    /// takes over after a hand-over numbers its epochs above it.
    pub fn highest_epoch(&self) -> u64 {
        self.current.number.max(self.voted).max(self.pending.as_ref().map_or(0, |p| p.0))
    }

    /// Keeps a commit of a newer epoch until its switch time.
    pub fn on_commit(&mut self, c: &TopologyCommit) {
        let newest_pending = self.pending.as_ref().map_or(self.current.number, |p| p.0);
        if c.epoch > self.current.number && c.epoch > newest_pending {
            let id = self.id;
            self.pending_listeners = c.arcs.iter().filter(|a| a.source == id).map(|a| a.listener).collect();
            self.pending_sources = c.arcs.iter().filter(|a| a.listener == id).map(|a| a.source).collect();
            self.pending_listeners.sort_unstable();
            self.pending_sources.sort_unstable();
            self.pending = Some((c.epoch, c.switch_at, c.arcs.iter().copied().collect()));
        }
    }

    /// Switches to the pending epoch once its time has come; returns whether it did.
    pub fn advance(&mut self, now: SimTime) -> bool {
        match &self.pending {
            Some((_, at, _)) if *at <= now => {
                let (number, _, arcs) = self.pending.take().expect("checked above");
                self.pending_listeners.clear();
                self.pending_sources.clear();
                self.current = Epoch { number, arcs, since: now };
                true
            }
            _ => false,
        }
    }
}
