//! The live view (teleswarm-live) seen by a Foxglove WebSocket client: `run --live` in process
//! and over Zenoh, and `view --connect` on a Zenoh run. The client checks the handshake, the
//! serverInfo and the advertised channels against run.mcap's, subscribes to everything, and
//! checks that every pose it is sent is the run's trace row at the message's log time, bit for
//! bit; and that the trace hash is the run's without a view.

mod common;

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::thread::JoinHandle;
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket, stream::MaybeTlsStream};

/// The default scenario's trace hash, seed 1 (pinned in tests/end_to_end.rs too).
const DEFAULT_HASH: &str = "b4527b4dcc2ab294473e8e1618ab77ab8322538f3cb7b45990b5d4046b9520aa";

type Ws = WebSocket<MaybeTlsStream<TcpStream>>;

/// Connects to the Foxglove server at `addr` as Foxglove does (offering the subprotocol),
/// retrying while it is not up yet; checks that the server selected the subprotocol.
fn connect(addr: &str) -> Ws {
    for _ in 0..1500 {
        let mut req = format!("ws://{addr}/").into_client_request().unwrap();
        req.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.websocket.v1".parse().unwrap());
        match tungstenite::connect(req) {
            Ok((ws, resp)) => {
                assert_eq!(resp.headers()["Sec-WebSocket-Protocol"], "foxglove.websocket.v1");
                // A hang guard: a view that is sent nothing for 5 minutes ends the listening
                // (and the test fails on what was heard) instead of blocking it for ever.
                if let MaybeTlsStream::Plain(tcp) = ws.get_ref() {
                    tcp.set_read_timeout(Some(std::time::Duration::from_secs(300))).unwrap();
                }
                return ws;
            }
            Err(_) => std::thread::sleep(std::time::Duration::from_millis(20)),
        }
    }
    panic!("no live view at {addr}");
}

/// What a client heard until the server closed the connection.
#[derive(Default)]
struct Heard {
    server_info: serde_json::Value,
    /// Channel id -> (topic, schema name).
    channels: BTreeMap<u64, (String, String)>,
    /// (topic, log time, body) of every Message Data frame.
    messages: Vec<(String, u64, serde_json::Value)>,
    /// Time frames, ns.
    times: Vec<u64>,
}

/// Reads everything: subscribes to each channel as it is advertised (subscription id = channel
/// id + 1000, so that the frames' ids are checked to be the client's).
fn listen(mut ws: Ws) -> Heard {
    let mut h = Heard::default();
    loop {
        let m = match ws.read() {
            Ok(m) => m,
            Err(_) => return h,
        };
        match m {
            Message::Text(t) => {
                let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
                match v["op"].as_str().unwrap() {
                    "serverInfo" => h.server_info = v,
                    "advertise" => {
                        let mut subs = Vec::new();
                        for c in v["channels"].as_array().unwrap() {
                            assert_eq!(c["encoding"], "json", "{c}");
                            assert_eq!(c["schemaEncoding"], "jsonschema", "{c}");
                            let schema: serde_json::Value =
                                serde_json::from_str(c["schema"].as_str().unwrap()).unwrap();
                            assert_eq!(schema["title"], c["schemaName"], "{c}");
                            let id = c["id"].as_u64().unwrap();
                            let entry = (
                                c["topic"].as_str().unwrap().to_string(),
                                c["schemaName"].as_str().unwrap().to_string(),
                            );
                            assert!(h.channels.insert(id, entry).is_none(), "channel {id} advertised twice");
                            subs.push(serde_json::json!({"id": id + 1000, "channelId": id}));
                        }
                        let sub = serde_json::json!({"op": "subscribe", "subscriptions": subs});
                        ws.send(Message::text(sub.to_string())).unwrap();
                    }
                    "status" => panic!("the server says: {v}"),
                    op => panic!("unexpected op {op}: {v}"),
                }
            }
            Message::Binary(b) => match b[0] {
                1 => {
                    let sub = u32::from_le_bytes(b[1..5].try_into().unwrap()) as u64;
                    let t = u64::from_le_bytes(b[5..13].try_into().unwrap());
                    let (topic, _) = h.channels.get(&(sub - 1000)).expect("a frame of a subscription of ours").clone();
                    h.messages.push((topic, t, serde_json::from_slice(&b[13..]).unwrap()));
                }
                2 => h.times.push(u64::from_le_bytes(b[1..9].try_into().unwrap())),
                op => panic!("unknown binary opcode {op}"),
            },
            Message::Close(_) => return h,
            _ => {}
        }
    }
}

