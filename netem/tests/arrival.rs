//! The links' arrival function arr(t), the earliest delivery of a message sent at or after t,
//! against a brute force over every physics instant, with its draw cache kept across queries as
//! the lookahead keeps it (its last answer decides later ones where it can), and the delays of
//! the messages sent drawn through the same cache (a link shares it between the two).

use proptest::prelude::*;
use teleswarm_config::DelayProcess;
use teleswarm_netem::{DelayModel, DrawCache};
use teleswarm_proto::SimTime;

const H_NS: u64 = 1_000_000;

/// min over grid instants t' >= from of t' + max(h, ceil_h(delay(t'))), capped at `until`: the
/// relay's delivery rule, sent at every instant (a delay is at most the bound, so the search ends).
fn brute_force(m: &DelayModel, from: u64, until: u64) -> u64 {
    let last = from + m.bound().as_nanos() + 2 * H_NS;
    (from..=last)
        .step_by(H_NS as usize)
        .map(|t| t + H_NS.max(m.delay_at(SimTime::from_nanos(t)).as_nanos().div_ceil(H_NS) * H_NS))
        .min()
        .expect("at least one instant")
        .min(until)
}

fn model(uniform: bool, hold_ms: u64, seed: u64) -> DelayModel {
    let hold_s = hold_ms as f64 * 1e-3;
    let process = if uniform {
        DelayProcess::Uniform { min_s: 0.0, max_s: 0.3, hold_s }
    } else {
        DelayProcess::TruncatedNormal { mean_s: 0.1, std_s: 0.08, min_s: 0.0, max_s: 0.3, hold_s }
    };
    DelayModel::new(&process, 0.3, seed).expect("a valid process")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// A run of queries with non-decreasing `from` (the peers' instants only move forward) and
    /// any cap: every answer is the brute force's, with the cache shared by all of them.
    #[test]
    fn cached_answers_are_the_brute_force(
        uniform: bool,
        hold_ms in 1u64..30,
        seed in 0u64..1000,
        steps in prop::collection::vec((0u64..40, 1u64..400), 1..60),
    ) {
        let m = model(uniform, hold_ms, seed);
        let h = SimTime::from_nanos(H_NS);
        let mut cache = DrawCache::default();
        let mut from = 0;
        for (advance_ms, cap_ms) in steps {
            from += advance_ms * H_NS;
            let until = from + cap_ms * H_NS;
            let got = m.earliest_delivery(SimTime::from_nanos(from), h, SimTime::from_nanos(until), &mut cache);
            prop_assert_eq!(got.as_nanos(), brute_force(&m, from, until), "from {} ns, until {} ns", from, until);
        }
    }

    /// The lookahead's queries and the delays of the messages the peer then sends, interleaved on
    /// one cache as a link interleaves them: every delay is the process's own value at its send
    /// time, and every arrival still the brute force's.
    #[test]
    fn delays_drawn_through_the_cache_are_the_process_values(
        uniform: bool,
        hold_ms in 1u64..30,
        seed in 0u64..1000,
        rounds in prop::collection::vec((0u64..40, 1u64..400, prop::collection::vec(0u64..25, 0..6)), 1..40),
    ) {
        let m = model(uniform, hold_ms, seed);
        let h = SimTime::from_nanos(H_NS);
        let mut cache = DrawCache::default();
        let mut from = 0;
        for (advance_ms, cap_ms, sends) in rounds {
            from += advance_ms * H_NS;
            let until = from + cap_ms * H_NS;
            let got = m.earliest_delivery(SimTime::from_nanos(from), h, SimTime::from_nanos(until), &mut cache);
            prop_assert_eq!(got.as_nanos(), brute_force(&m, from, until), "from {} ns, until {} ns", from, until);
            // The window's sends, in time order from the window's start.
            let mut t = from;
            for gap_ms in sends {
                t += gap_ms * H_NS;
                let at = SimTime::from_nanos(t);
                prop_assert_eq!(m.delay_at_cached(at, &mut cache), m.delay_at(at), "sent at {} ns", t);
            }
            from = t;
        }
    }
}
