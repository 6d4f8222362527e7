//! The rigidity matrix (eq. 1) and an incremental numerical rank of its rows.
//!
//! Row of edge (i, j), with 3n columns (three per vertex):
//! `[0 .. 0  (q_i - q_j)^T  0 .. 0  (q_j - q_i)^T  0 .. 0]`. A framework of n >= 2 vertices in 3D is
//! infinitesimally rigid iff the rank is [`required_rank`]`(n)` (Lemma 1); a rigid one is minimally rigid
//! iff it has exactly that many edges (Lemma 2).
//!
//! # Tolerance
//!
//! [`IncrementalRank`] keeps an orthonormal basis of the rows it accepted. A candidate row `a` is
//! projected onto the orthogonal complement of that basis; it is **dependent** when
//!
//! ```text
//! |residual| <= max( RANK_TOLERANCE * |a|,                                   RANK_TOLERANCE = 1e-9
//!                    NOISE_FACTOR * EPSILON * (|a| + sum_k |c_k| |a_k|) )     NOISE_FACTOR = 1000
//! ```
//!
//! where `a_k` are the accepted rows and `c_k` the coefficients of the projection of `a` on them.
//!
//! The first term is an angle: `|residual| / |a|` is the sine of the angle between the row and the span
//! of the accepted rows. The rows depend only on differences of positions, so the test is invariant
//! under translation, under rotation (an orthogonal change of the columns keeps every norm) and under
//! uniform scaling (every row, residual and `|c_k| |a_k|` scales by the same factor): a swarm in
//! millimetres or in kilometres gets the same graph.
//!
//! The second term is the rounding floor. A row that is exactly a combination of accepted rows comes out
//! of floating point with a residual of about `EPSILON * sum_k |c_k| |a_k|`, and the coefficients are
//! large when the framework built so far is nearly flexible, which the shortest-edge graphs of large
//! swarms are (smallest singular value of the unit-row rigidity matrix down to 1e-9 at n = 300). With
//! the angle test alone, random swarms of 300 UAVs got exactly dependent rows accepted with residuals
//! of 3e-9 and 9e-9 (2 of 10 seeds), and their graphs broke the count `|E(S)| <= 3|S| - 6`, so they were
//! not minimally rigid and could not be oriented. Measured on such swarms, exactly dependent rows sit
//! below 10 times the floor's `EPSILON * (..)` and independent ones above 1000 times it: a row within
//! `NOISE_FACTOR` of rounding is numerically dependent and is refused, which can only make the greedy
//! take a longer edge, never a dependent one. A zero row (an edge between coincident vertices) is
//! always dependent.
//!
//! The floor matters for small swarms too. Replayed against an exact rank (modulo the prime 2^61 - 1,
//! in `agents/tests/topology.rs`) on 20000 random swarms of 8 to 39 UAVs in [-50, 50]^3, all 2,170,645
//! decisions of the greedy agreed with exact arithmetic. The exactly dependent rows had relative
//! residuals up to 4.2e-9, above `RANK_TOLERANCE` (the angle test alone accepts one on the test's
//! regression swarm "seed 5157"), but at most 0.071 times the floor's `EPSILON * (..)`; the independent
//! rows had relative residuals of at least 3.7e-7 and at least 1.9e6 times `EPSILON * (..)`.
//!
//! # Refused by the tolerance
//!
//! A refused row is **refused by the tolerance** when its residual is above the rounding floor
//! `NOISE_FACTOR * EPSILON * (|a| + sum_k |c_k| |a_k|)` and so at most `RANK_TOLERANCE * |a|`:
//! rounding alone does not explain it, and only the angle test, a sine of at most 1e-9, made it
//! dependent. Residual and coefficients are the test's: after the second pass when the test ran
//! one, else the first pass's (a row refused on the first pass gets its floor computed from them).
//! Every other refused row is within the floor, as an exactly dependent row comes out (above). Points within about 1e-9 of a plane give such rows: the greedy then takes
//! a longer edge, and the graph can be heavier than the exact minimum. On the generic swarms above no
//! row is refused by the tolerance (`agents/tests/topology.rs`). [`IncrementalRank::insert_classified`]
//! tells the two apart; [`IncrementalRank::insert`] does not, and skips the extra work.
//!
//! # Rank is not conditioning
//!
//! The test is per row: every accepted row is at an angle above the tolerance to the rows accepted
//! before it. That does not bound the smallest singular value of the accepted rows, which can be far
//! smaller. About one random swarm in 750 of that distribution gets a minimum-weight graph that is
//! exactly rigid but nearly flexible: the smallest singular value of its unit-row rigidity matrix is
//! 4e-10 to 2e-8 of the largest, the next one 1e-6 to 2e-2, while (in the five such swarms examined)
//! every row had been accepted at a sine of 3.7e-6 or more. The rank is right about such a graph, and
//! the greedy's choice is the lightest rigid one, but its softest mode is nearly free; minimum weight
//! does not see conditioning. A dense check of this rank must therefore cut singular values at the
//! rounding level (about `EPSILON * sigma_max`; the trivial motions of a complete graph come out at 4
//! to 5 times that), not at a condition number: a cut at `1e-8 * sigma_max` calls these rigid graphs
//! flexible.
//!
//! # Cost
//!
//! Testing a row costs O(3n * rank): the first projection uses the row's six non-zeros for the
//! coefficients (and skips basis vectors that do not touch either vertex), and a second, classical
//! Gram-Schmidt pass ("twice is enough", Kahan-Parlett) re-orthogonalises only when the first pass
//! cancelled more than 1 - 1/sqrt(2) of the row, which is when orthogonality could be lost. Only then is
//! the rounding floor computed, by a triangular solve in O(rank^2) (rank <= 3n).

