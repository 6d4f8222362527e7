//! The minimum-weight minimally rigid graph (Lemma 3, Algorithm 1 as corrected in ERRATA).
//!
//! Every candidate edge is weighted by its length. The rows of the rigidity matrix form a linear
//! matroid, so the greedy rule is optimal: sort the edges by (length, i, j), accept an edge iff its row
//! raises the rank of the rows accepted so far ([`IncrementalRank`]), stop at [`required_rank`]`(n)`.
//! The result has exactly that many edges (Lemma 2) and the least total length of all minimally rigid
//! graphs on the usable edges. Rigid means full numerical rank under the tolerance documented in
//! [`super::rigidity`]; a rigid graph can still be nearly flexible (one tiny singular value, see "Rank is
//! not conditioning" there), which the weight does not see.
//!
//! Before building, the complete graph's rank is checked in closed form: the complete framework on n
//! vertices is infinitesimally rigid in 3D iff its points affinely span min(n - 1, 3) dimensions
//! (Asimow and Roth; coincident points do not change the affine hull, and each vertex of a complete
//! framework whose points span 3D is pinned by three non-coplanar edges). If they do not, the error names
//! the cause. If the geometry passes but the greedy still cannot reach full rank, the remaining
//! (screened-out) edges are fed to the same basis to find the complete graph's numerical rank, which
//! tells a degenerate configuration from a screening that leaves the framework flexible.

use super::error::{Degeneracy, TopologyError};
use super::rigidity::{IncrementalRank, Insertion, RigidityRow, required_rank};
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use std::cmp::Ordering;

/// Relative tolerance of the geometric degeneracy tests: UAVs closer than `GEOMETRY_TOLERANCE * spread`
/// coincide, and all lie on a line (plane) when none is farther than that from the principal axis
/// (plane). `spread` is the largest distance of a UAV from the centroid, so the test is scale-invariant
/// like [`super::rigidity::RANK_TOLERANCE`], which has the same value.
pub const GEOMETRY_TOLERANCE: f64 = 1e-9;

/// The largest coordinate magnitude the topology accepts, m. Squared lengths and the products of
/// the rank elimination then stay far inside f64's normal range (1e-308..1e308), so every test
/// above compares what it means to; past it a square could overflow and two UAVs look coincident.
pub const MAX_COORDINATE_M: f64 = 1e50;

/// The smallest non-zero spread it accepts, m (the largest coordinate difference of a UAV from the
/// centroid): the mirror of [`MAX_COORDINATE_M`] against underflow.
pub const MIN_SPREAD_M: f64 = 1e-50;

/// A minimum-weight minimally rigid graph on the callers' UAV ids.
#[derive(Debug, Clone, PartialEq)]
pub struct RigidGraph {
    /// The UAV ids, ascending.
    pub vertices: Vec<u16>,
    /// `(lower id, higher id, length in m)`, in the order the greedy accepted them (non-decreasing length).
    pub edges: Vec<(u16, u16, f64)>,
    /// Rank of the rigidity matrix of `edges`: always [`required_rank`]`(vertices.len())`.
    pub rank: usize,
    /// Sum of the edge lengths, m.
    pub total_weight: f64,
    /// The candidate edges the greedy tested and the angle tolerance refused (see "Refused by the
    /// tolerance" in [`super::rigidity`]); counted by [`min_weight_rigid_graph_reporting`] only
    /// (`None` otherwise: the count costs a triangular solve per refused edge).
    pub refused_by_tolerance: Option<ToleranceRefusals>,
}

/// How many candidate edges the rank tolerance refused although rounding does not explain their
/// dependence, and the smallest sine among them.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ToleranceRefusals {
    pub count: usize,
    /// The smallest sine of the angle between such an edge's row and the rows accepted before it;
    /// `None` when `count` is 0.
    pub smallest_sine: Option<f64>,
}

impl ToleranceRefusals {
    fn add(&mut self, sine: f64) {
        self.count += 1;
        self.smallest_sine = Some(self.smallest_sine.map_or(sine, |s| s.min(sine)));
    }
}

impl RigidGraph {
    /// Whether the undirected edge between `a` and `b` was chosen.
    pub fn contains(&self, a: u16, b: u16) -> bool {
        let (a, b) = (a.min(b), a.max(b));
        self.edges.iter().any(|&(i, j, _)| i == a && j == b)
    }

    /// Number of chosen edges at `id`.
    pub fn degree(&self, id: u16) -> usize {
        self.edges.iter().filter(|&&(i, j, _)| i == id || j == id).count()
    }
}

/// The vertices sorted by id, refused when fewer than two or degenerate: what every rigid-graph
/// computation starts from.
pub(crate) fn graphable_vertices(positions: &[(u16, Vector3<f64>)]) -> Result<Vec<(u16, Vector3<f64>)>, TopologyError> {
    let verts = sorted_vertices(positions)?;
    if verts.len() < 2 {
        return Err(TopologyError::TooFewUavs(verts.len()));
    }
    if let Some(cause) = degeneracy(&verts) {
        return Err(TopologyError::Degenerate(cause));
    }
    Ok(verts)
}

