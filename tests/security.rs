//! Mutual TLS and access control on loopback (docs/scenario.md, "Security"; docs/wire.md, "Who
//! may publish what"). A run with `[security] mode = "mtls"` gives the open run's figures and
//! trace hash; a stranger (a certificate of another CA, or none) never hears the run; an impostor
//! with a valid certificate (uav3's) that forges uav1's deliveries and Grants changes nothing, and
//! netem reports the forgeries. The open run with the same impostor shows what the access control
//! stops: there uav1 receives the forgeries.

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use teleswarm_runner::{ZenohEndpoints, runtime};

mod common;
use common::Reaped;
use common::intruders::{Forge, attack, bare_stranger, credentials, identity};
use common::summary_json::{count, figures, summary};

const SETTINGS: [&str; 4] = ["--set", "duration_s=20", "--set", "metrics.final_hover_s=5"];

/// The default scenario, `mtls` with the credentials in `dir` when given.
fn scenario_file(tmp: &Path, credentials: Option<&Path>) -> PathBuf {
    let mut text = teleswarm_config::DEFAULT_SCENARIO_TOML.to_string();
    if let Some(dir) = credentials {
        text += &format!("\n[security]\nmode = \"mtls\"\ncredentials = {:?}\n", dir.display().to_string());
    }
    let file = tmp.join(if credentials.is_some() { "secure.toml" } else { "open.toml" });
    std::fs::write(&file, text).unwrap();
    file
}

/// `teleswarm run` of `scenario` over Zenoh with an observer endpoint and the recorder's.
fn run(scenario: &Path, observer: &str, recorder: &str, out: &Path) -> (std::process::ExitStatus, String) {
    let log = out.with_extension("stderr");
    let mut child = Reaped(
        common::teleswarm()
            .arg("run")
            .arg(scenario)
            .args(["--transport", "zenoh", "--clock", "virtual", "--observer", observer])
            .args(["--recorder-listen", recorder])
            .args(SETTINGS)
            .arg("--out")
            .arg(out)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).unwrap())
            .spawn()
            .expect("teleswarm starts"),
    );
    let status = child.0.wait().unwrap();
    (status, std::fs::read_to_string(&log).unwrap())
}

fn reference(tmp: &Path) -> serde_json::Value {
    let clean = tmp.join("clean");
    let out =
        common::teleswarm().args(["run", "--transport", "inproc"]).args(SETTINGS).arg("--out").arg(&clean).output();
    let out = out.unwrap();
    assert!(out.status.success(), "the clean run failed: {}", String::from_utf8_lossy(&out.stderr));
    summary(&clean)
}

/// Two distinct free loopback endpoints: the observer's and the recorder's.
fn two_endpoints() -> (String, String) {
    let [a, b] = common::free_loopback_ports::<2>().map(|p| format!("tcp/127.0.0.1:{p}"));
    (a, b)
}