/// run.mcap's channels as (topic, schema name).
fn mcap_channels(dir: &Path) -> BTreeMap<String, String> {
    let bytes = std::fs::read(dir.join("run.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("run.mcap has a summary");
    summary
        .channels
        .values()
        .map(|c| (c.topic.clone(), c.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default()))
        .collect()
}

/// A trace's rows by their `t_s` as integer nanoseconds, each row's cells by column.
fn trace_rows(path: &Path) -> BTreeMap<u64, BTreeMap<String, f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            let (s, frac) = cells[0].split_once('.').unwrap();
            let ns = s.parse::<u64>().unwrap() * 1_000_000_000 + frac.parse::<u64>().unwrap();
            (ns, header[1..].iter().zip(&cells[1..]).map(|(k, v)| (k.to_string(), v.parse().unwrap())).collect())
        })
        .collect()
}

/// Every pose heard is the trace row at its log time, exactly; returns how many were checked.
fn poses_match_the_traces(h: &Heard, dir: &Path) -> usize {
    let mut traces = BTreeMap::new();
    let mut checked = 0;
    for (topic, t, body) in &h.messages {
        let Some(uav) = topic.strip_prefix('/').and_then(|s| s.strip_suffix("/tf")) else { continue };
        let rows =
            traces.entry(uav.to_string()).or_insert_with(|| trace_rows(&dir.join("trace").join(format!("{uav}.csv"))));
        let row = rows.get(t).unwrap_or_else(|| panic!("{topic} at {t} ns: no row of trace/{uav}.csv at that instant"));
        let tr = &body["translation"];
        let got = [tr["x"].as_f64().unwrap(), tr["y"].as_f64().unwrap(), tr["z"].as_f64().unwrap()];
        assert_eq!(got, [row["x"], row["y"], row["z"]], "{topic} at {t} ns");
        assert_eq!(body["child_frame_id"], uav);
        let stamp =
            body["timestamp"]["sec"].as_u64().unwrap() * 1_000_000_000 + body["timestamp"]["nsec"].as_u64().unwrap();
        assert_eq!(stamp, *t, "the message's own timestamp is its log time");
        checked += 1;
    }
    checked
}

/// The live channels are run.mcap's, with the same schema names, but for those the obs stream
/// cannot feed (`/events`) and, without the scenario, the obstacles.
fn channels_are_the_recordings(h: &Heard, dir: &Path, with_obstacles: bool) {
    let mut expected = mcap_channels(dir);
    expected.remove("/events");
    if !with_obstacles {
        expected.remove("/obstacles");
    }
    let live: BTreeMap<String, String> = h.channels.values().cloned().collect();
    assert_eq!(live, expected, "the live channels against run.mcap's");
}

fn summary_hash(dir: &Path) -> String {
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    s["trace_sha256"].as_str().unwrap().to_string()
}

/// Starts `cmd` with its stderr read as it comes (so that it never fills the pipe): each line
/// goes to the channel, and the thread returns them all.
fn spawn_reading_stderr(cmd: &mut Command) -> (common::Reaped, mpsc::Receiver<String>, JoinHandle<String>) {
    let mut child =
        common::Reaped(cmd.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap());
    let (tx, rx) = mpsc::channel();
    let stderr = child.0.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut all = String::new();
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line.clone());
            all.push_str(&line);
            all.push('\n');
        }
        all
    });
    (child, rx, reader)
}