/// Sorted by id, checked for duplicates and non-finite positions.
pub(crate) fn sorted_vertices(positions: &[(u16, Vector3<f64>)]) -> Result<Vec<(u16, Vector3<f64>)>, TopologyError> {
    let mut v = positions.to_vec();
    v.sort_by_key(|&(id, _)| id);
    for w in v.windows(2) {
        if w[0].0 == w[1].0 {
            return Err(TopologyError::DuplicateId(w[0].0));
        }
    }
    if let Some(&(id, _)) = v.iter().find(|(_, q)| !q.iter().all(|x| x.is_finite())) {
        return Err(TopologyError::NonFinitePosition(id));
    }
    if let Some(&(id, q)) = v.iter().find(|(_, q)| q.amax() > MAX_COORDINATE_M) {
        return Err(TopologyError::OutOfScale { what: format!("uav{id} has a coordinate of {:e} m", q.amax()) });
    }
    if !v.is_empty() {
        let centroid = v.iter().map(|(_, q)| q).sum::<Vector3<f64>>() / v.len() as f64;
        // The largest coordinate difference, not the norm: a norm's squares underflow first.
        let spread = v.iter().map(|(_, q)| (q - centroid).amax()).fold(0.0, f64::max);
        if spread > 0.0 && spread < MIN_SPREAD_M {
            return Err(TopologyError::OutOfScale { what: format!("the UAVs span only {spread:e} m") });
        }
    }
    Ok(v)
}

/// Why the complete graph on these UAVs cannot be rigid, by geometry alone (see the module
/// documentation), or `None` when it is. Positions must be finite.
pub fn degeneracy(positions: &[(u16, Vector3<f64>)]) -> Option<Degeneracy> {
    let n = positions.len();
    if n < 2 {
        return None;
    }
    let centroid = positions.iter().map(|(_, q)| q).sum::<Vector3<f64>>() / n as f64;
    let spread = positions.iter().map(|(_, q)| (q - centroid).norm()).fold(0.0, f64::max);
    let mut ids: Vec<u16> = positions.iter().map(|&(id, _)| id).collect();
    ids.sort_unstable();
    if spread == 0.0 {
        return Some(Degeneracy::Coincident { groups: vec![ids] });
    }
    let tol = GEOMETRY_TOLERANCE * spread;

    // Distinct positions: union-find over pairs closer than the tolerance.
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    // Pairs within `tol` are in neighbouring cells of side 2 tol (even after rounding the division).
    let cell = |q: &Vector3<f64>| ((q - centroid) / (2.0 * tol)).map(|x| x.floor() as i64);
    let mut cells: std::collections::HashMap<Vector3<i64>, Vec<usize>> = Default::default();
    for (i, (_, q)) in positions.iter().enumerate() {
        cells.entry(cell(q)).or_default().push(i);
    }
    for (i, (_, q)) in positions.iter().enumerate() {
        let c = cell(q);
        for d in (0..27).map(|k| Vector3::new(k % 3 - 1, k / 3 % 3 - 1, k / 9 - 1)) {
            // Wrapping: a saturated cell (a spread too small for the division) only adds pairs to test.
            let near = c.zip_map(&d, i64::wrapping_add);
            for &j in cells.get(&near).map_or(&[][..], |v| &v[..]) {
                if j > i && (q - positions[j].1).norm() <= tol {
                    let (a, b) = (root(&mut parent, i), root(&mut parent, j));
                    parent[a.max(b)] = a.min(b);
                }
            }
        }
    }
    let mut groups: std::collections::BTreeMap<usize, Vec<u16>> = Default::default();
    for (i, &(id, _)) in positions.iter().enumerate() {
        let r = root(&mut parent, i);
        groups.entry(r).or_default().push(id);
    }
    let distinct = groups.len();

    // Affine dimension from the principal axes of the scatter, confirmed by the largest deviation.
    let mut scatter = Matrix3::zeros();
    for (_, q) in positions {
        let d = q - centroid;
        scatter += d * d.transpose();
    }
    let eig = SymmetricEigen::new(scatter);
    let mut axes: Vec<(f64, Vector3<f64>)> =
        (0..3).map(|k| (eig.eigenvalues[k], eig.eigenvectors.column(k).into_owned())).collect();
    axes.sort_by(|a, b| b.0.total_cmp(&a.0));
    let (line, normal) = (axes[0].1, axes[2].1);
    let off_line = positions
        .iter()
        .map(|(_, q)| {
            let d = q - centroid;
            (d - line * d.dot(&line)).norm()
        })
        .fold(0.0, f64::max);
    let off_plane = positions.iter().map(|(_, q)| (q - centroid).dot(&normal).abs()).fold(0.0, f64::max);
    let dim = if off_line <= tol {
        1
    } else if off_plane <= tol {
        2
    } else {
        3
    };
    let needed = (n - 1).min(3);
    if dim >= needed {
        return None;
    }
    if distinct <= dim + 1 {
        // The distinct positions are in general position; there are just too few of them.
        let mut groups: Vec<Vec<u16>> = groups.into_values().filter(|g| g.len() > 1).collect();
        for g in &mut groups {
            g.sort_unstable();
        }
        groups.sort();
        Some(Degeneracy::Coincident { groups })
    } else if dim <= 1 {
        Some(Degeneracy::Collinear)
    } else {
        Some(Degeneracy::Coplanar)
    }
}

