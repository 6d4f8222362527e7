//! The topology algorithms (section 4 as corrected by ERRATA) against the paper's numbers, brute force,
//! closed forms, an independent dense rank (singular values by one-sided Jacobi) and an exact rank
//! (modulo a prime), plus property tests on random swarms.

use nalgebra::{DMatrix, Vector3};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::{BTreeMap, BTreeSet, VecDeque};
use teleswarm_agents::topology::{
    Degeneracy, IncrementalRank, LargeSwarmGraph, PersistentGraph, RigidGraph, RigidityRow, Topology, TopologyError,
    hakimi_orientation, min_weight_rigid_graph, min_weight_rigid_graph_large, min_weight_rigid_graph_reporting, orient,
    required_rank, sparse_rank::SparseRank,
};

type V = Vector3<f64>;

/// UAVs with 1-based ids in the order given.
fn uavs(points: &[[f64; 3]]) -> Vec<(u16, V)> {
    points.iter().enumerate().map(|(k, p)| (k as u16 + 1, V::new(p[0], p[1], p[2]))).collect()
}

/// The paper's initial positions (section 5, ERRATA): UAV1 is the leader.
fn paper() -> Vec<(u16, V)> {
    uavs(&[[3.0, 3.0, 2.5], [0.0, 0.0, 0.0], [6.0, 4.0, 0.0], [0.0, 5.0, 0.0], [5.0, 0.0, -1.0]])
}

fn random_uavs(n: usize, seed: u64, side: f64) -> Vec<(u16, V)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (1..=n as u16)
        .map(|id| (id, V::new(rng.random_range(0.0..side), rng.random_range(0.0..side), rng.random_range(0.0..side))))
        .collect()
}

fn all_usable(_: u16, _: u16) -> bool {
    true
}

fn position(uavs: &[(u16, V)], id: u16) -> V {
    uavs.iter().find(|u| u.0 == id).expect("known id").1
}

/// The rigidity matrix built here, independently of the crate, with unit rows when `unit` (the row of a
/// zero-length edge stays zero: it constrains nothing).
fn dense_matrix(uavs: &[(u16, V)], edges: &[(u16, u16)], unit: bool) -> DMatrix<f64> {
    let col = |id: u16| 3 * uavs.iter().position(|u| u.0 == id).expect("known id");
    let mut m = DMatrix::zeros(edges.len(), 3 * uavs.len());
    for (r, &(a, b)) in edges.iter().enumerate() {
        let d = position(uavs, a) - position(uavs, b);
        let s = if unit && d.norm() > 0.0 { 1.0 / d.norm() } else { 1.0 };
        for k in 0..3 {
            m[(r, col(a) + k)] = s * d[k];
            m[(r, col(b) + k)] = -s * d[k];
        }
    }
    m
}

// The oracles' thresholds. They have the values of the crate's documented tolerance (`RANK_TOLERANCE`,
// `NOISE_FACTOR` in `topology::rigidity`) but are written out here, so that changing the crate's constants
// does not move the oracle with them.

/// A quantity within this factor of its rounding error counts as zero.
const ROUNDING_FACTOR: f64 = 1000.0;
/// Sine of the angle below which the crate refuses a row however far above rounding it is.
const ANGLE_TOLERANCE: f64 = 1e-9;

/// Numerical rank by SVD of the unit-row rigidity matrix (the crate's test is invariant under scaling a
/// row, so unit rows are its dense counterpart): singular values above `ROUNDING_FACTOR * EPSILON *
/// sigma_max` count. A backward-stable SVD of a rank-deficient matrix returns its zero singular values at
/// about `EPSILON * sigma_max` (the six trivial motions of a complete graph come out at 4e-15 to 7e-15,
/// with sigma_max 4.7 to 6.2, in `ill_conditioned_rigid_swarms`), so this is where a dependent row shows.
///
/// Deliberately not a condition-number cut: an earlier version counted singular values above
/// `1e-8 * sigma_max` of the raw matrix, and it called exactly rigid graphs flexible. About one random
/// swarm in 750 of the property tests' distribution (22 to 39 UAVs in the cases found) gets a
/// minimum-weight graph with a near-flex: the smallest singular value of its unit-row matrix is 4e-10
/// to 2e-8 of sigma_max where that cut failed, the next one 1e-6 to 2e-2. Its rows are exactly
/// independent (the exact rank below is full), and in the five such seeds examined every row had been
/// accepted at a sine of 3.7e-6 or more: an angle per row does not bound the smallest singular value.
/// Such a singular value is still more than 2000 times this cut.
fn dense_rank(uavs: &[(u16, V)], edges: &[(u16, u16)]) -> usize {
    if edges.is_empty() {
        return 0;
    }
    let s = singular_values(uavs, edges);
    s.iter().filter(|&&x| x > rounding_threshold(&s)).count()
}

/// Singular values of the unit-row rigidity matrix, descending, by one-sided Jacobi (Hestenes): rotate
/// pairs of rows (of columns, when there are fewer) until every pair is orthogonal to working precision;
/// their norms are then the singular values. Not nalgebra's SVD: that one is occasionally inaccurate (nalgebra issue #1172). On
/// a 9 x 15 matrix of the grid test below its factors missed the matrix by 1.1e-2 (largest entry) and a
/// singular value came out 0.60261 from the matrix but 0.60251 from its transpose. Jacobi is backward
/// stable; here it converges in 8 to 15 sweeps.
fn singular_values(uavs: &[(u16, V)], edges: &[(u16, u16)]) -> Vec<f64> {
    let m = dense_matrix(uavs, edges, true);
    let m = if m.nrows() > m.ncols() { m.transpose() } else { m };
    let mut rows: Vec<Vec<f64>> = m.row_iter().map(|r| r.iter().copied().collect()).collect();
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    // Stop rotating a pair when its cosine is at the rounding level of a dot product of this length (the
    // tolerance of LAPACK's one-sided Jacobi, dgesvj) or when the pair is negligible outright: a row
    // shorter than EPSILON * |A|_F, or an inner product below (EPSILON * |A|_F)^2, moves no singular
    // value by more than about sqrt(rows) * EPSILON * |A|_F, far below the rank cut. A stricter rule
    // (cosine below EPSILON) never stops on nearly dependent rows, whose inner products are rounding.
    let cosine = m.ncols() as f64 * f64::EPSILON;
    let negligible = f64::EPSILON * m.norm();
    let mut converged = false;
    for _sweep in 0..100 {
        let mut rotated = false;
        for i in 0..rows.len() {
            for j in i + 1..rows.len() {
                let (a, b, c) = (dot(&rows[i], &rows[i]), dot(&rows[j], &rows[j]), dot(&rows[i], &rows[j]));
                if c.abs() <= cosine * (a * b).sqrt() || a.min(b).sqrt() <= negligible || c.abs() <= negligible.powi(2)
                {
                    continue;
                }
                rotated = true;
                // The rotation that zeroes the off-diagonal of [[a, c], [c, b]].
                let zeta = (b - a) / (2.0 * c);
                let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                let cs = 1.0 / (1.0 + t * t).sqrt();
                let sn = cs * t;
                let (head, tail) = rows.split_at_mut(j);
                for (x, y) in head[i].iter_mut().zip(tail[0].iter_mut()) {
                    (*x, *y) = (cs * *x - sn * *y, sn * *x + cs * *y);
                }
            }
        }
        if !rotated {
            converged = true;
            break;
        }
    }
    assert!(converged, "Jacobi did not converge for {} x {}", m.nrows(), m.ncols());
    let mut s: Vec<f64> = rows.iter().map(|r| dot(r, r).sqrt()).collect();
    s.sort_by(|a, b| b.total_cmp(a));
    s
}

/// Where `dense_rank` cuts, for singular values `s` (descending).
fn rounding_threshold(s: &[f64]) -> f64 {
    ROUNDING_FACTOR * f64::EPSILON * s[0]
}

/// For each edge in order, the sine of the angle between its row and the span of the rows before it:
/// the diagonal of R in a Householder QR of the unit rows (an independent computation of the crate's
/// `RowTest::relative_residual` for the rows it accepted).
fn acceptance_angles(uavs: &[(u16, V)], edges: &[(u16, u16)]) -> Vec<f64> {
    let r = dense_matrix(uavs, edges, true).transpose().qr().r();
    // `dense_matrix`'s unit rows are unit in `q_i - q_j`: the row itself has norm sqrt(2).
    (0..edges.len()).map(|k| r[(k, k)].abs() / std::f64::consts::SQRT_2).collect()
}

