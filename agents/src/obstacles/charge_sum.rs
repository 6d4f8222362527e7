//! The sum of the flux field's softened point charges at one point, the cost of every UAV's
//! control step (eqs 46-47 as ERRATA corrects them, evaluated by `FluxField`).
//!
//! `sum_j w_j (q - x_j) / (|q - x_j|^2 + s^2)^(3/2)`, added term by term in charge order.
//!
//! Each term needs a square root and a division, and those dominate. The charges are kept as
//! four columns (x, y, z, w), so a block of terms is computed several lanes at a time, and the
//! block's terms are then added one by one in charge order: every lane does the same IEEE
//! operations (subtract, multiply, add, square root, divide, each correctly rounded, and no fused
//! multiply-add) as the plain loop, so the sum is bit for bit the plain loop's on every machine.
//! Where the CPU has AVX2 (checked once, at run time) the lanes are four wide, and each group of
//! four terms is added while the next group's are computed; else two (SSE2), a block at a time.

use std::ops::Range;

/// Terms computed apart from their in-order sum, so their square roots and divisions overlap.
const BLOCK: usize = 32;

/// Surface charges as columns: position (m) and charge (units of flux).
#[derive(Clone, Debug, Default)]
pub(crate) struct ChargeColumns {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    w: Vec<f64>,
    /// Whether the four-wide path may run here.
    avx2: bool,
}

impl ChargeColumns {
    pub(crate) fn with_capacity(n: usize) -> Self {
        ChargeColumns {
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            z: Vec::with_capacity(n),
            w: Vec::with_capacity(n),
            avx2: has_avx2(),
        }
    }

    pub(crate) fn push(&mut self, x: [f64; 3], w: f64) {
        self.x.push(x[0]);
        self.y.push(x[1]);
        self.z.push(x[2]);
        self.w.push(w);
    }

    pub(crate) fn len(&self) -> usize {
        self.w.len()
    }

    /// Charge `j`: position and charge.
    pub(crate) fn get(&self, j: usize) -> ([f64; 3], f64) {
        ([self.x[j], self.y[j], self.z[j]], self.w[j])
    }

    /// The sum over the charges of `range` of `w_j (q - x_j) / (|q - x_j|^2 + s2)^(3/2)`.
    pub(crate) fn force_sum(&self, range: Range<usize>, q: [f64; 3], s2: f64) -> [f64; 3] {
        let cols = Columns {
            x: &self.x[range.clone()],
            y: &self.y[range.clone()],
            z: &self.z[range.clone()],
            w: &self.w[range],
        };
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU reported AVX2 at run time.
            return unsafe { force_sum_avx2(&cols, q, s2) };
        }
        force_sum_portable(&cols, q, s2)
    }

    /// The same sum on the two-wide path only, to test that both paths agree bit for bit.
    #[cfg(test)]
    fn force_sum_without_avx2(&self, q: [f64; 3], s2: f64) -> [f64; 3] {
        ChargeColumns { avx2: false, ..self.clone() }.force_sum(0..self.len(), q, s2)
    }
}

fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

struct Columns<'a> {
    x: &'a [f64],
    y: &'a [f64],
    z: &'a [f64],
    w: &'a [f64],
}

fn force_sum_portable(c: &Columns, q: [f64; 3], s2: f64) -> [f64; 3] {
    force_sum_blocked(c, q, s2)
}

/// Four terms at a time in AVX2 lanes, each group's terms added in order while the next group's
/// square roots and divisions run: the in-order sum is a chain of dependent additions, and
/// interleaving it with the next terms keeps both the divider and the adder busy. The same IEEE
/// operations as the plain loop, in the same order (no FMA: every product is rounded).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn force_sum_avx2(c: &Columns, q: [f64; 3], s2: f64) -> [f64; 3] {
    use std::arch::x86_64::*;
    let n = c.w.len();
    let groups = n / 4;
    let (qx, qy, qz, vs2) = (_mm256_set1_pd(q[0]), _mm256_set1_pd(q[1]), _mm256_set1_pd(q[2]), _mm256_set1_pd(s2));
    let terms = |i: usize| {
        // SAFETY: i + 4 <= n for every group, and the four columns have n entries.
        let load = |col: &[f64]| unsafe { _mm256_loadu_pd(col.as_ptr().add(i)) };
        let (dx, dy, dz) = (_mm256_sub_pd(qx, load(c.x)), _mm256_sub_pd(qy, load(c.y)), _mm256_sub_pd(qz, load(c.z)));
        let r2 = _mm256_add_pd(
            _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)), _mm256_mul_pd(dz, dz)),
            vs2,
        );
        let a = _mm256_div_pd(load(c.w), _mm256_mul_pd(r2, _mm256_sqrt_pd(r2)));
        (_mm256_mul_pd(a, dx), _mm256_mul_pd(a, dy), _mm256_mul_pd(a, dz))
    };
    let (mut fx, mut fy, mut fz) = (0.0, 0.0, 0.0);
    let mut add_in_order = |t: (__m256d, __m256d, __m256d)| {
        let (mut tx, mut ty, mut tz) = ([0.0; 4], [0.0; 4], [0.0; 4]);
        // SAFETY: each array holds four f64.
        unsafe {
            _mm256_storeu_pd(tx.as_mut_ptr(), t.0);
            _mm256_storeu_pd(ty.as_mut_ptr(), t.1);
            _mm256_storeu_pd(tz.as_mut_ptr(), t.2);
        }
        for k in 0..4 {
            fx += tx[k];
            fy += ty[k];
            fz += tz[k];
        }
    };
    if groups > 0 {
        let mut pending = terms(0);
        for g in 1..groups {
            let next = terms(4 * g);
            add_in_order(pending);
            pending = next;
        }
        add_in_order(pending);
    }
    for j in 4 * groups..n {
        let (dx, dy, dz) = (q[0] - c.x[j], q[1] - c.y[j], q[2] - c.z[j]);
        let r2 = dx * dx + dy * dy + dz * dz + s2;
        let a = c.w[j] / (r2 * r2.sqrt());
        (fx, fy, fz) = (fx + a * dx, fy + a * dy, fz + a * dz);
    }
    [fx, fy, fz]
}

