//! Screening by the environment (Algorithm 2 as DESIGN.md "Topology" states it): an edge is usable
//! only when its UAVs see each other past every obstacle, are within radio range, and neither its
//! link nor either peer is known to be down.

use crate::obstacles::ObstacleWorld;
use nalgebra::Vector3;
use std::collections::BTreeSet;

/// Why an edge may not be used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Unusable {
    /// The segment between the two UAVs touches an obstacle (parry3d ray cast).
    LineOfSight,
    /// Longer than the radio range.
    OutOfRange,
    /// A member reported the link silent.
    SilentLink,
    /// One of its UAVs is lost or failed.
    PeerDown,
}

/// The environment a coordinator screens edges against.
pub struct Screen<'a> {
    pub world: &'a ObstacleWorld,
    /// Radio range, m; `None`: unlimited.
    pub range_m: Option<f64>,
    /// Unordered pairs (lower id, higher id) with a link reported down.
    pub silent_pairs: &'a BTreeSet<(u16, u16)>,
    /// UAVs that may not be part of the graph.
    pub down: &'a BTreeSet<u16>,
}

impl Screen<'_> {
    /// The first reason the edge a-b is unusable, if any (peer, link, range, then line of sight: the
    /// cheap checks first).
    pub fn check(&self, a: u16, pa: &Vector3<f64>, b: u16, pb: &Vector3<f64>) -> Option<Unusable> {
        if self.down.contains(&a) || self.down.contains(&b) {
            return Some(Unusable::PeerDown);
        }
        if self.silent_pairs.contains(&(a.min(b), a.max(b))) {
            return Some(Unusable::SilentLink);
        }
        if self.range_m.is_some_and(|r| (pa - pb).norm() > r) {
            return Some(Unusable::OutOfRange);
        }
        if self.world.segment_blocked(pa, pb) {
            return Some(Unusable::LineOfSight);
        }
        None
    }
}