/// Exact rank over the rationals of the rigidity matrix at the positions as given, certified modulo the
/// prime p = 2^61 - 1. Every f64 is an integer times a power of two, so the positions scaled by a common
/// power of two are integers and the rows are integer vectors. The rank modulo p never exceeds the rank
/// over the rationals, so full rank modulo p proves the rows exactly independent, with no tolerance at
/// all; a rank that drops only modulo p needs p to divide every maximal minor (a chance of about 1/p).
#[derive(Clone)]
struct ExactRank {
    /// The coordinates, scaled to integers, modulo p.
    coords: Vec<[u64; 3]>,
    /// Echelon rows `(pivot, row)`, each row zero at the pivots before it and 1 at its own.
    rows: Vec<(usize, Vec<u64>)>,
}

impl ExactRank {
    const P: u64 = (1 << 61) - 1;

    fn mul(a: u64, b: u64) -> u64 {
        ((a as u128 * b as u128) % Self::P as u128) as u64
    }

    fn pow(mut a: u64, mut e: u64) -> u64 {
        let mut r = 1;
        while e > 0 {
            if e & 1 == 1 {
                r = Self::mul(r, a);
            }
            a = Self::mul(a, a);
            e >>= 1;
        }
        r
    }

    /// `x = sign * m * 2^e` exactly.
    fn split(x: f64) -> (bool, u64, i32) {
        let bits = x.to_bits();
        let exponent = ((bits >> 52) & 0x7ff) as i32;
        let fraction = bits & ((1 << 52) - 1);
        let (m, e) = if exponent == 0 { (fraction, -1074) } else { (fraction | (1 << 52), exponent - 1075) };
        (bits >> 63 == 1, m, e)
    }

    fn new(points: &[V]) -> Self {
        let low = points.iter().flat_map(|p| p.iter()).map(|&x| Self::split(x)).filter(|s| s.1 != 0).map(|s| s.2).min();
        let coords = points
            .iter()
            .map(|p| {
                [0, 1, 2].map(|k| {
                    let (negative, m, e) = Self::split(p[k]);
                    let v = Self::mul(m % Self::P, Self::pow(2, (e - low.unwrap_or(e)) as u64));
                    if negative && v != 0 { Self::P - v } else { v }
                })
            })
            .collect();
        Self { coords, rows: Vec::new() }
    }

    fn rank(&self) -> usize {
        self.rows.len()
    }

    /// Adds the row of edge (i, j) (0-based vertices); returns whether the rank rose.
    fn insert(&mut self, i: usize, j: usize) -> bool {
        let p = Self::P;
        let mut v = vec![0u64; 3 * self.coords.len()];
        for k in 0..3 {
            let d = (self.coords[i][k] + p - self.coords[j][k]) % p;
            v[3 * i + k] = d;
            v[3 * j + k] = (p - d) % p;
        }
        for (pivot, row) in &self.rows {
            let f = v[*pivot];
            if f != 0 {
                v.iter_mut().zip(row).for_each(|(x, &y)| *x = (*x + p - Self::mul(f, y)) % p);
            }
        }
        let Some(pivot) = v.iter().position(|&x| x != 0) else { return false };
        let inv = Self::pow(v[pivot], p - 2);
        v.iter_mut().for_each(|x| *x = Self::mul(*x, inv));
        self.rows.push((pivot, v));
        true
    }
}

/// Exact rank of the edges' rigidity rows (see [`ExactRank`]).
fn exact_rank(uavs: &[(u16, V)], edges: &[(u16, u16)]) -> usize {
    let index = |id: u16| uavs.iter().position(|u| u.0 == id).expect("known id");
    let mut r = ExactRank::new(&uavs.iter().map(|u| u.1).collect::<Vec<_>>());
    for &(a, b) in edges {
        r.insert(index(a), index(b));
    }
    r.rank()
}

/// The greedy of `min_weight_rigid_graph` (all edges usable, sorted by length then ids) with the exact
/// rank in place of the numerical one: the edges it accepts, in order.
fn exact_greedy(uavs: &[(u16, V)]) -> Vec<(u16, u16)> {
    let mut q = uavs.to_vec();
    q.sort_by_key(|u| u.0);
    let n = q.len();
    let mut candidates: Vec<(f64, usize, usize)> =
        (0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j))).map(|(i, j)| ((q[i].1 - q[j].1).norm(), i, j)).collect();
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut rank = ExactRank::new(&q.iter().map(|u| u.1).collect::<Vec<_>>());
    let mut accepted = Vec::new();
    for (_, i, j) in candidates {
        if rank.rank() == required_rank(n) {
            break;
        }
        if rank.insert(i, j) {
            accepted.push((q[i].0, q[j].0));
        }
    }
    accepted
}

fn pairs(g: &RigidGraph) -> Vec<(u16, u16)> {
    g.edges.iter().map(|e| (e.0, e.1)).collect()
}

fn edge_set(g: &RigidGraph) -> BTreeSet<(u16, u16)> {
    pairs(g).into_iter().collect()
}

fn complete_minus(n: u16, missing: (u16, u16)) -> BTreeSet<(u16, u16)> {
    (1..=n).flat_map(|a| (a + 1..=n).map(move |b| (a, b))).filter(|&e| e != missing).collect()
}

/// Independent cycle check (Kahn) on the arcs.
fn has_cycle(p: &PersistentGraph) -> bool {
    let mut indeg: BTreeMap<u16, usize> = p.out_neighbours.keys().map(|&v| (v, 0)).collect();
    for js in p.out_neighbours.values() {
        for j in js {
            *indeg.get_mut(j).unwrap() += 1;
        }
    }
    let mut queue: VecDeque<u16> = indeg.iter().filter(|e| *e.1 == 0).map(|e| *e.0).collect();
    let mut seen = 0;
    while let Some(v) = queue.pop_front() {
        seen += 1;
        for j in &p.out_neighbours[&v] {
            let d = indeg.get_mut(j).unwrap();
            *d -= 1;
            if *d == 0 {
                queue.push_back(*j);
            }
        }
    }
    seen < indeg.len()
}

/// The orientation invariants: leader 0, first follower 1, second 2, all others 3 (for n >= 3), every
/// undirected edge oriented exactly once and no other arc, `out_degree` consistent, `acyclic` honest.
fn check_orientation(g: &RigidGraph, p: &PersistentGraph, leader: u16) {
    let n = g.vertices.len();
    assert_eq!(p.leader, leader);
    assert_eq!(p.out_neighbours.len(), n);
    for v in &g.vertices {
        let expected = if *v == leader {
            0
        } else if Some(*v) == p.first_follower {
            1
        } else if Some(*v) == p.second_follower {
            2
        } else {
            3
        };
        assert_eq!(p.out_neighbours[v].len(), expected, "out-degree of uav{v}");
        assert_eq!(p.out_degree[v], expected);
    }
    assert_eq!(p.first_follower.is_some(), n >= 2);
    assert_eq!(p.second_follower.is_some(), n >= 3);
    assert_ne!(p.first_follower, p.second_follower);
    let mut seen = BTreeSet::new();
    for (i, j) in p.arcs() {
        assert!(g.contains(i, j), "arc uav{i} -> uav{j} is not a rigid-graph edge");
        assert!(seen.insert((i.min(j), i.max(j))), "edge uav{i}-uav{j} oriented twice");
    }
    assert_eq!(seen, edge_set(g));
    assert_eq!(p.acyclic, !has_cycle(p));
}

// ---------------------------------------------------------------------------------------------------
// The paper's configuration

#[test]
fn paper_min_weight_graph_is_k5_minus_uav2_uav3() {
    let q = paper();
    let g = min_weight_rigid_graph(&q, all_usable).unwrap();
    assert_eq!(edge_set(&g), complete_minus(5, (2, 3)));
    assert_eq!(g.rank, 9);
    assert_eq!(dense_rank(&q, &pairs(&g)), 9);
    assert!((g.total_weight - 45.934).abs() < 1e-3, "total weight {}", g.total_weight);
    let sum: f64 = g.edges.iter().map(|e| (position(&q, e.0) - position(&q, e.1)).norm()).sum();
    assert!((sum - g.total_weight).abs() < 1e-12);
    assert!(g.edges.windows(2).all(|w| w[0].2 <= w[1].2), "edges come in non-decreasing length");
}

#[test]
fn paper_g2_is_not_the_minimum() {
    // ERRATA: K5 minus the shortest edge UAV1-UAV3 (the paper's G2) is rigid but heavier.
    let q = paper();
    let best = min_weight_rigid_graph(&q, all_usable).unwrap();
    let g2 = min_weight_rigid_graph(&q, |a, b| (a, b) != (1, 3)).unwrap();
    assert_eq!(edge_set(&g2), complete_minus(5, (1, 3)));
    assert!(g2.total_weight > best.total_weight + 0.5, "{} vs {}", g2.total_weight, best.total_weight);
}

