//! Netem's watch on its own keys: only netem publishes `rx/*` and `clock/tick/*`, so whatever
//! arrives there from another session is a forgery. Netem counts it (`rejects`, cause `forged`)
//! and says so on stderr when the run ends, in an open run (where the addressee also takes it) and
//! in an `mtls` run (where access control keeps it from the addressee, docs/wire.md, "Who may
//! publish what"). Netem's own publications never reach these subscribers (remote origin only).

use std::sync::Arc;
use teleswarm_proto::reject::{Cause, KeyFamily, RejectCounter, Rejects};
use teleswarm_proto::{Keys, PeerId};
use zenoh::Session;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Locality;

/// The subscribers and what they counted; dropping it undeclares them.
pub struct ForgeryWatch {
    counts: Arc<RejectCounter>,
    _subscribers: Vec<Subscriber<()>>,
}

/// `clock/tick/*` of the run, from its concrete form.
fn ticks_all(keys: &Keys) -> String {
    keys.tick(PeerId::Netem).replace("/clock/tick/netem", "/clock/tick/*")
}

/// `rx/*` of the run.
fn rx_all(keys: &Keys) -> String {
    keys.rx(PeerId::Netem).replace("/rx/netem", "/rx/*")
}

impl ForgeryWatch {
    /// Subscribes to the run's `rx/*` and `clock/tick/*` from other sessions.
    pub async fn declare(session: &Session, keys: &Keys) -> Result<Self, String> {
        let counts = Arc::new(RejectCounter::default());
        let mut subscribers = Vec::new();
        for (key, family) in [(rx_all(keys), KeyFamily::Rx), (ticks_all(keys), KeyFamily::Tick)] {
            let c = Arc::clone(&counts);
            let sub = session
                .declare_subscriber(&key)
                .allowed_origin(Locality::Remote)
                // Counting is all the callback does: it never blocks.
                .callback(move |_| c.count(family, Cause::Forged))
                .await
                .map_err(|e| format!("cannot watch `{key}` for forgeries: {e}"))?;
            subscribers.push(sub);
        }
        Ok(ForgeryWatch { counts, _subscribers: subscribers })
    }

    /// What was forged so far, by key family.
    pub fn counted(&self) -> Rejects {
        self.counts.snapshot()
    }
}

/// The line netem writes on stderr when it heard forgeries; `None` when it heard none.
pub fn warning(forged: &Rejects) -> Option<String> {
    if forged.forged == 0 {
        return None;
    }
    let by_key: Vec<String> = forged
        .by_key
        .iter()
        .filter_map(|(family, causes)| causes.get(Cause::Forged.name()).map(|n| format!("{n} on {family}")))
        .collect();
    Some(format!(
        "netem: {} forged publication(s) heard ({}): only netem publishes there; another session of the run did",
        forged.forged,
        by_key.join(", ")
    ))
}