/// Waits for the child; its exit status and stderr. A hang guard, far from any real outcome: a
/// view that hears nothing would wait for its run's end for ever, so after 5 minutes it is
/// killed and the test fails with what it printed.
fn finish(mut child: common::Reaped, reader: JoinHandle<String>) -> (ExitStatus, String) {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(300);
    let status = loop {
        if let Some(status) = child.0.try_wait().unwrap() {
            break status;
        }
        if std::time::Instant::now() > deadline {
            let _ = child.0.kill();
            let _ = child.0.wait();
            panic!("still running after 5 minutes; its stderr:\n{}", reader.join().unwrap());
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    (status, reader.join().unwrap())
}

/// Runs `teleswarm ARGS --live=ADDR` with a client listening; returns what it heard.
fn run_live(args: &[&str], out: &Path) -> Heard {
    let addr = format!("127.0.0.1:{}", common::free_loopback_port());
    let mut cmd = common::teleswarm();
    cmd.args(args).arg("--out").arg(out).arg(format!("--live={addr}"));
    let (run, _lines, reader) = spawn_reading_stderr(&mut cmd);
    let heard = listen(connect(&addr));
    let (status, stderr) = finish(run, reader);
    assert!(status.success(), "the run failed:\n{stderr}");
    assert!(stderr.contains(&format!("live view: ws://{addr}")), "{stderr}");
    assert!(stderr.contains("messages sent to clients"), "{stderr}");
    heard
}

/// The same scenario in process, without a view: its trace hash.
fn reference_hash(tmp: &Path, overrides: &[&str]) -> String {
    let reference = tmp.join("reference");
    let status = common::teleswarm()
        .args([&["run", "--transport", "inproc", "--no-views"][..], overrides].concat())
        .arg("--out")
        .arg(&reference)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    summary_hash(&reference)
}

#[test]
fn run_live_in_process_serves_the_recordings_channels_and_the_traces_poses() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    // The default run: its pinned hash says that a run with a client attached is unchanged.
    let h = run_live(&["run", "--transport", "inproc"], &dir);
    assert_eq!(summary_hash(&dir), DEFAULT_HASH, "--live changed the run");
    assert_eq!(h.server_info["name"], "teleswarm");
    assert!(h.server_info["capabilities"].as_array().unwrap().contains(&"time".into()));
    channels_are_the_recordings(&h, &dir, true);
    let checked = poses_match_the_traces(&h, &dir);
    println!("{checked} poses checked, {} messages, {} time frames", h.messages.len(), h.times.len());
    assert!(checked > 100, "only {checked} poses heard");
    assert!(h.times.windows(2).all(|w| w[0] < w[1]), "the clock only goes forward");
    // The obstacles reach a client that subscribed after they were published.
    let obstacles = |(topic, t, body): &(String, u64, serde_json::Value)| {
        topic == "/obstacles" && *t == 0 && body["entities"].as_array().is_some_and(|e| !e.is_empty())
    };
    assert!(h.messages.iter().any(obstacles), "no obstacles heard");
}

#[test]
fn run_live_over_zenoh_serves_the_traces_poses() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let short = ["--set", "duration_s=20", "--set", "metrics.final_hover_s=2"];
    let h = run_live(&[&["run", "--transport", "zenoh"][..], &short].concat(), &dir);
    channels_are_the_recordings(&h, &dir, true);
    let checked = poses_match_the_traces(&h, &dir);
    println!("{checked} poses checked, {} messages", h.messages.len());
    assert!(checked > 100, "only {checked} poses heard");
    // The same traces as in process without a view.
    assert_eq!(summary_hash(&dir), reference_hash(tmp.path(), &short), "--live changed the run");
}

#[test]
fn view_connect_serves_a_zenoh_run_from_its_obs_stream() {
    let tmp = tempfile::tempdir().unwrap();
    view_a_zenoh_run(tmp.path(), None);
}

/// In an `mtls` run the view authenticates as `observer` from the run's scenario file and serves
/// the run as in an open one. (That a session without a certificate is refused is
/// tests/security.rs's.)
#[test]
#[ignore = "a view joining an mtls run makes netem lose a peer's liveliness token and the run stop, in 6 of 8 runs on 2026-12-24 (docs/viewing.md, known problem); run it with --ignored"]
fn view_connect_authenticates_as_observer_in_an_mtls_run() {
    let tmp = tempfile::tempdir().unwrap();
    let creds = tmp.path().join("credentials");
    let plan = common::teleswarm().args(["plan", "--hosts", "1", "--secure"]).arg(&creds).output().unwrap();
    assert!(plan.status.success(), "plan --secure failed: {}", String::from_utf8_lossy(&plan.stderr));
    let scenario = tmp.path().join("secure.toml");
    let security = format!("\n[security]\nmode = \"mtls\"\ncredentials = {:?}\n", creds.display().to_string());
    std::fs::write(&scenario, format!("{}{security}", teleswarm_config::DEFAULT_SCENARIO_TOML)).unwrap();
    view_a_zenoh_run(tmp.path(), Some(&scenario));
}

