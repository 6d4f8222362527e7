//! Link faults of the scenario (`[[faults]]`, config/src/faults.rs) as the relay applies them:
//! outages (link-down, pair-down, peer-links-down, partition), Gilbert-Elliott burst loss and
//! delay spikes. Process faults (kill, freeze) are the driver's and are ignored here.
//!
//! Every fault acts on a message by its **send time** (`Envelope::sent_at`), like the delay
//! processes: a message sent while an outage is in force is dropped, wherever it would have been
//! at the end of the outage; a message sent just before an outage is still delivered. So a
//! message's fate is a function of the message (and, for burst loss, of the link's earlier messages
//! in the window), the same in every driver. Windows are `[at_s, until_s)` in integer nanoseconds.
//!
//! Randomness: a burst-loss fault has its own chain and counter-based stream per directed link,
//! seeded by (scenario seed, `"<src>-><dst>/burst/<k>"`), k counting the burst-loss faults that
//! select that link, in scenario order; the message with sequence number `seq` draws from stream
//! `seq`. No fault touches the link's delay or loss streams, and no link's streams depend on
//! another link's faults.

use crate::NetemError;
use crate::loss::{GeParams, GilbertElliott};
use crate::stream::CounterStreams;
use std::collections::BTreeMap;
use teleswarm_config::Fault;
use teleswarm_proto::{PeerEvent, PeerId, SimTime, stream_seed};

/// What the faults in force do to one message.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FaultEffect {
    /// Dropped by an outage or a burst-loss fault.
    pub drop: bool,
    /// Added to the link's delay (the sum of the delay spikes in force).
    pub extra_delay: SimTime,
}

impl FaultEffect {
    pub const NONE: FaultEffect = FaultEffect { drop: false, extra_delay: SimTime::ZERO };
}

/// The label of burst-loss fault `k` of a link's stream, `"<src>-><dst>/burst/<k>"`.
pub fn burst_stream_label(from: PeerId, to: PeerId, k: usize) -> String {
    format!("{from}->{to}/burst/{k}")
}

#[derive(Clone, Copy, Debug)]
struct Window {
    at: SimTime,
    until: Option<SimTime>,
}

impl Window {
    fn of(f: &Fault) -> Self {
        Window { at: SimTime::from_secs_f64(f.at_s()), until: f.until_s().map(SimTime::from_secs_f64) }
    }

    fn contains(&self, t: SimTime) -> bool {
        t >= self.at && self.until.is_none_or(|u| t < u)
    }
}

#[derive(Clone, Debug)]
struct Burst {
    window: Window,
    chain: GilbertElliott,
    streams: CounterStreams,
}

/// The faults that select one directed link.
#[derive(Clone, Debug, Default)]
struct OnLink {
    outages: Vec<Window>,
    bursts: Vec<Burst>,
    spikes: Vec<(Window, SimTime)>,
}

/// Whether the link fault `f` acts on the directed link `from -> to` (peer names).
fn selects(f: &Fault, from: &str, to: &str) -> bool {
    let any = |sel: &Option<String>, p: &str| sel.as_deref().is_none_or(|s| s == p);
    match f {
        Fault::LinkDown { from: a, to: b, .. } => a == from && b == to,
        Fault::PairDown { a, b, .. } => (a == from && b == to) || (b == from && a == to),
        Fault::PeerLinksDown { peer, .. } => peer == from || peer == to,
        Fault::Partition { side_a, side_b, .. } => {
            let (a, b) = (|p: &str| side_a.iter().any(|q| q == p), |p: &str| side_b.iter().any(|q| q == p));
            (a(from) && b(to)) || (b(from) && a(to))
        }
        Fault::BurstLoss { from: f, to: t, .. } | Fault::DelaySpike { from: f, to: t, .. } => {
            any(f, from) && any(t, to)
        }
        Fault::Kill { .. } | Fault::Freeze { .. } => false,
    }
}

