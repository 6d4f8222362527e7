//! Radio energy: the first-order radio model (eqs 48-49 as corrected in ERRATA) and the per-peer
//! ledger of what every link carried and cost.
//!
//! `E_tx(l, d) = l E_elec + l eps_fs d^2` for `d < d0`, `l E_elec + l eps_mp d^4` for `d >= d0`,
//! `E_rx(l) = l E_elec`, with `d0 = sqrt(eps_fs / eps_mp)` (the two amplifier terms are equal there,
//! so the cost is continuous). Units are SI: J/bit, J/bit/m^2, J/bit/m^4, m, J.
//!
//! A peer's [`EnergyMeter`] is part of its deterministic state. Once per step, after the peer has
//! taken its inbox and produced its outgoing messages, [`EnergyMeter::account`] charges
//!
//! - every received envelope `E_rx(l)` on the link (sender, rx): only what netem delivered; a message
//!   lost on the way costs its receiver nothing;
//! - every sent message `E_tx(l, d)` on the link (destination, tx), where d is the distance the sender
//!   believes its destination to be at (its own position and the position the destination last
//!   reported). In [`RadioMode::Broadcast`] the messages sent at one step with the same body are one
//!   transmission, costed at the farthest of their recipients, and that cost is shared equally among
//!   their links; every recipient still pays its own rx.
//!
//! A message's length l is the configured `message_bits` or, when none is configured, the real
//! encoded size of its envelope (`8 * layout::envelope_encoded_len`). Tx bits and messages are counted
//! per link, as netem counts them (a broadcast to k recipients counts k messages of l bits, one
//! transmission): so on every link the sender's tx bits are at least the receiver's rx bits, equal
//! when nothing is lost or still in flight.
//!
//! When the distance to a destination is not known (nothing heard from it yet), the meter uses its
//! `unknown_distance_m` (the radio range when one is configured, else 0 m: electronics only, the
//! amplifier term being ~0.5 % of it at swarm spacings) and counts the message in
//! [`EnergyLedger::unknown_distance`].

use crate::layout::{ENVELOPE_HEADER_LEN, body_encoded_len, envelope_encoded_len};
use crate::{Body, Envelope, Outgoing, PeerId};
use serde::{Deserialize, Serialize};

/// The constants of the first-order radio model, SI units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RadioModel {
    /// E_elec: electronics energy per bit, for sending and receiving alike.
    pub e_elec_j_per_bit: f64,
    /// eps_fs: free-space (d^2) amplifier energy.
    pub eps_fs_j_per_bit_m2: f64,
    /// eps_mp: multipath (d^4) amplifier energy.
    pub eps_mp_j_per_bit_m4: f64,
}

impl RadioModel {
    /// ERRATA "Radio energy": E_elec = 50 nJ/bit, eps_fs = 10 pJ/bit/m^2, eps_mp = 0.0013 pJ/bit/m^4.
    pub const PAPER: RadioModel =
        RadioModel { e_elec_j_per_bit: 50e-9, eps_fs_j_per_bit_m2: 10e-12, eps_mp_j_per_bit_m4: 0.0013e-12 };

    /// d0 = sqrt(eps_fs / eps_mp), about 87.7 m with the paper's constants.
    pub fn crossover_distance_m(&self) -> f64 {
        (self.eps_fs_j_per_bit_m2 / self.eps_mp_j_per_bit_m4).sqrt()
    }

    /// E_tx(l, d) (eq. 48, corrected): energy to send `bits` over `distance_m`.
    pub fn tx_energy_j(&self, bits: u64, distance_m: f64) -> f64 {
        let l = bits as f64;
        let d2 = distance_m * distance_m;
        let amplifier = if distance_m < self.crossover_distance_m() {
            self.eps_fs_j_per_bit_m2 * d2
        } else {
            self.eps_mp_j_per_bit_m4 * d2 * d2
        };
        l * self.e_elec_j_per_bit + l * amplifier
    }

    /// E_rx(l) (eq. 49): energy to receive `bits`.
    pub fn rx_energy_j(&self, bits: u64) -> f64 {
        bits as f64 * self.e_elec_j_per_bit
    }
}

impl Default for RadioModel {
    fn default() -> Self {
        Self::PAPER
    }
}

