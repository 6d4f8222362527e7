//! The minimum-weight minimally rigid graph of a large swarm: the greedy of [`super::rigid_graph`] over
//! near candidate edges ([`super::candidates`]) with the sparse rank ([`super::sparse_rank`]).
//!
//! # Candidates, and when the answer is the exact minimum
//!
//! Round 1 takes every UAV's [`NEAREST`] nearest neighbours and every pair within R1, the median over
//! the UAVs of the distance to the [`NEAREST`]-th neighbour (all within the radio range when one is
//! set). The greedy's answer is **certified** (the same graph as the greedy over every usable pair,
//! under the same rank test) when its longest edge L is at most the radius R within which every pair
//! was a candidate: the greedy over all pairs sees the same edges in the same order up to R, so it
//! makes the same decisions there, and it is at full rank by then, so it takes nothing after. With a
//! radio range, R at or beyond the range means every usable pair was a candidate.
//!
//! When L > R1, round 2 takes every pair within R2 = L (and the nearest neighbours). The first graph
//! is a basis inside these candidates, and the greedy's basis has the least longest edge of all bases
//! of a matroid (the bottleneck property of the greedy), so round 2's longest edge is at most R2 and
//! round 2 is certified. Round 2 runs only when it has at most [`CANDIDATE_BUDGET_PER_UAV`] candidates
//! per UAV (a far outlier can make R2 span the whole swarm); otherwise round 1's graph is returned as
//! rigid but not certified minimal, and says so.
//!
//! # Fallback when the candidates leave the swarm flexible
//!
//! If round 1 does not reach full rank, the number of nearest neighbours grows by [`GROWTH`] (and R1
//! with it) and round 1 is repeated, [`GROWTH_ROUNDS`] times; then every usable pair (within the
//! range) is a candidate, as in [`super::min_weight_rigid_graph`], with the same errors, if there are
//! at most [`ALL_PAIRS_BUDGET`] of them (memory: 16 bytes each), else the error
//! [`TopologyError::FlexibleAmongCandidates`] says that only the near candidates were tried.

use super::candidates::{Candidate, CandidateRule, candidate_edges, count_within, kth_neighbour_distances};
use super::error::{Degeneracy, TopologyError};
use super::neighbours::KdTree;
use super::rigid_graph::{RigidGraph, graphable_vertices};
use super::rigidity::{RigidityRow, required_rank};
use super::sparse_rank::SparseRank;
use nalgebra::Vector3;

/// Nearest neighbours per UAV in the first round.
pub const NEAREST: usize = 12;

/// The factor by which the nearest neighbours grow when the candidates leave the swarm flexible.
pub const GROWTH: usize = 4;

/// How many times the nearest neighbours grow before every pair is tried.
pub const GROWTH_ROUNDS: usize = 2;

/// The most candidate pairs the last fallback holds (200 MB; every pair of 5,000 UAVs).
pub const ALL_PAIRS_BUDGET: usize = 12_497_500;

/// Round 2 runs only with at most this many candidate edges per UAV (module documentation).
pub const CANDIDATE_BUDGET_PER_UAV: usize = 256;

/// A rigid graph of a large swarm and what it was chosen from.
#[derive(Debug, Clone, PartialEq)]
pub struct LargeSwarmGraph {
    /// The graph (`refused_by_tolerance` is `None`: the rank is exact, [`super::sparse_rank`]).
    pub graph: RigidGraph,
    /// The rule of the round that gave it.
    pub rule: CandidateRule,
    /// Candidate edges in that round.
    pub candidates: usize,
    /// Non-zeros of the sparse elimination at its end (six per accepted row plus fill).
    pub nonzeros: usize,
    /// Whether it is certified to be the greedy's graph over every usable pair (module documentation).
    pub certified: bool,
}

/// [`super::min_weight_rigid_graph_reporting`] for large swarms (see the module documentation).
///
/// `range_m` is the radio range (no longer pair is a candidate); `usable(a, b)` (ids, `a < b`) is
/// called for candidate pairs only, at most once per pair and round; `progress(rank, required)` after
/// every accepted edge.
pub fn min_weight_rigid_graph_large(
    positions: &[(u16, Vector3<f64>)],
    range_m: Option<f64>,
    mut usable: impl FnMut(u16, u16) -> bool,
    mut progress: impl FnMut(usize, usize),
) -> Result<LargeSwarmGraph, TopologyError> {
    let verts = graphable_vertices(positions)?;
    let n = verts.len();
    let points: Vec<Vector3<f64>> = verts.iter().map(|v| v.1).collect();
    let ids: Vec<u16> = verts.iter().map(|v| v.0).collect();
    let tree = KdTree::new(&points);
    let range = range_m.unwrap_or(f64::INFINITY);
    let total_pairs = n * (n - 1) / 2;
    let within_range =
        if range.is_finite() { count_within(&tree, n, range, usize::MAX).unwrap_or(0) } else { total_pairs };
    let (mut nearest, mut reached) = (NEAREST, 0);
    for round in 0..=GROWTH_ROUNDS + 1 {
        let rule = if round > GROWTH_ROUNDS || nearest >= n - 1 {
            if within_range > ALL_PAIRS_BUDGET {
                return Err(TopologyError::FlexibleAmongCandidates {
                    rank: reached,
                    required: required_rank(n),
                    nearest: nearest / GROWTH,
                    pairs: within_range,
                    budget: ALL_PAIRS_BUDGET,
                });
            }
            CandidateRule { nearest: n - 1, radius_m: f64::INFINITY, range_m: range }
        } else {
            let mut r = kth_neighbour_distances(&tree, n, nearest);
            r.sort_by(f64::total_cmp);
            CandidateRule { nearest, radius_m: r[n / 2], range_m: range }
        };
        let candidates = candidate_edges(&points, &tree, &rule);
        match greedy(&points, &ids, &candidates, &mut usable, &mut progress) {
            Round::Rigid(graph, nonzeros) => {
                let first = LargeSwarmGraph {
                    certified: certified(&graph, &rule),
                    graph,
                    rule,
                    candidates: candidates.len(),
                    nonzeros,
                };
                return Ok(if first.certified {
                    first
                } else {
                    second_round(first, &points, &ids, &tree, usable, progress)
                });
            }
            Round::Flexible { rank, degree } if rule.radius_m.is_infinite() => {
                return Err(flexible(&points, &ids, &tree, rank, &degree));
            }
            Round::Flexible { rank, .. } => {
                reached = rank;
                nearest *= GROWTH;
            }
        }
    }
    unreachable!("the last round takes every pair")
}

