//! Shared helpers: a seeded generator (no global randomness) and random poses inside the stops.
#![allow(dead_code)]

use nalgebra::Vector3;
use teleswarm_config::OmniParams;
use teleswarm_operator::JointLimits;

/// SplitMix64: small, seeded, reproducible.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn vector(&mut self, scale: f64) -> Vector3<f64> {
        Vector3::new(self.uniform(-scale, scale), self.uniform(-scale, scale), self.uniform(-scale, scale))
    }
    /// A pose inside the default joint stops (the band |th2 - th3| <= D included).
    pub fn pose(&mut self, p: &OmniParams) -> Vector3<f64> {
        let lim = JointLimits::from_params(p).unwrap();
        loop {
            let th = Vector3::new(
                self.uniform(lim.min[0], lim.max[0]),
                self.uniform(lim.min[1], lim.max[1]),
                self.uniform(lim.min[2], lim.max[2]),
            );
            if lim.contains(&th) {
                return th;
            }
        }
    }
}

/// Largest absolute entry.
pub fn max_abs(m: &nalgebra::Matrix3<f64>) -> f64 {
    m.iter().fold(0.0f64, |a, v| a.max(v.abs()))
}

/// The Omni's gravitational potential energy m g z_com(theta), J, written from the geometry of
/// eq. (51) (device y is up) and not from eq. (60). The constants k8..k10 of eq. (61) are mass
/// moments m g l (N m) of three lumps: link 1 with what it carries out to the elbow (k8, at the
/// elbow's height L1 sin th2 over L1), link 2 below the elbow (k9, along the elbow-to-HIP height
/// -L2 cos th3 over L2) and the mass mounted a quarter turn behind link 1 (k10, at the height of a
/// unit lever at th2 - pi/2).
pub fn potential_energy(p: &OmniParams, th: &Vector3<f64>) -> f64 {
    let [l1, l2] = p.link_lengths_m;
    let [k8, k9, k10] = p.gravity_k;
    let elbow = l1 * th[1].sin();
    let hip = elbow - l2 * th[2].cos();
    k8 * elbow / l1 + k9 * (hip - elbow) / l2 + k10 * (th[1] - std::f64::consts::FRAC_PI_2).sin()
}

/// d V / d theta by central differences.
pub fn potential_gradient(p: &OmniParams, th: &Vector3<f64>) -> Vector3<f64> {
    let e = 1e-6;
    Vector3::from_fn(|i, _| {
        let (mut a, mut b) = (*th, *th);
        a[i] += e;
        b[i] -= e;
        (potential_energy(p, &a) - potential_energy(p, &b)) / (2.0 * e)
    })
}