/// How a peer's messages go on the air.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RadioMode {
    /// Every destination is its own transmission, at that destination's distance (the paper's count).
    #[default]
    Unicast,
    /// The messages of one step with the same body are one transmission, at the farthest recipient.
    Broadcast,
}

/// Which way a link's traffic goes, seen from the ledger's owner.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Direction {
    /// Owner -> other peer.
    Tx,
    /// Other peer -> owner.
    Rx,
}

/// Messages, bits and joules.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Tally {
    pub messages: u64,
    pub bits: u64,
    pub joules: f64,
}

impl Tally {
    fn add(&mut self, messages: u64, bits: u64, joules: f64) {
        self.messages += messages;
        self.bits += bits;
        self.joules += joules;
    }
}

/// One link and direction of a ledger.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinkTally {
    /// The other end of the link.
    pub peer: PeerId,
    pub direction: Direction,
    #[serde(flatten)]
    pub tally: Tally,
}

/// A peer's radio account since the start of the run: totals, and per (other peer, direction).
/// Ordered by (peer, direction), so that equal histories give equal ledgers and equal encodings.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EnergyLedger {
    pub tx: Tally,
    pub rx: Tally,
    /// Radio transmissions: equal to `tx.messages` in unicast, fewer in broadcast.
    pub transmissions: u64,
    /// Messages sent to a destination whose distance was not known (see the module documentation).
    pub unknown_distance: u64,
    /// Serialized as a list of [`LinkTally`] (a map with non-string keys has no JSON form).
    #[serde(deserialize_with = "link_list::deserialize")]
    links: Vec<LinkTally>,
}

impl EnergyLedger {
    /// The position of (peer, direction) among the links, or where it would go.
    fn find(&self, peer: PeerId, direction: Direction) -> Result<usize, usize> {
        self.links.binary_search_by(|l| (l.peer, l.direction).cmp(&(peer, direction)))
    }

    /// The tally of one link and direction (zero if nothing went over it).
    pub fn link(&self, peer: PeerId, direction: Direction) -> Tally {
        self.find(peer, direction).map_or_else(|_| Tally::default(), |i| self.links[i].tally)
    }

    /// Every link and direction with traffic, in (peer, direction) order.
    pub fn links(&self) -> impl Iterator<Item = LinkTally> + '_ {
        self.links.iter().copied()
    }

    /// Number of (peer, direction) entries.
    pub fn link_count(&self) -> usize {
        self.links.len()
    }

    /// tx + rx joules.
    pub fn total_joules(&self) -> f64 {
        self.tx.joules + self.rx.joules
    }

    /// Rebuilds a ledger from its parts (the wire decoder); the totals are taken as given. Links
    /// are put in order; of several tallies of one link and direction, the last is kept.
    pub fn from_parts(
        tx: Tally,
        rx: Tally,
        transmissions: u64,
        unknown_distance: u64,
        links: impl IntoIterator<Item = LinkTally>,
    ) -> Self {
        EnergyLedger { tx, rx, transmissions, unknown_distance, links: link_list::ordered(links) }
    }

    fn charge(&mut self, peer: PeerId, direction: Direction, bits: u64, joules: f64) {
        let i = self.find(peer, direction).unwrap_or_else(|i| {
            self.links.insert(i, LinkTally { peer, direction, tally: Tally::default() });
            i
        });
        self.links[i].tally.add(1, bits, joules);
    }
}

/// The links of a ledger: a sorted list rather than a tree, so that a ledger, copied into every
/// observation a peer gives the recorder (200 a second per peer), is cloned and dropped as one
/// allocation.
mod link_list {
    use super::LinkTally;
    use serde::{Deserialize, Deserializer};

