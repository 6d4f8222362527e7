//! Progress over Zenoh in virtual time: netem's `clock/passed` (docs/wire.md). An observer
//! listening where every peer connects hears it rise to the end, and the supervisor's reports rise
//! to 1. That the supervisor takes the further of netem's word and the `obs` samples is the unit
//! test of `Progress` (src/driver/zenoh/supervise.rs): a live run cannot tell the two apart.

mod common;

use std::path::Path;
use std::sync::{Arc, Mutex};
use teleswarm::run::{RunMode, run_scenario};
use teleswarm_config::{DEFAULT_SCENARIO_TOML, load_str};
use teleswarm_proto::SimTime;
use teleswarm_runner::{ClockMode, ZenohEndpoints, open_session, runtime};
use teleswarm_wire::clock::decode_passed;

#[test]
fn netem_says_how_far_every_peer_has_come_and_the_supervisor_reaches_the_end() {
    let tmp = tempfile::tempdir().unwrap();
    let text = DEFAULT_SCENARIO_TOML.replacen("duration_s = 170.0", "duration_s = 20.0", 1);
    assert_ne!(text, DEFAULT_SCENARIO_TOML, "the default scenario's duration");
    let s = load_str(&text, "progress.toml", Path::new(".")).unwrap();
    let end = s.end_time();

    let observer = format!("tcp/127.0.0.1:{}", common::free_loopback_port());
    let rt = runtime().unwrap();
    let session =
        rt.block_on(open_session(&ZenohEndpoints { listen: vec![observer.clone()], ..Default::default() })).unwrap();
    let heard: Arc<Mutex<Vec<Result<SimTime, String>>>> = Arc::default();
    let h = Arc::clone(&heard);
    let _sub = rt
        .block_on(async {
            session
                .declare_subscriber("teleswarm/*/clock/passed")
                .callback(move |sample| {
                    h.lock().unwrap().push(decode_passed(sample.payload()).map_err(|e| e.to_string()));
                })
                .await
        })
        .unwrap();

    let mode = RunMode {
        peer_exe: Some(env!("CARGO_BIN_EXE_teleswarm").into()),
        observers: vec![observer],
        ..RunMode::zenoh(ClockMode::Virtual)
    };
    let mut progress = Vec::new();
    run_scenario(&s, &tmp.path().join("run"), mode, |f| progress.push(f)).unwrap();

    // Netem's word: decoded, rising, within the run, the last one the end (every peer stepped
    // every instant, the last included), and several of them (one every 50 ms of wall time).
    let heard: Vec<SimTime> =
        heard.lock().unwrap().iter().map(|r| r.clone().unwrap_or_else(|e| panic!("clock/passed: {e}"))).collect();
    assert!(heard.len() >= 3, "clock/passed heard {} times", heard.len());
    assert!(heard.windows(2).all(|w| w[0] < w[1]), "not rising: {heard:?}");
    let step = SimTime::from_nanos(1_000_000_000 / u64::from(s.time.physics_rate_hz()));
    assert_eq!(*heard.last().unwrap(), end + step, "the last word is the end, once every instant was stepped");
    // The supervisor's reports: rising, ending at 1.
    assert!(progress.windows(2).all(|w| w[0] < w[1]), "{progress:?}");
    assert_eq!(progress.last(), Some(&1.0), "{progress:?}");
    rt.block_on(async { session.close().await }).unwrap();
}
