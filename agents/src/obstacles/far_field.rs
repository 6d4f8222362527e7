//! The flux field's far field (opt-in, `obstacles.flux_field.far_field_tolerance_n`): a tree over
//! the surface charges whose distant cells are summed as one softened multipole, with an a-priori
//! bound on the force error. The exact sum (charge_sum.rs) stays the default.
//!
//! **Tree.** The charges are split at the median of the longest side of their bounding box until a
//! cell holds at most [`LEAF`] of them. Every cell keeps, about the centre c of its |w|-weighted
//! charges, its charge W = sum w_j, dipole D = sum w_j y_j, second moments M = sum w_j y_j y_j^T
//! (y_j = x_j - c) and radius b = max |y_j|.
//!
//! **Expansion.** With r = q - c and R^2 = |r|^2 + s^2, the softened potential of a charge is
//! w g(r - y), g(v) = (|v|^2 + s^2)^(-1/2), and its Taylor series in y to second order summed over a
//! cell gives `phi ~ W g(r) - D . grad g(r) + 1/2 sum_ik M_ik d_i d_k g(r)`, so that (force = -grad phi)
//!
//! `f ~ r (W/R^3 + 3 (D.r)/R^5 - 3/2 tr(M)/R^5 + 15/2 (r^T M r)/R^7) - D/R^3 - 3 M r/R^5`.
//!
//! **Bound.** `|r - y|^2 + s^2 = R^2 (1 - 2 rho u + rho^2)` with rho = |y|/R and u = r.y/(R|y|),
//! |u| <= 1, so `g(r - y) = sum_n |y|^n R^-(n+1) P_n(u)` (Legendre's generating function), whose
//! terms of degree n <= 2 are the expansion above. The gradient of the n-th term is at most
//! (2n + 1) rho^n / R^2: |grad R| <= 1, |grad u| <= sqrt(1 - u^2)/R, |P_n| <= 1 and, by Bernstein's
//! inequality for P_n(cos t), sqrt(1 - u^2) |P_n'(u)| <= n. With beta = b/R < 1 and
//! rho^n <= (|y|/b)^3 beta^n for n >= 3, a cell taken whole thus errs by at most
//!
//! `k_obs/(4 pi) * B / R^2 * S(beta)`,  `B = sum_j |w_j| (|y_j|/b)^3`,  `S(beta) = sum_{n>=3} (2n+1) beta^n = beta^3 (7/(1-beta) + 2 beta/(1-beta)^2)`.
//!
//! A cell is taken whole where that is at most the tolerance times its share of the charge,
//! sum_j |w_j| over the whole field's; `S(b/R)/R^2` falls as R grows, so each cell has a least R^2
//! from which it is taken whole, found once by bisection. The errors of all cells taken whole then
//! add up to at most the tolerance, at every point: the force is
//! within `far_field_tolerance_n` newtons of the exact sum (summation rounding aside, about 1e-16 of
//! the sum of the terms' magnitudes). Other cells are opened, and a leaf that is opened is summed
//! charge by charge. The order of the additions is the tree's, fixed, so the result is the same on
//! every machine and in every run.

use crate::obstacles::charge_sum::ChargeColumns;

/// The most charges a leaf cell holds.
const LEAF: usize = 16;

/// Deeper than any median-split tree of `MAX_CHARGES` charges (about log2 of it).
const MAX_DEPTH: usize = 64;

/// Surface charges in tree order, and the tree's cells (the root first).
#[derive(Clone, Debug)]
pub(crate) struct FarField {
    charges: ChargeColumns,
    cells: Vec<Cell>,
}

#[derive(Clone, Debug)]
struct Cell {
    centre: [f64; 3],
    charge: f64,
    dipole: [f64; 3],
    /// Second moments about the centre: xx, yy, zz, xy, xz, yz.
    second: [f64; 6],
    radius: f64,
    /// The cell is taken whole where R^2 is at least this: there `S(b/R) / R^2` is within the
    /// cell's share of the tolerance (it falls as R grows), and R > b.
    whole_from_r2: f64,
    /// The cell's charges, in tree order.
    first: u32,
    end: u32,
    /// The two halves, or none for a leaf.
    halves: Option<[u32; 2]>,
}