/// Runs the default scenario (30 s) over Zenoh, `scenario` if given, with a `view --connect` of
/// it (given the same scenario) and a client of the view; checks what the client heard against
/// the traces and the hash against the in-process run.
fn view_a_zenoh_run(tmp: &Path, scenario: Option<&Path>) {
    let dir = tmp.join("run");
    let short = ["--set", "duration_s=30", "--set", "metrics.final_hover_s=2"];
    let with_scenario = |cmd: &mut Command| {
        if let Some(file) = scenario {
            cmd.arg("--scenario").arg(file);
        }
    };
    let mut cmd = common::teleswarm();
    cmd.arg("run");
    cmd.args(scenario);
    cmd.args(short).arg("--out").arg(&dir);
    let (run, lines, run_reader) = spawn_reading_stderr(&mut cmd);
    // netem's endpoint, as the run prints it.
    let netem = loop {
        let line = lines.recv().expect("the run prints netem's endpoint");
        if let Some(rest) = line.split("netem listens on ").nth(1) {
            break rest.split([',', ' ']).next().unwrap().to_string();
        }
    };
    let addr = format!("127.0.0.1:{}", common::free_loopback_port());
    let mut cmd = common::teleswarm();
    cmd.args(["view", "--connect", &netem, "--listen", &addr]);
    with_scenario(&mut cmd);
    let (view, _, view_reader) = spawn_reading_stderr(&mut cmd);
    let h = listen(connect(&addr));
    let (status, run_stderr) = finish(run, run_reader);
    assert!(status.success(), "the run failed:\n{run_stderr}");
    let (view_status, view_stderr) = finish(view, view_reader);
    assert!(view_status.success(), "the view failed:\n{view_stderr}");
    let endpoints: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("endpoints.json")).unwrap()).unwrap();
    let name = endpoints["run"].as_str().unwrap();
    assert!(view_stderr.contains(&format!("view: showing run `{name}`")), "{view_stderr}");
    assert!(view_stderr.contains(&format!("view: run `{name}` ended")), "the view ends with the run: {view_stderr}");
    channels_are_the_recordings(&h, &dir, scenario.is_some());
    let checked = poses_match_the_traces(&h, &dir);
    println!("{checked} poses checked, {} messages", h.messages.len());
    assert!(checked > 100, "only {checked} poses heard");
    assert_eq!(summary_hash(&dir), reference_hash(tmp, &short), "the view changed the run");
}

/// A view whose run dies never hears `clock/end`: it ends when netem's liveliness token goes,
/// and says the run ended, instead of waiting for ever.
#[test]
fn view_connect_ends_when_its_run_dies() {
    let tmp = tempfile::tempdir().unwrap();
    let mut cmd = common::teleswarm();
    cmd.args(["run", "--no-views", "--set", "duration_s=3000", "--out"]).arg(tmp.path().join("run"));
    let (mut run, lines, _run_reader) = spawn_reading_stderr(&mut cmd);
    let netem = loop {
        let line = lines.recv().expect("the run prints netem's endpoint");
        if let Some(rest) = line.split("netem listens on ").nth(1) {
            break rest.split([',', ' ']).next().unwrap().to_string();
        }
    };
    let addr = format!("127.0.0.1:{}", common::free_loopback_port());
    let (view, view_lines, view_reader) =
        spawn_reading_stderr(common::teleswarm().args(["view", "--connect", &netem, "--listen", &addr]));
    let run_name = loop {
        let line = view_lines.recv().expect("the view shows the run before it ends");
        if let Some(rest) = line.strip_prefix("view: showing run `") {
            break rest.split('`').next().unwrap().to_string();
        }
    };
    // SIGKILL of the supervisor: every peer dies with it (PR_SET_PDEATHSIG), and no `clock/end`.
    run.0.kill().unwrap();
    run.0.wait().unwrap();
    let (status, stderr) = finish(view, view_reader);
    assert!(status.success(), "the view failed:\n{stderr}");
    assert!(stderr.contains(&format!("view: run `{run_name}` ended")), "{stderr}");
}