#[test]
fn paper_orientation_follows_the_documented_rule() {
    let q = paper();
    let g = min_weight_rigid_graph(&q, all_usable).unwrap();
    let p = orient(&g, 1).unwrap();
    check_orientation(&g, &p, 1);
    // Peeling: uav2 and uav3 have degree 3; uav2 is farther from the leader (4.92 m vs 4.03 m) and goes
    // first, then uav5 (5.02 m) from the remaining K4; uav3 (nearest) and uav4 are the followers.
    assert_eq!(p.first_follower, Some(3));
    assert_eq!(p.second_follower, Some(4));
    assert!(p.acyclic);
    let expected: BTreeMap<u16, Vec<u16>> =
        [(1, vec![]), (2, vec![1, 4, 5]), (3, vec![1]), (4, vec![1, 3]), (5, vec![1, 3, 4])].into_iter().collect();
    assert_eq!(p.out_neighbours, expected);
    assert_eq!(p.listeners(1), vec![2, 3, 4, 5]);
    assert_eq!(p.listeners(2), Vec::<u16>::new());
}

#[test]
fn paper_every_leader_gets_a_valid_acyclic_orientation() {
    let q = paper();
    let g = min_weight_rigid_graph(&q, all_usable).unwrap();
    for leader in 1..=5 {
        let p = orient(&g, leader).unwrap();
        check_orientation(&g, &p, leader);
        assert!(p.acyclic, "leader uav{leader}");
    }
    assert_eq!(orient(&g, 9), Err(TopologyError::UnknownLeader(9)));
}

#[test]
fn topology_summary_joins_graph_and_orientation() {
    let t = Topology::compute(&paper(), 1, None, all_usable).unwrap();
    assert_eq!((t.rank, t.required_rank, t.edges.len()), (9, 9, 9));
    assert!((t.total_weight_m - 45.934).abs() < 1e-3);
    assert!(t.edges.iter().all(|e| e.listener != 1), "the leader hears nobody");
    assert_eq!(t.out_degree.values().sum::<usize>(), 9);
    let text = t.to_string();
    assert!(text.contains("rank 9 of 9") && text.contains("uav5     hears uav1"), "{text}");
    assert_eq!(Topology::compute(&paper(), 7, None, all_usable), Err(TopologyError::UnknownLeader(7)));
}

// ---------------------------------------------------------------------------------------------------
// Brute force on small n

/// Every k-subset of 0..m, in lexicographic order.
fn for_each_subset(m: usize, k: usize, mut f: impl FnMut(&[usize])) {
    let mut idx: Vec<usize> = (0..k).collect();
    loop {
        f(&idx);
        let Some(p) = (0..k).rev().find(|&p| idx[p] != p + m - k) else { return };
        idx[p] += 1;
        for q in p + 1..k {
            idx[q] = idx[q - 1] + 1;
        }
    }
}

#[test]
fn greedy_matches_brute_force_for_every_n_up_to_7() {
    for n in 2..=7usize {
        let seeds = if n == 7 { 4 } else { 12 };
        for seed in 0..seeds {
            let q = random_uavs(n, 1000 * n as u64 + seed, 10.0);
            let g = min_weight_rigid_graph(&q, all_usable).unwrap();
            let k = required_rank(n);
            assert_eq!((g.edges.len(), g.rank), (k, k));
            assert_eq!(dense_rank(&q, &pairs(&g)), k, "n {n} seed {seed}: greedy graph not rigid");

            let all: Vec<(u16, u16)> = (1..=n as u16).flat_map(|a| (a + 1..=n as u16).map(move |b| (a, b))).collect();
            let w: Vec<f64> = all.iter().map(|&(a, b)| (position(&q, a) - position(&q, b)).norm()).collect();
            let mut subsets: Vec<(f64, Vec<usize>)> = Vec::new();
            for_each_subset(all.len(), k, |s| subsets.push((s.iter().map(|&e| w[e]).sum(), s.to_vec())));
            // Lightest first: the first infinitesimally rigid subset is the minimum over all of them.
            subsets.sort_by(|a, b| a.0.total_cmp(&b.0));
            let min_degree = (n - 1).min(3);
            let rigid = |s: &[usize]| {
                let edges: Vec<(u16, u16)> = s.iter().map(|&e| all[e]).collect();
                let mut deg = vec![0; n + 1];
                for &(a, b) in &edges {
                    deg[a as usize] += 1;
                    deg[b as usize] += 1;
                }
                deg[1..].iter().all(|&d| d >= min_degree) && dense_rank(&q, &edges) == k
            };
            let (best_w, best) = subsets.iter().find(|(_, s)| rigid(s)).expect("a rigid subset exists");
            assert!(
                (best_w - g.total_weight).abs() < 1e-9,
                "n {n} seed {seed}: brute {best_w} greedy {}",
                g.total_weight
            );
            let best: BTreeSet<(u16, u16)> = best.iter().map(|&e| all[e]).collect();
            assert_eq!(best, edge_set(&g), "n {n} seed {seed}: the (generically unique) minimiser");
            if n == 5 {
                // ERRATA: the minimally rigid graphs on five generic points are exactly K5 minus one edge.
                assert_eq!(subsets.iter().filter(|(_, s)| rigid(s)).count(), 10);
            }
        }
    }
}

/// The minimum weight over every rigid k-edge subset by brute force, `None` when no subset is rigid.
fn brute_force_min_weight(q: &[(u16, V)]) -> Option<f64> {
    let n = q.len();
    let k = required_rank(n);
    let ids: Vec<u16> = q.iter().map(|u| u.0).collect();
    let all: Vec<(u16, u16)> =
        (0..n).flat_map(|a| (a + 1..n).map(move |b| (a, b))).map(|(a, b)| (ids[a], ids[b])).collect();
    let w: Vec<f64> = all.iter().map(|&(a, b)| (position(q, a) - position(q, b)).norm()).collect();
    let mut best: Option<f64> = None;
    for_each_subset(all.len(), k, |s| {
        let weight: f64 = s.iter().map(|&e| w[e]).sum();
        if best.is_some_and(|b| b <= weight - 1e-9) {
            return;
        }
        let edges: Vec<(u16, u16)> = s.iter().map(|&e| all[e]).collect();
        if dense_rank(q, &edges) == k {
            best = Some(best.map_or(weight, |b: f64| b.min(weight)));
        }
    });
    best
}

/// Special positions: points of a 3 x 3 x 2 integer grid, so that many edge lengths tie, four or more
/// points are often coplanar and some configurations are flat. Where the greedy finds a graph, no
/// rigid graph is lighter (ties make the minimiser non-unique, so only the weight is compared); where
/// it reports a degenerate configuration, brute force finds no rigid subset either.
#[test]
fn greedy_matches_brute_force_on_special_positions_with_ties_and_flat_subsets() {
    let grid: Vec<[f64; 3]> = (0..18).map(|k| [(k % 3) as f64, ((k / 3) % 3) as f64, (k / 9) as f64]).collect();
    let (mut rigid, mut degenerate) = (0, 0);
    for n in 4..=6usize {
        for seed in 0..20u64 {
            let mut rng = ChaCha8Rng::seed_from_u64(7000 + 100 * n as u64 + seed);
            let mut picked: Vec<usize> = Vec::new();
            while picked.len() < n {
                let k = rng.random_range(0..grid.len());
                if !picked.contains(&k) {
                    picked.push(k);
                }
            }
            let q = uavs(&picked.iter().map(|&k| grid[k]).collect::<Vec<_>>());
            let brute = brute_force_min_weight(&q);
            match (min_weight_rigid_graph(&q, all_usable), brute) {
                (Ok(g), Some(best)) => {
                    rigid += 1;
                    assert_eq!(dense_rank(&q, &pairs(&g)), required_rank(n), "n {n} seed {seed}");
                    assert!(
                        (g.total_weight - best).abs() < 1e-9,
                        "n {n} seed {seed}: greedy {} brute {best}",
                        g.total_weight
                    );
                    check_orientation(&g, &orient(&g, 1).unwrap(), 1);
                }
                (Err(TopologyError::Degenerate(_)), None) => degenerate += 1,
                (got, brute) => panic!("n {n} seed {seed} {picked:?}: greedy {got:?}, brute force {brute:?}"),
            }
        }
    }
    // Both kinds occurred, so the test exercised both branches.
    assert!(rigid > 10 && degenerate > 0, "rigid {rigid}, degenerate {degenerate}");
}

#[test]
fn incremental_rank_agrees_with_svd_on_random_edge_sets() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for trial in 0..60 {
        let n = 3 + trial % 9;
        let q = random_uavs(n, 500 + trial as u64, 5.0);
        let mut all: Vec<(u16, u16)> = (1..=n as u16).flat_map(|a| (a + 1..=n as u16).map(move |b| (a, b))).collect();
        all.retain(|_| rng.random_range(0.0..1.0) < 0.6);
        let mut basis = IncrementalRank::new(3 * n);
        for &(a, b) in &all {
            let (i, j) = (a as usize - 1, b as usize - 1);
            basis.insert(&RigidityRow::new(i, j, &q[i].1, &q[j].1));
        }
        assert_eq!(basis.rank(), dense_rank(&q, &all), "trial {trial}");
        assert_eq!(basis.rank(), exact_rank(&q, &all), "trial {trial}");
        assert!(basis.rank() <= required_rank(n));
    }
}

