//! Hostile input on the wire: an attacker publishes garbage, truncated messages, messages of
//! another protocol version, envelopes of another run and messages that disagree with their key,
//! on every key family a live Zenoh run receives on (tx, rx, obs, clock/tick, clock/done,
//! clock/passed, clock/start, clock/end; liveliness tokens carry no payload), for the whole run. No peer may
//! crash, every receiver must count what it dropped, by key and cause, in `summary.json`, and the
//! run's figures and trace hash must be those of a clean run of the same scenario and seed.
//!
//! A forged but valid message (right version, right run, right key) cannot be told apart from a
//! real one without authentication (docs/wire.md, "Bad input"); the attacker sends none.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Stdio;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;
use teleswarm_proto::{
    Body, EnergyLedger, Envelope, Keys, MasterCommand, Observation, PROTOCOL_VERSION, PeerId, SimTime, UavState,
};
use teleswarm_runner::{ZenohEndpoints, open_session, runtime};
use teleswarm_wire::clock::{
    Delivery, Done, Grant, Handed, encode_done, encode_grant, encode_obs_sample, encode_passed, encode_start,
};
use teleswarm_wire::encode_envelope;

mod common;
use common::summary_json::{count, figures, summary};
use common::{Reaped, free_loopback_port};

const SETTINGS: [&str; 4] = ["--set", "duration_s=20", "--set", "metrics.final_hover_s=5"];

/// What the attacker sends on a key.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Kind {
    /// Random bytes of random length (never empty on `clock/end`, where empty is the real end).
    Garbage,
    /// A valid message of the key's type, cut short.
    Truncated,
    /// A valid message of the key's type with another version byte.
    WrongVersion,
    /// A valid envelope of another run (on keys that carry no envelope: just not their type).
    WrongRun,
    /// A valid message of this run that disagrees with its key.
    WrongKey,
}

fn envelope(src: PeerId, run_id: u64, seq: u64) -> Vec<u8> {
    let body = match src {
        PeerId::Uav(id) => Body::UavState(UavState {
            id,
            position_m: [1.0, 2.0, 3.0],
            velocity_m_s: [0.5, 0.0, -0.5],
            reference_velocity_m_s: [0.1, 0.2, 0.3],
            yaw_rad: -0.5,
        }),
        _ => Body::MasterCommand(MasterCommand { stylus_position_m: [0.01, 0.02, 0.03] }),
    };
    encode_envelope(&Envelope { version: PROTOCOL_VERSION, run_id, src, seq, sent_at: SimTime::from_millis(seq), body })
}

fn obs_sample(peer: PeerId) -> Vec<u8> {
    let obs = match peer {
        PeerId::Uav(id) => Observation::Uav {
            id,
            position_m: [9.0, 9.0, 9.0],
            velocity_m_s: [0.0; 3],
            commanded_velocity_m_s: None,
            energy: EnergyLedger::default(),
        },
        _ => Observation::Operator {
            stylus_position_m: [0.0; 3],
            feedback_force_n: [1.0; 3],
            hand_force_n: [0.0; 3],
            energy: EnergyLedger::default(),
        },
    };
    encode_obs_sample(SimTime::from_millis(100), &obs).to_bytes().into_owned()
}

/// Another peer of the run than `p`.
fn other(p: PeerId) -> PeerId {
    if p == PeerId::Uav(2) { PeerId::Uav(3) } else { PeerId::Uav(2) }
}

struct Attacker {
    rng: ChaCha8Rng,
    run_id: u64,
    seq: u64,
    sent: BTreeMap<(String, Kind), u64>,
    /// The attacker's own tally of what it sent, by (receiver, key family, the cause the receiver
    /// must count it under): the most each receiver can have counted.
    expected: Tally,
}

