//! Bernoulli loss: rate, independence, determinism, and its own stream.

use teleswarm_config::{DelayProcess, LinkSpec, LossModel as SpecLoss};
use teleswarm_netem::{Fate, LinkLoss, LinkModel, LossModel, NetemError};
use teleswarm_proto::{PeerId, SimTime};

const N: u64 = 100_000;

#[test]
fn bernoulli_loss_rate_is_within_3_sigma_of_p() {
    for (p, seed) in [(0.01, 1), (0.1, 2), (0.5, 3), (0.9, 4)] {
        let mut loss = LinkLoss::new(LossModel::Bernoulli { p }, seed).unwrap();
        let lost = (0..N).filter(|&s| loss.is_lost(s)).count() as f64;
        let sigma = (N as f64 * p * (1.0 - p)).sqrt();
        assert!((lost - N as f64 * p).abs() <= 3.0 * sigma, "p = {p}: {lost} lost of {N}");
    }
}

#[test]
fn losses_are_independent_from_one_message_to_the_next() {
    // Consecutive pairs both lost: mean (N - 1) p^2; overlapping pairs share a message, so the
    // variance is N (p^2 (1 - p^2) + 2 (p^3 - p^4)). Allow 4 sigma.
    let p = 0.3;
    let mut loss = LinkLoss::new(LossModel::Bernoulli { p }, 12).unwrap();
    let lost: Vec<bool> = (0..N).map(|s| loss.is_lost(s)).collect();
    let pairs = lost.windows(2).filter(|w| w[0] && w[1]).count() as f64;
    let expected = (N - 1) as f64 * p * p;
    let sigma = (N as f64 * (p * p * (1.0 - p * p) + 2.0 * (p.powi(3) - p.powi(4)))).sqrt();
    assert!((pairs - expected).abs() < 4.0 * sigma, "{pairs} vs {expected}");
}

#[test]
fn certain_and_impossible_loss() {
    let mut never = LinkLoss::new(LossModel::Bernoulli { p: 0.0 }, 1).unwrap();
    let mut always = LinkLoss::new(LossModel::Bernoulli { p: 1.0 }, 1).unwrap();
    let mut none = LinkLoss::new(LossModel::None, 1).unwrap();
    assert!((0..10_000).all(|s| !never.is_lost(s) && always.is_lost(s) && !none.is_lost(s)));
    assert!(matches!(LinkLoss::new(LossModel::Bernoulli { p: 1.5 }, 1), Err(NetemError::Loss(_))));
    assert!(LossModel::try_from(&SpecLoss::Bernoulli { p: -0.1 }).is_err());
}

fn spec(delay: DelayProcess, p: f64) -> LinkSpec {
    LinkSpec { delay, delay_bound_s: 1.2, loss: SpecLoss::Bernoulli { p } }
}

fn pattern(l: &mut LinkModel, seqs: impl Iterator<Item = u64>) -> Vec<(u64, bool)> {
    seqs.map(|s| (s, l.fate(SimTime::from_millis(5 * s), s) == Fate::Lost)).collect()
}

#[test]
fn a_message_fate_depends_on_its_link_and_sequence_not_on_call_order() {
    let (a, b) = (PeerId::Uav(2), PeerId::Uav(4));
    let uniform = DelayProcess::Uniform { min_s: 0.0, max_s: 0.8, hold_s: 0.01 };
    let mut l = LinkModel::new(a, b, &spec(uniform.clone(), 0.2), 5).unwrap();
    let forward = pattern(&mut l, 0..5000);
    let mut again = LinkModel::new(a, b, &spec(uniform.clone(), 0.2), 5).unwrap();
    let mut backward = pattern(&mut again, (0..5000).rev());
    backward.reverse();
    assert_eq!(forward, backward);
    // The loss stream is not the delay stream: another delay process leaves the losses alone.
    let mut other_delay = LinkModel::new(a, b, &spec(DelayProcess::Constant { value_s: 0.1 }, 0.2), 5).unwrap();
    assert_eq!(pattern(&mut other_delay, 0..5000), forward);
    // Another link or seed loses other messages.
    let mut reverse_link = LinkModel::new(b, a, &spec(uniform.clone(), 0.2), 5).unwrap();
    assert_ne!(pattern(&mut reverse_link, 0..5000), forward);
    let mut other_seed = LinkModel::new(a, b, &spec(uniform, 0.2), 6).unwrap();
    assert_ne!(pattern(&mut other_seed, 0..5000), forward);
    // The link counted them.
    let s = l.stats();
    assert_eq!(s.sent, 5000);
    assert_eq!(s.lost as usize, forward.iter().filter(|(_, lost)| *lost).count());
    assert_eq!(s.in_flight, s.sent - s.lost);
}