#[test]
fn the_basis_stays_orthonormal_and_reports_its_floor() {
    let q = random_uavs(40, 9, 15.0);
    let mut basis = IncrementalRank::new(120);
    let mut floors = 0;
    for i in 0..40 {
        for j in i + 1..40 {
            let row = RigidityRow::new(i, j, &q[i].1, &q[j].1);
            let t = basis.test(&row);
            if let Some(f) = t.relative_noise_floor {
                floors += 1;
                assert!(f > 0.0 && f < 1e-6, "floor {f}");
            }
            assert_eq!(basis.insert(&row), t.independent);
        }
    }
    assert_eq!(basis.rank(), 114);
    assert!(floors > 0, "the second pass ran");
    assert!(basis.orthogonality_error() < 1e-13, "{}", basis.orthogonality_error());
}

/// Regression for the rounding floor (see `rigidity`): with the angle test alone, seed 0 here accepted
/// exactly dependent rows and its graph could not be oriented. Not ignored: in a release build (the
/// README's test command) the three swarms take about 3.4 s on the 2-core CI machine under load
/// (about a minute in a debug build).
#[test]
fn large_random_swarms_are_minimally_rigid_and_orientable() {
    let n = 300usize;
    let side = 5.0 * (n as f64).cbrt();
    for seed in 0..3 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let q: Vec<(u16, V)> =
            (1..=n as u16).map(|id| (id, V::from([(); 3].map(|_| rng.random_range(0.0..side))))).collect();
        let g = min_weight_rigid_graph_reporting(&q, all_usable, |_, _| {}).unwrap();
        assert_eq!((g.edges.len(), g.rank), (894, 894));
        assert_eq!(g.refused_by_tolerance, Some(Default::default()), "seed {seed}");
        let p = orient(&g, 1).unwrap();
        check_orientation(&g, &p, 1);
    }
}

// ---------------------------------------------------------------------------------------------------
// Ill-conditioned swarms (regressions for the property tests)

/// A swarm the property test drew with a random seed (leader uav7): its minimum-weight graph is exactly
/// rigid (full exact rank), but the smallest singular value of its unit-row rigidity matrix is 1.3e-8
/// (sigma_max 2.6, the next one 2.8e-3). The test's old dense rank (raw rows, cut at 1e-8 * sigma_max)
/// said 101 where the incremental rank said 102 = 3n - 6.
const PROPTEST_SWARM_36: [[f64; 3]; 36] = [
    [-25.636109695092372, 29.469922774364125, 17.242194781215986],
    [10.495394508404768, -23.272289484883583, -16.793326547143916],
    [-0.2918613930842169, 27.43812408088379, -13.39949158967001],
    [-14.648979250495046, 14.058055947275628, 2.5423159204300396],
    [-13.793266656799771, 23.636147871724603, -4.703172221070332],
    [26.458338790004174, 45.49901882832967, -19.06107791153206],
    [21.988490733021365, -40.633132332115245, 45.016656123860095],
    [-23.034817011240534, -47.5738797636556, 48.442045224330094],
    [48.460135126761884, 13.77697148946782, 27.41682853622759],
    [-35.57128577684042, 25.778816440846665, 27.78176308795078],
    [-14.375397076584873, 41.50176114034191, -20.872089345236095],
    [-21.4851473848947, 48.08228989337527, 43.40168265396653],
    [-33.5347065586008, -39.3877679475565, -16.671974718392633],
    [-28.297481142192492, 39.312897341662726, 47.536214471866636],
    [12.746180276589662, 6.510136438910872, 49.9237069697962],
    [-30.538486008664318, -33.579594170369305, 48.40165072478616],
    [-10.301985120972459, 24.99534732003258, 49.19195264671713],
    [-0.6002106802624471, 25.53755427701889, 7.826453945092213],
    [-24.074262805356792, -9.034445629464205, -5.258675134091285],
    [45.32196268196259, 25.574769360631645, 20.053808695843056],
    [9.379045767348806, -9.359206881512442, -10.23045239652495],
    [15.569278025280656, 44.54956259074556, -40.04505836087153],
    [-40.093288690279074, 26.079676034375048, -46.49456862996096],
    [-34.39153790352711, 38.381823534795, 13.878050732466576],
    [23.113823529322463, -7.57158207379401, 28.63584987387032],
    [-47.17374990720469, 46.14539500954346, 36.92675278345169],
    [-22.049582975446132, -36.41005505952045, -48.87178963292458],
    [32.501751775145564, -35.73360337612917, 15.34968378640828],
    [-0.47430798441966937, 35.956325926313625, -1.8646044668642057],
    [49.18186944559435, -24.530099331968533, -23.17994247399662],
    [35.180317992459145, -6.034767587097727, -19.55212356657439],
    [5.450255099017872, 29.73808464058432, -12.288406289468186],
    [-20.709526408042215, -32.12974304970929, -47.06837660576069],
    [-34.544963447380766, 8.61995179545763, -38.4177245951588],
    [-38.4521178176966, 4.408026810100044, -31.254819080827843],
    [-39.766721623630644, -16.50430250055257, 2.4133724631124167],
];

/// The property tests' distribution with a fixed generator: n in 8..40, coordinates uniform in [-50, 50).
fn proptest_like_swarm(seed: u64) -> Vec<(u16, V)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = rng.random_range(8..40u16);
    (1..=n).map(|id| (id, V::from([(); 3].map(|_| rng.random_range(-50.0..50.0))))).collect()
}

/// Swarms whose graphs are rigid but nearly flexible: each has one singular value of the unit-row
/// matrix far below the others, yet far above rounding. The incremental rank is right about them
/// (every decision of the greedy is the exact one); the test's old oracles (a 1e-8 condition cut for the
/// rank, fixed cuts of 1e-7 on the swap coefficients and 1e-8 on the span residual) were not.
#[test]
fn ill_conditioned_rigid_swarms() {
    let mut cases = vec![("proptest n 36".to_string(), uavs(&PROPTEST_SWARM_36), 7)];
    // Old failures: 1256 dense rank 59 of 60; 1756 a swap coefficient of 2.6e-7 that is exactly zero;
    // 5157 (the smallest sigma_min / sigma_max, 4.4e-10, of seeds 0..20000) all three: dense rank 110
    // of 111, a swap coefficient of 4.8e-4, a span residual of 5.7e-7.
    for seed in [1256, 1756, 5157] {
        cases.push((format!("seed {seed}"), proptest_like_swarm(seed), 1));
    }
    for (name, q, leader) in cases {
        let (g, margins) = check_swarm(&q, leader).unwrap_or_else(|e| panic!("{name}: {e}"));
        let s = singular_values(&q, &pairs(&g));
        let (top, low, next) = (s[0], s[s.len() - 1], s[s.len() - 2]);
        println!(
            "{name}: n {}, unit-row sigma max {top:.3e}, min {low:.3e}, next {next:.3e}, cut {:.3e}; {margins:?}",
            q.len(),
            rounding_threshold(&s)
        );
        // Still the hard case (a changed generator would make it an easy one) ...
        assert!(low < 1e-5 * top, "{name}: sigma_min {low} is not small");
        // ... and the gap: the near-flex is orders of magnitude above rounding, where the complete
        // graph's six trivial motions (exact zeros) come out.
        assert!(low > 1e3 * rounding_threshold(&s), "{name}: sigma_min {low} is near rounding");
        let n = q.len() as u16;
        let all: Vec<(u16, u16)> = (1..=n).flat_map(|a| (a + 1..=n).map(move |b| (a, b))).collect();
        let full = singular_values(&q, &all);
        let k = required_rank(q.len());
        println!(
            "  complete graph: sigma_max {:.3e}, sigma_{k} {:.3e}, sigma_{} {:.3e}",
            full[0],
            full[k - 1],
            k + 1,
            full[k]
        );
        assert!(full[k] < 0.1 * rounding_threshold(&full), "{name}: the trivial motions are at {:e}", full[k]);
        assert_eq!(dense_rank(&q, &all), k);
        assert_eq!(exact_greedy(&q), pairs(&g), "{name}: a decision differs from exact arithmetic");
    }
}

// ---------------------------------------------------------------------------------------------------
// Degenerate configurations

fn degenerate(points: &[[f64; 3]]) -> Degeneracy {
    match min_weight_rigid_graph(&uavs(points), all_usable) {
        Err(TopologyError::Degenerate(cause)) => cause,
        other => panic!("expected a degenerate configuration, got {other:?}"),
    }
}