    /// In (peer, direction) order, the last tally of a link and direction kept (as collecting
    /// them into a map would).
    pub fn ordered(links: impl IntoIterator<Item = LinkTally>) -> Vec<LinkTally> {
        let mut list: Vec<LinkTally> = links.into_iter().collect();
        // Stable: of equal keys, the last given stays last.
        list.sort_by_key(|l| (l.peer, l.direction));
        let mut out: Vec<LinkTally> = Vec::with_capacity(list.len());
        for l in list {
            match out.last_mut() {
                Some(last) if (last.peer, last.direction) == (l.peer, l.direction) => *last = l,
                _ => out.push(l),
            }
        }
        out
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<LinkTally>, D::Error> {
        Ok(ordered(Vec::<LinkTally>::deserialize(d)?))
    }
}

/// How a peer's radio is set up: the model, the mode, the message length and the fallback distance.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Radio {
    pub model: RadioModel,
    pub mode: RadioMode,
    /// l for every message; `None`: the real encoded size of its envelope.
    pub message_bits: Option<u64>,
    /// The distance charged when a destination's distance is not known.
    pub unknown_distance_m: f64,
}

impl Default for Radio {
    fn default() -> Self {
        Radio { model: RadioModel::PAPER, mode: RadioMode::Unicast, message_bits: None, unknown_distance_m: 0.0 }
    }
}

impl Radio {
    /// l of a message with this body.
    pub fn body_bits(&self, body: &Body) -> u64 {
        self.message_bits.unwrap_or(8 * (ENVELOPE_HEADER_LEN + body_encoded_len(body)) as u64)
    }

    /// l of a received envelope.
    pub fn envelope_bits(&self, envelope: &Envelope) -> u64 {
        self.message_bits.unwrap_or(8 * envelope_encoded_len(envelope) as u64)
    }
}

/// A peer's radio and its ledger: the one piece of energy state a peer keeps.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EnergyMeter {
    radio: Radio,
    ledger: EnergyLedger,
}

impl EnergyMeter {
    pub fn new(radio: Radio) -> Self {
        EnergyMeter { radio, ledger: EnergyLedger::default() }
    }

    pub fn radio(&self) -> &Radio {
        &self.radio
    }

    pub fn ledger(&self) -> &EnergyLedger {
        &self.ledger
    }

    /// Charges one step: the envelopes received (`inbox`) and the messages sent (`sent`). `distance`
    /// is the sender's belief of how far a destination is, `None` when it does not know.
    pub fn account(&mut self, inbox: &[Envelope], sent: &[Outgoing], mut distance: impl FnMut(PeerId) -> Option<f64>) {
        let (radio, ledger) = (&self.radio, &mut self.ledger);
        for env in inbox {
            let bits = radio.envelope_bits(env);
            let joules = radio.model.rx_energy_j(bits);
            ledger.rx.add(1, bits, joules);
            ledger.charge(env.src, Direction::Rx, bits, joules);
        }
        let mut known = |dst: PeerId, unknown: &mut u64| {
            distance(dst).unwrap_or_else(|| {
                *unknown += 1;
                radio.unknown_distance_m
            })
        };
        match radio.mode {
            RadioMode::Unicast => {
                for o in sent {
                    let bits = radio.body_bits(&o.body);
                    let d = known(o.dst, &mut ledger.unknown_distance);
                    let joules = radio.model.tx_energy_j(bits, d);
                    ledger.tx.add(1, bits, joules);
                    ledger.transmissions += 1;
                    ledger.charge(o.dst, Direction::Tx, bits, joules);
                }
            }
            RadioMode::Broadcast => {
                // Groups of equal bodies, in order of first appearance; there are one or two per step,
                // so a linear search over the groups is cheaper than hashing bodies of floats.
                let mut groups: Vec<(&Body, Vec<PeerId>)> = Vec::new();
                for o in sent {
                    match groups.iter_mut().find(|(b, _)| *b == &o.body) {
                        Some((_, dsts)) => dsts.push(o.dst),
                        None => groups.push((&o.body, vec![o.dst])),
                    }
                }
                for (body, dsts) in groups {
                    let bits = radio.body_bits(body);
                    let farthest = dsts.iter().map(|&d| known(d, &mut ledger.unknown_distance)).fold(0.0_f64, f64::max);
                    let joules = radio.model.tx_energy_j(bits, farthest);
                    let share = joules / dsts.len() as f64;
                    ledger.tx.add(dsts.len() as u64, bits * dsts.len() as u64, joules);
                    ledger.transmissions += 1;
                    for dst in dsts {
                        ledger.charge(dst, Direction::Tx, bits, share);
                    }
                }
            }
        }
    }
}

