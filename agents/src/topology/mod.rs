//! Communication topology (section 4, corrected by ERRATA "Topology"): pure algorithms, no networking.
//!
//! - [`rigidity`]: the rigidity matrix (eq. 1) and an incremental numerical rank. A framework of n >= 2
//!   UAVs is infinitesimally rigid iff the rank is 3n - 6 (Lemma 1; 1 for n = 2), and minimally rigid iff
//!   it also has exactly that many edges (Lemma 2).
//! - [`rigid_graph`]: the minimum-weight minimally rigid graph (Lemma 3), by the greedy rule that
//!   Algorithm 1 meant: edges by increasing length, accepted iff they raise the rank. The caller screens
//!   edges with a predicate (line of sight, radio range, failed links), as Algorithm 2 screens the
//!   environment.
//! - [`persistence`]: its orientation into a minimally persistent graph. Lemma 4's bound of 2 is the 2D
//!   statement; in 3D the out-degrees are 0 (leader), 1, 2, 3, 3, ... (ERRATA), found exactly by
//!   Hakimi's max-flow, acyclic whenever a vertex-addition order from the leader exists.
//!
//! - [`choice`]: which of the two computations of the rigid graph (dense, or the large-swarm one of
//!   [`large_swarm`]) a swarm gets, by its size.
//!
//! [`Topology::compute`] chains the choice and the orientation for the coordinator and `check`.

pub mod candidates;
pub mod choice;
pub mod error;
pub mod large_swarm;
pub mod neighbours;
pub mod persistence;
pub mod rigid_graph;
pub mod rigidity;
pub mod screening;
pub mod sparse_rank;

pub use candidates::pairs_farther_than;
pub use choice::{CandidateSet, ChosenGraph, DENSE_MAX_UAVS, Refusals, chosen_rigid_graph};
pub use error::{Degeneracy, TopologyError};
pub use large_swarm::{LargeSwarmGraph, min_weight_rigid_graph_large};
pub use persistence::{PersistentGraph, hakimi_orientation, orient};
pub use rigid_graph::{
    GEOMETRY_TOLERANCE, MAX_COORDINATE_M, MIN_SPREAD_M, RigidGraph, ToleranceRefusals, degeneracy,
    min_weight_rigid_graph, min_weight_rigid_graph_reporting,
};
pub use rigidity::{
    IncrementalRank, Insertion, NOISE_FACTOR, RANK_TOLERANCE, RigidityRow, RowTest, required_rank, rigidity_matrix,
};
pub use screening::{Screen, Unusable};

use nalgebra::Vector3;
use std::collections::BTreeMap;
use std::fmt;

/// One link of the topology.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TopologyEdge {
    /// The UAV that listens (the tail of the arc, out-degree side).
    pub listener: u16,
    /// The UAV it hears, which transmits its state to `listener`.
    pub source: u16,
    /// Edge length (its weight), m.
    pub length_m: f64,
}

/// A summary of a computed topology: the rigid graph's edges with their weights and orientation.
#[derive(Debug, Clone, PartialEq)]
pub struct Topology {
    pub leader: u16,
    pub first_follower: Option<u16>,
    pub second_follower: Option<u16>,
    /// In the order the greedy accepted them (non-decreasing length).
    pub edges: Vec<TopologyEdge>,
    /// Out-degree (number of UAVs heard) of every UAV.
    pub out_degree: BTreeMap<u16, usize>,
    /// Rank of the rigidity matrix, equal to `required_rank`.
    pub rank: usize,
    pub required_rank: usize,
    /// Sum of edge lengths, m.
    pub total_weight_m: f64,
    pub acyclic: bool,
    /// Candidate edges the rank tolerance refused, when counted (see [`RigidGraph::refused_by_tolerance`]).
    pub refused_by_tolerance: Option<ToleranceRefusals>,
    /// What the rigid graph was chosen from, and whether it is certified minimal.
    pub candidates: CandidateSet,
}

impl Topology {
    /// The minimum-weight minimally rigid graph over the usable edges, computed as [`chosen_rigid_graph`]
    /// chooses (without counting the tolerance's refusals), oriented from `leader`. `usable` must
    /// refuse every pair farther apart than `range_m`; see [`orient`] for the orientation rule.
    pub fn compute(
        positions: &[(u16, Vector3<f64>)],
        leader: u16,
        range_m: Option<f64>,
        usable: impl FnMut(u16, u16) -> bool,
    ) -> Result<Self, TopologyError> {
        if !positions.iter().any(|&(id, _)| id == leader) {
            return Err(TopologyError::UnknownLeader(leader));
        }
        let chosen = chosen_rigid_graph(positions, range_m, usable, Refusals::Skip, |_, _| {})?;
        let persistent = orient(&chosen.graph, leader)?;
        Ok(Self::from_parts(&chosen.graph, &persistent, chosen.candidates))
    }

    /// Joins a rigid graph, its orientation and what the graph was chosen from.
    pub fn from_parts(rigid: &RigidGraph, persistent: &PersistentGraph, candidates: CandidateSet) -> Self {
        let edges = rigid
            .edges
            .iter()
            .map(|&(a, b, w)| {
                let a_hears_b = persistent.out_neighbours.get(&a).is_some_and(|o| o.contains(&b));
                let (listener, source) = if a_hears_b { (a, b) } else { (b, a) };
                TopologyEdge { listener, source, length_m: w }
            })
            .collect();
        Self {
            leader: persistent.leader,
            first_follower: persistent.first_follower,
            second_follower: persistent.second_follower,
            edges,
            out_degree: persistent.out_degree.clone(),
            rank: rigid.rank,
            required_rank: required_rank(rigid.vertices.len()),
            total_weight_m: rigid.total_weight,
            acyclic: persistent.acyclic,
            refused_by_tolerance: rigid.refused_by_tolerance,
            candidates,
        }
    }
}

impl fmt::Display for Topology {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = |id: Option<u16>| id.map_or("-".to_string(), |id| format!("uav{id}"));
        writeln!(
            f,
            "{} edges, rank {} of {}, total length {:.3} m, leader uav{}, followers {} (1) and {} (2), {}",
            self.edges.len(),
            self.rank,
            self.required_rank,
            self.total_weight_m,
            self.leader,
            name(self.first_follower),
            name(self.second_follower),
            if self.acyclic { "acyclic" } else { "with cycles" }
        )?;
        for e in &self.edges {
            writeln!(f, "  uav{:<5} hears uav{:<5} {:>10.3} m", e.listener, e.source, e.length_m)?;
        }
        write!(f, "  out-degree:")?;
        for (id, d) in &self.out_degree {
            write!(f, " uav{id}={d}")?;
        }
        if let Some(r) = &self.refused_by_tolerance {
            write!(
                f,
                "\n  refused by the rank tolerance (sine at most {RANK_TOLERANCE:e}, above rounding): {} candidate edges",
                r.count
            )?;
            if let Some(sine) = r.smallest_sine {
                write!(f, ", smallest sine {sine:.3e}")?;
            }
        }
        Ok(())
    }
}
