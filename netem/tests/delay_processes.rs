//! The delay processes: bounds, statistics, hold intervals, determinism.
//!
//! Statistical tolerances: every check below uses 4 to 5 standard errors of the estimate, so a
//! correct implementation fails a given seed with probability below 1e-4 per check; the seeds are
//! fixed, so each test is deterministic (it either always passes or always fails).

use teleswarm_config::{DelayProcess, LinkSpec, LossModel};
use teleswarm_netem::{DelayModel, LinkModel, NetemError};
use teleswarm_proto::{PeerId, SimTime};

const N: u64 = 100_000;

fn uniform(min_s: f64, max_s: f64, hold_s: f64) -> DelayProcess {
    DelayProcess::Uniform { min_s, max_s, hold_s }
}

fn normal(mean_s: f64, std_s: f64, min_s: f64, max_s: f64, hold_s: f64) -> DelayProcess {
    DelayProcess::TruncatedNormal { mean_s, std_s, min_s, max_s, hold_s }
}

/// One query in each of N consecutive hold intervals, at a varying offset inside the interval.
fn draws(m: &DelayModel) -> Vec<f64> {
    let hold = m.hold().expect("a random process").as_nanos();
    (0..N).map(|k| m.delay_at(SimTime::from_nanos(k * hold + (k * 7919) % hold)).as_secs_f64()).collect()
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

fn variance(x: &[f64]) -> f64 {
    let m = mean(x);
    x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64
}

#[test]
fn no_random_process_exceeds_its_bound_over_1e5_draws() {
    // Processes whose largest value is the bound itself: the tightest case.
    let cases = [
        (uniform(0.0, 0.8, 0.01), 0.8),
        (uniform(0.0, 0.3, 0.01), 0.7),
        (normal(0.4, 0.3, 0.0, 0.8, 0.01), 0.8),
        // Mean far above the interval: every value comes from the inversion fallback.
        (normal(1.0, 0.01, 0.0, 0.1, 0.01), 0.1),
        // Mean inside, std huge: acceptance ~ 1e-4, mostly the fallback too.
        (normal(0.4, 100.0, 0.39, 0.41, 0.01), 0.41),
    ];
    for (process, bound_s) in cases {
        let m = DelayModel::new(&process, bound_s, 11).unwrap();
        assert_eq!(m.bound(), SimTime::from_secs_f64(bound_s));
        let d = draws(&m);
        let max = d.iter().copied().fold(f64::MIN, f64::max);
        let min = d.iter().copied().fold(f64::MAX, f64::min);
        assert!(max <= bound_s, "{process:?}: {max} > bound {bound_s}");
        assert!(min >= 0.0);
        // Not trivially bounded: the draws reach the top of their range.
        let top = match process {
            DelayProcess::Uniform { max_s, .. } | DelayProcess::TruncatedNormal { max_s, .. } => max_s,
            _ => unreachable!(),
        };
        assert!(max > top - 0.01 * top, "{process:?}: max draw {max} far below {top}");
    }
}

#[test]
fn the_constant_process_is_its_value_and_at_most_its_bound() {
    let m = DelayModel::new(&DelayProcess::Constant { value_s: 0.7 }, 0.7, 1).unwrap();
    assert_eq!(m.hold(), None);
    for k in 0..N {
        assert_eq!(m.delay_at(SimTime::from_nanos(k * 1_234_567)), SimTime::from_millis(700));
    }
}

#[test]
fn a_process_that_could_exceed_its_bound_is_refused() {
    let over = [
        (DelayProcess::Constant { value_s: 0.71 }, 0.7),
        (uniform(0.0, 0.8, 0.01), 0.7999),
        (normal(0.1, 0.1, 0.0, 1.3, 0.01), 1.2),
    ];
    for (p, bound) in over {
        let e = DelayModel::new(&p, bound, 1).unwrap_err();
        assert!(matches!(&e, NetemError::Delay(m) if m.contains("exceeds delay_bound_s")), "{p:?}: {e}");
    }
    let malformed = [
        (uniform(0.5, 0.4, 0.01), 1.0),
        (uniform(0.0, 0.4, 0.0), 1.0),
        (uniform(-0.1, 0.4, 0.01), 1.0),
        (normal(0.1, 0.0, 0.0, 0.4, 0.01), 1.0),
        (normal(f64::NAN, 0.1, 0.0, 0.4, 0.01), 1.0),
        (DelayProcess::Constant { value_s: 0.1 }, f64::INFINITY),
    ];
    for (p, bound) in malformed {
        assert!(matches!(DelayModel::new(&p, bound, 1), Err(NetemError::Delay(_))), "{p:?} accepted");
    }
}

#[test]
fn uniform_draws_have_mean_half_range_and_cover_it() {
    let (lo, hi) = (0.2, 1.0);
    let d = draws(&DelayModel::new(&uniform(lo, hi, 0.01), 1.2, 5).unwrap());
    let w = hi - lo;
    // Standard error of the mean: w / sqrt(12 N) = 7.3e-4; allow 4 of them.
    let se = w / (12.0 * N as f64).sqrt();
    assert!((mean(&d) - (lo + hi) / 2.0).abs() < 4.0 * se, "mean {}", mean(&d));
    // Variance w^2 / 12; its relative standard error is sqrt(0.8 / N) = 0.28 %: allow 1.5 %.
    assert!((variance(&d) / (w * w / 12.0) - 1.0).abs() < 0.015, "variance {}", variance(&d));
    // Coverage: no draw in the bottom or top 0.1 % has probability 0.999^N = e^-100.
    let (min, max) = d.iter().fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
    assert!(min >= lo && min < lo + 1e-3 * w, "min {min}");
    assert!(max <= hi && max > hi - 1e-3 * w, "max {max}");
    // Ten equal bins: each count is Binomial(N, 0.1), sd 94.9; allow 5 sd.
    let mut bins = [0u64; 10];
    for x in &d {
        bins[(((x - lo) / w * 10.0) as usize).min(9)] += 1;
    }
    for (i, &c) in bins.iter().enumerate() {
        assert!((c as f64 - 10_000.0).abs() < 5.0 * 94.9, "bin {i}: {c}");
    }
}

#[test]
fn the_papers_uniform_process_matches_its_moments() {
    // T = 0.8 rand() (section 5.2) on the 1.2 s bound: mean 0.4 s, std 0.8 / sqrt 12.
    let d = draws(&DelayModel::new(&uniform(0.0, 0.8, 0.01), 1.2, 2024).unwrap());
    let se = 0.8 / (12.0 * N as f64).sqrt();
    assert!((mean(&d) - 0.4).abs() < 4.0 * se);
}

#[test]
fn truncated_normal_has_the_truncated_mean() {
    // Normal(0.2, 0.2) on [0, 0.8]: alpha = -1, beta = 3, mean = mu + s (phi(a) - phi(b)) / Z
    // = 0.256557 and sd 0.156989 (computed in closed form); standard error 5e-4, allow 4.
    let d = draws(&DelayModel::new(&normal(0.2, 0.2, 0.0, 0.8, 0.01), 0.8, 9).unwrap());
    assert!((mean(&d) - 0.256_557).abs() < 4.0 * 0.156_989 / (N as f64).sqrt(), "mean {}", mean(&d));
    assert!((variance(&d).sqrt() / 0.156_989 - 1.0).abs() < 0.02);
    assert!(d.iter().all(|&x| (0.0..=0.8).contains(&x)));
}

#[test]
fn truncated_normal_far_from_its_interval_piles_at_the_near_end() {
    // Normal(1.0, 0.01) on [0, 0.1]: z in [-100, -90]; by the Mills ratio the mean is
    // 1 - 0.01 (90 + 1/90 - 2/90^3) = 0.09988893, with sd ~ 0.01 / 90 = 1.1e-4.
    let d = draws(&DelayModel::new(&normal(1.0, 0.01, 0.0, 0.1, 0.01), 0.1, 3).unwrap());
    let se = 1.11e-4 / (N as f64).sqrt();
    assert!((mean(&d) - 0.099_888_93).abs() < 5.0 * se + 1e-9, "mean {}", mean(&d));
    // Std huge relative to [0.39, 0.41]: the law is nearly uniform there (mean 0.4).
    let d = draws(&DelayModel::new(&normal(0.4, 100.0, 0.39, 0.41, 0.01), 0.41, 3).unwrap());
    assert!((mean(&d) - 0.4).abs() < 4.0 * 0.02 / (12.0 * N as f64).sqrt());
    assert!(d.iter().all(|&x| (0.39..=0.41).contains(&x)));
}

#[test]
fn values_hold_within_an_interval_and_change_across_intervals() {
    for process in [uniform(0.0, 0.8, 0.05), normal(0.4, 0.2, 0.0, 0.8, 0.05)] {
        let m = DelayModel::new(&process, 1.2, 77).unwrap();
        let hold = m.hold().unwrap();
        assert_eq!(hold, SimTime::from_millis(50));
        let h = hold.as_nanos();
        let mut previous = None;
        for k in 0..2000 {
            let start = m.delay_at(SimTime::from_nanos(k * h));
            for offset in [1, h / 3, h / 2, h - 1] {
                assert_eq!(m.delay_at(SimTime::from_nanos(k * h + offset)), start, "interval {k} +{offset} ns");
            }
            // Continuous draws in whole ns: two equal neighbours have probability ~1e-9.
            assert_ne!(Some(start), previous, "intervals {} and {k} drew the same value", k.max(1) - 1);
            previous = Some(start);
        }
        // On the 1 ms physics grid, 1 s of queries sees exactly 20 distinct runs.
        let grid: Vec<SimTime> = (0..1000).map(|ms| m.delay_at(SimTime::from_millis(ms))).collect();
        assert_eq!(grid.windows(2).filter(|w| w[0] != w[1]).count() + 1, 20);
    }
}

fn link(from: PeerId, to: PeerId, seed: u64) -> LinkModel {
    let spec = LinkSpec { delay: uniform(0.0, 0.8, 0.01), delay_bound_s: 1.2, loss: LossModel::None };
    LinkModel::new(from, to, &spec, seed).unwrap()
}

fn sequence(l: &LinkModel) -> Vec<SimTime> {
    (0..1000).map(|ms| l.delay_model().delay_at(SimTime::from_millis(10 * ms))).collect()
}

#[test]
fn same_seed_same_sequence_other_seed_or_link_differs() {
    let (a, b) = (PeerId::Uav(1), PeerId::Uav(2));
    let reference = sequence(&link(a, b, 7));
    assert_eq!(sequence(&link(a, b, 7)), reference);
    let same = |other: &[SimTime]| other.iter().zip(&reference).filter(|(x, y)| x == y).count();
    // With 8e8 possible values per draw, a coincidence among 1000 pairs has probability ~1e-6.
    assert_eq!(same(&sequence(&link(a, b, 8))), 0, "another seed");
    assert_eq!(same(&sequence(&link(b, a, 7))), 0, "the reverse link");
    assert_eq!(same(&sequence(&link(a, PeerId::Uav(3), 7))), 0, "another destination");
    assert_eq!(same(&sequence(&link(PeerId::Operator, a, 7))), 0, "the operator's link");
}

#[test]
fn querying_times_out_of_order_gives_the_same_values() {
    let processes = [uniform(0.0, 0.8, 0.01), normal(0.3, 0.2, 0.0, 0.8, 0.002)];
    for p in processes {
        let m = DelayModel::new(&p, 1.2, 99).unwrap();
        let times: Vec<SimTime> = (0..20_000u64).map(|k| SimTime::from_nanos(k * 333_333)).collect();
        let in_order: Vec<SimTime> = times.iter().map(|&t| m.delay_at(t)).collect();
        // Reverse order, on a fresh model.
        let fresh = DelayModel::new(&p, 1.2, 99).unwrap();
        let reversed: Vec<SimTime> = times.iter().rev().map(|&t| fresh.delay_at(t)).collect();
        assert_eq!(reversed.into_iter().rev().collect::<Vec<_>>(), in_order);
        // A scrambled permutation (stride coprime with the length), with repeats.
        let n = times.len();
        for i in 0..n {
            let j = (i * 7_919) % n;
            assert_eq!(fresh.delay_at(times[j]), in_order[j]);
            assert_eq!(m.delay_at(times[j]), in_order[j]);
        }
    }
}
