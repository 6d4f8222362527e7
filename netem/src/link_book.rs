//! Which directed links a scenario has, and each one's model, made on its first use.
//!
//! A swarm of N UAVs has N (N - 1) + 2N directed links (the operator has one to and from every
//! UAV, for a hand-over). Most of them carry nothing in a sparse topology, so a link's model (its
//! delay process, loss chain and counters) is built the first time a message or the lookahead
//! needs it. Every model is seeded by its own link's labels alone ([`crate::link::delay_stream_label`]),
//! so when it is built changes no draw: a link built late draws what it would have drawn if it
//! had been built first.
//!
//! Every distinct specification (the three classes and each `[[network.links]]` override) is built
//! once when the book is made, in the order the links are listed, so a bad specification or trace
//! file fails before the run and names the first link that uses it, and a later build cannot fail.

use crate::delay::TraceCache;
use crate::{LinkModel, NetemError};
use std::collections::BTreeMap;
use teleswarm_config::{LinkSpec, Scenario};
use teleswarm_proto::PeerId;

/// Where a link's specification comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Source {
    MasterToLeader,
    LeaderToMaster,
    UavToUav,
    /// `network.links[i]`.
    Override(usize),
}

/// The scenario's link specifications and the trace files they read.
#[derive(Debug)]
pub(crate) struct LinkBook {
    seed: u64,
    master_to_leader: LinkSpec,
    leader_to_master: LinkSpec,
    uav_to_uav: LinkSpec,
    overrides: Vec<LinkSpec>,
    /// `network.links` by (from, to); the first override of a pair wins, as in `Scenario::link_spec`.
    override_of: BTreeMap<(PeerId, PeerId), usize>,
    /// The scenario's UAVs, ascending.
    uavs: Vec<u16>,
    traces: TraceCache,
}

impl LinkBook {
    /// The book of `scenario`'s links, every distinct specification checked (module doc).
    pub(crate) fn new(scenario: &Scenario) -> Result<Self, NetemError> {
        let net = &scenario.network;
        let mut override_of = BTreeMap::new();
        for (i, o) in net.links.iter().enumerate() {
            if let (Ok(f), Ok(t)) = (o.from.parse::<PeerId>(), o.to.parse::<PeerId>()) {
                override_of.entry((f, t)).or_insert(i);
            }
        }
        let mut book = LinkBook {
            seed: scenario.seed,
            master_to_leader: net.master_to_leader.clone(),
            leader_to_master: net.leader_to_master.clone(),
            uav_to_uav: net.uav_to_uav.clone(),
            overrides: net
                .links
                .iter()
                .map(|o| LinkSpec { delay: o.delay.clone(), delay_bound_s: o.delay_bound_s, loss: o.loss.clone() })
                .collect(),
            override_of,
            uavs: scenario.uav_ids(),
            traces: TraceCache::default(),
        };
        book.check_every_specification()?;
        Ok(book)
    }

    /// Builds the first link of every distinct specification, in [`Self::pairs`] order.
    fn check_every_specification(&mut self) -> Result<(), NetemError> {
        let distinct = 3 + self.override_of.len();
        let mut checked = std::collections::BTreeSet::new();
        let pairs: Vec<(PeerId, PeerId)> = self.pairs().collect();
        for (from, to) in pairs {
            if checked.len() == distinct {
                break;
            }
            let source = self.source(from, to).expect("pairs() lists links only");
            if checked.insert(source) {
                self.build(from, to)?;
            }
        }
        Ok(())
    }

    /// Whether `from -> to` is a link: operator <-> UAV, or two distinct UAVs of the scenario.
    pub(crate) fn is_link(&self, from: PeerId, to: PeerId) -> bool {
        self.source(from, to).is_some()
    }

    fn has_uav(&self, id: u16) -> bool {
        self.uavs.binary_search(&id).is_ok()
    }

    fn source(&self, from: PeerId, to: PeerId) -> Option<Source> {
        let class = match (from, to) {
            (PeerId::Operator, PeerId::Uav(j)) if self.has_uav(j) => Source::MasterToLeader,
            (PeerId::Uav(i), PeerId::Operator) if self.has_uav(i) => Source::LeaderToMaster,
            (PeerId::Uav(i), PeerId::Uav(j)) if i != j && self.has_uav(i) && self.has_uav(j) => Source::UavToUav,
            _ => return None,
        };
        Some(self.override_of.get(&(from, to)).map_or(class, |&i| Source::Override(i)))
    }

    /// Every link, in the order a relay used to list them: per UAV i, operator -> i, i ->
    /// operator, then i -> every other UAV.
    pub(crate) fn pairs(&self) -> impl Iterator<Item = (PeerId, PeerId)> + '_ {
        self.uavs.iter().flat_map(move |&i| {
            let (me, op) = (PeerId::Uav(i), PeerId::Operator);
            [(op, me), (me, op)]
                .into_iter()
                .chain(self.uavs.iter().filter(move |&&j| j != i).map(move |&j| (me, PeerId::Uav(j))))
        })
    }

    /// The model of the link `from -> to` (which must be a link), built as the scenario states it.
    pub(crate) fn build(&mut self, from: PeerId, to: PeerId) -> Result<LinkModel, NetemError> {
        let spec = match self.source(from, to).expect("a link of the scenario") {
            Source::MasterToLeader => &self.master_to_leader,
            Source::LeaderToMaster => &self.leader_to_master,
            Source::UavToUav => &self.uav_to_uav,
            Source::Override(i) => &self.overrides[i],
        };
        LinkModel::build(from, to, spec, self.seed, &mut self.traces)
    }
}