#[test]
fn coplanar_five_are_reported_as_coplanar() {
    let plane = [[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [0.0, 3.0, 0.0], [5.0, 6.0, 0.0], [1.0, 7.0, 0.0]];
    assert_eq!(degenerate(&plane), Degeneracy::Coplanar);
    // A tilted plane is no different.
    let tilted: Vec<[f64; 3]> = plane.iter().map(|p| [p[0], p[1], 0.3 * p[0] - 2.0 * p[1] + 1.0]).collect();
    assert_eq!(degenerate(&tilted), Degeneracy::Coplanar);
    // Out of plane by about 3e-12 of the spread: within the tolerance, still coplanar.
    let mut almost = plane;
    almost[3][2] = 1e-11;
    assert_eq!(degenerate(&almost), Degeneracy::Coplanar);
    // A real offset makes it rigid.
    almost[3][2] = 0.5;
    assert!(min_weight_rigid_graph(&uavs(&almost), all_usable).is_ok());
    // Three coplanar UAVs are not degenerate: a triangle is rigid.
    assert_eq!(min_weight_rigid_graph(&uavs(&plane[..3]), all_usable).unwrap().edges.len(), 3);
}

#[test]
fn collinear_uavs_are_reported_as_collinear() {
    let line = |n: usize| -> Vec<[f64; 3]> {
        (0..n).map(|k| [1.0 + 2.0 * k as f64, -1.0 + 3.0 * k as f64, 0.5 * k as f64]).collect()
    };
    assert_eq!(degenerate(&line(3)), Degeneracy::Collinear);
    assert_eq!(degenerate(&line(4)), Degeneracy::Collinear);
    assert_eq!(degenerate(&line(6)), Degeneracy::Collinear);
    let err = min_weight_rigid_graph(&uavs(&line(4)), all_usable).unwrap_err();
    assert!(err.to_string().contains("collinear"), "{err}");
}

#[test]
fn coincident_uavs_are_named() {
    // Four UAVs, two at one place: only three distinct positions remain.
    let four = [[0.0, 0.0, 0.0], [1.0, 2.0, 3.0], [4.0, 0.0, 1.0], [1.0, 2.0, 3.0]];
    assert_eq!(degenerate(&four), Degeneracy::Coincident { groups: vec![vec![2, 4]] });
    let err = min_weight_rigid_graph(&uavs(&four), all_usable).unwrap_err();
    assert!(err.to_string().contains("coincident UAVs uav2, uav4"), "{err}");
    // Two UAVs at one place.
    assert_eq!(degenerate(&[[1.0, 1.0, 1.0], [1.0, 1.0, 1.0]]), Degeneracy::Coincident { groups: vec![vec![1, 2]] });
    // Five UAVs on three places: two groups.
    let five = [[0.0, 0.0, 0.0], [3.0, 1.0, 0.0], [0.0, 0.0, 0.0], [1.0, 4.0, 2.0], [3.0, 1.0, 0.0]];
    assert_eq!(degenerate(&five), Degeneracy::Coincident { groups: vec![vec![1, 3], vec![2, 5]] });
    // Collinear is the cause, not the coincidence, when three distinct places are on a line.
    let line = [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [1.0, 1.0, 1.0], [2.0, 2.0, 2.0]];
    assert_eq!(degenerate(&line), Degeneracy::Collinear);
}

#[test]
fn a_coincident_pair_among_spanning_uavs_is_still_rigid() {
    // Each of the two coincident UAVs is pinned by three non-coplanar edges, so the complete graph is
    // rigid; the zero-length edge between them carries no constraint and is never chosen.
    let mut pts =
        [[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [0.0, 3.0, 0.0], [0.0, 0.0, 5.0], [2.0, 2.0, 2.0], [0.0, 0.0, 0.0]];
    pts[5] = pts[0];
    let q = uavs(&pts);
    let g = min_weight_rigid_graph(&q, all_usable).unwrap();
    assert!(!g.contains(1, 6));
    assert_eq!(dense_rank(&q, &pairs(&g)), 12);
}

#[test]
fn bad_inputs_are_errors() {
    assert_eq!(min_weight_rigid_graph(&uavs(&[[0.0; 3]]), all_usable), Err(TopologyError::TooFewUavs(1)));
    let mut q = paper();
    q[3].0 = 2;
    assert_eq!(min_weight_rigid_graph(&q, all_usable), Err(TopologyError::DuplicateId(2)));
    let mut q = paper();
    q[2].1.y = f64::NAN;
    assert_eq!(min_weight_rigid_graph(&q, all_usable), Err(TopologyError::NonFinitePosition(3)));
}

#[test]
fn the_graph_is_invariant_under_scale_rotation_translation_and_input_order() {
    let q = paper();
    let base = min_weight_rigid_graph(&q, all_usable).unwrap();
    let rot = nalgebra::Rotation3::from_euler_angles(0.3, -1.1, 2.0);
    for scale in [1e-4, 1e-2, 1.0, 1e3, 1e6] {
        let mut moved: Vec<(u16, V)> =
            q.iter().map(|&(id, p)| (id, rot * (scale * p) + V::new(1e3 * scale, -7.0, 2.5))).collect();
        moved.reverse();
        let g = min_weight_rigid_graph(&moved, all_usable).unwrap();
        assert_eq!(edge_set(&g), edge_set(&base), "scale {scale}");
        assert!((g.total_weight / scale - base.total_weight).abs() < 1e-9 * base.total_weight, "scale {scale}");
    }
}

// ---------------------------------------------------------------------------------------------------
// Screening

#[test]
fn forbidden_edges_are_never_chosen_and_the_result_stays_rigid() {
    let q = paper();
    let g = min_weight_rigid_graph(&q, |a, b| (a, b) != (1, 2)).unwrap();
    assert!(!g.contains(1, 2));
    assert_eq!(edge_set(&g), complete_minus(5, (1, 2)));

    for seed in 0..6 {
        let q = random_uavs(12, 40 + seed, 20.0);
        let base = min_weight_rigid_graph(&q, all_usable).unwrap();
        for &(a, b, _) in base.edges.iter().take(6) {
            let g = min_weight_rigid_graph(&q, |x, y| (x, y) != (a, b)).unwrap();
            assert!(!g.contains(a, b));
            assert_eq!(g.edges.len(), 30);
            assert_eq!(dense_rank(&q, &pairs(&g)), 30);
            assert!(g.total_weight >= base.total_weight - 1e-12);
        }
        // A radio range: with a generous one only shorter links appear.
        let range = base.edges.last().unwrap().2 * 1.2;
        let g = min_weight_rigid_graph(&q, |x, y| (position(&q, x) - position(&q, y)).norm() <= range).unwrap();
        assert_eq!(edge_set(&g), edge_set(&base));
        // Without the chosen longest edge and everything longer, the greedy's last step is missing: every
        // shorter edge was already found dependent, so one degree of freedom stays free.
        let tight = base.edges.last().unwrap().2 * 0.999;
        let err = min_weight_rigid_graph(&q, |x, y| (position(&q, x) - position(&q, y)).norm() <= tight);
        assert!(matches!(err, Err(TopologyError::Flexible { rank: 29, required: 30, .. })), "{err:?}");
    }
}

#[test]
fn the_predicate_sees_every_pair_once_in_id_order() {
    let mut q = random_uavs(8, 3, 10.0);
    q.reverse();
    let mut calls = Vec::new();
    min_weight_rigid_graph(&q, |a, b| {
        calls.push((a, b));
        true
    })
    .unwrap();
    let unique: BTreeSet<(u16, u16)> = calls.iter().copied().collect();
    assert_eq!((calls.len(), unique.len()), (28, 28));
    assert!(calls.iter().all(|&(a, b)| a < b));
}

#[test]
fn screening_that_leaves_a_uav_loose_is_a_flexible_error() {
    let q = random_uavs(6, 11, 10.0);
    // uav6 may talk to uav1 and uav2 only: one degree of freedom stays free (rank 9 + 2 of 12).
    let err = min_weight_rigid_graph(&q, |a, b| b != 6 || a <= 2).unwrap_err();
    assert_eq!(err, TopologyError::Flexible { rank: 11, required: 12, under_constrained: vec![6] });
    assert!(err.to_string().contains("rank 11 of required 12") && err.to_string().contains("uav6"), "{err}");
    // A failed peer: no link to uav3 at all.
    let err = min_weight_rigid_graph(&q, |a, b| a != 3 && b != 3).unwrap_err();
    assert_eq!(err, TopologyError::Flexible { rank: 9, required: 12, under_constrained: vec![3] });
    // Every UAV keeps three links but two tetrahedra joined by a hinge bend: global flexibility.
    let two = uavs(&[
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.3, 1.0, 0.0],
        [0.4, 0.3, 1.0],
        [0.5, -1.0, 0.1],
        [0.6, -0.4, -1.0],
    ]);
    let left = [1, 2, 3, 4];
    let right = [1, 2, 5, 6];
    let err = min_weight_rigid_graph(&two, |a, b| {
        (left.contains(&a) && left.contains(&b)) || (right.contains(&a) && right.contains(&b))
    })
    .unwrap_err();
    assert_eq!(err, TopologyError::Flexible { rank: 11, required: 12, under_constrained: vec![] });
}

// ---------------------------------------------------------------------------------------------------
// Orientation

#[test]
fn two_and_three_uavs() {
    let q = uavs(&[[0.0, 0.0, 0.0], [3.0, 4.0, 0.0]]);
    let g = min_weight_rigid_graph(&q, all_usable).unwrap();
    assert_eq!(g.edges, vec![(1, 2, 5.0)]);
    let p = orient(&g, 2).unwrap();
    check_orientation(&g, &p, 2);
    assert_eq!(p.out_neighbours[&1], vec![2]);

    let q = uavs(&[[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
    let g = min_weight_rigid_graph(&q, all_usable).unwrap();
    let p = orient(&g, 1).unwrap();
    check_orientation(&g, &p, 1);
    // uav3 is nearer the leader than uav2: it is the first follower.
    assert_eq!((p.first_follower, p.second_follower), (Some(3), Some(2)));
    assert_eq!(p.out_neighbours[&2], vec![1, 3]);
}

/// A convex triangulated polyhedron is minimally rigid (Cauchy, Dehn) and has no vertex of degree 3:
/// no vertex-addition order exists, so the orientation has cycles and comes from the flow.
fn check_polyhedron(points: &[[f64; 3]], edges: usize, degree: usize) {
    let q = uavs(points);
    let g = min_weight_rigid_graph(&q, all_usable).unwrap();
    assert_eq!(g.edges.len(), edges);
    assert_eq!(dense_rank(&q, &pairs(&g)), edges);
    assert!(g.vertices.iter().all(|&v| g.degree(v) == degree));
    for leader in [1, points.len() as u16] {
        let p = orient(&g, leader).unwrap();
        check_orientation(&g, &p, leader);
        assert!(!p.acyclic && has_cycle(&p));
    }
}

#[test]
fn octahedron_and_icosahedron_need_the_flow_and_have_cycles() {
    let octa =
        [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]];
    check_polyhedron(&octa, 12, 4);
    let phi = (1.0 + 5f64.sqrt()) / 2.0;
    let mut ico = Vec::new();
    for s in [1.0, -1.0] {
        for t in [phi, -phi] {
            ico.push([0.0, s, t]);
            ico.push([s, t, 0.0]);
            ico.push([t, 0.0, s]);
        }
    }
    check_polyhedron(&ico, 30, 5);
}

#[test]
fn hakimi_orientation_is_exact() {
    // K4 with capacities 0, 1, 2, 3 has a unique orientation; with 0, 1, 2, 2 none.
    let k4 = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];
    let tails = hakimi_orientation(4, &k4, &[0, 1, 2, 3]).unwrap();
    assert_eq!(tails, vec![1, 2, 3, 2, 3, 3]);
    assert_eq!(hakimi_orientation(4, &k4, &[0, 1, 2, 2]), Err(5));
    // A rigid graph oriented with uav-indices as capacities matches Hakimi's counting bound.
    let q = random_uavs(15, 2, 10.0);
    let g = min_weight_rigid_graph(&q, all_usable).unwrap();
    let e: Vec<(usize, usize)> = g.edges.iter().map(|&(a, b, _)| (a as usize - 1, b as usize - 1)).collect();
    let mut cap = vec![3; 15];
    cap[4] = 0;
    cap[9] = 1;
    cap[13] = 2;
    let tails = hakimi_orientation(15, &e, &cap).unwrap();
    let mut out = vec![0; 15];
    for (t, &(i, j)) in tails.iter().zip(&e) {
        assert!(*t == i || *t == j);
        out[*t] += 1;
    }
    assert_eq!(out, cap);
    cap[0] = 2;
    assert!(matches!(hakimi_orientation(15, &e, &cap), Err(p) if p < e.len()));
    // A graph with too many edges cannot be oriented by `orient` either.
    let k5 = RigidGraph {
        vertices: vec![1, 2, 3, 4, 5],
        edges: (1..=5u16).flat_map(|a| (a + 1..=5).map(move |b| (a, b, 1.0))).collect(),
        rank: 9,
        total_weight: 10.0,
        refused_by_tolerance: None,
    };
    assert!(matches!(orient(&k5, 1), Err(TopologyError::NoOrientation { oriented: 9, edges: 10 })));
}

// ---------------------------------------------------------------------------------------------------
// Property tests on larger random swarms

/// For every non-chosen edge e, its unit row's coordinates c in the chosen unit rows (the fundamental
/// circuit of e). Replacing chosen f by e keeps full rank iff c_f != 0, so optimality is: c_f = 0
/// whenever w(e) < w(f). A few such swaps are also checked directly, by the dense and the exact rank.
///
/// "Zero" is judged the way the crate judges a row, on the distance of e's unit row from the span of the
/// rows that would remain: that distance is `|c_f| * d_f`, where `d_f` is the distance of f's unit row
/// from the other chosen rows. It counts as zero when it is at most `max(ANGLE_TOLERANCE,
/// ROUNDING_FACTOR * EPSILON * (1 + sum_k |c_k|))`, the crate's criterion for a unit row combined from
/// unit rows with coefficients c (whose rounding error is about `EPSILON * (1 + sum_k |c_k|)`). The
/// greedy guarantees the bound: when it refused e, e was within it of the span of the lighter accepted
/// rows, which all stay. A fixed cut on c_f (this test used 1e-7, and 1e-8 on the span residual) fails
/// on ill-conditioned graphs: with a near-flex the coefficients reach 3e8, and a c_f that is exactly
/// zero (the swapped graph's exact rank is short by one) came out at up to 5e-4.
///
/// With B = QR (Householder; the chosen unit rows are the columns of B), c = R^-1 Q^T r and
/// `d_f = 1 / |row f of R^-1|` (row f of the pseudo-inverse R^-1 Q^T has the same norm).
fn check_no_lighter_swap(q: &[(u16, V)], g: &RigidGraph) -> Result<SwapMargins, TestCaseError> {
    let n = q.len() as u16;
    let chosen = pairs(g);
    let others: Vec<(u16, u16)> =
        (1..=n).flat_map(|a| (a + 1..=n).map(move |b| (a, b))).filter(|&(a, b)| !g.contains(a, b)).collect();
    let len = |(a, b): (u16, u16)| (position(q, a) - position(q, b)).norm();
    let m = chosen.len();
    let bt = dense_matrix(q, &chosen, true).transpose();
    let rt = dense_matrix(q, &others, true).transpose();
    let qr = bt.clone().qr();
    let (qm, r) = (qr.q(), qr.r());
    let r_inv =
        r.solve_upper_triangular(&DMatrix::identity(m, m)).ok_or_else(|| TestCaseError::fail("R is singular"))?;
    let d: Vec<f64> = (0..m).map(|f| 1.0 / r_inv.row(f).norm()).collect();
    // Back substitution, not R^-1 times: that is backward stable, an explicit inverse is not.
    let c = r.solve_upper_triangular(&(qm.transpose() * &rt)).ok_or_else(|| TestCaseError::fail("R is singular"))?;
    let residuals = &bt * &c - &rt;
    let mut margins = SwapMargins::default();
    let mut direct = 0;
    for (col, &e) in others.iter().enumerate() {
        let weight = 1.0 + c.column(col).abs().sum();
        let zero = ANGLE_TOLERANCE.max(ROUNDING_FACTOR * f64::EPSILON * weight);
        let residual = residuals.column(col).norm();
        prop_assert!(residual <= zero, "non-chosen {:?} is outside the chosen span: {} > {}", e, residual, zero);
        margins.residual = margins.residual.max(residual / zero);
        for (row, &f) in chosen.iter().enumerate() {
            if len(e) < len(f) {
                let distance = c[(row, col)].abs() * d[row];
                prop_assert!(
                    distance <= zero,
                    "swapping {:?} for lighter {:?} stays rigid: distance {} > {} (c_f {})",
                    f,
                    e,
                    distance,
                    zero,
                    c[(row, col)]
                );
                margins.swap = margins.swap.max(distance / zero);
                if direct < 4 {
                    direct += 1;
                    let swapped: Vec<(u16, u16)> = chosen.iter().map(|&x| if x == f { e } else { x }).collect();
                    prop_assert!(dense_rank(q, &swapped) < chosen.len());
                    prop_assert!(exact_rank(q, &swapped) < chosen.len());
                }
            }
        }
    }
    margins.max_coefficient = c.abs().max();
    Ok(margins)
}

/// How close `check_no_lighter_swap` came to its bounds (1 = at the bound).
#[derive(Debug, Default)]
struct SwapMargins {
    residual: f64,
    swap: f64,
    max_coefficient: f64,
}

/// Every property of the minimum-weight graph of one swarm; returns the graph and the swap margins.
fn check_swarm(q: &[(u16, V)], leader: u16) -> Result<(RigidGraph, SwapMargins), TestCaseError> {
    let n = q.len();
    let g = min_weight_rigid_graph(q, all_usable).unwrap();
    prop_assert_eq!(g.edges.len(), 3 * n - 6);
    prop_assert_eq!(g.rank, 3 * n - 6);
    // No dependent row accepted: exactly (no tolerance), and by the singular values at the rounding level.
    prop_assert_eq!(exact_rank(q, &pairs(&g)), 3 * n - 6);
    prop_assert_eq!(dense_rank(q, &pairs(&g)), 3 * n - 6);
    // No row accepted at an angle below the tolerance (half of it: the two computations round differently).
    let angle = acceptance_angles(q, &pairs(&g)).into_iter().fold(f64::INFINITY, f64::min);
    prop_assert!(angle > 0.5 * ANGLE_TOLERANCE, "a row was accepted at sine {}", angle);
    // Generic positions: every refused row is exactly dependent, none refused by the tolerance.
    let counted = min_weight_rigid_graph_reporting(q, all_usable, |_, _| {}).unwrap();
    prop_assert_eq!(counted.refused_by_tolerance, Some(Default::default()));
    prop_assert_eq!(&counted.edges, &g.edges);
    prop_assert_eq!(g.refused_by_tolerance, None);
    let sum: f64 = g.edges.iter().map(|e| e.2).sum();
    prop_assert!((sum - g.total_weight).abs() < 1e-9 * sum);
    let p = orient(&g, leader).unwrap();
    check_orientation(&g, &p, leader);
    let margins = check_no_lighter_swap(q, &g)?;
    // The input order does not matter.
    let mut shuffled = q.to_vec();
    shuffled.rotate_left(n / 3);
    prop_assert_eq!(&min_weight_rigid_graph(&shuffled, all_usable).unwrap(), &g);
    Ok((g, margins))
}

fn swarm() -> impl Strategy<Value = (Vec<(u16, V)>, u16)> {
    (8usize..40).prop_flat_map(|n| {
        (prop::collection::vec((-50.0..50.0f64, -50.0..50.0f64, -50.0..50.0f64), n), 1..=n as u16).prop_map(|(p, l)| {
            (p.into_iter().enumerate().map(|(k, (x, y, z))| (k as u16 + 1, V::new(x, y, z))).collect(), l)
        })
    })
}

/// 24 cases from a fixed seed, so that CI runs the same swarms every time; `PROPTEST_CASES` and
/// `PROPTEST_RNG_SEED` override both, to explore (for example `PROPTEST_CASES=2000 PROPTEST_RNG_SEED=7`).
/// The rare ill-conditioned swarms on which the old oracles failed are kept as fixed regression cases
/// (`ill_conditioned_rigid_swarms`) rather than left to a random seed to find: 24 random cases meet one
/// with a chance of about 3 %, which would make CI red at random if an oracle regressed.
fn swarm_config() -> ProptestConfig {
    let env = ProptestConfig::default();
    let set = |name: &str| std::env::var_os(name).is_some();
    ProptestConfig {
        cases: if set("PROPTEST_CASES") { env.cases } else { 24 },
        rng_seed: if set("PROPTEST_RNG_SEED") { env.rng_seed } else { proptest::test_runner::RngSeed::Fixed(20261216) },
        ..env
    }
}

proptest! {
    #![proptest_config(swarm_config())]

    #[test]
    fn random_swarms_get_a_minimal_rigid_persistent_graph((q, leader) in swarm()) {
        check_swarm(&q, leader)?;
    }

    #[test]
    fn screened_edges_are_avoided_on_random_swarms((q, leader) in swarm(), drop in 0usize..1000) {
        let base = min_weight_rigid_graph(&q, all_usable).unwrap();
        let (a, b, _) = base.edges[drop % base.edges.len()];
        let g = min_weight_rigid_graph(&q, |x, y| (x, y) != (a, b)).unwrap();
        prop_assert!(!g.contains(a, b));
        prop_assert_eq!(exact_rank(&q, &pairs(&g)), 3 * q.len() - 6);
        prop_assert_eq!(dense_rank(&q, &pairs(&g)), 3 * q.len() - 6);
        prop_assert!(g.total_weight >= base.total_weight - 1e-9);
        let p = orient(&g, leader).unwrap();
        check_orientation(&g, &p, leader);
    }
}

#[test]
fn the_graph_is_the_same_at_every_scale_within_the_limits_and_refused_beyond_them() {
    let base = random_uavs(12, 3, 10.0);
    let reference = pairs(&min_weight_rigid_graph(&base, all_usable).unwrap());
    let scaled = |k: i32| -> Vec<(u16, V)> { base.iter().map(|&(id, q)| (id, q * 2f64.powi(k))).collect() };
    // Powers of two scale exactly: a scale-free algorithm must choose the same edges. 2^160 puts
    // the coordinates near 1.5e49 m (squares near 2e98), 2^-160 near 7e-48 m (squares near 5e-95).
    for k in [-160, -100, -40, 40, 100, 160] {
        let g = min_weight_rigid_graph(&scaled(k), all_usable).unwrap_or_else(|e| panic!("scale 2^{k}: {e}"));
        assert_eq!(pairs(&g), reference, "scale 2^{k}");
    }
    // Beyond the limits the error says what is wrong, not "coincident".
    for k in [180, -180, 600, -600] {
        let err = min_weight_rigid_graph(&scaled(k), all_usable).unwrap_err();
        assert!(matches!(err, TopologyError::OutOfScale { .. }), "scale 2^{k}: {err}");
        let text = err.to_string();
        assert!(text.contains("too large or too small to compare"), "{text}");
        assert!(!text.contains("coincident"), "{text}");
    }
}

// ---------------------------------------------------------------------------------------------------
// Rows refused by the tolerance (see "Refused by the tolerance" in `topology::rigidity`)

/// The greedy replayed with the oracles: for each candidate edge it tested and refused (all edges
/// usable, sorted by length then ids, up to the last accepted edge), whether the row is exactly
/// independent of the rows `g` had accepted before it, and the sine of its angle to them by a dense QR.
fn refused_candidates(q: &[(u16, V)], g: &RigidGraph) -> Vec<(u16, u16, bool, f64)> {
    let mut q = q.to_vec();
    q.sort_by_key(|u| u.0);
    let n = q.len();
    let mut candidates: Vec<(f64, usize, usize)> =
        (0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j))).map(|(i, j)| ((q[i].1 - q[j].1).norm(), i, j)).collect();
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut exact = ExactRank::new(&q.iter().map(|u| u.1).collect::<Vec<_>>());
    let mut accepted: Vec<(u16, u16)> = Vec::new();
    let mut refused = Vec::new();
    for (_, i, j) in candidates {
        if accepted.len() == g.edges.len() {
            break;
        }
        let e = (q[i].0, q[j].0);
        if g.edges.get(accepted.len()).is_some_and(|c| (c.0, c.1) == e) {
            assert!(exact.insert(i, j), "an accepted row is exactly dependent");
            accepted.push(e);
            continue;
        }
        let independent = exact.clone().insert(i, j);
        let mut rows = accepted.clone();
        rows.push(e);
        let sine = acceptance_angles(&q, &rows)[accepted.len()];
        refused.push((e.0, e.1, independent, sine));
    }
    refused
}

