//! `summary.json` `information_age`: per directed link `src->dst`, how old the newest sample of
//! `src` that `dst`'s controller used was at its control instants (docs/summary.md), beside the
//! delays the link's model gave the messages it delivered.
//!
//! The ages are the peers' own (`Peer::information_age`): a UAV records, at each control instant,
//! every neighbour sample it steers by and, as the leader, the operator's command; the operator
//! records the leader feedback in use at each haptic instant. A peer killed by a fault reports
//! nothing (over Zenoh its report is never written), so its links have no entry in either driver.

use serde::Serialize;
use std::collections::BTreeMap;
use teleswarm_netem::LinkStats;
use teleswarm_proto::{InformationAge, PeerId};

/// One link's information age against its delays.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LinkAge {
    /// Control instants at which the receiver used a sample of this link.
    pub used: u64,
    /// The mean age, s (exact).
    pub mean_s: f64,
    /// The 95th percentile, s, by nearest rank at 1 ms (the upper edge of its bin): exact in
    /// virtual time, where every instant is a whole physics step of 1 ms.
    pub p95_s: f64,
    /// The largest age, s (exact).
    pub max_s: f64,
    /// The modelled delays of the messages the link delivered (`links.<link>`), for comparison.
    pub delay_mean_s: Option<f64>,
    pub delay_p95_s: Option<f64>,
    pub delay_bound_s: Option<f64>,
}

/// The `information_age` section from each receiver's ages and the links' statistics.
pub fn link_ages(
    ages: &BTreeMap<PeerId, InformationAge>,
    links: &[(PeerId, PeerId, LinkStats)],
) -> BTreeMap<String, LinkAge> {
    let stats: BTreeMap<(PeerId, PeerId), &LinkStats> = links.iter().map(|(a, b, st)| ((*a, *b), st)).collect();
    let mut out = BTreeMap::new();
    for (&dst, age) in ages {
        for (src, h) in age.sources() {
            let (Some(mean), Some(p95), Some(max)) = (h.mean(), h.percentile(0.95), h.max()) else { continue };
            let link = stats.get(&(src, dst));
            out.insert(
                format!("{src}->{dst}"),
                LinkAge {
                    used: h.total(),
                    mean_s: mean.as_secs_f64(),
                    p95_s: p95.as_secs_f64(),
                    max_s: max.as_secs_f64(),
                    delay_mean_s: link.and_then(|l| l.delay_mean_s),
                    delay_p95_s: link.and_then(|l| l.delay_p95_s),
                    delay_bound_s: link.map(|l| l.delay_bound_s),
                },
            );
        }
    }
    out
}
