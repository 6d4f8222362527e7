//! `teleswarm view --connect EP`: the live view of a run already going (src/view.rs), and the
//! line that `--live` and `view` print when their view ends.

use super::flags::ViewArgs;
use anyhow::Result;
use teleswarm::view::{describe, watch};
use teleswarm_live::{LiveOptions, LiveServer, LiveStats};
use teleswarm_proto::SimTime;

pub fn run(args: &ViewArgs) -> Result<()> {
    // Refused before anything listens.
    teleswarm_config::parse_endpoint(&args.connect).map_err(|e| anyhow::anyhow!("--connect: {e}"))?;
    let scenario = match &args.scenario {
        Some(path) => Some(teleswarm_config::load_file(path).map_err(|e| anyhow::anyhow!("--scenario: {e}"))?),
        None => None,
    };
    let rate = args.rate_hz.or(scenario.as_ref().map(|s| s.time.trace_rate_hz)).unwrap_or(50).max(1);
    let mut metadata = serde_json::Map::new();
    metadata.insert("source".into(), format!("obs stream at {}", args.connect).into());
    let live = LiveServer::start(LiveOptions {
        listen: &args.listen,
        scenario: scenario.as_ref(),
        period_ns: SimTime::NANOS_PER_SEC / u64::from(rate),
        metadata,
    })?;
    eprintln!(
        "live view: ws://{} (Foxglove: Open connection, Foxglove WebSocket, ws://{}), joining the run at {}",
        live.addr(),
        live.addr(),
        args.connect
    );
    let tls = match &scenario {
        Some(s) => s.checked_tls_identity(teleswarm_runner::acl::OBSERVER).map_err(anyhow::Error::msg)?,
        None => None,
    };
    let outcome = watch(&args.connect, tls, args.run.clone(), live.sink(), |run| {
        eprintln!("view: showing run `{run}` (keys teleswarm/{run}/...)")
    });
    report_live(live.finish(std::time::Duration::from_secs(2)));
    match outcome? {
        Some(run) => eprintln!("view: run `{run}` ended"),
        None => eprintln!("view: no run heard"),
    }
    Ok(())
}

/// What a live view served and dropped, on stderr.
pub fn report_live(s: LiveStats) {
    eprintln!("{}", describe(&s));
}