/// (receiver, key family, cause) -> messages.
type Tally = BTreeMap<(String, String, &'static str), u64>;

/// The cause under which a receiver must drop `bytes` of `kind` sent on a key of `family`
/// (docs/wire.md, "Bad input"). Random garbage that happened to be a valid message would not be
/// dropped at all, which the tally allows for: it is an upper bound.
fn predicted_cause(family: &str, kind: Kind, bytes: &[u8]) -> &'static str {
    // clock/end: anything but the empty payload of the real end.
    if family == "clock/end" {
        return "malformed";
    }
    let envelope_key = matches!(family, "tx" | "rx" | "net" | "ctl/topology");
    match kind {
        // The version byte is checked first; a cut message keeps it (or is empty).
        Kind::Garbage if bytes.first().is_some_and(|&v| v != PROTOCOL_VERSION) => "wrong_version",
        Kind::Garbage | Kind::Truncated => "malformed",
        Kind::WrongVersion => "wrong_version",
        // On a key that carries no envelope, an envelope does not decode.
        Kind::WrongRun if envelope_key => "wrong_run",
        Kind::WrongRun => "malformed",
        Kind::WrongKey => "wrong_key",
    }
}

/// Who receives what is put (or queried) on `key` of `family`.
fn receivers(family: &str, key: &str, peers: &[PeerId]) -> Vec<String> {
    let segments: Vec<&str> = key.split('/').collect();
    match family {
        "tx" | "clock/done" | "net" => vec!["netem".into()],
        "obs" | "clock/passed" => vec!["recorder".into()],
        "rx" | "clock/tick" => vec![segments.last().unwrap().to_string()],
        "ctl/topology" => vec![segments[segments.len() - 2].to_string()],
        "clock/start" | "clock/end" => peers.iter().map(|p| p.to_string()).collect(),
        _ => panic!("no receivers known for {family}"),
    }
}

impl Attacker {
    fn tally(&mut self, out: &[(String, String, Kind, Vec<u8>)], peers: &[PeerId]) {
        for (family, key, kind, bytes) in out {
            *self.sent.entry((family.clone(), *kind)).or_default() += 1;
            let cause = predicted_cause(family, *kind, bytes);
            for r in receivers(family, key, peers) {
                *self.expected.entry((r, family.clone(), cause)).or_default() += 1;
            }
            // Only netem publishes there: its watch counts whatever else arrives as forged
            // (netem-peer/src/forgery.rs), whatever the payload.
            if matches!(family.as_str(), "rx" | "clock/tick") {
                *self.expected.entry(("netem".into(), family.clone(), "forged")).or_default() += 1;
            }
        }
    }

    fn garbage(&mut self, min_len: usize) -> Vec<u8> {
        let len = self.rng.random_range(min_len..160);
        (0..len).map(|_| self.rng.random()).collect()
    }

    fn truncated(&mut self, valid: &[u8], min_len: usize) -> Vec<u8> {
        valid[..self.rng.random_range(min_len..valid.len())].to_vec()
    }

    fn wrong_version(&mut self, valid: &[u8]) -> Vec<u8> {
        let mut b = valid.to_vec();
        // Any version but the current one (an old one included).
        let others: Vec<u8> = [0u8, 1, 2, 3, 0x7f, 0xff].into_iter().filter(|&v| v != PROTOCOL_VERSION).collect();
        b[0] = others[self.rng.random_range(0..others.len())];
        b
    }

    fn foreign(&mut self, src: PeerId) -> Vec<u8> {
        self.seq += 1;
        envelope(src, self.run_id ^ 0x5eed_f00d, self.seq)
    }

    fn ours(&mut self, src: PeerId) -> Vec<u8> {
        self.seq += 1;
        envelope(src, self.run_id, self.seq)
    }

