//! Faults a scenario declares (`[[faults]]`): link events that netem applies, and process faults
//! that the driver applies to a peer. Every fault has a start `at_s` and, where it can end, an
//! optional `until_s` (absent: until the end of the run). Times are simulated seconds, so in
//! virtual time a fault lands at the same instant on every run with the same seed.

use serde::{Deserialize, Serialize};
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Fault {
    /// The directed link `from -> to` delivers nothing.
    LinkDown {
        from: String,
        to: String,
        at_s: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        until_s: Option<f64>,
    },
    /// Both directions between `a` and `b`.
    PairDown {
        a: String,
        b: String,
        at_s: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        until_s: Option<f64>,
    },
    /// Every link to and from `peer`.
    PeerLinksDown {
        peer: String,
        at_s: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        until_s: Option<f64>,
    },
    /// No link between a peer of `side_a` and a peer of `side_b` (both directions).
    Partition {
        side_a: Vec<String>,
        side_b: Vec<String>,
        at_s: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        until_s: Option<f64>,
    },
    /// Gilbert-Elliott burst loss on the selected links: a two-state Markov chain stepped once per
    /// message, losing with `loss_good` in the good state and `loss_bad` in the bad one.
    /// `from`/`to` select links (absent: any peer).
    BurstLoss {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        from: Option<String>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        to: Option<String>,
        p_good_to_bad: f64,
        p_bad_to_good: f64,
        #[serde(default)]
        loss_good: f64,
        #[serde(default = "one")]
        loss_bad: f64,
        at_s: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        until_s: Option<f64>,
    },
    /// `extra_s` added to the delay of every message sent on the selected links in the window.
    /// It may exceed the link's `delay_bound_s`: that is the experiment (Theorem 1 no longer
    /// covers the run; `check` says so for any scenario with faults).
    DelaySpike {
        #[serde(default, skip_serializing_if = "Option::is_none")]
        from: Option<String>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        to: Option<String>,
        extra_s: f64,
        at_s: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        until_s: Option<f64>,
    },
    /// The peer's process is killed (SIGKILL over Zenoh; in process, the peer stops for good).
    Kill { peer: String, at_s: f64 },
    /// The peer's process is stopped (SIGSTOP) at `at_s` and continued (SIGCONT) at `until_s`.
    Freeze {
        peer: String,
        at_s: f64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        until_s: Option<f64>,
    },
}

fn one() -> f64 {
    1.0
}

impl Fault {
    /// The kebab-case kind, as written in the scenario and in events.csv.
    pub fn kind(&self) -> &'static str {
        match self {
            Fault::LinkDown { .. } => "link-down",
            Fault::PairDown { .. } => "pair-down",
            Fault::PeerLinksDown { .. } => "peer-links-down",
            Fault::Partition { .. } => "partition",
            Fault::BurstLoss { .. } => "burst-loss",
            Fault::DelaySpike { .. } => "delay-spike",
            Fault::Kill { .. } => "kill",
            Fault::Freeze { .. } => "freeze",
        }
    }

    pub fn at_s(&self) -> f64 {
        match self {
            Fault::LinkDown { at_s, .. }
            | Fault::PairDown { at_s, .. }
            | Fault::PeerLinksDown { at_s, .. }
            | Fault::Partition { at_s, .. }
            | Fault::BurstLoss { at_s, .. }
            | Fault::DelaySpike { at_s, .. }
            | Fault::Kill { at_s, .. }
            | Fault::Freeze { at_s, .. } => *at_s,
        }
    }

    /// When the fault ends; `None` for a kill or an open-ended fault.
    pub fn until_s(&self) -> Option<f64> {
        match self {
            Fault::LinkDown { until_s, .. }
            | Fault::PairDown { until_s, .. }
            | Fault::PeerLinksDown { until_s, .. }
            | Fault::Partition { until_s, .. }
            | Fault::BurstLoss { until_s, .. }
            | Fault::DelaySpike { until_s, .. }
            | Fault::Freeze { until_s, .. } => *until_s,
            Fault::Kill { .. } => None,
        }
    }

    /// Whether the fault is in force at simulated time `t_s` (the window is [at_s, until_s)).
    pub fn active_at(&self, t_s: f64) -> bool {
        t_s >= self.at_s() && self.until_s().is_none_or(|u| t_s < u)
    }

    /// The peer a process fault acts on.
    pub fn process_peer(&self) -> Option<&str> {
        match self {
            Fault::Kill { peer, .. } | Fault::Freeze { peer, .. } => Some(peer),
            _ => None,
        }
    }

    /// A one-line description for tables and events.csv, e.g. `kill uav3 at 60 s`.
    pub fn describe(&self) -> String {
        let window = match self.until_s() {
            Some(u) => format!("{} s .. {} s", self.at_s(), u),
            None => format!("at {} s", self.at_s()),
        };
        let any = |p: &Option<String>| p.clone().unwrap_or_else(|| "*".into());
        let what = match self {
            Fault::LinkDown { from, to, .. } => format!("link-down {from}->{to}"),
            Fault::PairDown { a, b, .. } => format!("pair-down {a}<->{b}"),
            Fault::PeerLinksDown { peer, .. } => format!("peer-links-down {peer}"),
            Fault::Partition { side_a, side_b, .. } => {
                format!("partition {} | {}", side_a.join(","), side_b.join(","))
            }
            Fault::BurstLoss { from, to, .. } => format!("burst-loss {}->{}", any(from), any(to)),
            Fault::DelaySpike { from, to, extra_s, .. } => {
                format!("delay-spike +{extra_s} s {}->{}", any(from), any(to))
            }
            Fault::Kill { peer, .. } => format!("kill {peer}"),
            Fault::Freeze { peer, .. } => format!("freeze {peer}"),
        };
        format!("{what} {window}")
    }
}