#[inline(always)]
fn force_sum_blocked(c: &Columns, q: [f64; 3], s2: f64) -> [f64; 3] {
    let (mut fx, mut fy, mut fz) = (0.0, 0.0, 0.0);
    let (mut tx, mut ty, mut tz) = ([0.0; BLOCK], [0.0; BLOCK], [0.0; BLOCK]);
    let n = c.w.len();
    let mut start = 0;
    while start < n {
        let end = (start + BLOCK).min(n);
        let (xs, ys, zs, ws) = (&c.x[start..end], &c.y[start..end], &c.z[start..end], &c.w[start..end]);
        for k in 0..ws.len() {
            let (dx, dy, dz) = (q[0] - xs[k], q[1] - ys[k], q[2] - zs[k]);
            let r2 = dx * dx + dy * dy + dz * dz + s2;
            let a = ws[k] / (r2 * r2.sqrt());
            (tx[k], ty[k], tz[k]) = (a * dx, a * dy, a * dz);
        }
        for k in 0..ws.len() {
            fx += tx[k];
            fy += ty[k];
            fz += tz[k];
        }
        start = end;
    }
    [fx, fy, fz]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The plain loop every path must equal: one term after the other.
    fn plain(c: &ChargeColumns, q: [f64; 3], s2: f64) -> [f64; 3] {
        let mut f = [0.0; 3];
        for j in 0..c.len() {
            let (x, w) = c.get(j);
            let (dx, dy, dz) = (q[0] - x[0], q[1] - x[1], q[2] - x[2]);
            let r2 = dx * dx + dy * dy + dz * dz + s2;
            let a = w / (r2 * r2.sqrt());
            f[0] += a * dx;
            f[1] += a * dy;
            f[2] += a * dz;
        }
        f
    }

    fn columns(charges: &[([f64; 3], f64)]) -> ChargeColumns {
        let mut c = ChargeColumns::with_capacity(charges.len());
        for &(x, w) in charges {
            c.push(x, w);
        }
        c
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]

        /// Both lane widths give the plain loop's bits, for any count (blocks and their remainder).
        #[test]
        fn every_path_adds_the_terms_as_the_plain_loop_does(
            charges in prop::collection::vec((prop::array::uniform3(-20.0..20.0f64), 1e-6..3.0f64), 0..200),
            q in prop::array::uniform3(-25.0..25.0f64),
            s in 0.0..0.5f64,
        ) {
            let c = columns(&charges);
            let want = plain(&c, q, s * s).map(f64::to_bits);
            prop_assert_eq!(c.force_sum(0..c.len(), q, s * s).map(f64::to_bits), want);
            prop_assert_eq!(c.force_sum_without_avx2(q, s * s).map(f64::to_bits), want);
        }
    }

    #[test]
    fn a_range_sums_only_its_charges() {
        let c = columns(&[([1.0, 0.0, 0.0], 1.0), ([0.0, 2.0, 0.0], 2.0), ([0.0, 0.0, 3.0], 3.0)]);
        let only_second = columns(&[([0.0, 2.0, 0.0], 2.0)]);
        let q = [0.5, -0.5, 0.25];
        assert_eq!(c.force_sum(1..2, q, 0.01), plain(&only_second, q, 0.01));
        assert_ne!(c.force_sum(0..3, q, 0.01), c.force_sum(1..2, q, 0.01));
    }
}