/// The minimum-weight minimally rigid graph over the edges `usable(a, b)` accepts.
///
/// `positions` are `(UAV id, position in m)`, in any order, ids unique. `usable(a, b)` is called once
/// for every pair, with `a < b`, before the greedy starts; it screens the environment (line of sight,
/// radio range, failed links or peers). Ties in length are broken by the ids `(a, b)`, so the result
/// does not depend on the order of `positions`.
///
/// Errors: [`TopologyError::Degenerate`] when even the complete graph is flexible (no graph is
/// returned then), [`TopologyError::Flexible`] when the usable edges cannot reach full rank.
pub fn min_weight_rigid_graph(
    positions: &[(u16, Vector3<f64>)],
    usable: impl FnMut(u16, u16) -> bool,
) -> Result<RigidGraph, TopologyError> {
    greedy(positions, usable, false, |_, _| {})
}

/// [`min_weight_rigid_graph`] (the same graph) that also counts the candidate edges the rank
/// tolerance refused, and calls `progress(rank, required)` after each accepted edge: the rank
/// reached and the rank of a rigid graph (a command shows it for large swarms).
pub fn min_weight_rigid_graph_reporting(
    positions: &[(u16, Vector3<f64>)],
    usable: impl FnMut(u16, u16) -> bool,
    progress: impl FnMut(usize, usize),
) -> Result<RigidGraph, TopologyError> {
    greedy(positions, usable, true, progress)
}

fn greedy(
    positions: &[(u16, Vector3<f64>)],
    mut usable: impl FnMut(u16, u16) -> bool,
    count_refusals: bool,
    mut progress: impl FnMut(usize, usize),
) -> Result<RigidGraph, TopologyError> {
    let verts = graphable_vertices(positions)?;
    let n = verts.len();
    let required = required_rank(n);

    struct Candidate {
        i: usize,
        j: usize,
        w: f64,
    }
    let mut allowed = Vec::new();
    let mut screened = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            let c = Candidate { i, j, w: (verts[i].1 - verts[j].1).norm() };
            if usable(verts[i].0, verts[j].0) {
                allowed.push(c);
            } else {
                screened.push(c);
            }
        }
    }
    let by_weight =
        |a: &Candidate, b: &Candidate| -> Ordering { a.w.total_cmp(&b.w).then(a.i.cmp(&b.i)).then(a.j.cmp(&b.j)) };
    allowed.sort_by(by_weight);

    let mut basis = IncrementalRank::new(3 * n);
    let mut edges = Vec::with_capacity(required);
    let mut refused_by_tolerance = ToleranceRefusals::default();
    for c in &allowed {
        if basis.rank() == required {
            break;
        }
        let row = RigidityRow::new(c.i, c.j, &verts[c.i].1, &verts[c.j].1);
        let inserted = if count_refusals {
            basis.insert_classified(&row)
        } else if basis.insert(&row) {
            Insertion::Accepted
        } else {
            Insertion::Dependent
        };
        match inserted {
            Insertion::Accepted => {
                edges.push((verts[c.i].0, verts[c.j].0, c.w));
                progress(basis.rank(), required);
            }
            Insertion::RefusedByTolerance { sine } => refused_by_tolerance.add(sine),
            Insertion::Dependent => {}
        }
    }
    if basis.rank() == required {
        let total_weight = edges.iter().map(|e| e.2).sum();
        let vertices = verts.iter().map(|v| v.0).collect();
        let refused_by_tolerance = count_refusals.then_some(refused_by_tolerance);
        return Ok(RigidGraph { vertices, edges, rank: required, total_weight, refused_by_tolerance });
    }

    // Not rigid on the usable edges: is the complete graph rigid at all?
    let usable_rank = basis.rank();
    screened.sort_by(by_weight);
    for c in &screened {
        if basis.rank() == required {
            break;
        }
        basis.insert(&RigidityRow::new(c.i, c.j, &verts[c.i].1, &verts[c.j].1));
    }
    if basis.rank() < required {
        return Err(TopologyError::Degenerate(Degeneracy::Rank { rank: basis.rank(), required }));
    }
    let min_degree = (n - 1).min(3);
    let mut degree = vec![0usize; n];
    for c in &allowed {
        degree[c.i] += 1;
        degree[c.j] += 1;
    }
    let under_constrained = (0..n).filter(|&k| degree[k] < min_degree).map(|k| verts[k].0).collect();
    Err(TopologyError::Flexible { rank: usable_rank, required, under_constrained })
}