/// `n` UAVs uniform in [-50, 50]^2 and within `delta * 50` m of the plane z = 0.
fn near_planar_uavs(n: u16, seed: u64, delta: f64) -> Vec<(u16, V)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut at = || rng.random_range(-50.0..50.0);
    (1..=n).map(|id| (id, V::new(at(), at(), delta * at()))).collect()
}

/// On swarms within a few 1e-9 of a plane the tolerance refuses rows that exact arithmetic would take:
/// the graph counts exactly those, with the smallest sine among them (computed here by a dense QR),
/// and comes out heavier than the exact greedy's. Nearer 1e-8 the same swarms have no such row.
#[test]
fn near_planar_swarms_count_the_rows_the_tolerance_refused() {
    for (seed, delta, expect_some) in [(4u64, 3e-9, true), (5, 2e-9, true), (3, 1e-8, false), (2, 3e-8, false)] {
        let q = near_planar_uavs(16, seed, delta);
        let mut ranks = Vec::new();
        let g = min_weight_rigid_graph_reporting(&q, all_usable, |rank, of| ranks.push((rank, of))).unwrap();
        assert_eq!(pairs(&g), pairs(&min_weight_rigid_graph(&q, all_usable).unwrap()), "seed {seed}");
        assert_eq!(ranks, (1..=g.rank).map(|r| (r, g.rank)).collect::<Vec<_>>(), "seed {seed}: progress");
        let counted = g.refused_by_tolerance.expect("counted");
        let refused = refused_candidates(&q, &g);
        // A refused row that is exactly independent is one the tolerance refused; the others are
        // exactly dependent and come out at rounding.
        let by_tolerance: Vec<f64> = refused.iter().filter(|r| r.2).map(|r| r.3).collect();
        let dependent = refused.iter().filter(|r| !r.2).map(|r| r.3).fold(0.0, f64::max);
        println!(
            "seed {seed}, delta {delta:e}: {:?}; {} refused, exactly dependent up to sine {dependent:e}",
            g.refused_by_tolerance,
            refused.len()
        );
        assert_eq!(by_tolerance.is_empty(), !expect_some, "seed {seed}: the swarm is not the case it should be");
        assert!(dependent < 1e-12, "seed {seed}: an exactly dependent row at sine {dependent:e}");
        assert_eq!(counted.count, by_tolerance.len(), "seed {seed}");
        let smallest = by_tolerance.iter().copied().reduce(f64::min);
        match (counted.smallest_sine, smallest) {
            (Some(s), Some(m)) => {
                // Two computations of a sine near 3e-11 agree to about 1e-6 of it (rounding in the accepted rows).
                assert!((s - m).abs() <= 1e-4 * m, "seed {seed}: smallest sine {s:e}, dense QR {m:e}");
                assert!(s <= ANGLE_TOLERANCE, "seed {seed}: a row refused at sine {s:e}");
            }
            (None, None) => {}
            other => panic!("seed {seed}: {other:?}"),
        }
        let exact = exact_greedy(&q);
        let weight = |edges: &[(u16, u16)]| -> f64 {
            edges.iter().map(|&(a, b)| (position(&q, a) - position(&q, b)).norm()).sum()
        };
        if expect_some {
            assert!(g.total_weight > weight(&exact), "seed {seed}: no heavier than exact arithmetic's");
        } else {
            assert_eq!(pairs(&g), exact, "seed {seed}");
        }
    }
}

