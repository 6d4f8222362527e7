//! Niemeyer-Slotine wave variables for the master-leader channel (`operator.channel = "wave"`;
//! docs/scenario.md, "The wave-variable channel").
//!
//! Each end of the channel is a port with a velocity xdot (m/s) and a force F (N), per world axis,
//! signed so that F . xdot is the power flowing INTO the channel at the master and OUT of it at the
//! leader. With the wave impedance b (N s/m) the two directions carry
//!
//!   u = (b xdot_m + F_m) / sqrt(2b)     master -> leader (forward wave)
//!   v = (b xdot_s - F_s) / sqrt(2b)     leader -> master (returned wave)
//!
//! so that at either port u^2/2 - v^2/2 = F . xdot: the power balance. A wave is in sqrt(W); its
//! square, held over a sample period, is energy. Both ends solve for what they do not know:
//! the master knows xdot_m and the returned v, the leader knows the forward u and its own state.
//!
//! Pure functions on `[f64; 3]` (this crate has no linear algebra); the receiver that holds the
//! newest wave and keeps the energy books is [`crate::wave_receiver`].

/// A 3-vector in world axes.
pub type Vec3 = [f64; 3];

/// The wave impedance b, N s/m: finite and > 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WaveImpedance {
    b: f64,
    /// sqrt(2b), used by every transform.
    root_2b: f64,
}

/// The master's port at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MasterPort {
    /// F_m = b xdot_m - sqrt(2b) v: the force the channel takes from the master, N. The hand
    /// feels -F_m.
    pub force: Vec3,
    /// u = sqrt(2b) xdot_m - v: the forward wave to send.
    pub u: Vec3,
}

/// The leader's port at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlavePort {
    /// xdot_s: the velocity the channel commands the leader to track, m/s.
    pub velocity: Vec3,
    /// F_s = k (xdot_s - v_1): the leader's tracking force on that command, N.
    pub force: Vec3,
    /// v = (b xdot_s - F_s) / sqrt(2b): the returned wave to send.
    pub v: Vec3,
}

fn map(f: impl Fn(usize) -> f64) -> Vec3 {
    [f(0), f(1), f(2)]
}

/// |a|^2 / 2: the power a wave carries, W.
pub fn wave_power(a: &Vec3) -> f64 {
    0.5 * a.iter().map(|x| x * x).sum::<f64>()
}