impl FarField {
    /// The tree over `charges`, for a force within `tolerance_n` newtons of the exact sum, where the
    /// field is `scale` (k_obs / (4 pi)) times the softened sum.
    pub(crate) fn new(charges: &ChargeColumns, scale: f64, tolerance_n: f64) -> Self {
        let total: f64 = (0..charges.len()).map(|j| charges.get(j).1.abs()).sum();
        let accept = tolerance_n / (scale.abs() * total);
        let mut order: Vec<u32> = (0..charges.len() as u32).collect();
        let mut cells = Vec::new();
        if !order.is_empty() {
            split(charges, &mut order, 0, accept, &mut cells);
        }
        let mut sorted = ChargeColumns::with_capacity(order.len());
        for &j in &order {
            let (x, w) = charges.get(j as usize);
            sorted.push(x, w);
        }
        FarField { charges: sorted, cells }
    }

    /// The softened sum `sum_j w_j (q - x_j) / (|q - x_j|^2 + s2)^(3/2)` within the bound above.
    pub(crate) fn force_sum(&self, q: [f64; 3], s2: f64) -> [f64; 3] {
        self.force_sum_counted(q, s2).0
    }

    /// The sum, how many cells were taken whole and how many charges were summed one by one.
    ///
    /// The walk only sorts cells into those taken whole and charges to sum; both are summed in
    /// batches ([`WHOLE_BATCH`] cells; runs of adjacent leaves), so no branch of the walk waits on a
    /// square root. The order of the additions is fixed by the tree alone.
    pub(crate) fn force_sum_counted(&self, q: [f64; 3], s2: f64) -> ([f64; 3], Terms) {
        let mut sum = Sum { f: [0.0; 3], whole: [0; WHOLE_BATCH], n_whole: 0, run: 0..0, terms: Terms::default() };
        if self.cells.is_empty() {
            return (sum.f, sum.terms);
        }
        let mut stack = [0u32; MAX_DEPTH];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let id = stack[top];
            let cell = &self.cells[id as usize];
            let r = [q[0] - cell.centre[0], q[1] - cell.centre[1], q[2] - cell.centre[2]];
            let r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + s2;
            if r2 >= cell.whole_from_r2 {
                sum.whole[sum.n_whole] = id;
                sum.n_whole += 1;
                if sum.n_whole == WHOLE_BATCH {
                    self.add_whole(&mut sum, q, s2);
                }
                continue;
            }
            match cell.halves {
                Some([a, b]) => {
                    // The first half is walked first.
                    (stack[top], stack[top + 1]) = (b, a);
                    top += 2;
                }
                None if cell.first == sum.run.end && !sum.run.is_empty() => sum.run.end = cell.end,
                None => {
                    self.add_run(&mut sum, q, s2);
                    sum.run = cell.first..cell.end;
                }
            }
        }
        self.add_whole(&mut sum, q, s2);
        self.add_run(&mut sum, q, s2);
        (sum.f, sum.terms)
    }

    /// Adds the pending cells taken whole, in the order they were met.
    fn add_whole(&self, sum: &mut Sum, q: [f64; 3], s2: f64) {
        let mut g = [[0.0; 3]; WHOLE_BATCH];
        for (k, &id) in sum.whole[..sum.n_whole].iter().enumerate() {
            let cell = &self.cells[id as usize];
            let r = [q[0] - cell.centre[0], q[1] - cell.centre[1], q[2] - cell.centre[2]];
            g[k] = cell.expansion(r, r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + s2);
        }
        for g in &g[..sum.n_whole] {
            (sum.f[0], sum.f[1], sum.f[2]) = (sum.f[0] + g[0], sum.f[1] + g[1], sum.f[2] + g[2]);
        }
        sum.terms.cells_whole += sum.n_whole;
        sum.n_whole = 0;
    }

    /// Adds the pending run of charges, one by one.
    fn add_run(&self, sum: &mut Sum, q: [f64; 3], s2: f64) {
        if !sum.run.is_empty() {
            let g = self.charges.force_sum(sum.run.start as usize..sum.run.end as usize, q, s2);
            (sum.f[0], sum.f[1], sum.f[2]) = (sum.f[0] + g[0], sum.f[1] + g[1], sum.f[2] + g[2]);
            sum.terms.charges_apart += sum.run.len();
            sum.run = 0..0;
        }
    }
}

/// Cells taken whole are summed this many at a time.
const WHOLE_BATCH: usize = 32;

/// A far-field sum under way.
struct Sum {
    f: [f64; 3],
    /// Cells taken whole, not yet added.
    whole: [u32; WHOLE_BATCH],
    n_whole: usize,
    /// Charges of adjacent opened leaves, not yet added.
    run: std::ops::Range<u32>,
    terms: Terms,
}

/// What one far-field sum added up.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Terms {
    /// Cells whose multipole stood for all their charges.
    pub cells_whole: usize,
    /// Charges of opened leaves, summed one by one.
    pub charges_apart: usize,
}

