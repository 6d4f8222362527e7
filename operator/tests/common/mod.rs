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