/// a . b.
pub fn dot(a: &Vec3, b: &Vec3) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl WaveImpedance {
    /// b in N s/m; refused unless finite and > 0.
    pub fn new(b: f64) -> Result<Self, String> {
        if !(b.is_finite() && b > 0.0) {
            return Err(format!("the wave impedance must be finite and > 0 N s/m (got {b})"));
        }
        Ok(WaveImpedance { b, root_2b: (2.0 * b).sqrt() })
    }

    pub fn b(&self) -> f64 {
        self.b
    }

    /// The forward wave of a port with velocity `xdot` and force `f`: (b xdot + F) / sqrt(2b).
    pub fn forward(&self, xdot: &Vec3, f: &Vec3) -> Vec3 {
        map(|i| (self.b * xdot[i] + f[i]) / self.root_2b)
    }

    /// The returned wave of a port with velocity `xdot` and force `f`: (b xdot - F) / sqrt(2b).
    pub fn returned(&self, xdot: &Vec3, f: &Vec3) -> Vec3 {
        map(|i| (self.b * xdot[i] - f[i]) / self.root_2b)
    }

    /// The master's port: it imposes xdot_m and hears the returned wave `v`. Solving
    /// v = (b xdot_m - F_m)/sqrt(2b) for F_m gives F_m = b xdot_m - sqrt(2b) v, and then
    /// u = (b xdot_m + F_m)/sqrt(2b) = sqrt(2b) xdot_m - v.
    pub fn master(&self, xdot_m: &Vec3, v: &Vec3) -> MasterPort {
        MasterPort {
            force: map(|i| self.b * xdot_m[i] - self.root_2b * v[i]),
            u: map(|i| self.root_2b * xdot_m[i] - v[i]),
        }
    }

    /// The leader's port: it hears the forward wave `u`, flies at `v_1` and tracks a commanded
    /// velocity with the gain `k` (N s/m), F_s = k (xdot_s - v_1). Solving
    /// u = (b xdot_s + F_s)/sqrt(2b) with that F_s for xdot_s:
    ///   xdot_s = (sqrt(2b) u + k v_1) / (b + k),
    /// then v = (b xdot_s - F_s)/sqrt(2b). `k` must be >= 0 (validated with the gains).
    pub fn slave(&self, u: &Vec3, v_1: &Vec3, k: f64) -> SlavePort {
        let velocity = map(|i| (self.root_2b * u[i] + k * v_1[i]) / (self.b + k));
        let force = map(|i| k * (velocity[i] - v_1[i]));
        SlavePort { velocity, force, v: self.returned(&velocity, &force) }
    }

    /// The leader's port when the failsafe holds it still (no fresh command: xdot_s = 0 imposed
    /// outside the channel), F_s = k (0 - v_1).
    pub fn slave_held(&self, v_1: &Vec3, k: f64) -> SlavePort {
        let velocity = [0.0; 3];
        let force = map(|i| -k * v_1[i]);
        SlavePort { velocity, force, v: self.returned(&velocity, &force) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn rand3(rng: &mut rand_chacha::ChaCha8Rng, r: f64) -> Vec3 {
        [rng.random_range(-r..r), rng.random_range(-r..r), rng.random_range(-r..r)]
    }

    #[test]
    fn the_impedance_must_be_finite_and_positive() {
        for b in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(WaveImpedance::new(b).unwrap_err().contains("finite and > 0"), "{b}");
        }
        assert_eq!(WaveImpedance::new(2.5).unwrap().b(), 2.5);
    }

    /// u^2/2 - v^2/2 = F . xdot at any port, and at the master's and the leader's ports as they
    /// solve for their unknowns.
    #[test]
    fn the_power_balance_holds_at_every_port() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..1000 {
            let w = WaveImpedance::new(rng.random_range(0.01..20.0)).unwrap();
            let (xdot, f) = (rand3(&mut rng, 3.0), rand3(&mut rng, 5.0));
            let (u, v) = (w.forward(&xdot, &f), w.returned(&xdot, &f));
            let scale = 1.0 + dot(&xdot, &xdot) * w.b() + dot(&f, &f) / w.b();
            assert!((wave_power(&u) - wave_power(&v) - dot(&f, &xdot)).abs() < 1e-13 * scale);

            let m = w.master(&xdot, &v);
            let p = wave_power(&m.u) - wave_power(&v) - dot(&m.force, &xdot);
            assert!(p.abs() < 1e-12 * scale, "master {p}");
            // The master's F_m is the port's own F: it reproduces the wave it heard.
            let back = w.returned(&xdot, &m.force);
            assert!((0..3).all(|i| (back[i] - v[i]).abs() < 1e-12 * scale.sqrt()));

            let (v_1, k) = (rand3(&mut rng, 2.0), rng.random_range(0.0..10.0));
            let s = w.slave(&u, &v_1, k);
            let p = wave_power(&u) - wave_power(&s.v) - dot(&s.force, &s.velocity);
            assert!(p.abs() < 1e-12 * scale, "slave {p}");
            let fwd = w.forward(&s.velocity, &s.force);
            assert!((0..3).all(|i| (fwd[i] - u[i]).abs() < 1e-12 * scale.sqrt()), "{fwd:?} vs {u:?}");
            assert!((0..3).all(|i| (s.force[i] - k * (s.velocity[i] - v_1[i])).abs() < 1e-12 * scale));
        }
    }

    /// Matched termination: a leader held against a wall (v_1 = 0) with k = b returns no wave,
    /// so the master feels a pure damper b, F_m = b xdot_m, whatever the delay.
    #[test]
    fn a_matched_blocked_leader_reflects_nothing() {
        let w = WaveImpedance::new(1.7).unwrap();
        let xdot = [0.4, -0.1, 0.05];
        let m = w.master(&xdot, &[0.0; 3]);
        let s = w.slave(&m.u, &[0.0; 3], w.b());
        assert!(s.v.iter().all(|x| x.abs() < 1e-15), "{:?}", s.v);
        assert!((0..3).all(|i| (m.force[i] - w.b() * xdot[i]).abs() < 1e-15));
    }

    /// A blocked leader (v_1 = 0) is a damper k at the channel's far end; with the round trip as
    /// the unit of time and xdot_m held, the returned wave after n round trips is
    /// v_n = v* (1 - (-G)^n), G = (b - k)/(b + k) the reflection coefficient and
    /// v* = (b - k) xdot_m / sqrt(2b), so F_m = b xdot_m - sqrt(2b) v_n tends to k xdot_m:
    /// with no delay left to matter (steady state) the channel is transparent, the master feels
    /// the leader's impedance.
    #[test]
    fn round_trips_converge_to_the_leader_impedance_in_closed_form() {
        for (b, k) in [(0.5, 2.3), (2.3, 0.5), (1.0, 1.0), (3.0, 0.1)] {
            let w = WaveImpedance::new(b).unwrap();
            let xdot = [0.5, -0.2, 0.1];
            let g = (b - k) / (b + k);
            let mut v = [0.0; 3];
            for n in 0..400 {
                let closed = map(|i| (b - k) * xdot[i] / (2.0 * b).sqrt() * (1.0 - (-g).powi(n)));
                assert!((0..3).all(|i| (v[i] - closed[i]).abs() < 1e-12), "b {b} k {k} n {n}: {v:?} vs {closed:?}");
                let m = w.master(&xdot, &v);
                v = w.slave(&m.u, &[0.0; 3], k).v;
            }
            let m = w.master(&xdot, &v);
            assert!((0..3).all(|i| (m.force[i] - k * xdot[i]).abs() < 1e-6), "b {b} k {k}: {:?}", m.force);
        }
    }

    /// The failsafe's port: the leader holds still (xdot_s = 0) and the wave it returns is its
    /// braking force's, v = k v_1 / sqrt(2b).
    #[test]
    fn a_held_leader_returns_its_braking_force() {
        let w = WaveImpedance::new(2.0).unwrap();
        let s = w.slave_held(&[0.3, 0.0, -0.1], 2.3);
        assert_eq!(s.velocity, [0.0; 3]);
        assert!((s.force[0] + 0.69).abs() < 1e-15 && (s.v[0] - 0.69 / 2.0).abs() < 1e-15, "{s:?}");
    }
}