// ---------------------------------------------------------------------------------------------------
// Large swarms: near candidates and the exact sparse rank (large_swarm.rs, sparse_rank.rs)

fn large(q: &[(u16, V)], usable: impl FnMut(u16, u16) -> bool) -> Result<LargeSwarmGraph, TopologyError> {
    min_weight_rigid_graph_large(q, None, usable, |_, _| {})
}

/// The sparse rank's decisions against the dense exact oracle (another elimination, dense, in id
/// order) and the SVD, on random edge sets of random swarms, including repeated and dependent edges.
#[test]
fn sparse_rank_agrees_with_the_exact_oracle_on_random_edge_sets() {
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    for seed in 0..40 {
        let n = 4 + seed as usize % 20;
        let q = random_uavs(n, 500 + seed, 30.0);
        let p: Vec<V> = q.iter().map(|u| u.1).collect();
        let (mut sparse, mut exact) = (SparseRank::new(&p), ExactRank::new(&p));
        let mut accepted = Vec::new();
        for _ in 0..4 * n {
            let i = rng.random_range(0..n);
            let j = (i + rng.random_range(1..n)) % n;
            let row = RigidityRow::new(i, j, &p[i], &p[j]);
            let tested = sparse.test(&row);
            let inserted = sparse.insert(&row);
            assert_eq!(tested, inserted);
            assert_eq!(inserted, exact.insert(i, j), "seed {seed}: edge ({i}, {j})");
            if inserted {
                accepted.push((q[i].0, q[j].0));
            }
            assert_eq!(sparse.rank(), exact.rank());
        }
        assert_eq!(dense_rank(&q, &accepted), sparse.rank(), "seed {seed}");
    }
}