impl Cell {
    /// The cell's softened monopole, dipole and quadrupole force at r = q - c (module doc).
    fn expansion(&self, r: [f64; 3], r2: f64) -> [f64; 3] {
        let inv = 1.0 / r2.sqrt();
        let inv2 = inv * inv;
        let inv3 = inv2 * inv;
        let inv5 = inv3 * inv2;
        let inv7 = inv5 * inv2;
        let [xx, yy, zz, xy, xz, yz] = self.second;
        let m_r =
            [xx * r[0] + xy * r[1] + xz * r[2], xy * r[0] + yy * r[1] + yz * r[2], xz * r[0] + yz * r[1] + zz * r[2]];
        let r_m_r = r[0] * m_r[0] + r[1] * m_r[1] + r[2] * m_r[2];
        let d = self.dipole;
        let d_r = d[0] * r[0] + d[1] * r[1] + d[2] * r[2];
        let radial = self.charge * inv3 + 3.0 * d_r * inv5 - 1.5 * (xx + yy + zz) * inv5 + 7.5 * r_m_r * inv7;
        [0, 1, 2].map(|k| r[k] * radial - d[k] * inv3 - 3.0 * m_r[k] * inv5)
    }
}

/// `S(beta) = sum_{n>=3} (2n + 1) beta^n` for 0 <= beta < 1: the bound's series (module doc).
fn series(beta: f64) -> f64 {
    let rest = 1.0 - beta;
    beta * beta * beta * (7.0 / rest + 2.0 * beta / (rest * rest))
}

/// The least R^2 at which a cell of radius `b` may be taken whole: `S(b/R) / R^2 <= accept`, found
/// by bisection on R in (b, hi] and rounded up (the side where the bound holds).
fn whole_from_r2(b: f64, accept: f64) -> f64 {
    if b == 0.0 {
        // Charges at one point: the monopole is exact wherever it is finite.
        return f64::MIN_POSITIVE;
    }
    let within = |big_r: f64| big_r > b && series(b / big_r) <= accept * big_r * big_r;
    // Beyond 2b, S(beta) <= 18 beta^3, so S/R^2 <= 18 b^3 / R^5: this R is far enough.
    let mut hi = (2.0 * b).max((18.0 * b * b * b / accept).powf(0.2));
    while !within(hi) {
        if !hi.is_finite() {
            return f64::INFINITY;
        }
        hi *= 2.0;
    }
    let mut lo = b;
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if within(mid) { hi = mid } else { lo = mid }
    }
    hi * hi
}

/// Adds the cell of the charges `order` (tree positions from `first`) and its halves; returns its
/// index. The halves are the charges below and above the median, ties broken by index: the same
/// sets whatever selection algorithm finds them.
fn split(charges: &ChargeColumns, order: &mut [u32], first: u32, accept: f64, cells: &mut Vec<Cell>) -> u32 {
    let id = cells.len() as u32;
    cells.push(moments(charges, order, first, accept));
    if order.len() <= LEAF {
        // A leaf sums its charges in their own order, whatever order the selection left them in.
        order.sort_unstable();
    } else {
        let axis = longest_side(charges, order);
        let coordinate = |j: &u32| charges.get(*j as usize).0[axis];
        let mid = order.len() / 2;
        order.select_nth_unstable_by(mid, |a, b| coordinate(a).total_cmp(&coordinate(b)).then(a.cmp(b)));
        let (low, high) = order.split_at_mut(mid);
        let a = split(charges, low, first, accept, cells);
        let b = split(charges, high, first + mid as u32, accept, cells);
        cells[id as usize].halves = Some([a, b]);
    }
    id
}

/// The axis along which the charges `order` spread the most.
fn longest_side(charges: &ChargeColumns, order: &[u32]) -> usize {
    let mut low = [f64::INFINITY; 3];
    let mut high = [f64::NEG_INFINITY; 3];
    for &j in order {
        let x = charges.get(j as usize).0;
        for k in 0..3 {
            low[k] = low[k].min(x[k]);
            high[k] = high[k].max(x[k]);
        }
    }
    (0..3).max_by(|&a, &b| (high[a] - low[a]).total_cmp(&(high[b] - low[b]))).unwrap_or(0)
}

