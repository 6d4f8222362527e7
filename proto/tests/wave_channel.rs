//! The wave channel closed at both ends (master: proto's `master` port; leader: its `slave` port
//! tracking with gain k), at one sample rate, through delays: the energy it stores.
//!
//! The energy the channel holds after step n is E_n = sum over steps of (P_m - P_s) dt, with
//! P_m = F_m . xdot_m the power the master puts in and P_s = F_s . xdot_s the power the leader
//! takes out (docs/scenario.md, "The wave-variable channel").

use rand::{RngExt, SeedableRng};
use std::collections::VecDeque;
use teleswarm_proto::SimTime;
use teleswarm_proto::wave::{Vec3, WaveImpedance, dot, wave_power};
use teleswarm_proto::wave_receiver::WaveReceiver;

const DT: f64 = 0.005;
/// A wave on its way: (arrival step, send step, wave).
type InFlight = (usize, usize, Vec3);

fn rand3(rng: &mut rand_chacha::ChaCha8Rng, r: f64) -> Vec3 {
    [rng.random_range(-r..r), rng.random_range(-r..r), rng.random_range(-r..r)]
}

/// A constant delay of D samples each way: the channel stores exactly the energy of the waves in
/// flight, sum of (|u|^2 + |v|^2)/2 dt over them, which is never negative.
#[test]
fn with_a_constant_delay_the_stored_energy_is_the_energy_in_flight() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for (b, k, d) in [(2.3, 2.3, 1), (0.5, 2.3, 20), (5.0, 0.4, 160), (1.0, 0.0, 7)] {
        let w = WaveImpedance::new(b).unwrap();
        // Waves in flight, oldest first; zero waves (no energy) before the first arrive.
        let mut forward: VecDeque<Vec3> = std::iter::repeat_n([0.0; 3], d).collect();
        let mut back: VecDeque<Vec3> = std::iter::repeat_n([0.0; 3], d).collect();
        let mut stored = 0.0;
        for n in 0..3000 {
            let xdot_m = rand3(&mut rng, 1.0);
            let v_1 = rand3(&mut rng, 1.0);
            let m = w.master(&xdot_m, &back.pop_front().unwrap());
            forward.push_back(m.u);
            let s = w.slave(&forward.pop_front().unwrap(), &v_1, k);
            back.push_back(s.v);
            stored += (dot(&m.force, &xdot_m) - dot(&s.force, &s.velocity)) * DT;
            let in_flight: f64 = forward.iter().chain(&back).map(|x| wave_power(x) * DT).sum();
            assert!(
                (stored - in_flight).abs() < 1e-9 * (1.0 + in_flight),
                "b {b} k {k} D {d} n {n}: {stored} vs {in_flight}"
            );
            assert!(stored >= -1e-12, "b {b} k {k} D {d} n {n}: the channel gave out energy it never had ({stored} J)");
        }
    }
}

/// Delays that grow and shrink (each sample its own, up to 40 samples; the newest by send time is
/// held): plain wave variables give out more energy than they were given at some step, the
/// channel with each end's reservoir never does.
#[test]
fn with_time_varying_delays_only_the_reservoir_keeps_the_stored_energy_non_negative() {
    let mut plain_went_negative = 0;
    for seed in 0..10 {
        for limit in [false, true] {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let (w, k, steps) = (WaveImpedance::new(2.3).unwrap(), 2.3, 4000usize);
            let (mut to_leader, mut to_master) = (WaveReceiver::new(DT, limit), WaveReceiver::new(DT, limit));
            // Both directions.
            let (mut fwd, mut ret): (Vec<InFlight>, Vec<InFlight>) = (Vec::new(), Vec::new());
            let (mut stored, mut lowest) = (0.0f64, 0.0f64);
            // A delay that drifts slowly (so it stretches and squeezes the stream) plus jitter.
            let delay = |n: usize, rng: &mut rand_chacha::ChaCha8Rng| {
                (20.0 + 18.0 * (n as f64 / 300.0).sin() + rng.random_range(-2.0..2.0)).round().max(0.0) as usize
            };
            for n in 0..steps {
                let t = n as f64 * DT;
                let xdot_m = [0.5 * (0.7 * t).sin() + 0.3, 0.2 * (1.3 * t).cos(), 0.0];
                let v_1 = [0.4 * (0.5 * t).sin(), 0.1, 0.0];
                for (q, r) in [(&mut ret, &mut to_master), (&mut fwd, &mut to_leader)] {
                    for &(_, sent, x) in q.iter().filter(|(at, _, _)| *at == n) {
                        r.offer(SimTime::from_secs_f64(sent as f64 * DT), sent as u64, x);
                    }
                    q.retain(|(at, _, _)| *at > n);
                }
                let m = w.master(&xdot_m, &to_master.take(DT));
                let s = w.slave(&to_leader.take(DT), &v_1, k);
                fwd.push((n + delay(n, &mut rng), n, m.u));
                ret.push((n + delay(n + 77, &mut rng), n, s.v));
                stored += (dot(&m.force, &xdot_m) - dot(&s.force, &s.velocity)) * DT;
                lowest = lowest.min(stored);
            }
            if limit {
                assert!(lowest >= -1e-9, "seed {seed}: with the reservoir the channel gave out {lowest} J");
            } else if lowest < -1e-3 {
                plain_went_negative += 1;
            }
        }
    }
    eprintln!("plain went negative in {plain_went_negative} of 10 seeds");
    // Measured: all 10 seeds.
    assert!(plain_went_negative >= 8, "plain wave variables rarely gave out energy: the test shows little");
}