type Check = Result<(), (String, String)>;

/// Names, windows and parameters of every fault. `peers` are the link endpoints (`operator`,
/// `uav<N>`); process faults may also name `netem`.
pub(crate) fn validate(faults: &[Fault], peers: &[String], duration_s: f64) -> Check {
    let fail = |k: String, p: String| -> Check { Err((k, p)) };
    let allowed = peers.join("`, `");
    for (i, f) in faults.iter().enumerate() {
        let key = format!("faults[{i}]");
        let peer_ok = |field: &str, p: &str, netem: bool| -> Check {
            if peers.iter().any(|q| q == p) || (netem && p == "netem") {
                Ok(())
            } else {
                let extra = if netem { "`, `netem" } else { "" };
                Err((format!("{key}.{field}"), format!("`{p}` is not a peer: expected one of `{allowed}{extra}`")))
            }
        };
        let at = f.at_s();
        if !(0.0..duration_s).contains(&at) {
            return fail(format!("{key}.at_s"), format!("must be in [0, duration_s = {duration_s}) (got {at})"));
        }
        if let Some(u) = f.until_s()
            && u <= at
        {
            return fail(format!("{key}.until_s"), format!("must be after at_s = {at} (got {u})"));
        }
        let probability = |field: &str, p: f64| -> Check {
            if (0.0..=1.0).contains(&p) {
                Ok(())
            } else {
                Err((format!("{key}.{field}"), format!("is a probability: must be in [0, 1] (got {p})")))
            }
        };
        match f {
            Fault::LinkDown { from, to, .. } | Fault::PairDown { a: from, b: to, .. } => {
                let (fa, fb) = if matches!(f, Fault::LinkDown { .. }) { ("from", "to") } else { ("a", "b") };
                peer_ok(fa, from, false)?;
                peer_ok(fb, to, false)?;
                if from == to {
                    return fail(key, format!("`{from}` and `{to}` are the same peer: a link joins two peers"));
                }
            }
            Fault::PeerLinksDown { peer, .. } => peer_ok("peer", peer, false)?,
            Fault::Partition { side_a, side_b, .. } => {
                for (field, side) in [("side_a", side_a), ("side_b", side_b)] {
                    if side.is_empty() {
                        return fail(format!("{key}.{field}"), "must name at least one peer".into());
                    }
                    for p in side {
                        peer_ok(field, p, false)?;
                    }
                }
                if let Some(p) = side_a.iter().find(|p| side_b.contains(p)) {
                    return fail(key, format!("`{p}` is on both sides of the partition"));
                }
            }
            Fault::BurstLoss { from, to, p_good_to_bad, p_bad_to_good, loss_good, loss_bad, .. } => {
                for (field, p) in [("from", from), ("to", to)] {
                    if let Some(p) = p {
                        peer_ok(field, p, false)?;
                    }
                }
                probability("p_good_to_bad", *p_good_to_bad)?;
                probability("p_bad_to_good", *p_bad_to_good)?;
                probability("loss_good", *loss_good)?;
                probability("loss_bad", *loss_bad)?;
                if *p_bad_to_good == 0.0 && *p_good_to_bad > 0.0 {
                    return fail(
                        format!("{key}.p_bad_to_good"),
                        "must be > 0: with 0 the chain never leaves the bad state (use link-down for an outage)".into(),
                    );
                }
            }
            Fault::DelaySpike { from, to, extra_s, .. } => {
                for (field, p) in [("from", from), ("to", to)] {
                    if let Some(p) = p {
                        peer_ok(field, p, false)?;
                    }
                }
                if extra_s.is_nan() || *extra_s <= 0.0 {
                    return fail(format!("{key}.extra_s"), format!("must be > 0 (got {extra_s})"));
                }
            }
            Fault::Kill { peer, .. } | Fault::Freeze { peer, .. } => {
                peer_ok("peer", peer, true)?;
                let earlier_kill = faults
                    .iter()
                    .enumerate()
                    .any(|(j, g)| j != i && matches!(g, Fault::Kill { peer: q, .. } if q == peer) && g.at_s() <= at);
                if earlier_kill {
                    return fail(
                        format!("{key}.peer"),
                        format!("`{peer}` is already killed at that time by another fault"),
                    );
                }
            }
        }
    }
    Ok(())
}