/// A cell's moments about the |w|-weighted centre of its charges, and where it may be taken whole.
fn moments(charges: &ChargeColumns, order: &[u32], first: u32, accept: f64) -> Cell {
    // Summed in the charges' own order, so that the moments' bits depend on the set alone (the
    // selection's order within a half is the standard library's business).
    let mut order = order.to_vec();
    order.sort_unstable();
    let order = &order[..];
    let mut weight = 0.0;
    let mut centre = [0.0; 3];
    for &j in order {
        let (x, w) = charges.get(j as usize);
        weight += w.abs();
        (0..3).for_each(|k| centre[k] += w.abs() * x[k]);
    }
    // A cell of zero charges only: its moments are all zero wherever its centre is.
    let centre = if weight > 0.0 { centre.map(|m| m / weight) } else { charges.get(order[0] as usize).0 };
    let mut cell = Cell {
        centre,
        charge: 0.0,
        dipole: [0.0; 3],
        second: [0.0; 6],
        radius: 0.0,
        whole_from_r2: f64::INFINITY,
        first,
        end: first + order.len() as u32,
        halves: None,
    };
    let mut third = 0.0;
    for &j in order {
        let (x, w) = charges.get(j as usize);
        let y = [x[0] - centre[0], x[1] - centre[1], x[2] - centre[2]];
        cell.charge += w;
        (0..3).for_each(|k| cell.dipole[k] += w * y[k]);
        let products = [y[0] * y[0], y[1] * y[1], y[2] * y[2], y[0] * y[1], y[0] * y[2], y[1] * y[2]];
        (0..6).for_each(|k| cell.second[k] += w * products[k]);
        let distance = (products[0] + products[1] + products[2]).sqrt();
        cell.radius = cell.radius.max(distance);
        third += w.abs() * distance * distance * distance;
    }
    // The cell's share of the tolerance is its |charge| over the total; its error is at most
    // sum_j |w_j| (|y_j|/b)^3 S(b/R) / R^2 (module doc), so S(b/R)/R^2 may reach this.
    let b3 = cell.radius * cell.radius * cell.radius;
    let allowed = if third > 0.0 { accept * weight * b3 / third } else { f64::INFINITY };
    cell.whole_from_r2 = whole_from_r2(cell.radius, allowed);
    cell
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The series against its terms added up.
    #[test]
    fn the_series_is_its_closed_form() {
        for beta in [0.0, 0.1, 0.5, 0.9] {
            let terms: f64 = (3..2000).map(|n| (2 * n + 1) as f64 * f64::powi(beta, n)).sum();
            assert!(
                (series(beta) - terms).abs() <= 1e-12 * terms.max(1e-300),
                "beta {beta}: {} vs {terms}",
                series(beta)
            );
        }
    }

    proptest! {
        /// The distance found is where the bound first holds: it holds there and, 1e-9 closer, not.
        #[test]
        fn a_cell_is_taken_whole_from_the_least_distance_where_its_bound_holds(
            b in 1e-3..10.0f64,
            log_accept in -12.0..2.0f64,
        ) {
            let accept = 10f64.powf(log_accept);
            let r2 = whole_from_r2(b, accept);
            let holds = |big_r: f64| big_r > b && series(b / big_r) <= accept * big_r * big_r;
            let big_r = r2.sqrt();
            prop_assert!(holds(big_r * (1.0 + 1e-12)), "b {b}, accept {accept}: R {big_r}");
            prop_assert!(!holds(big_r * (1.0 - 1e-9)), "b {b}, accept {accept}: R {big_r} is not the least");
        }
    }

    /// The charges of a cell are in its range, and the halves split the range.
    #[test]
    fn the_tree_partitions_the_charges() {
        let mut c = ChargeColumns::with_capacity(500);
        for k in 0..500 {
            let t = k as f64;
            c.push([(t * 0.37).sin() * 5.0, (t * 0.11).cos() * 3.0, t * 0.01], 1.0 + (k % 3) as f64);
        }
        let far = FarField::new(&c, 1.0, 1e-3);
        let root = &far.cells[0];
        assert_eq!((root.first, root.end), (0, 500));
        assert_eq!(root.charge, 999.0, "167 charges of 1, 167 of 2 and 166 of 3");
        for cell in &far.cells {
            match cell.halves {
                Some([a, b]) => {
                    let (a, b) = (&far.cells[a as usize], &far.cells[b as usize]);
                    assert_eq!((a.first, a.end, b.first, b.end), (cell.first, a.end, a.end, cell.end));
                }
                None => assert!(cell.end - cell.first <= LEAF as u32),
            }
            for j in cell.first..cell.end {
                let (x, _) = far.charges.get(j as usize);
                let d = (0..3).map(|k| (x[k] - cell.centre[k]).powi(2)).sum::<f64>().sqrt();
                assert!(d <= cell.radius, "a charge outside its cell's radius");
            }
        }
    }
}
