//! An exact incremental rank of rigidity rows by sparse elimination, for large swarms.
//!
//! # The criterion: exact rank, no tolerance
//!
//! Every f64 coordinate is a rational `m 2^e`; multiplying all of them by one power of two makes them
//! integers, which changes no rank. The rows are then reduced modulo the prime `P = 2^61 - 1`: a row
//! is independent iff it is independent over the rationals, except when P divides one of the non-zero
//! integer minors that decide it: for inputs not built against this prime, a chance of the order of
//! `rank / P` per graph (about 1e-14 at n = 10,000). The decision has no tolerance, so it is scale-free exactly for scalings by powers of
//! two and for any scaling up to the rounding of the scaled coordinates themselves. It is the oracle
//! `agents/tests/topology.rs` checks the dense test against: on generic swarms the two agree
//! (docs/topology.md). Unlike the dense test it accepts a row at any non-zero angle to the accepted
//! ones, so on a swarm within about 1e-9 of a plane it finds the exact minimum, which can be a graph
//! whose softest mode is nearly free, where the dense test refuses such rows and takes longer edges.
//!
//! # Reduced echelon form, and why it stays sparse
//!
//! The accepted rows are kept in reduced row echelon form: row k is 1 at its pivot column and zero at
//! every other pivot column. A candidate row (six non-zeros) is reduced by the at most six rows whose
//! pivots it touches, and what is left on the free (non-pivot) columns is its residual. Accepting it
//! makes one free column a pivot, chosen among the residual's non-zeros as the one that the fewest
//! stored rows contain, and eliminates that column from those rows. For a rigid cluster of UAVs the
//! rows have non-zeros only on the pivot and the cluster's free columns (6 once it is rigid), so the
//! rows stay short; a UAV joining a cluster pivots on its own columns, which no stored row contains.
//! Memory is the stored non-zeros plus their column index (one entry or more per non-zero: stale
//! entries are skipped, not removed).

use super::rigidity::RigidityRow;
use nalgebra::Vector3;

/// The prime modulus, a Mersenne prime so that reduction is a shift and an add.
pub const P: u64 = (1 << 61) - 1;

fn reduce(x: u128) -> u64 {
    let lo = (x as u64 & P) + ((x >> 61) as u64 & P) + ((x >> 122) as u64);
    let lo = (lo & P) + (lo >> 61);
    if lo >= P { lo - P } else { lo }
}

fn mul(a: u64, b: u64) -> u64 {
    reduce(a as u128 * b as u128)
}

fn sub(a: u64, b: u64) -> u64 {
    if a >= b { a - b } else { a + P - b }
}

fn inverse(a: u64) -> u64 {
    // Fermat: a^(P - 2).
    let (mut base, mut e, mut r) = (a, P - 2, 1u64);
    while e > 0 {
        if e & 1 == 1 {
            r = mul(r, base);
        }
        base = mul(base, base);
        e >>= 1;
    }
    r
}

/// The coordinates of `points` as integers modulo P, all scaled by the same power of two.
pub fn exact_coordinates(points: &[Vector3<f64>]) -> Vec<[u64; 3]> {
    let split = |x: f64| {
        let bits = x.to_bits();
        let exponent = ((bits >> 52) & 0x7ff) as i64;
        let fraction = bits & ((1 << 52) - 1);
        let (m, e) = if exponent == 0 { (fraction, -1074) } else { (fraction | (1 << 52), exponent - 1075) };
        (bits >> 63 == 1, m, e)
    };
    let low = points.iter().flat_map(|p| p.iter()).map(|&x| split(x)).filter(|s| s.1 != 0).map(|s| s.2).min();
    points
        .iter()
        .map(|p| {
            [0, 1, 2].map(|k| {
                let (negative, m, e) = split(p[k]);
                // 2^61 = 1 modulo P.
                let v = mul(m, 1u64 << ((e - low.unwrap_or(e)) % 61));
                if negative && v != 0 { P - v } else { v }
            })
        })
        .collect()
}

/// The accepted rows in reduced echelon form modulo P (see the module documentation).
#[derive(Debug, Clone)]
pub struct SparseRank {
    coords: Vec<[u64; 3]>,
    /// `pivot_of[c]`: the row whose pivot is column c.
    pivot_of: Vec<Option<u32>>,
    /// Row k's entries off its pivot, `(column, value)`, columns ascending; all on free columns.
    rows: Vec<Vec<(u32, u64)>>,
    /// For every column, the rows that may have a non-zero there (a superset: stale entries are
    /// skipped when read).
    holders: Vec<Vec<u32>>,
    nonzeros: usize,
    /// Scratch: the dense residual, zero outside `touched`.
    work: Vec<u64>,
    touched: Vec<u32>,
    in_work: Vec<bool>,
}