    /// One round: every kind of bad input on every key. `family` names the key family.
    fn round(&mut self, keys: &Keys, peers: &[PeerId]) -> Vec<(String, String, Kind, Vec<u8>)> {
        let mut out = Vec::new();
        let stranger = PeerId::Uav(9);
        let mut push = |family: &str, key: String, kind: Kind, bytes: Vec<u8>| {
            out.push((family.to_string(), key, kind, bytes));
        };
        // tx/<src>/<dst>: every ordered pair of the run's peers, and a source that is not in it.
        let mut pairs: Vec<(PeerId, PeerId)> =
            peers.iter().flat_map(|&a| peers.iter().filter(move |&&b| b != a).map(move |&b| (a, b))).collect();
        pairs.push((stranger, PeerId::Uav(1)));
        for (src, dst) in pairs {
            let key = keys.tx(src, dst);
            let valid = self.ours(src);
            push("tx", key.clone(), Kind::Garbage, self.garbage(0));
            push("tx", key.clone(), Kind::Truncated, self.truncated(&valid, 0));
            push("tx", key.clone(), Kind::WrongVersion, self.wrong_version(&valid));
            push("tx", key.clone(), Kind::WrongRun, self.foreign(src));
            // From another peer than the key's source (or from a stranger on the stranger's key).
            let liar = if src == stranger { self.ours(stranger) } else { self.ours(other(src)) };
            push("tx", key, Kind::WrongKey, liar);
        }
        for &p in peers {
            // rx/<dst>: what netem would deliver.
            let key = keys.rx(p);
            let valid = self.ours(other(p));
            push("rx", key.clone(), Kind::Garbage, self.garbage(0));
            push("rx", key.clone(), Kind::Truncated, self.truncated(&valid, 0));
            push("rx", key.clone(), Kind::WrongVersion, self.wrong_version(&valid));
            push("rx", key.clone(), Kind::WrongRun, self.foreign(other(p)));
            // A peer is never handed its own envelope.
            push("rx", key, Kind::WrongKey, self.ours(p));
            // clock/tick/<peer>
            let key = keys.tick(p);
            let t = SimTime::from_millis(self.seq);
            let tick = encode_grant(&Grant {
                from: t,
                to: t,
                deliveries: vec![
                    Delivery { at: t, what: Handed::Queried { src: PeerId::Uav(2), seq: self.seq } },
                    Delivery { at: t, what: Handed::Queried { src: PeerId::Operator, seq: 3 } },
                ],
            })
            .to_bytes()
            .into_owned();
            push("clock/tick", key.clone(), Kind::Garbage, self.garbage(0));
            push("clock/tick", key.clone(), Kind::Truncated, self.truncated(&tick, 0));
            push("clock/tick", key.clone(), Kind::WrongVersion, self.wrong_version(&tick));
            push("clock/tick", key, Kind::WrongRun, self.foreign(p));
        }
        let observed: Vec<PeerId> = peers.iter().copied().chain([stranger]).collect();
        for &p in &observed {
            // obs/<peer>: ground truth for the recorder.
            let key = keys.obs(p);
            let valid = obs_sample(other(p));
            push("obs", key.clone(), Kind::Garbage, self.garbage(0));
            push("obs", key.clone(), Kind::Truncated, self.truncated(&valid, 0));
            push("obs", key.clone(), Kind::WrongVersion, self.wrong_version(&valid));
            push("obs", key.clone(), Kind::WrongRun, self.foreign(PeerId::Operator));
            // Another peer's observation (on the stranger's key, its own: no peer of the run).
            let liar = if p == stranger { obs_sample(stranger) } else { valid };
            push("obs", key, Kind::WrongKey, liar);
            // clock/done/<peer>
            let key = keys.done(p);
            let t = SimTime::from_millis(self.seq);
            let done = encode_done(&Done { t, next_send: t, queried: 2, sent: vec![] }).to_bytes().into_owned();
            push("clock/done", key.clone(), Kind::Garbage, self.garbage(0));
            push("clock/done", key.clone(), Kind::Truncated, self.truncated(&done, 0));
            push("clock/done", key.clone(), Kind::WrongVersion, self.wrong_version(&done));
            push("clock/done", key.clone(), Kind::WrongRun, self.foreign(PeerId::Operator));
            if p == stranger {
                // A Done from no peer of the run.
                push("clock/done", key, Kind::WrongKey, done);
            }
        }
        // clock/passed: the supervisor's progress in virtual time.
        let passed = encode_passed(SimTime::from_millis(self.seq)).to_bytes().into_owned();
        push("clock/passed", keys.passed(), Kind::Garbage, self.garbage(0));
        push("clock/passed", keys.passed(), Kind::Truncated, self.truncated(&passed, 0));
        push("clock/passed", keys.passed(), Kind::WrongVersion, self.wrong_version(&passed));
        let start = encode_start(1_700_000_000_000_000_000).to_bytes().into_owned();
        push("clock/start", keys.start(), Kind::Garbage, self.garbage(0));
        push("clock/start", keys.start(), Kind::Truncated, self.truncated(&start, 0));
        push("clock/start", keys.start(), Kind::WrongVersion, self.wrong_version(&start));
        push("clock/start", keys.start(), Kind::WrongRun, self.foreign(PeerId::Operator));
        // clock/end: the end is an empty payload; anything else must not end the run.
        let env = self.ours(PeerId::Operator);
        push("clock/end", keys.end(), Kind::Garbage, self.garbage(1));
        push("clock/end", keys.end(), Kind::Truncated, self.truncated(&env, 1));
        push("clock/end", keys.end(), Kind::WrongVersion, self.wrong_version(&start));
        push("clock/end", keys.end(), Kind::WrongRun, self.foreign(PeerId::Operator));
        self.tally(&out, peers);
        out
    }
}

