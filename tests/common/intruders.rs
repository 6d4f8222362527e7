//! The intruders of the access-control tests (tests/security.rs, tests/netns_security.rs): an
//! attacking session that listens to everything and forges what it is told, and a stranger that
//! trusts the run's CA but has no certificate.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;
use teleswarm_proto::{Body, Envelope, Keys, PROTOCOL_VERSION, PeerId, SimTime, UavState};
use teleswarm_runner::{TlsIdentity, ZenohEndpoints, open_session};
use teleswarm_wire::clock::{Grant, encode_grant};
use teleswarm_wire::encode_envelope;

/// `teleswarm plan --secure DIR`: a CA and every participant's certificate.
pub fn credentials(dir: &Path) {
    let out = super::teleswarm().args(["plan", "--hosts", "1", "--secure"]).arg(dir).output().unwrap();
    assert!(out.status.success(), "plan --secure failed: {}", String::from_utf8_lossy(&out.stderr));
}

pub fn identity(dir: &Path, me: &str) -> TlsIdentity {
    let peers = ["netem", "operator", "uav1", "uav2", "uav3", "uav4", "uav5"].map(String::from).to_vec();
    TlsIdentity {
        me: me.into(),
        peers,
        ca: dir.join("ca.pem"),
        certificate: dir.join(format!("{me}.pem")),
        private_key: dir.join(format!("{me}.key")),
    }
}

/// What one attacking session saw and did.
#[derive(Debug, Default)]
pub struct Seen {
    /// The run's name, from the first liveliness token it saw.
    pub run: Option<String>,
    pub samples: u64,
    pub forged_rx: u64,
    pub forged_ticks: u64,
}

/// What an attacker forges.
#[derive(Clone, Copy)]
pub enum Forge {
    Nothing,
    /// A plausible delivery to uav1 (from uav2, this run's id) on `rx/uav1`.
    Deliveries,
    /// That, and a plausible Grant on `clock/tick/uav1`.
    DeliveriesAndGrants,
}

/// A session on `endpoints` that listens to everything and, once it knows the run's name, forges
/// what `forge` says every 25 ms until `stop`.
pub async fn attack(endpoints: ZenohEndpoints, forge: Forge, stop: Arc<AtomicBool>) -> Seen {
    let Ok(session) = open_session(&endpoints).await else { return Seen::default() };
    let samples = Arc::new(AtomicU64::new(0));
    let s = Arc::clone(&samples);
    let _all = session.declare_subscriber("**").callback(move |_| {
        s.fetch_add(1, Ordering::Relaxed);
    });
    let _all = _all.await.unwrap();
    let (names_tx, mut names) = tokio::sync::mpsc::unbounded_channel();
    let _alive = session
        .liveliness()
        .declare_subscriber("**")
        .history(true)
        .callback(move |sample| {
            let _ = names_tx.send(sample.key_expr().as_str().split('/').nth(1).unwrap_or("").to_string());
        })
        .await
        .unwrap();
    let mut seen = Seen::default();
    while !stop.load(Ordering::Relaxed) {
        if seen.run.is_none()
            && let Ok(name) = names.try_recv()
        {
            seen.run = Some(name);
        }
        if let (Forge::Deliveries | Forge::DeliveriesAndGrants, Some(run)) = (forge, &seen.run) {
            let keys = Keys::new(run).unwrap();
            let seq = 1_000_000 + seen.forged_rx;
            let env = Envelope {
                version: PROTOCOL_VERSION,
                run_id: teleswarm_proto::run_id(run),
                src: PeerId::Uav(2),
                seq,
                sent_at: SimTime::from_millis(100),
                body: Body::UavState(UavState {
                    id: 2,
                    position_m: [50.0, 50.0, 50.0],
                    velocity_m_s: [9.0, 9.0, 9.0],
                    reference_velocity_m_s: [9.0, 9.0, 9.0],
                    yaw_rad: 3.0,
                }),
            };
            session.put(keys.rx(PeerId::Uav(1)), encode_envelope(&env)).await.unwrap();
            seen.forged_rx += 1;
        }
        if let (Forge::DeliveriesAndGrants, Some(run)) = (forge, &seen.run) {
            let keys = Keys::new(run).unwrap();
            let grant = Grant { from: SimTime::from_millis(1), to: SimTime::from_millis(2), deliveries: Vec::new() };
            session.put(keys.tick(PeerId::Uav(1)), encode_grant(&grant).to_bytes().into_owned()).await.unwrap();
            seen.forged_ticks += 1;
        }
        tokio::time::sleep(Duration::from_millis(25)).await;
    }
    seen.samples = samples.load(Ordering::Relaxed);
    let _ = session.close().await;
    seen
}

/// A TLS session that trusts the run's CA but presents no certificate, connecting to `endpoint`:
/// the number of samples and liveliness tokens it heard.
pub async fn bare_stranger(endpoint: String, ca: PathBuf, stop: Arc<AtomicBool>) -> u64 {
    let mut c = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"peer\"".to_string()),
        ("connect/endpoints", format!("[{endpoint:?}]")),
        ("scouting/multicast/enabled", "false".into()),
        ("transport/link/tls/root_ca_certificate", format!("{:?}", ca.display().to_string())),
        ("transport/link/tls/verify_name_on_connect", "false".into()),
    ] {
        c.insert_json5(k, &v).unwrap();
    }
    let Ok(session) = zenoh::open(c).await else { return 0 };
    let heard = Arc::new(AtomicU64::new(0));
    let (h1, h2) = (Arc::clone(&heard), Arc::clone(&heard));
    let _s = session.declare_subscriber("**").callback(move |_| {
        h1.fetch_add(1, Ordering::Relaxed);
    });
    let _s = _s.await.unwrap();
    let _l = session.liveliness().declare_subscriber("**").history(true).callback(move |_| {
        h2.fetch_add(1, Ordering::Relaxed);
    });
    let _l = _l.await.unwrap();
    while !stop.load(Ordering::Relaxed) {
        tokio::time::sleep(Duration::from_millis(25)).await;
    }
    let _ = session.close().await;
    heard.load(Ordering::Relaxed)
}
