//! The supervisor watchdog of a peer process: with `--supervisor ENDPOINT` (what `teleswarm run`
//! passes), the peer watches the supervisor's liveliness token (`alive/recorder/recorder`) and
//! exits as soon as it is gone, so that no peer outlives its run, even when the supervisor was
//! SIGKILLed or the peer was started through a launcher (`--peer-exec`, `ssh`) that a
//! PR_SET_PDEATHSIG of the supervisor's child cannot reach.
//!
//! It runs on its own thread, runtime and Zenoh session (a client of the supervisor's endpoint,
//! declaring nothing), apart from the peer's: every runner (agents, operator, netem) gets it
//! without a change, and a busy peer does not delay it. The Zenoh callback only pushes into a
//! channel; the watchdog's task acts on it. A peer started by hand (no `--supervisor`) arms none.

use super::PeerProcessArgs;
use std::time::Duration;
use tokio::time::Instant;
use zenoh::sample::SampleKind;

/// How often the watchdog tries to reach the supervisor while starting (the supervisor's session
/// opens after it has started its peers).
const RETRY: Duration = Duration::from_millis(100);

/// Arms the watchdog of the peer `me` when `args.supervisor` is given: from then on the process
/// exits (status 1, one line on stderr) when the supervisor's token goes away, or when it does not
/// appear within `args.timeout()`. Its session authenticates with `tls` in an `mtls` run.
/// Returns at once; errors only on a bad endpoint or run name.
pub fn arm(args: &PeerProcessArgs, me: &str, tls: Option<teleswarm_config::TlsIdentity>) -> Result<(), String> {
    let Some(endpoint) = args.supervisor.clone() else { return Ok(()) };
    super::parse_endpoint(&endpoint).map_err(|e| format!("--supervisor: {e}"))?;
    let key = teleswarm_proto::Keys::new(&args.run)?.recorder_alive();
    let patience = args.timeout();
    let me = me.to_string();
    std::thread::Builder::new()
        .name("watchdog".into())
        .spawn(move || {
            let why = watch(&endpoint, &key, patience, tls);
            eprintln!("error: {me}: {why}; exiting");
            std::process::exit(1);
        })
        .map_err(|e| format!("cannot start the supervisor watchdog: {e}"))?;
    Ok(())
}

/// Watches `key` at `endpoint` until the supervisor is gone; returns why it stopped watching.
fn watch(endpoint: &str, key: &str, patience: Duration, tls: Option<teleswarm_config::TlsIdentity>) -> String {
    let rt = match tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build() {
        Ok(rt) => rt,
        Err(e) => return format!("the supervisor watchdog has no runtime ({e})"),
    };
    rt.block_on(async {
        let deadline = Instant::now() + patience;
        let config = match super::session::client_config(endpoint, tls) {
            Ok(c) => c,
            Err(e) => return e.to_string(),
        };
        let session = loop {
            match zenoh::open(config.clone()).await {
                Ok(s) => break s,
                Err(_) if Instant::now() < deadline => tokio::time::sleep(RETRY).await,
                Err(e) => return format!("cannot reach the supervisor at {endpoint} within {patience:?}: {e}"),
            }
        };
        let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
        let subscribed = session
            .liveliness()
            .declare_subscriber(key)
            .history(true)
            .callback(move |sample| {
                let _ = tx.send(sample.kind() == SampleKind::Put);
            })
            .await;
        let _subscriber = match subscribed {
            Ok(s) => s,
            Err(e) => return format!("cannot watch the supervisor's token `{key}`: {e}"),
        };
        let appeared = tokio::time::timeout_at(deadline, async {
            while let Some(present) = rx.recv().await {
                if present {
                    return true;
                }
            }
            false
        });
        if !matches!(appeared.await, Ok(true)) {
            return format!("the supervisor's token `{key}` did not appear at {endpoint} within {patience:?}");
        }
        while let Some(true) = rx.recv().await {}
        format!("the supervisor is gone (its token `{key}` was withdrawn)")
    })
}
