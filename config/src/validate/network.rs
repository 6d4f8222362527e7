//! The network's checks: the three default links, every per-link override, and each link's
//! delay process (bounded by its `delay_bound_s`) and loss model.

use super::{Check, fail, non_negative, positive};
use crate::{DelayProcess, LinkSpec, LossModel, Scenario, load_delay_trace};
use std::collections::BTreeSet;

pub(super) fn network(s: &Scenario) -> Check {
    let n = &s.network;
    link("network.master_to_leader", &n.master_to_leader)?;
    link("network.leader_to_master", &n.leader_to_master)?;
    link("network.uav_to_uav", &n.uav_to_uav)?;
    let ids = s.uav_ids();
    let leader = format!("uav{}", s.formation.leader);
    let mut seen = BTreeSet::new();
    for (i, l) in n.links.iter().enumerate() {
        let key = format!("network.links[{i}]");
        let peer_ok = |p: &str| p == "operator" || ids.iter().any(|id| format!("uav{id}") == p);
        for (field, v) in [("from", &l.from), ("to", &l.to)] {
            if !peer_ok(v) {
                return fail(
                    format!("{key}.{field}"),
                    format!("`{v}` is not a peer: expected `operator` or `uav1`..`uav{}`", ids.len()),
                );
            }
        }
        let op_link = l.from == "operator" || l.to == "operator";
        if l.from == l.to || (op_link && l.from != leader && l.to != leader) {
            return fail(
                key,
                format!("`{}` -> `{}` is not a link: links join two UAVs, or the operator and {leader}", l.from, l.to),
            );
        }
        if !seen.insert((l.from.as_str(), l.to.as_str())) {
            return fail(key, format!("`{}` -> `{}` is overridden twice", l.from, l.to));
        }
        link(&key, &LinkSpec { delay: l.delay.clone(), delay_bound_s: l.delay_bound_s, loss: l.loss.clone() })?;
    }
    Ok(())
}

fn link(key: &str, l: &LinkSpec) -> Check {
    let bound_key = format!("{key}.delay_bound_s");
    non_negative(&bound_key, l.delay_bound_s)?;
    let b = l.delay_bound_s;
    let dk = format!("{key}.delay");
    let exceeds = |what: &str, v: f64| {
        fail(
            format!("{dk}.{what}"),
            format!("the delay can reach {v} s, above {bound_key} = {b} s; it must stay within the bound"),
        )
    };
    match &l.delay {
        DelayProcess::Constant { value_s } => {
            non_negative(&format!("{dk}.value_s"), *value_s)?;
            if *value_s > b {
                return exceeds("value_s", *value_s);
            }
        }
        DelayProcess::Uniform { min_s, max_s, hold_s } | DelayProcess::TruncatedNormal { min_s, max_s, hold_s, .. } => {
            non_negative(&format!("{dk}.min_s"), *min_s)?;
            if max_s < min_s {
                return fail(format!("{dk}.max_s"), format!("must be >= min_s = {min_s}"));
            }
            if *max_s > b {
                return exceeds("max_s", *max_s);
            }
            positive(&format!("{dk}.hold_s"), *hold_s)?;
            if let DelayProcess::TruncatedNormal { std_s, .. } = &l.delay {
                positive(&format!("{dk}.std_s"), *std_s)?;
            }
        }
        DelayProcess::Trace { file, .. } => {
            let trace = load_delay_trace(file).map_err(|e| (format!("{dk}.file"), e))?;
            let max = trace.max_delay_s();
            if max > b {
                return exceeds("file", max);
            }
        }
    }
    match &l.loss {
        LossModel::None => Ok(()),
        LossModel::Bernoulli { p } if (0.0..=1.0).contains(p) => Ok(()),
        LossModel::Bernoulli { p } => {
            fail(format!("{key}.loss.p"), format!("a probability must be in [0, 1] (got {p})"))
        }
        LossModel::GilbertElliott { p_good_to_bad, p_bad_to_good, loss_good, loss_bad } => {
            for (name, p) in [
                ("p_good_to_bad", p_good_to_bad),
                ("p_bad_to_good", p_bad_to_good),
                ("loss_good", loss_good),
                ("loss_bad", loss_bad),
            ] {
                if !(0.0..=1.0).contains(p) {
                    return fail(format!("{key}.loss.{name}"), format!("a probability must be in [0, 1] (got {p})"));
                }
            }
            if *p_bad_to_good == 0.0 && *p_good_to_bad > 0.0 {
                return fail(
                    format!("{key}.loss.p_bad_to_good"),
                    "must be > 0: with 0 the chain never leaves the bad state",
                );
            }
            Ok(())
        }
    }
}
