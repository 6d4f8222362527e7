//! The candidate edges of the greedy for a large swarm: every pair within a radius, and every UAV's k
//! nearest neighbours (so that an isolated UAV still has edges), within the radio range when there is
//! one. Found with a [`KdTree`], never by a pass over all pairs unless all pairs are asked for.

use super::neighbours::KdTree;
use nalgebra::Vector3;
use std::cmp::Ordering;

/// A candidate edge between vertex indices `i < j`, weighted by its length `w`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    pub i: u32,
    pub j: u32,
    pub w: f64,
}

/// The greedy's order: by length, ties by the vertex indices (as [`super::min_weight_rigid_graph`]).
pub fn by_weight(a: &Candidate, b: &Candidate) -> Ordering {
    a.w.total_cmp(&b.w).then(a.i.cmp(&b.i)).then(a.j.cmp(&b.j))
}

/// Which pairs are candidates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CandidateRule {
    /// Each vertex's `nearest` nearest others (ties by index).
    pub nearest: usize,
    /// Every pair at most this far apart, m (`f64::INFINITY`: all pairs).
    pub radius_m: f64,
    /// No pair farther than this, m (the radio range; `f64::INFINITY` without one).
    pub range_m: f64,
}

/// The distance of every point to its `k`-th nearest other point (`k >= 1`; the farthest when there
/// are fewer than k others).
pub fn kth_neighbour_distances(tree: &KdTree<'_>, n: usize, k: usize) -> Vec<f64> {
    (0..n).map(|i| tree.nearest(i, k).last().map_or(0.0, |d| d.0)).collect()
}

/// The number of pairs at most `radius` apart, or `None` as soon as it passes `limit`.
pub fn count_within(tree: &KdTree<'_>, n: usize, radius: f64, limit: usize) -> Option<usize> {
    let mut twice = 0usize;
    for i in 0..n {
        tree.within(i, radius, |_, _| twice += 1);
        if twice / 2 > limit {
            return None;
        }
    }
    Some(twice / 2)
}

/// The number of pairs of `positions` farther apart than `range_m` (what a radio range screens out),
/// without a pass over all pairs.
pub fn pairs_farther_than(positions: &[(u16, Vector3<f64>)], range_m: f64) -> usize {
    let points: Vec<Vector3<f64>> = positions.iter().map(|p| p.1).collect();
    let n = points.len();
    let tree = KdTree::new(&points);
    n * n.saturating_sub(1) / 2 - count_within(&tree, n, range_m, usize::MAX).unwrap_or(0)
}

/// The candidate edges of `rule`, each once, sorted [`by_weight`].
pub fn candidate_edges(points: &[Vector3<f64>], tree: &KdTree<'_>, rule: &CandidateRule) -> Vec<Candidate> {
    let n = points.len();
    let mut out = Vec::new();
    if rule.radius_m.is_infinite() && rule.range_m.is_infinite() {
        for i in 0..n {
            for j in i + 1..n {
                out.push(Candidate { i: i as u32, j: j as u32, w: (points[i] - points[j]).norm() });
            }
        }
    } else {
        let radius = rule.radius_m.min(rule.range_m);
        for i in 0..n {
            tree.within(i, radius, |j, w| {
                if i < j {
                    out.push(Candidate { i: i as u32, j: j as u32, w });
                }
            });
            if radius >= rule.range_m {
                continue;
            }
            for (w, j) in tree.nearest(i, rule.nearest) {
                if w > radius && w <= rule.range_m {
                    let (a, b) = (i.min(j), i.max(j));
                    out.push(Candidate { i: a as u32, j: b as u32, w });
                }
            }
        }
    }
    out.sort_by(by_weight);
    out.dedup_by(|a, b| a.i == b.i && a.j == b.j);
    out
}