/// Euclidean distance of two points, m.
pub fn distance_m(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{LeaderFeedback, PROTOCOL_VERSION, SimTime};

    #[test]
    fn d0_is_about_87_7_m() {
        let d0 = RadioModel::PAPER.crossover_distance_m();
        assert!((d0 - 87.7058).abs() < 1e-3, "{d0}");
    }

    #[test]
    fn ledger_serializes_to_json_and_back() {
        let mut m = EnergyMeter::new(Radio { message_bits: Some(400), ..Radio::default() });
        let body = Body::LeaderFeedback(LeaderFeedback { velocity_m_s: [1.0, 2.0, 3.0] });
        let env = Envelope {
            version: PROTOCOL_VERSION,
            run_id: 1,
            src: PeerId::Operator,
            seq: 0,
            sent_at: SimTime::ZERO,
            body: body.clone(),
        };
        m.account(&[env], &[Outgoing { dst: PeerId::Uav(2), body }], |_| Some(3.0));
        let json = serde_json::to_string(m.ledger()).unwrap();
        let back: EnergyLedger = serde_json::from_str(&json).unwrap();
        assert_eq!(&back, m.ledger(), "{json}");
        assert_eq!(m.ledger().link_count(), 2);
    }

    #[test]
    fn a_ledger_rebuilt_from_parts_keeps_link_order_and_the_last_tally_of_a_link() {
        // What collecting the links into a map, as the ledger once held them, gives.
        let t = |m: u64| Tally { messages: m, bits: 8 * m, joules: m as f64 * 1e-6 };
        let link = |p: u16, d: Direction, m: u64| LinkTally { peer: PeerId::Uav(p), direction: d, tally: t(m) };
        let given = [
            link(3, Direction::Rx, 1),
            link(1, Direction::Tx, 2),
            link(3, Direction::Tx, 3),
            link(1, Direction::Tx, 4),
            link(2, Direction::Rx, 5),
            link(3, Direction::Rx, 6),
            link(1, Direction::Rx, 7),
        ];
        let map: std::collections::BTreeMap<(PeerId, Direction), Tally> =
            given.iter().map(|l| ((l.peer, l.direction), l.tally)).collect();
        let ledger = EnergyLedger::from_parts(t(0), t(0), 0, 0, given);
        let from_map: Vec<LinkTally> =
            map.iter().map(|(&(peer, direction), &tally)| LinkTally { peer, direction, tally }).collect();
        assert_eq!(ledger.links().collect::<Vec<_>>(), from_map);
        assert_eq!(ledger.link(PeerId::Uav(1), Direction::Tx), t(4));
        assert_eq!(ledger.link(PeerId::Uav(2), Direction::Tx), Tally::default());
        // And the JSON form reads back the same way, duplicates and all.
        let json = serde_json::to_string(&given.to_vec()).unwrap();
        let back: EnergyLedger = serde_json::from_str(&format!(
            r#"{{"tx":{0},"rx":{0},"transmissions":0,"unknown_distance":0,"links":{json}}}"#,
            serde_json::to_string(&t(0)).unwrap()
        ))
        .unwrap();
        assert_eq!(back, ledger);
    }

    #[test]
    fn charges_keep_the_links_in_peer_then_direction_order() {
        let mut m = EnergyMeter::new(Radio { message_bits: Some(400), ..Radio::default() });
        let body = Body::LeaderFeedback(LeaderFeedback { velocity_m_s: [1.0, 2.0, 3.0] });
        let env = |src: PeerId| Envelope {
            version: PROTOCOL_VERSION,
            run_id: 1,
            src,
            seq: 0,
            sent_at: SimTime::ZERO,
            body: body.clone(),
        };
        let out = |dst: u16| Outgoing { dst: PeerId::Uav(dst), body: body.clone() };
        m.account(&[env(PeerId::Uav(5)), env(PeerId::Operator)], &[out(9), out(2), out(5)], |_| Some(3.0));
        m.account(&[env(PeerId::Uav(2))], &[out(5)], |_| Some(3.0));
        let keys: Vec<(PeerId, Direction)> = m.ledger().links().map(|l| (l.peer, l.direction)).collect();
        let mut sorted = keys.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(keys, sorted);
        assert_eq!(keys.len(), 6);
        assert_eq!(m.ledger().link(PeerId::Uav(5), Direction::Tx).messages, 2);
    }
}