use nalgebra::{DMatrix, Vector3};

/// Relative tolerance of the rank test: see the module documentation.
pub const RANK_TOLERANCE: f64 = 1e-9;

/// Rank of an infinitesimally rigid framework of `n` vertices in 3D (Lemma 1): `3n - 6` for n >= 3
/// (this equals n(n-1)/2 for n = 3 and n = 4), 1 for two vertices, 0 for one or none.
pub fn required_rank(n: usize) -> usize {
    match n {
        0 | 1 => 0,
        2 => 1,
        _ => 3 * n - 6,
    }
}

/// The six non-zeros of the row of edge (i, j) (eq. 1): `q_i - q_j` at columns `3i..3i+3` and its
/// negation at `3j..3j+3`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidityRow {
    pub i: usize,
    pub j: usize,
    /// `q_i - q_j`.
    pub d: Vector3<f64>,
}

impl RigidityRow {
    pub fn new(i: usize, j: usize, qi: &Vector3<f64>, qj: &Vector3<f64>) -> Self {
        assert_ne!(i, j, "a rigidity row needs two distinct vertices");
        Self { i, j, d: qi - qj }
    }

    /// Euclidean norm of the row: `sqrt(2) * |q_i - q_j|`.
    pub fn norm(&self) -> f64 {
        std::f64::consts::SQRT_2 * self.d.norm()
    }

    /// The row as a dense vector of length `dim` (= 3n).
    pub fn to_dense(&self, dim: usize) -> Vec<f64> {
        let mut v = vec![0.0; dim];
        for a in 0..3 {
            v[3 * self.i + a] = self.d[a];
            v[3 * self.j + a] = -self.d[a];
        }
        v
    }
}

/// The rigidity matrix of eq. (1): one row per edge (in the order given), 3 columns per vertex.
/// Edges are index pairs into `positions`.
pub fn rigidity_matrix(positions: &[Vector3<f64>], edges: &[(usize, usize)]) -> DMatrix<f64> {
    let dim = 3 * positions.len();
    let mut m = DMatrix::zeros(edges.len(), dim);
    for (r, &(i, j)) in edges.iter().enumerate() {
        let row = RigidityRow::new(i, j, &positions[i], &positions[j]);
        for a in 0..3 {
            m[(r, 3 * i + a)] = row.d[a];
            m[(r, 3 * j + a)] = -row.d[a];
        }
    }
    m
}

/// How far above rounding a residual must be to count (see the module documentation).
pub const NOISE_FACTOR: f64 = 1000.0;

/// An orthonormal basis of the rigidity rows accepted so far; [`IncrementalRank::rank`] is their
/// numerical rank under [`RANK_TOLERANCE`] and [`NOISE_FACTOR`] (see the module documentation).
#[derive(Debug, Clone)]
pub struct IncrementalRank {
    dim: usize,
    tolerance: f64,
    /// Row-major, `rank * dim` entries: basis vector k is `basis[k*dim .. (k+1)*dim]`.
    basis: Vec<f64>,
    /// Packed lower triangle L, row k of length k + 1: accepted row k is `sum_{j<=k} L[k][j] basis[j]`.
    lower: Vec<f64>,
    /// Norms of the accepted rows.
    row_norms: Vec<f64>,
    /// Scratch: the residual of the row under test.
    work: Vec<f64>,
    /// Scratch: the coefficients of the row under test on the basis vectors.
    coef: Vec<f64>,
    /// Scratch for the triangular solve.
    solve: Vec<f64>,
}