impl SparseRank {
    /// An empty echelon form for the rigidity rows of `points`.
    pub fn new(points: &[Vector3<f64>]) -> Self {
        let dim = 3 * points.len();
        Self {
            coords: exact_coordinates(points),
            pivot_of: vec![None; dim],
            rows: Vec::new(),
            holders: vec![Vec::new(); dim],
            nonzeros: 0,
            work: vec![0; dim],
            touched: Vec::new(),
            in_work: vec![false; dim],
        }
    }

    /// Number of accepted rows.
    pub fn rank(&self) -> usize {
        self.rows.len()
    }

    /// Non-zeros stored, pivots included.
    pub fn nonzeros(&self) -> usize {
        self.nonzeros + self.rows.len()
    }

    /// Whether the row of edge (i, j) would raise the rank, without changing anything.
    pub fn test(&mut self, row: &RigidityRow) -> bool {
        let independent = self.residual(row.i, row.j);
        self.clear_work();
        independent
    }

    /// Accepts the row of edge (i, j) iff it raises the rank; returns whether it did.
    pub fn insert(&mut self, row: &RigidityRow) -> bool {
        let independent = self.residual(row.i, row.j);
        if independent {
            self.accept();
        }
        self.clear_work();
        independent
    }

    fn add(&mut self, c: usize, v: u64) {
        if v == 0 {
            return;
        }
        if !self.in_work[c] {
            self.in_work[c] = true;
            self.touched.push(c as u32);
        }
        self.work[c] = reduce(self.work[c] as u128 + v as u128);
    }

    /// Leaves the residual of edge (i, j) in `work`; returns whether it is non-zero.
    fn residual(&mut self, i: usize, j: usize) -> bool {
        assert!(i != j && 3 * i.max(j) + 3 <= self.work.len(), "edge ({i}, {j}) does not fit");
        for a in 0..3 {
            let d = sub(self.coords[i][a], self.coords[j][a]);
            let entries = [(3 * i + a, d), (3 * j + a, sub(0, d))];
            for (c, v) in entries {
                match self.pivot_of[c] {
                    // The row is 1 at c: subtracting v times it zeroes c and touches only free columns.
                    Some(k) => {
                        let minus = sub(0, v);
                        for t in 0..self.rows[k as usize].len() {
                            let (col, x) = self.rows[k as usize][t];
                            self.add(col as usize, mul(minus, x));
                        }
                    }
                    None => self.add(c, v),
                }
            }
        }
        self.touched.iter().any(|&c| self.work[c as usize] != 0)
    }

    /// Stores the residual in `work` as a new row (module documentation).
    fn accept(&mut self) {
        let mut entries: Vec<(u32, u64)> =
            self.touched.iter().map(|&c| (c, self.work[c as usize])).filter(|e| e.1 != 0).collect();
        entries.sort_unstable_by_key(|e| e.0);
        let &(pivot, value) = entries
            .iter()
            .min_by_key(|e| (self.holders[e.0 as usize].len(), e.0))
            .expect("an independent residual has a non-zero entry");
        let scale = inverse(value);
        let new: Vec<(u32, u64)> = entries.iter().filter(|e| e.0 != pivot).map(|&(c, v)| (c, mul(v, scale))).collect();
        let k = self.rows.len() as u32;
        // Eliminate the pivot column from every row that holds it.
        let holders = std::mem::take(&mut self.holders[pivot as usize]);
        for h in holders {
            self.eliminate(h, pivot, &new);
        }
        for &(c, _) in &new {
            self.holders[c as usize].push(k);
        }
        self.nonzeros += new.len();
        self.rows.push(new);
        self.pivot_of[pivot as usize] = Some(k);
    }

    /// Row h -= h[pivot] * new (new is 1 at the pivot, which it does not store).
    fn eliminate(&mut self, h: u32, pivot: u32, new: &[(u32, u64)]) {
        let row = &self.rows[h as usize];
        let Ok(at) = row.binary_search_by_key(&pivot, |e| e.0) else { return };
        let f = row[at].1;
        let mut merged = Vec::with_capacity(row.len() + new.len());
        let (mut a, mut b) = (0, 0);
        while a < row.len() || b < new.len() {
            let (ca, cb) = (row.get(a).map_or(u32::MAX, |e| e.0), new.get(b).map_or(u32::MAX, |e| e.0));
            if ca == pivot {
                a += 1;
            } else if ca < cb {
                merged.push(row[a]);
                a += 1;
            } else if cb < ca {
                merged.push((cb, sub(0, mul(f, new[b].1))));
                self.holders[cb as usize].push(h);
                b += 1;
            } else {
                let v = sub(row[a].1, mul(f, new[b].1));
                if v != 0 {
                    merged.push((ca, v));
                }
                a += 1;
                b += 1;
            }
        }
        self.nonzeros = self.nonzeros + merged.len() - row.len();
        self.rows[h as usize] = merged;
    }

    fn clear_work(&mut self) {
        for &c in &self.touched {
            self.work[c as usize] = 0;
            self.in_work[c as usize] = false;
        }
        self.touched.clear();
    }
}