#[test]
fn mtls_refuses_strangers_and_impostors_and_changes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let (creds, other_ca) = (tmp.path().join("credentials"), tmp.path().join("other-ca"));
    credentials(&creds);
    credentials(&other_ca);
    let scenario = scenario_file(tmp.path(), Some(&creds));
    let (observer, recorder) = two_endpoints();
    let rt = runtime().unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    // The impostor listens where every peer connects, with uav3's valid certificate.
    let impostor =
        ZenohEndpoints { listen: vec![observer.clone()], tls: Some(identity(&creds, "uav3")), ..Default::default() };
    let impostor = rt.spawn(attack(impostor, Forge::DeliveriesAndGrants, Arc::clone(&stop)));
    // A stranger with a certificate of another CA, connecting to the recorder.
    let foreign = ZenohEndpoints {
        connect: vec![recorder.clone()],
        tls: Some(identity(&other_ca, "observer")),
        ..Default::default()
    };
    let foreign = rt.spawn(attack(foreign, Forge::Nothing, Arc::clone(&stop)));
    // A stranger that trusts the run's CA but has no certificate of its own.
    let bare = rt.spawn(bare_stranger(recorder.replace("tcp/", "tls/"), creds.join("ca.pem"), Arc::clone(&stop)));

    let out = tmp.path().join("secure");
    let (status, stderr) = run(&scenario, &observer, &recorder, &out);
    stop.store(true, Ordering::Relaxed);
    let (impostor, foreign, bare) =
        rt.block_on(async { (impostor.await.unwrap(), foreign.await.unwrap(), bare.await.unwrap()) });
    println!("impostor {impostor:?}, stranger of another CA {foreign:?}, stranger without a certificate {bare}");
    assert!(status.success(), "the secure run failed ({status}):\n{stderr}");

    let (secure, open) = (summary(&out), reference(tmp.path()));
    assert_eq!(secure["trace_sha256"], open["trace_sha256"], "mtls changed the traces");
    assert_eq!(figures(secure.clone()), figures(open), "mtls changed the figures");
    // Strangers hear nothing, not even that the run exists.
    assert_eq!((foreign.run.as_deref(), foreign.samples), (None, 0), "the stranger of another CA joined");
    assert_eq!(bare, 0, "the stranger without a certificate heard the run");
    // The impostor is admitted (uav3's certificate is valid) and forges...
    assert!(impostor.run.is_some() && impostor.forged_rx > 0, "the impostor never found the run: {impostor:?}");
    // ...but uav1 never receives it: it would count a delivery on rx in virtual time as wrong_key.
    assert_eq!(secure["rejected"]["peers"]["uav1"]["total"], 0, "{}", secure["rejected"]);
    // Netem hears the forgeries and reports them.
    let (rx, tick) = (count(&secure, "netem", "rx", "forged"), count(&secure, "netem", "clock/tick", "forged"));
    assert!(rx > 0 && rx <= impostor.forged_rx, "netem counted {rx} forgeries on rx of {}", impostor.forged_rx);
    assert!(tick > 0 && tick <= impostor.forged_ticks, "netem counted {tick} on clock/tick");
    let netem_log = std::fs::read_to_string(out.join("logs/netem.log")).unwrap();
    assert!(netem_log.contains("forged publication(s) heard"), "netem did not say so:\n{netem_log}");
}

/// Without access control the impostor's forged deliveries reach uav1 (which drops a delivery on
/// `rx` in virtual time as `wrong_key`), and netem reports them all the same: the secure test's
/// zero at uav1 is the access control's doing. (No Grants are forged here: uav1 would take them.)
#[test]
fn in_an_open_run_the_impostors_forgeries_reach_uav1_and_netem_reports_them() {
    let tmp = tempfile::tempdir().unwrap();
    let scenario = scenario_file(tmp.path(), None);
    let (observer, recorder) = two_endpoints();
    let rt = runtime().unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let impostor = ZenohEndpoints { listen: vec![observer.clone()], ..Default::default() };
    let impostor = rt.spawn(attack(impostor, Forge::Deliveries, Arc::clone(&stop)));
    let out = tmp.path().join("open");
    let (status, stderr) = run(&scenario, &observer, &recorder, &out);
    stop.store(true, Ordering::Relaxed);
    let impostor = rt.block_on(impostor).unwrap();
    println!("impostor {impostor:?}");
    assert!(status.success(), "the open run failed ({status}):\n{stderr}");
    let s = summary(&out);
    let (at_uav1, at_netem) = (count(&s, "uav1", "rx", "wrong_key"), count(&s, "netem", "rx", "forged"));
    assert!(at_uav1 > 0, "uav1 never received the forgeries: {}", s["rejected"]);
    assert!(at_netem > 0 && at_netem <= impostor.forged_rx, "netem counted {at_netem}: {}", s["rejected"]);
    let netem_log = std::fs::read_to_string(out.join("logs/netem.log")).unwrap();
    assert!(netem_log.contains("forged publication(s) heard"), "netem did not say so:\n{netem_log}");
}