/// What testing a row found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowTest {
    /// `|residual| / |row|`: the sine of the angle between the row and the accepted span (0 for a zero row).
    pub relative_residual: f64,
    /// The rounding floor divided by `|row|`, when it was computed (see the module documentation).
    pub relative_noise_floor: Option<f64>,
    /// Whether the row is independent of the accepted rows (it would raise the rank).
    pub independent: bool,
}

/// What [`IncrementalRank::insert_classified`] did with a row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Insertion {
    /// Independent: the rank rose.
    Accepted,
    /// Refused as dependent: its residual is within the rounding floor (or it is a zero row).
    Dependent,
    /// Refused by the angle tolerance alone: its residual is above the rounding floor, but the
    /// sine of its angle to the accepted rows, `sine`, is at most [`RANK_TOLERANCE`].
    RefusedByTolerance { sine: f64 },
}

impl IncrementalRank {
    /// An empty basis for rows of `dim` (= 3n) columns, with [`RANK_TOLERANCE`].
    pub fn new(dim: usize) -> Self {
        Self::with_tolerance(dim, RANK_TOLERANCE)
    }

    /// An empty basis with another angle tolerance (for experiments; the graphs use the default).
    pub fn with_tolerance(dim: usize, tolerance: f64) -> Self {
        assert!(tolerance > 0.0 && tolerance < 1.0, "relative tolerance must be in (0, 1)");
        Self {
            dim,
            tolerance,
            basis: Vec::new(),
            lower: Vec::new(),
            row_norms: Vec::new(),
            work: vec![0.0; dim],
            coef: Vec::new(),
            solve: Vec::new(),
        }
    }

