//! Access control across hosts: the three network-namespace hosts of tests/netns.rs (netem and
//! the supervisor on A, the operator and the leader on B, the followers on C) run the default
//! scenario in `mtls` mode, and from host C a stranger and an impostor try their luck: a stranger
//! with a certificate of another CA connects to the recorder, one with no certificate to netem,
//! and an impostor with uav3's valid certificate listens where every peer connects and forges
//! uav1's deliveries (`rx/uav1`) and Grants (`clock/tick/uav1`). The strangers hear nothing; the
//! impostor's forgeries reach no peer and netem reports them; the trace hash and the figures are
//! the in-process run's. Root and `ip netns` only, otherwise it skips (tests/common/skip.rs).

mod common;
use common::intruders::{Forge, attack, bare_stranger, credentials, identity};
use common::netns::{hosts_or_skip, in_namespace, start_run};

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use teleswarm::run::{RunMode, run_scenario};
use teleswarm_config::{DEFAULT_SCENARIO_TOML, load_file_with};
use teleswarm_runner::{ZenohEndpoints, runtime};

const SETTINGS: [&str; 2] = ["duration_s=20", "metrics.final_hover_s=5"];

fn count(s: &serde_json::Value, peer: &str, family: &str, cause: &str) -> u64 {
    s["rejected"]["peers"][peer]["by_key"][family][cause].as_u64().unwrap_or(0)
}

#[test]
fn across_hosts_mtls_refuses_a_stranger_and_an_impostor() {
    let test = "across_hosts_mtls_refuses_a_stranger_and_an_impostor";
    let Some((ns, hosts)) = hosts_or_skip(test, "tsx") else { return };
    let tmp = tempfile::tempdir().unwrap();
    let (creds, other_ca) = (tmp.path().join("credentials"), tmp.path().join("other-ca"));
    credentials(&creds);
    credentials(&other_ca);
    let scenario = tmp.path().join("secure-three-hosts.toml");
    std::fs::write(
        &scenario,
        format!(
            "{DEFAULT_SCENARIO_TOML}\n[network.endpoints.netem]\nlisten = [\"tcp/10.77.0.1:7447\"]\n\
             [security]\nmode = \"mtls\"\ncredentials = {:?}\n",
            creds.display().to_string()
        ),
    )
    .unwrap();
    let settings: Vec<String> = SETTINGS.iter().map(|s| s.to_string()).collect();
    let s = load_file_with(&scenario, &settings).unwrap();
    let (inproc, _) = run_scenario(&s, &tmp.path().join("inproc"), RunMode::INPROC, |_| {}).unwrap();

    let (observer, recorder) = ("tcp/10.77.0.3:7500", "tcp/10.77.0.1:7600");
    let stop = Arc::new(AtomicBool::new(false));
    let intruders = {
        let (stop, creds, other_ca) = (Arc::clone(&stop), creds.clone(), other_ca.clone());
        in_namespace(&hosts[2], move || {
            let rt = runtime().unwrap();
            rt.block_on(async move {
                let impostor = ZenohEndpoints {
                    listen: vec![observer.into()],
                    tls: Some(identity(&creds, "uav3")),
                    ..Default::default()
                };
                let foreign = ZenohEndpoints {
                    connect: vec![recorder.into()],
                    tls: Some(identity(&other_ca, "observer")),
                    ..Default::default()
                };
                let impostor = tokio::spawn(attack(impostor, Forge::DeliveriesAndGrants, Arc::clone(&stop)));
                let foreign = tokio::spawn(attack(foreign, Forge::Nothing, Arc::clone(&stop)));
                let bare = tokio::spawn(bare_stranger("tls/10.77.0.1:7447".into(), creds.join("ca.pem"), stop));
                (impostor.await.unwrap(), foreign.await.unwrap(), bare.await.unwrap())
            })
        })
    };
    let out = tmp.path().join("zenoh");
    let stderr = tmp.path().join("run.stderr");
    let mut args = vec!["--observer", observer, "--recorder-listen", recorder];
    for s in SETTINGS {
        args.extend(["--set", s]);
    }
    let mut run = common::Reaped(start_run(&scenario, &out, &stderr, &hosts, &args));
    let status = run.0.wait().unwrap();
    stop.store(true, Ordering::Relaxed);
    let (impostor, foreign, bare) = intruders.join().unwrap();
    println!("impostor {impostor:?}, stranger of another CA {foreign:?}, stranger without a certificate {bare}");
    let err = std::fs::read_to_string(&stderr).unwrap_or_default();
    assert!(status.success(), "the secure run across namespaces failed ({status}):\n{err}");

    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["trace_sha256"].as_str(), Some(inproc.trace_sha256.as_str()), "mtls changed the traces");
    assert_eq!((foreign.run.as_deref(), foreign.samples), (None, 0), "the stranger of another CA joined");
    assert_eq!(bare, 0, "the stranger without a certificate heard the run");
    assert!(impostor.run.is_some() && impostor.forged_rx > 0, "the impostor never found the run: {impostor:?}");
    assert_eq!(summary["rejected"]["peers"]["uav1"]["total"], 0, "{}", summary["rejected"]);
    let (rx, tick) = (count(&summary, "netem", "rx", "forged"), count(&summary, "netem", "clock/tick", "forged"));
    assert!(rx > 0 && rx <= impostor.forged_rx, "netem counted {rx} forgeries on rx of {}", impostor.forged_rx);
    assert!(tick > 0 && tick <= impostor.forged_ticks, "netem counted {tick} on clock/tick");
    drop(ns);
}