/// The link faults of a run, compiled per directed link, and their start and end events.
#[derive(Clone, Debug, Default)]
pub struct LinkFaults {
    links: BTreeMap<(PeerId, PeerId), OnLink>,
    /// `fault_start` / `fault_end` of every link fault, in time order; `taken` of them handed out.
    events: Vec<PeerEvent>,
    taken: usize,
}

impl LinkFaults {
    /// The link faults among `faults` on the given directed links. `faults` indices (as in the
    /// scenario) name the faults in the events.
    pub fn new(
        faults: &[Fault],
        links: impl IntoIterator<Item = (PeerId, PeerId)>,
        scenario_seed: u64,
    ) -> Result<Self, NetemError> {
        let mut out = LinkFaults::default();
        // Without a link fault no link needs a look (a large swarm has a million of them).
        let any_link_fault = faults.iter().any(|f| f.process_peer().is_none());
        for (from, to) in links.into_iter().filter(|_| any_link_fault) {
            let (f_name, t_name) = (from.to_string(), to.to_string());
            let mut on = OnLink::default();
            let mut bursts = 0;
            for f in faults.iter().filter(|f| selects(f, &f_name, &t_name)) {
                let window = Window::of(f);
                match f {
                    Fault::BurstLoss { p_good_to_bad, p_bad_to_good, loss_good, loss_bad, .. } => {
                        let params = GeParams {
                            p_good_to_bad: *p_good_to_bad,
                            p_bad_to_good: *p_bad_to_good,
                            loss_good: *loss_good,
                            loss_bad: *loss_bad,
                        };
                        let chain = GilbertElliott::new(params).map_err(|e| e.on_link(from, to))?;
                        let seed = stream_seed(scenario_seed, &burst_stream_label(from, to, bursts));
                        bursts += 1;
                        on.bursts.push(Burst { window, chain, streams: CounterStreams::new(seed) });
                    }
                    Fault::DelaySpike { extra_s, .. } => on.spikes.push((window, SimTime::from_secs_f64(*extra_s))),
                    _ => on.outages.push(window),
                }
            }
            if !(on.outages.is_empty() && on.bursts.is_empty() && on.spikes.is_empty()) {
                out.links.insert((from, to), on);
            }
        }
        for (i, f) in faults.iter().enumerate().filter(|(_, f)| f.process_peer().is_none()) {
            let w = Window::of(f);
            let detail = format!("fault={i} {}", f.describe());
            out.events.push(PeerEvent { time: w.at, kind: "fault_start".into(), detail: detail.clone() });
            if let Some(until) = w.until {
                out.events.push(PeerEvent { time: until, kind: "fault_end".into(), detail });
            }
        }
        // Stable: at one instant, in scenario order.
        out.events.sort_by_key(|e| e.time);
        Ok(out)
    }

    /// Whether no fault acts on any link.
    pub fn is_empty(&self) -> bool {
        self.links.is_empty()
    }

    /// What the faults do to the message `seq` sent at `sent_at` on `from -> to`. Call it once per
    /// message on the link, in the link's order: every burst-loss chain in force steps, whether or
    /// not an outage drops the message too, so a chain's path does not depend on other faults.
    pub fn on_send(&mut self, from: PeerId, to: PeerId, sent_at: SimTime, seq: u64) -> FaultEffect {
        let Some(on) = self.links.get_mut(&(from, to)) else {
            return FaultEffect::NONE;
        };
        let mut drop = on.outages.iter().any(|w| w.contains(sent_at));
        for b in on.bursts.iter_mut().filter(|b| b.window.contains(sent_at)) {
            drop |= b.chain.step(&mut b.streams.at(seq));
        }
        let extra = on.spikes.iter().filter(|(w, _)| w.contains(sent_at)).map(|(_, e)| e.as_nanos()).sum();
        FaultEffect { drop, extra_delay: SimTime::from_nanos(extra) }
    }