fn certified(graph: &RigidGraph, rule: &CandidateRule) -> bool {
    let longest = graph.edges.iter().map(|e| e.2).fold(0.0, f64::max);
    rule.radius_m >= rule.range_m || longest <= rule.radius_m
}

/// Round 2 (module documentation), or round 1's graph when it would exceed the budget.
fn second_round(
    first: LargeSwarmGraph,
    points: &[Vector3<f64>],
    ids: &[u16],
    tree: &KdTree<'_>,
    mut usable: impl FnMut(u16, u16) -> bool,
    mut progress: impl FnMut(usize, usize),
) -> LargeSwarmGraph {
    let n = points.len();
    let longest = first.graph.edges.iter().map(|e| e.2).fold(0.0, f64::max);
    if count_within(tree, n, longest, CANDIDATE_BUDGET_PER_UAV * n).is_none() {
        return first;
    }
    let rule = CandidateRule { radius_m: longest, ..first.rule };
    let candidates = candidate_edges(points, tree, &rule);
    match greedy(points, ids, &candidates, &mut usable, &mut progress) {
        Round::Rigid(graph, nonzeros) => {
            LargeSwarmGraph { certified: certified(&graph, &rule), graph, rule, candidates: candidates.len(), nonzeros }
        }
        // A superset of round 1's candidates: cannot happen unless `usable` changed its mind.
        Round::Flexible { .. } => first,
    }
}

enum Round {
    /// The graph and the non-zeros of the elimination.
    Rigid(RigidGraph, usize),
    /// The rank reached, and every UAV's number of usable candidate edges.
    Flexible { rank: usize, degree: Vec<usize> },
}

/// The greedy of [`super::min_weight_rigid_graph`] over `candidates` (sorted), with the sparse rank.
fn greedy(
    points: &[Vector3<f64>],
    ids: &[u16],
    candidates: &[Candidate],
    usable: &mut impl FnMut(u16, u16) -> bool,
    progress: &mut impl FnMut(usize, usize),
) -> Round {
    let n = points.len();
    let required = required_rank(n);
    let mut rank = SparseRank::new(points);
    let mut edges = Vec::with_capacity(required);
    let mut degree = vec![0usize; n];
    for c in candidates {
        if rank.rank() == required {
            break;
        }
        let (i, j) = (c.i as usize, c.j as usize);
        if !usable(ids[i], ids[j]) {
            continue;
        }
        degree[i] += 1;
        degree[j] += 1;
        let row = RigidityRow::new(i, j, &points[i], &points[j]);
        if rank.insert(&row) {
            edges.push((ids[i], ids[j], c.w));
            progress(rank.rank(), required);
        }
    }
    if rank.rank() < required {
        return Round::Flexible { rank: rank.rank(), degree };
    }
    let total_weight = edges.iter().map(|e| e.2).sum();
    let graph = RigidGraph { vertices: ids.to_vec(), edges, rank: required, total_weight, refused_by_tolerance: None };
    Round::Rigid(graph, rank.nonzeros())
}

/// The error when every usable pair leaves the swarm flexible (`rank` reached, `degree`: usable
/// edges per UAV): [`TopologyError::Degenerate`] when the complete graph, screened pairs included, is
/// flexible too, else [`TopologyError::Flexible`] naming the UAVs with too few edges. The complete
/// graph is tried only within [`ALL_PAIRS_BUDGET`]; past it the closed-form test of
/// [`degeneracy`] (passed before) stands for it.
fn flexible(points: &[Vector3<f64>], ids: &[u16], tree: &KdTree<'_>, rank: usize, degree: &[usize]) -> TopologyError {
    let n = points.len();
    let required = required_rank(n);
    let every = CandidateRule { nearest: n - 1, radius_m: f64::INFINITY, range_m: f64::INFINITY };
    if n * (n - 1) / 2 <= ALL_PAIRS_BUDGET {
        let mut complete = SparseRank::new(points);
        for c in &candidate_edges(points, tree, &every) {
            if complete.rank() == required {
                break;
            }
            let (i, j) = (c.i as usize, c.j as usize);
            complete.insert(&RigidityRow::new(i, j, &points[i], &points[j]));
        }
        if complete.rank() < required {
            return TopologyError::Degenerate(Degeneracy::Rank { rank: complete.rank(), required });
        }
    }
    let min_degree = (n - 1).min(3);
    let under_constrained = (0..n).filter(|&k| degree[k] < min_degree).map(|k| ids[k]).collect();
    TopologyError::Flexible { rank, required, under_constrained }
}
