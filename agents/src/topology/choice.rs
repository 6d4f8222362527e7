//! Which computation of the rigid graph a swarm gets, for every caller (the coordinator, `check`,
//! `teleswarm topology`): up to [`DENSE_MAX_UAVS`] UAVs the dense greedy over every pair
//! ([`super::min_weight_rigid_graph`], its rank under a tolerance, O(n^3)); above, the large-swarm
//! greedy ([`super::min_weight_rigid_graph_large`]: near candidates, exact sparse rank), which on
//! generic swarms gives the same graph and says when it cannot certify that (docs/topology.md).

use super::error::TopologyError;
use super::large_swarm::min_weight_rigid_graph_large;
use super::rigid_graph::{RigidGraph, min_weight_rigid_graph, min_weight_rigid_graph_reporting};
use nalgebra::Vector3;

/// Up to this many UAVs the graph is the dense greedy over every pair; above, the large-swarm
/// computation. Every swarm up to it, the paper's 5 UAVs among them, gets exactly the graph it got
/// before the large-swarm code existed.
pub const DENSE_MAX_UAVS: usize = 100;

/// What a graph was chosen from, and whether it is certified minimal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CandidateSet {
    /// Candidate edges the greedy chose from (in the round that gave the graph).
    pub count: usize,
    /// Every UAV's this many nearest neighbours were candidates; `None`: every pair was.
    pub nearest: Option<usize>,
    /// Every pair at most this far apart (m) was a candidate; `None`: every pair was.
    pub radius_m: Option<f64>,
    /// Whether the graph is the greedy's over every usable pair (always so over every pair; above
    /// [`DENSE_MAX_UAVS`], see [`super::large_swarm`]). When false the graph is rigid, and only that.
    pub certified: bool,
}

impl CandidateSet {
    /// Every pair of `n` UAVs.
    pub fn every_pair(n: usize) -> Self {
        CandidateSet { count: n * n.saturating_sub(1) / 2, nearest: None, radius_m: None, certified: true }
    }
}

/// Whether the dense greedy counts the candidate edges its rank tolerance refused
/// ([`RigidGraph::refused_by_tolerance`]; it costs a triangular solve per refused edge).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusals {
    Count,
    Skip,
}

/// A rigid graph and what it was chosen from.
#[derive(Debug, Clone, PartialEq)]
pub struct ChosenGraph {
    pub graph: RigidGraph,
    pub candidates: CandidateSet,
}

/// The minimum-weight minimally rigid graph of `positions` by the computation their number calls
/// for (module documentation).
///
/// `usable(a, b)` (ids, `a < b`) screens a pair, and must refuse every pair farther apart than
/// `range_m` (the radio range): the large-swarm path offers no such pair, the dense path relies on
/// `usable`. `progress(rank, required)` is called after every accepted edge.
pub fn chosen_rigid_graph(
    positions: &[(u16, Vector3<f64>)],
    range_m: Option<f64>,
    usable: impl FnMut(u16, u16) -> bool,
    refusals: Refusals,
    progress: impl FnMut(usize, usize),
) -> Result<ChosenGraph, TopologyError> {
    let n = positions.len();
    if n <= DENSE_MAX_UAVS {
        let graph = match refusals {
            Refusals::Count => min_weight_rigid_graph_reporting(positions, usable, progress)?,
            Refusals::Skip => min_weight_rigid_graph(positions, usable)?,
        };
        return Ok(ChosenGraph { graph, candidates: CandidateSet::every_pair(n) });
    }
    let large = min_weight_rigid_graph_large(positions, range_m, usable, progress)?;
    let candidates = CandidateSet {
        count: large.candidates,
        nearest: Some(large.rule.nearest),
        radius_m: large.rule.radius_m.is_finite().then_some(large.rule.radius_m),
        certified: large.certified,
    };
    Ok(ChosenGraph { graph: large.graph, candidates })
}