    /// Number of accepted (independent) rows.
    pub fn rank(&self) -> usize {
        self.row_norms.len()
    }

    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }

    /// Whether `row` would raise the rank, without changing the basis.
    pub fn test(&mut self, row: &RigidityRow) -> RowTest {
        self.project(row)
    }

    /// Tests `row` and, if it is independent, adds it to the basis. Returns whether the rank rose.
    pub fn insert(&mut self, row: &RigidityRow) -> bool {
        let t = self.project(row);
        if t.independent {
            self.accept(row);
        }
        t.independent
    }

    /// [`IncrementalRank::insert`] (the same decision, the same basis after it), and for a refused
    /// row whether the angle tolerance refused it ("Refused by the tolerance" in the module
    /// documentation). Costs the rounding floor's triangular solve, O(rank^2), for a refused row
    /// whose first pass did not compute it, which `insert` does not pay.
    pub fn insert_classified(&mut self, row: &RigidityRow) -> Insertion {
        let t = self.project(row);
        if t.independent {
            self.accept(row);
            return Insertion::Accepted;
        }
        let floor = match t.relative_noise_floor {
            Some(floor) => floor,
            // A zero row, or one the first pass left below every possible floor.
            None if t.relative_residual <= NOISE_FACTOR * f64::EPSILON => return Insertion::Dependent,
            // The floor of the first pass's coefficients: a triangular solve, no second pass.
            None => NOISE_FACTOR * f64::EPSILON * (1.0 + self.combination_weight() / row.norm()),
        };
        if t.relative_residual > floor {
            Insertion::RefusedByTolerance { sine: t.relative_residual }
        } else {
            Insertion::Dependent
        }
    }

    /// Adds the residual `project` left in `self.work` to the basis.
    fn accept(&mut self, row: &RigidityRow) {
        let norm = norm(&self.work);
        let inv = 1.0 / norm;
        self.basis.extend(self.work.iter().map(|x| x * inv));
        self.lower.extend_from_slice(&self.coef);
        self.lower.push(norm);
        self.row_norms.push(row.norm());
    }

    /// Largest `|<b_i, b_j> - delta_ij|` over the basis: a diagnostic for tests, O(rank^2 * dim).
    pub fn orthogonality_error(&self) -> f64 {
        let b: Vec<&[f64]> = self.basis.chunks_exact(self.dim.max(1)).collect();
        let mut worst = 0.0f64;
        for i in 0..b.len() {
            for j in 0..=i {
                let d: f64 = b[i].iter().zip(b[j]).map(|(x, y)| x * y).sum();
                worst = worst.max((d - if i == j { 1.0 } else { 0.0 }).abs());
            }
        }
        worst
    }

    /// Leaves the residual of `row` in `self.work` and its coefficients on the basis in `self.coef`.
    fn project(&mut self, row: &RigidityRow) -> RowTest {
        assert!(
            3 * row.i + 3 <= self.dim && 3 * row.j + 3 <= self.dim,
            "row ({}, {}) does not fit {} columns",
            row.i,
            row.j,
            self.dim
        );
        let row_norm = row.norm();
        if row_norm == 0.0 || !row_norm.is_finite() {
            return RowTest { relative_residual: 0.0, relative_noise_floor: None, independent: false };
        }
        let dim = self.dim;
        let (bi, bj) = (3 * row.i, 3 * row.j);
        let w = &mut self.work;
        w.iter_mut().for_each(|x| *x = 0.0);
        for a in 0..3 {
            w[bi + a] = row.d[a];
            w[bj + a] = -row.d[a];
        }
        // Pass 1 (classical Gram-Schmidt): coefficients from the sparse row, O(6) per basis vector;
        // a basis vector that is zero on both vertices contributes nothing and is skipped.
        self.coef.clear();
        for b in self.basis.chunks_exact(dim) {
            let c =
                (b[bi] - b[bj]) * row.d[0] + (b[bi + 1] - b[bj + 1]) * row.d[1] + (b[bi + 2] - b[bj + 2]) * row.d[2];
            self.coef.push(c);
            if c != 0.0 {
                w.iter_mut().zip(b).for_each(|(x, y)| *x -= c * y);
            }
        }
        let r1 = norm(w);
        // The computed residual bounds the true distance to the span from above (any coefficients do),
        // so a small one settles dependence without a second pass.
        if r1 <= self.tolerance * row_norm {
            return RowTest { relative_residual: r1 / row_norm, relative_noise_floor: None, independent: false };
        }
        // Most of the row survived: clearly independent, and orthogonal to working precision already.
        if r1 >= std::f64::consts::FRAC_1_SQRT_2 * row_norm {
            return RowTest { relative_residual: r1 / row_norm, relative_noise_floor: None, independent: true };
        }
        self.reorthogonalise();
        let r2 = norm(&self.work);
        let floor = NOISE_FACTOR * f64::EPSILON * (row_norm + self.combination_weight());
        RowTest {
            relative_residual: r2 / row_norm,
            relative_noise_floor: Some(floor / row_norm),
            independent: r2 > (self.tolerance * row_norm).max(floor),
        }
    }

    /// Pass 2: re-orthogonalises the residual in `self.work` (modified Gram-Schmidt over the dense
    /// residual), adding what it removes to `self.coef`.
    fn reorthogonalise(&mut self) {
        let w = &mut self.work;
        for (b, h) in self.basis.chunks_exact(self.dim).zip(self.coef.iter_mut()) {
            let c: f64 = w.iter().zip(b).map(|(x, y)| x * y).sum();
            *h += c;
            w.iter_mut().zip(b).for_each(|(x, y)| *x -= c * y);
        }
    }

    /// `sum_k |c_k| |a_k|` for the projection `sum_j coef_j b_j = sum_k c_k a_k`: solves `L^T c = coef`
    /// by back substitution, column by column so that L is read row-contiguously.
    fn combination_weight(&mut self) -> f64 {
        let h = &mut self.solve;
        h.clear();
        h.extend_from_slice(&self.coef);
        let mut weight = 0.0;
        let mut end = self.lower.len();
        for k in (0..h.len()).rev() {
            let l = &self.lower[end - (k + 1)..end];
            end -= k + 1;
            let c = h[k] / l[k];
            weight += c.abs() * self.row_norms[k];
            h[..k].iter_mut().zip(&l[..k]).for_each(|(x, y)| *x -= c * y);
        }
        weight
    }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    #[test]
    fn tetrahedron_has_rank_six_and_a_fifth_vertex_adds_three() {
        let q = [v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.0, 1.0, 0.0), v(0.0, 0.0, 1.0), v(1.0, 1.0, 1.0)];
        let mut r = IncrementalRank::new(15);
        for i in 0..4 {
            for j in i + 1..4 {
                assert!(r.insert(&RigidityRow::new(i, j, &q[i], &q[j])));
            }
        }
        assert_eq!(r.rank(), 6);
        let accepted: Vec<bool> = (0..4).map(|i| r.insert(&RigidityRow::new(i, 4, &q[i], &q[4]))).collect();
        assert_eq!(accepted, [true, true, true, false]);
        assert_eq!(r.rank(), required_rank(5));
    }

    #[test]
    fn zero_row_is_dependent_and_test_does_not_insert() {
        let q = [v(1.0, 2.0, 3.0), v(1.0, 2.0, 3.0), v(0.0, 0.0, 0.0)];
        let mut r = IncrementalRank::new(9);
        assert!(!r.insert(&RigidityRow::new(0, 1, &q[0], &q[1])));
        assert!(r.test(&RigidityRow::new(0, 2, &q[0], &q[2])).independent);
        assert_eq!(r.rank(), 0);
    }
}