/// The large-swarm graph is today's (the dense greedy over every pair) and is certified, on random
/// swarms from 5 to 300 UAVs, on the proptest-like swarms, and on the paper's positions.
#[test]
fn large_swarm_graph_is_todays_dense_graph_on_random_swarms() {
    let mut swarms: Vec<Vec<(u16, V)>> = vec![paper()];
    swarms.extend((0..30).map(|s| random_uavs(5 + s as usize, 900 + s, 40.0)));
    swarms.extend((0..8).map(proptest_like_swarm));
    swarms.extend((0..3).map(|s| random_uavs(150, 950 + s, 5.0 * 150f64.cbrt())));
    swarms.extend((0..2).map(|s| random_uavs(300, 960 + s, 5.0 * 300f64.cbrt())));
    for (k, q) in swarms.iter().enumerate() {
        let dense = min_weight_rigid_graph(q, all_usable).unwrap();
        let g = large(q, all_usable).unwrap();
        assert_eq!(g.graph.edges, dense.edges, "swarm {k} ({} UAVs)", q.len());
        assert_eq!(g.graph.rank, dense.rank);
        assert!(g.certified, "swarm {k}");
        assert!(g.candidates <= q.len() * (q.len() - 1) / 2);
    }
    // The exact greedy agrees too, on the smaller ones.
    for q in &swarms[..20] {
        assert_eq!(pairs(&large(q, all_usable).unwrap().graph), exact_greedy(q));
    }
}

/// Near candidates are fewer than all pairs; a far outlier makes round 1's longest edge exceed its
/// radius (not certified), and round 2 (every pair within that edge) certifies the same graph as the
/// dense greedy. The predicate sees candidate pairs only, once each per round, in id order.
#[test]
fn an_outlier_needs_the_second_round_and_gets_todays_graph() {
    let mut q = random_uavs(200, 31, 30.0);
    q.push((201, V::new(400.0, 15.0, 15.0)));
    let dense = min_weight_rigid_graph(&q, all_usable).unwrap();
    let mut calls = Vec::new();
    let g = large(&q, |a, b| {
        calls.push((a, b));
        true
    })
    .unwrap();
    assert_eq!(g.graph.edges, dense.edges);
    assert!(g.certified);
    let longest = g.graph.edges.iter().map(|e| e.2).fold(0.0, f64::max);
    assert_eq!(g.rule.radius_m, longest, "round 2's radius is round 1's longest edge");
    assert!(g.candidates < 201 * 200 / 2);
    assert!(calls.iter().all(|&(a, b)| a < b));
    assert!(calls.len() < 201 * 200, "candidates only: {}", calls.len());
}

/// A screening predicate the dense greedy also gets: the same graph, where certified.
#[test]
fn screened_edges_give_todays_graph_on_large_swarms() {
    for seed in 0..4 {
        let q = random_uavs(120, 70 + seed, 25.0);
        let drop = |a: u16, b: u16| !(a as u32 * 7919 + b as u32 * 104_729 + seed as u32).is_multiple_of(5);
        let dense = min_weight_rigid_graph(&q, drop).unwrap();
        let g = large(&q, drop).unwrap();
        assert!(g.certified);
        assert_eq!(g.graph.edges, dense.edges, "seed {seed}");
    }
    // A radio range: candidates never exceed it, and every pair within it was a candidate.
    let q = random_uavs(150, 5, 27.0);
    let range = 9.0;
    let within = |a: u16, b: u16| (position(&q, a) - position(&q, b)).norm() <= range;
    let dense = min_weight_rigid_graph(&q, within).unwrap();
    let g = min_weight_rigid_graph_large(&q, Some(range), all_usable, |_, _| {}).unwrap();
    assert_eq!(g.graph.edges, dense.edges);
    assert!(g.certified && g.graph.edges.iter().all(|e| e.2 <= range));
}

/// Two clusters far apart: every UAV's 12 nearest and the median radius stay inside its cluster, so
/// round 1 is flexible; the grown candidates bridge the gap and give today's graph.
#[test]
fn flexible_near_candidates_fall_back_to_more_neighbours() {
    let mut q = random_uavs(20, 1, 5.0);
    q.extend(random_uavs(20, 2, 5.0).into_iter().map(|(id, p)| (id + 20, p + V::new(100.0, 0.0, 0.0))));
    let dense = min_weight_rigid_graph(&q, all_usable).unwrap();
    let g = large(&q, all_usable).unwrap();
    assert!(g.rule.nearest > 12, "{:?}", g.rule);
    assert_eq!(g.graph.edges, dense.edges);
    assert!(g.certified);
}

/// The errors of the fallback over every pair are the dense greedy's.
#[test]
fn large_swarm_errors_are_todays() {
    let q = random_uavs(6, 11, 10.0);
    let loose = |a: u16, b: u16| b != 6 || a <= 2;
    assert_eq!(large(&q, loose).unwrap_err(), min_weight_rigid_graph(&q, loose).unwrap_err());
    let flat = uavs(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0], [2.0, 0.5, 0.0]]);
    assert_eq!(large(&flat, all_usable).unwrap_err(), TopologyError::Degenerate(Degeneracy::Coplanar));
    let q = random_uavs(150, 12, 26.0);
    let no_uav3 = |a: u16, b: u16| a != 3 && b != 3;
    assert_eq!(large(&q, no_uav3).unwrap_err(), min_weight_rigid_graph(&q, no_uav3).unwrap_err());
}