impl Attacker {
    /// One round of bad queries: on netem's proxies `net/<src>/<dst>` and on every peer's
    /// `ctl/<id>/topology`. A valid envelope of the run that is no negotiation request (a UAV
    /// state, a master command) is on the wrong key there.
    fn query_round(&mut self, keys: &Keys, peers: &[PeerId]) -> Vec<(String, String, Kind, Vec<u8>)> {
        let mut out = Vec::new();
        let mut push = |family: &str, key: String, kind: Kind, bytes: Vec<u8>| {
            out.push((family.to_string(), key, kind, bytes));
        };
        for &src in peers {
            let dst = other(src);
            let key = keys.net(src, dst);
            let valid = self.ours(src);
            push("net", key.clone(), Kind::Garbage, self.garbage(0));
            push("net", key.clone(), Kind::Truncated, self.truncated(&valid, 0));
            push("net", key.clone(), Kind::WrongVersion, self.wrong_version(&valid));
            push("net", key.clone(), Kind::WrongRun, self.foreign(src));
            push("net", key, Kind::WrongKey, valid);
            let key = keys.ctl_topology(src);
            let valid = self.ours(dst);
            push("ctl/topology", key.clone(), Kind::Garbage, self.garbage(0));
            push("ctl/topology", key.clone(), Kind::Truncated, self.truncated(&valid, 0));
            push("ctl/topology", key.clone(), Kind::WrongVersion, self.wrong_version(&valid));
            push("ctl/topology", key.clone(), Kind::WrongRun, self.foreign(dst));
            push("ctl/topology", key, Kind::WrongKey, valid);
        }
        self.tally(&out, peers);
        out
    }
}