    /// Appends the start and end events at or before `now` not handed out yet.
    pub fn take_events(&mut self, now: SimTime, out: &mut Vec<PeerEvent>) {
        let ready = self.events[self.taken..].iter().take_while(|e| e.time <= now).count();
        out.extend_from_slice(&self.events[self.taken..self.taken + ready]);
        self.taken += ready;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fault from its TOML keys written as `key = value` pairs separated by `;`.
    fn fault(keys: &str) -> Fault {
        let fields: Vec<String> = keys
            .split(';')
            .map(|kv| {
                let (k, v) = kv.split_once('=').unwrap();
                format!("\"{}\": {}", k.trim(), v.trim())
            })
            .collect();
        serde_json::from_str(&format!("{{{}}}", fields.join(", "))).unwrap()
    }

    #[test]
    fn selection_follows_each_kind() {
        let sel = |f: &str, a: &str, b: &str| selects(&fault(f), a, b);
        let down = "kind = \"link-down\"; from = \"uav1\"; to = \"uav2\"; at_s = 1.0";
        assert!(sel(down, "uav1", "uav2") && !sel(down, "uav2", "uav1") && !sel(down, "uav1", "uav3"));
        let pair = "kind = \"pair-down\"; a = \"uav1\"; b = \"uav2\"; at_s = 1.0";
        assert!(sel(pair, "uav1", "uav2") && sel(pair, "uav2", "uav1") && !sel(pair, "uav1", "uav3"));
        let peer = "kind = \"peer-links-down\"; peer = \"uav3\"; at_s = 1.0";
        assert!(sel(peer, "uav3", "uav1") && sel(peer, "uav2", "uav3") && !sel(peer, "uav1", "uav2"));
        let part = "kind = \"partition\"; side_a = [\"operator\", \"uav1\"]; side_b = [\"uav2\", \"uav3\"]; at_s = 1.0";
        assert!(sel(part, "uav1", "uav2") && sel(part, "uav3", "operator") && sel(part, "uav2", "uav1"));
        assert!(!sel(part, "uav1", "operator") && !sel(part, "uav2", "uav3"), "within a side");
        assert!(!sel(part, "uav1", "uav4") && !sel(part, "uav4", "uav5"), "outside both sides");
        let spike = "kind = \"delay-spike\"; to = \"uav2\"; extra_s = 0.5; at_s = 1.0";
        assert!(sel(spike, "uav1", "uav2") && sel(spike, "uav5", "uav2") && !sel(spike, "uav2", "uav1"));
        let burst = "kind = \"burst-loss\"; p_good_to_bad = 0.1; p_bad_to_good = 0.5; at_s = 1.0";
        assert!(sel(burst, "uav1", "uav2") && sel(burst, "operator", "uav1"));
        assert!(!sel("kind = \"kill\"; peer = \"uav1\"; at_s = 1.0", "uav1", "uav2"));
    }

    #[test]
    fn events_name_the_fault_by_index_in_time_order_and_leave_process_faults_out() {
        let faults = [
            fault("kind = \"kill\"; peer = \"uav3\"; at_s = 1.0"),
            fault("kind = \"link-down\"; from = \"uav1\"; to = \"uav2\"; at_s = 5.0; until_s = 6.0"),
            fault("kind = \"pair-down\"; a = \"uav1\"; b = \"uav4\"; at_s = 2.0"),
        ];
        let mut lf = LinkFaults::new(&faults, [(PeerId::Uav(1), PeerId::Uav(2))], 1).unwrap();
        let mut out = Vec::new();
        lf.take_events(SimTime::from_millis(5_000), &mut out);
        let rows: Vec<(u64, &str, &str)> =
            out.iter().map(|e| (e.time.as_nanos() / 1_000_000, e.kind.as_str(), e.detail.as_str())).collect();
        assert_eq!(
            rows,
            [
                (2000, "fault_start", "fault=2 pair-down uav1<->uav4 at 2 s"),
                (5000, "fault_start", "fault=1 link-down uav1->uav2 5 s .. 6 s")
            ]
        );
        out.clear();
        lf.take_events(SimTime::from_millis(5_999), &mut out);
        assert!(out.is_empty(), "nothing new before the end, and nothing twice");
        lf.take_events(SimTime::from_millis(6_000), &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!((out[0].kind.as_str(), out[0].time), ("fault_end", SimTime::from_millis(6_000)));
    }
}