#[test]
fn hostile_input_on_every_key_is_counted_and_changes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = teleswarm_config::default_scenario();
    let peers: Vec<PeerId> =
        std::iter::once(PeerId::Operator).chain(scenario.uav_ids().into_iter().map(PeerId::Uav)).collect();
    let endpoint = format!("tcp/127.0.0.1:{}", free_loopback_port());
    let rt = runtime().unwrap();
    // The attacker listens where every peer of the run connects (`--observer`).
    let session = rt
        .block_on(open_session(&ZenohEndpoints { listen: vec![endpoint.clone()], ..Default::default() }))
        .expect("the attacker's session opens");
    let stop = Arc::new(AtomicBool::new(false));
    let attack = {
        let session = session.clone();
        let stop = Arc::clone(&stop);
        let peers = peers.clone();
        rt.spawn(async move {
            // The run's name is chosen by `teleswarm run`; the first liveliness token reveals it.
            let (names_tx, mut names) = tokio::sync::mpsc::unbounded_channel();
            let _alive = session
                .liveliness()
                .declare_subscriber("teleswarm/*/alive/**")
                .history(true)
                .callback(move |sample| {
                    let _ = names_tx.send(sample.key_expr().as_str().split('/').nth(1).unwrap_or("").to_string());
                })
                .await
                .unwrap();
            let run = loop {
                tokio::select! {
                    Some(name) = names.recv() => break name,
                    _ = tokio::time::sleep(Duration::from_millis(20)) => {
                        if stop.load(Ordering::Relaxed) {
                            return (None, BTreeMap::new(), Tally::new(), 0u64);
                        }
                    }
                }
            };
            let keys = Keys::new(&run).unwrap();
            let mut attacker = Attacker {
                rng: ChaCha8Rng::seed_from_u64(5),
                run_id: teleswarm_proto::stream_seed(0, &run),
                seq: 1_000_000,
                sent: BTreeMap::new(),
                expected: Tally::new(),
            };
            let mut rounds = 0u64;
            while !stop.load(Ordering::Relaxed) {
                for (_, key, _, bytes) in attacker.round(&keys, &peers) {
                    session.put(key, bytes).await.unwrap();
                }
                for (_, key, _, bytes) in attacker.query_round(&keys, &peers) {
                    // No reply is expected: the receiver drops a bad query, which ends it.
                    session.get(key).payload(bytes).timeout(Duration::from_secs(2)).callback(|_| {}).await.unwrap();
                }
                rounds += 1;
                tokio::time::sleep(Duration::from_millis(25)).await;
            }
            (Some(run), attacker.sent, attacker.expected, rounds)
        })
    };

    let attacked = tmp.path().join("attacked");
    let log = tmp.path().join("attacked.stderr");
    let mut run = Reaped(
        common::teleswarm()
            .args(["run", "--transport", "zenoh", "--clock", "virtual", "--observer", &endpoint])
            .args(SETTINGS)
            .arg("--out")
            .arg(&attacked)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).unwrap())
            .spawn()
            .expect("teleswarm starts"),
    );
    let status = run.0.wait().unwrap();
    stop.store(true, Ordering::Relaxed);
    let (run_name, sent, tally, rounds) = rt.block_on(attack).unwrap();
    rt.block_on(async { session.close().await }).unwrap();
    println!("attacked run {run_name:?}: {rounds} rounds; sent per (key, kind): {sent:?}");
    assert!(status.success(), "the attacked run failed ({status}):\n{}", std::fs::read_to_string(&log).unwrap());
    assert!(run_name.is_some() && rounds > 0, "the attacker never found the run");

    let clean = tmp.path().join("clean");
    let out = common::teleswarm()
        .args(["run", "--transport", "inproc"])
        .args(SETTINGS)
        .arg("--out")
        .arg(&clean)
        .output()
        .unwrap();
    assert!(out.status.success(), "the clean run failed: {}", String::from_utf8_lossy(&out.stderr));

    let (hostile, reference) = (summary(&attacked), summary(&clean));
    println!("rejected: {}", serde_json::to_string_pretty(&hostile["rejected"]).unwrap());
    assert_eq!(hostile["transport"], "zenoh");
    assert_eq!(hostile["trace_sha256"], reference["trace_sha256"], "the attack changed the traces");
    assert_eq!(figures(hostile.clone()), figures(reference.clone()), "the attack changed the figures");
    // The events too, but for the transport named in `run_start`.
    let events = |dir: &Path| std::fs::read_to_string(dir.join("events.csv")).unwrap();
    assert_eq!(
        events(&attacked).replacen("transport zenoh", "transport inproc", 1),
        events(&clean),
        "the attack changed the events"
    );

    // In process nothing crosses a wire.
    assert_eq!(reference["rejected"]["total"], 0, "{}", reference["rejected"]);
    let clean_peers = reference["rejected"]["peers"].as_object().unwrap();
    assert_eq!(clean_peers.len(), peers.len() + 2, "every receiver is listed: {clean_peers:?}");
    assert!(clean_peers.values().all(|r| r["total"] == 0));

    // Every receiver counted every kind it was sent, on every key it receives on.
    let envelope_causes = ["malformed", "wrong_version", "wrong_run", "wrong_key"];
    let mut expected: Vec<(String, &str, Vec<&str>)> = vec![
        ("netem".into(), "tx", envelope_causes.to_vec()),
        ("netem".into(), "clock/done", vec!["malformed", "wrong_version", "wrong_key"]),
        ("netem".into(), "net", envelope_causes.to_vec()),
        ("recorder".into(), "obs", vec!["malformed", "wrong_version", "wrong_key"]),
        ("recorder".into(), "clock/passed", vec!["malformed", "wrong_version"]),
    ];
    for p in &peers {
        expected.push((p.to_string(), "rx", envelope_causes.to_vec()));
        expected.push((p.to_string(), "clock/tick", vec!["malformed", "wrong_version"]));
        expected.push((p.to_string(), "clock/start", vec!["malformed", "wrong_version"]));
        expected.push((p.to_string(), "clock/end", vec!["malformed"]));
        expected.push((p.to_string(), "ctl/topology", envelope_causes.to_vec()));
    }
    for (peer, family, causes) in &expected {
        for cause in causes {
            assert!(
                count(&hostile, peer, family, cause) > 0,
                "{peer} counted no `{cause}` on {family}: {}",
                hostile["rejected"]["peers"][peer.as_str()]
            );
        }
    }
    // And never more than the attacker sent it of that cause: not counted twice, not under
    // another cause, not on another key (what the attacker sent no receiver on a key family
    // under a cause, that receiver counts none of there). Not exactly as many: the messages sent
    // before a receiver subscribed or after it left are not delivered to it.
    let by_peer = hostile["rejected"]["peers"].as_object().unwrap();
    let mut counted = 0;
    for (peer, r) in by_peer {
        for (family, causes) in r["by_key"].as_object().unwrap() {
            for (cause, n) in causes.as_object().unwrap() {
                let n = n.as_u64().unwrap();
                let most =
                    tally.iter().find(|((p, f, c), _)| p == peer && f == family && c == cause).map_or(0, |e| *e.1);
                println!("{peer:>9} {family:<13} {cause:<14} counted {n:>5} of at most {most:>5}");
                assert!(n <= most, "{peer} counted {n} `{cause}` on {family}; the attacker sent it {most} such");
                counted += n;
            }
        }
    }
    let delivered: u64 = tally.values().sum();
    println!("the receivers counted {counted} of the {delivered} (receiver, message) pairs the attacker sent");
    assert_eq!(hostile["rejected"]["total"].as_u64(), Some(counted), "the total is the sum by key");
    // The totals add up.
    assert_eq!(by_peer.len(), peers.len() + 2, "{by_peer:?}");
    let sum: u64 = by_peer.values().map(|r| r["total"].as_u64().unwrap()).sum();
    assert_eq!(hostile["rejected"]["total"].as_u64(), Some(sum));
    for r in by_peer.values() {
        let causes: u64 = ["malformed", "wrong_version", "wrong_run", "wrong_key", "wrong_time", "forged"]
            .iter()
            .map(|c| r[*c].as_u64().unwrap())
            .sum();
        assert_eq!(r["total"].as_u64(), Some(causes), "{r}");
    }
    // netem.json says the same as the summary.
    let netem: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(attacked.join("netem.json")).unwrap()).unwrap();
    assert_eq!(netem["rejects"], hostile["rejected"]["peers"]["netem"]);
    assert_eq!(netem["rejected"], hostile["rejected"]["peers"]["netem"]["total"]);
}
