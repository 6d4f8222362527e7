//! `teleswarm plan --launcher shell|ssh|slurm`: each script parses (`bash -n`), and, run with stub
//! `teleswarm`, `ssh`, `scp`, `srun` and `scontrol` first on PATH (scripts that log their argv),
//! starts every peer of the printed plan exactly once, on its host: the shell script on each host
//! its own, the ssh script over ssh with each host's files copied (never ca.key), the slurm script
//! on the node `host_of` gives, every peer connecting to the first node. Bad input writes nothing.

mod common;

use std::collections::BTreeMap;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};
use teleswarm_proto::PeerId;

/// `teleswarm plan ARGS` run in `dir`.
fn plan_in(dir: &Path, args: &[&str]) -> Output {
    common::teleswarm().current_dir(dir).arg("plan").args(args).output().unwrap()
}

fn ok(out: &Output) -> String {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout.clone()).unwrap()
}

/// The peer commands of the printed plan (no `--launcher`), host by host, as argv.
fn planned(dir: &Path, args: &[&str]) -> Vec<Vec<Vec<String>>> {
    let text = ok(&plan_in(dir, args));
    text.split("\n## host ")
        .skip(1)
        .map(|section| {
            section
                .lines()
                .filter(|l| l.starts_with("teleswarm "))
                .map(|l| {
                    let l = l.strip_suffix(" &").unwrap_or(l);
                    assert!(!l.contains('\''), "a quoted word; split by hand below: {l}");
                    l.split(' ').map(String::from).collect()
                })
                .collect()
        })
        .collect()
}

/// A stub program in `dir`: bash, `body` after a line that appends its argv to $LOG, one call a
/// line, the words separated by \x1f. Each line is one write: the steps a script starts in the
/// background log at once, and two writes of one call could interleave with another's.
fn stub(dir: &Path, name: &str, body: &str) {
    let path = dir.join(name);
    let text =
        format!("#!/bin/bash\nline=$(printf '%s\\037' {name} \"$@\")\nprintf '%s\\n' \"$line\" >> \"$LOG\"\n{body}\n");
    std::fs::write(&path, text).unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
}

/// The calls logged to `log`: argv, program first.
fn calls(log: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    text.lines().map(|l| l.split('\x1f').filter(|w| !w.is_empty()).map(String::from).collect()).collect()
}

fn path_with(stubs: &Path) -> String {
    format!("{}:{}", stubs.display(), std::env::var("PATH").unwrap())
}

fn bash_n(script: &Path) {
    let out = Command::new("bash").arg("-n").arg(script).output().unwrap();
    assert!(out.status.success(), "bash -n {}: {}", script.display(), String::from_utf8_lossy(&out.stderr));
}

fn is_executable(path: &Path) -> bool {
    std::fs::metadata(path).unwrap().permissions().mode() & 0o100 != 0
}

/// The peer a `teleswarm ROLE ...` argv starts.
fn peer_of(cmd: &[String]) -> PeerId {
    match cmd[1].as_str() {
        "netem" => PeerId::Netem,
        "operator" => PeerId::Operator,
        "agent" => {
            let i = cmd.iter().position(|w| w == "--id").unwrap();
            PeerId::Uav(cmd[i + 1].parse().unwrap())
        }
        other => panic!("not a peer command: {other} in {cmd:?}"),
    }
}

fn sorted(mut v: Vec<Vec<String>>) -> Vec<Vec<String>> {
    v.sort();
    v
}

#[test]
fn the_shell_script_starts_on_each_host_exactly_its_own_peers() {
    let tmp = tempfile::tempdir().unwrap();
    let (script, scenario) = (tmp.path().join("launch.sh"), tmp.path().join("scenario.toml"));
    let base = ["--hosts", "3"];
    let expected = planned(tmp.path(), &base);
    let mut args = base.to_vec();
    args.extend(["--launcher", "shell", "--out", "launch.sh", "--write-scenario", "scenario.toml"]);
    let out = plan_in(tmp.path(), &args);
    assert!(ok(&out).is_empty(), "with --out, the script goes to the file only");
    assert!(String::from_utf8_lossy(&out.stderr).contains("launch.sh 1"), "and how to run it is said");
    bash_n(&script);
    assert!(is_executable(&script));
    let stubs = tmp.path().join("stubs");
    std::fs::create_dir(&stubs).unwrap();
    // A peer whose argv holds $FAIL fails with 3.
    stub(&stubs, "teleswarm", "[[ -n \"${FAIL:-}\" && \" $* \" == *\" $FAIL \"* ]] && exit 3\nexit 0");
    let run = |host: &str, dir: &Path, fail: &str| {
        let log = dir.join("calls.log");
        let _ = std::fs::remove_file(&log);
        let out = Command::new("bash")
            .arg(&script)
            .args((!host.is_empty()).then_some(host))
            .current_dir(dir)
            .env("PATH", path_with(&stubs))
            .env("LOG", &log)
            .env("FAIL", fail)
            .output()
            .unwrap();
        (out, calls(&log))
    };
    for (i, own) in expected.iter().enumerate() {
        let dir = tmp.path().join(format!("host{}", i + 1));
        std::fs::create_dir(&dir).unwrap();
        std::fs::copy(&scenario, dir.join("scenario.toml")).unwrap();
        let (out, started) = run(&(i + 1).to_string(), &dir, "");
        assert!(out.status.success(), "host {}: {}", i + 1, String::from_utf8_lossy(&out.stderr));
        assert_eq!(sorted(started), sorted(own.clone()), "host {}", i + 1);
    }
    // A failed peer is the script's status; the others still ran.
    let (out, started) = run("2", &tmp.path().join("host2"), "1");
    assert_eq!(out.status.code(), Some(3), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(started.len(), 2);
    // No host number, a host not in the plan, no scenario.toml: a clear refusal and nothing started.
    for (host, dir, code, says) in [
        ("", tmp.path().join("host1"), 2, "usage"),
        ("4", tmp.path().join("host1"), 2, "no host 4"),
        ("1", stubs.clone(), 1, "no scenario.toml"),
    ] {
        let (out, started) = run(host, &dir, "");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{host:?}: {err}");
        assert!(err.contains(says), "{host:?}: {err}");
        assert!(started.is_empty(), "{host:?}: {started:?}");
    }
}

#[test]
fn the_shell_script_with_the_real_binary_on_one_host_flies_the_in_process_trace() {
    // The peers it starts find each other through netem's endpoint alone, on loopback.
    let tmp = tempfile::tempdir().unwrap();
    let bin = tmp.path().join("bin");
    std::fs::create_dir(&bin).unwrap();
    std::os::unix::fs::symlink(env!("CARGO_BIN_EXE_teleswarm"), bin.join("teleswarm")).unwrap();
    let port = common::free_loopback_port_run(2).to_string();
    let short = ["--set", "duration_s=20", "--set", "metrics.final_hover_s=5"];
    let mut args = vec!["--hosts", "1", "--address", "127.0.0.1", "--port", &port, "--timeout-s", "60"];
    args.extend(short);
    args.extend(["--launcher", "shell", "--out", "launch.sh", "--write-scenario", "scenario.toml"]);
    ok(&plan_in(tmp.path(), &args));
    let launch = Command::new("bash")
        .args(["launch.sh", "1"])
        .current_dir(tmp.path())
        .env("PATH", path_with(&bin))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Netem waits for the recorder: the plan's third step, as it prints it.
    let recorder = format!("tcp/127.0.0.1:{}", port.parse::<u16>().unwrap() + 1);
    let record = common::teleswarm()
        .args(["record", "scenario.toml", "--connect", &format!("tcp/127.0.0.1:{port}"), "--listen", &recorder])
        .args(["--timeout-s", "60", "--no-views", "--out", "recorded"])
        .current_dir(tmp.path())
        .output()
        .unwrap();
    let out = launch.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(record.status.success(), "{}", String::from_utf8_lossy(&record.stderr));
    let inproc = tmp.path().join("inproc");
    let run = common::teleswarm().args(["run", "--transport", "inproc", "--out"]).arg(&inproc).args(short).output();
    assert!(run.unwrap().status.success());
    let want = common::summary_json::summary(&inproc)["trace_sha256"].as_str().unwrap().to_string();
    assert_eq!(teleswarm::run_dir::trace_sha256(&tmp.path().join("trace")).unwrap(), want);
    assert_eq!(
        common::summary_json::summary(&tmp.path().join("recorded"))["trace_sha256"].as_str(),
        Some(want.as_str())
    );
    assert!(tmp.path().join("netem.json").is_file());
}

#[test]
fn the_shell_script_goes_to_stdout_without_out() {
    let tmp = tempfile::tempdir().unwrap();
    let text = ok(&plan_in(tmp.path(), &["--hosts", "2", "--launcher", "shell"]));
    assert!(text.starts_with("#!/bin/bash\n") && text.contains("\nset -euo pipefail\n"), "{text}");
    let file = tmp.path().join("printed.sh");
    std::fs::write(&file, &text).unwrap();
    bash_n(&file);
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 1, "nothing else was written");
}

#[test]
fn the_ssh_script_copies_each_hosts_files_and_starts_its_peers_there() {
    let tmp = tempfile::tempdir().unwrap();
    let addresses = ["192.0.2.1", "192.0.2.2", "192.0.2.3"];
    let mut base = vec!["--hosts", "3"];
    base.extend(addresses.iter().flat_map(|a| ["--address", a]));
    let expected = planned(tmp.path(), &base);
    let mut args = base.clone();
    args.extend(["--secure", "creds", "--write-scenario", "scenario.toml", "--launcher", "ssh", "--out", "launch.sh"]);
    ok(&plan_in(tmp.path(), &args));
    let script = tmp.path().join("launch.sh");
    bash_n(&script);
    assert!(is_executable(&script));

    // ssh HOST CMD runs CMD with sh in $ROOT/HOST (that host's home); scp copies into it.
    let stubs = tmp.path().join("stubs");
    let root = tmp.path().join("hosts");
    std::fs::create_dir_all(&stubs).unwrap();
    stub(&stubs, "ssh", "host=\"$1\"; shift; mkdir -p \"$ROOT/$host\" && cd \"$ROOT/$host\" && exec sh -c \"$*\"");
    stub(
        &stubs,
        "scp",
        "dest=\"${!#}\"; host=\"${dest%%:*}\"; path=\"${dest#*:}\"\n\
         for src in \"${@:1:$#-1}\"; do cp \"$src\" \"$ROOT/$host/$path\" || exit 1; done",
    );
    let (log, peer_log) = (tmp.path().join("calls.log"), tmp.path().join("peers.log"));
    stub(
        &stubs,
        "teleswarm",
        "line=$(printf '%s\\037' \"$PWD\" teleswarm \"$@\")\nprintf '%s\\n' \"$line\" >> \"$PEER_LOG\"",
    );
    let out = Command::new("bash")
        .arg(&script)
        .current_dir(tmp.path())
        .env("PATH", path_with(&stubs))
        .env("ROOT", &root)
        .env("LOG", &log)
        .env("PEER_LOG", &peer_log)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // The peers were started in the background: wait for all of them to have logged.
    let deadline = Instant::now() + Duration::from_secs(20);
    while calls(&peer_log).len() < 7 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    let all = calls(&log);
    assert!(all.iter().flatten().all(|w| !w.contains("ca.key")), "ca.key was named: {all:?}");

    // Every file copied, every peer started, by host; the stub teleswarm runs in the host's home.
    let mut started: BTreeMap<String, Vec<Vec<String>>> = BTreeMap::new();
    let mut copied: BTreeMap<String, Vec<String>> = BTreeMap::new();
    let mut ssh_phases = Vec::new();
    for c in &all {
        match c[0].as_str() {
            "ssh" => ssh_phases.push((c[1].clone(), c[2].contains("nohup"))),
            "scp" => {
                let (host, path) = c.last().unwrap().split_once(':').unwrap();
                for src in &c[1..c.len() - 1] {
                    let name = Path::new(src).file_name().unwrap().to_string_lossy();
                    let to = if path.ends_with('/') { format!("{path}{name}") } else { path.to_string() };
                    copied.entry(host.to_string()).or_default().push(to);
                }
            }
            "teleswarm" => {}
            other => panic!("unexpected call {other}"),
        }
    }
    for c in calls(&peer_log) {
        // Run in $ROOT/HOST/teleswarm-paper, with its pid beside its log there.
        let cwd = Path::new(&c[0]);
        assert_eq!(cwd.file_name().unwrap(), "teleswarm-paper");
        assert!(cwd.join("logs").join(format!("{}.pid", peer_of(&c[1..]))).is_file(), "{c:?}");
        let host = cwd.parent().unwrap().file_name().unwrap().to_string_lossy().into_owned();
        started.entry(host).or_default().push(c[1..].to_vec());
    }
    // First every host is prepared and checked, then every host's peers are started: 2 ssh each.
    let hosts: Vec<String> = addresses.iter().map(|a| a.to_string()).collect();
    let phases: Vec<(String, bool)> =
        hosts.iter().map(|h| (h.clone(), false)).chain(hosts.iter().map(|h| (h.clone(), true))).collect();
    assert_eq!(ssh_phases, phases);
    let secured = |peers: &[&str]| {
        let mut files = vec!["teleswarm-paper/scenario.toml".to_string(), "teleswarm-paper/credentials/ca.pem".into()];
        for p in peers {
            files.extend([
                format!("teleswarm-paper/credentials/{p}.pem"),
                format!("teleswarm-paper/credentials/{p}.key"),
            ]);
        }
        files
    };
    let expected_copies = BTreeMap::from([
        (hosts[0].clone(), secured(&["netem"])),
        (hosts[1].clone(), secured(&["operator", "uav1"])),
        (hosts[2].clone(), secured(&["uav2", "uav3", "uav4", "uav5"])),
    ]);
    assert_eq!(copied, expected_copies);
    for (i, own) in expected.iter().enumerate() {
        let got = started.get(&hosts[i]).cloned().unwrap_or_default();
        assert_eq!(sorted(got), sorted(own.clone()), "host {}", hosts[i]);
        // Each host got the plan's scenario and its own credentials, byte for byte.
        let remote = root.join(&hosts[i]).join("teleswarm-paper");
        assert_eq!(
            std::fs::read(remote.join("scenario.toml")).unwrap(),
            std::fs::read(tmp.path().join("scenario.toml")).unwrap()
        );
        for f in std::fs::read_dir(remote.join("credentials")).unwrap() {
            let f = f.unwrap();
            assert_eq!(
                std::fs::read(f.path()).unwrap(),
                std::fs::read(tmp.path().join("creds").join(f.file_name())).unwrap()
            );
        }
        assert!(remote.join("logs").is_dir());
    }
}

#[test]
fn the_slurm_script_places_netem_first_then_operator_and_leader_then_followers_as_host_of_deals() {
    let tmp = tempfile::tempdir().unwrap();
    let expected = planned(tmp.path(), &["--hosts", "4"]);
    ok(&plan_in(
        tmp.path(),
        &["--hosts", "4", "--write-scenario", "scenario.toml", "--launcher", "slurm", "--out", "job.sh"],
    ));
    let script = tmp.path().join("job.sh");
    bash_n(&script);
    assert!(is_executable(&script));
    let head = std::fs::read_to_string(&script).unwrap();
    assert!(
        head.starts_with("#!/bin/bash\n#SBATCH --job-name=teleswarm-paper\n#SBATCH --nodes=4\n#SBATCH --ntasks=8\n")
    );

    let stubs = tmp.path().join("stubs");
    std::fs::create_dir(&stubs).unwrap();
    stub(&stubs, "scontrol", "[ \"$1 $2\" = 'show hostnames' ] || exit 1\nprintf '%s\\n' $FAKE_NODES");
    stub(&stubs, "srun", "exit 0");
    let run = |nodes: &str, netem_address: Option<&str>| {
        let log = tmp.path().join("calls.log");
        let _ = std::fs::remove_file(&log);
        let mut cmd = Command::new("bash");
        cmd.arg(&script)
            .current_dir(tmp.path())
            .env("PATH", path_with(&stubs))
            .env("LOG", &log)
            .env("SLURM_JOB_NODELIST", "node[01-04]")
            .env("FAKE_NODES", nodes)
            .env_remove("TELESWARM_NETEM_ADDRESS");
        if let Some(a) = netem_address {
            cmd.env("TELESWARM_NETEM_ADDRESS", a);
        }
        (cmd.output().unwrap(), calls(&log))
    };
    let s = teleswarm_config::default_scenario();
    for (address, connect) in [(None, "tcp/node01:7447"), (Some("10.9.9.9"), "tcp/10.9.9.9:7447")] {
        let (out, log) = run("node01 node02 node03 node04", address);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        assert_eq!(log[0], ["scontrol", "show", "hostnames", "node[01-04]"]);
        let mut by_node: BTreeMap<String, Vec<Vec<String>>> = BTreeMap::new();
        let recorder = connect.replace(":7447", ":7448");
        let mut recorders = 0;
        for c in &log[1..] {
            assert_eq!(c[0], "srun", "{c:?}");
            let program = c.iter().position(|w| !w.starts_with("--") && w != "srun").unwrap();
            let (options, cmd) = (&c[1..program], c[program..].to_vec());
            let node = options.iter().find_map(|o| o.strip_prefix("--nodelist=")).unwrap();
            // The recorder: on the first node, to netem, listening where every peer connects.
            if cmd[1] == "record" {
                assert_eq!(node, "node01");
                let at = |flag: &str| cmd.iter().position(|w| w == flag).map(|i| cmd[i + 1].as_str());
                assert_eq!((at("--connect"), at("--listen")), (Some(connect), Some("tcp/0.0.0.0:7448")), "{cmd:?}");
                recorders += 1;
                continue;
            }
            assert!(options.contains(&"--nodes=1".to_string()) && options.contains(&"--ntasks=1".to_string()));
            let peer = peer_of(&cmd);
            assert!(options.contains(&format!("--output=logs/{peer}.log")), "{options:?}");
            // The node is the plan's host for this peer: node i = host i.
            assert_eq!(node, format!("node{:02}", teleswarm::plan::host_of(&s, 4, peer)), "{peer}");
            let endpoint = |flag: &str| cmd.iter().position(|w| w == flag).map(|i| cmd[i + 1].as_str());
            if peer == PeerId::Netem {
                assert_eq!(endpoint("--listen"), Some("tcp/0.0.0.0:7447"));
            } else {
                assert_eq!(endpoint("--connect"), Some(connect), "{peer}");
            }
            assert!(cmd.windows(2).any(|w| w[0] == "--connect" && w[1] == recorder), "{peer} to the recorder");
            assert!(cmd.iter().all(|w| !w.contains("10.0.0.")), "a placeholder address is left: {cmd:?}");
            by_node.entry(node.to_string()).or_default().push(cmd);
        }
        // Otherwise exactly the plan's commands, host i's on node i.
        for (i, own) in expected.iter().enumerate() {
            let want: Vec<Vec<String>> = own
                .iter()
                .map(|cmd| {
                    cmd.iter()
                        .enumerate()
                        .map(|(j, w)| match (w.as_str(), cmd[j.saturating_sub(1)].as_str()) {
                            ("tcp/10.0.0.1:7447", "--listen") => "tcp/0.0.0.0:7447".to_string(),
                            ("tcp/10.0.0.1:7447", _) => connect.to_string(),
                            ("tcp/10.0.0.1:7448", _) => recorder.clone(),
                            _ => w.clone(),
                        })
                        .collect()
                })
                .collect();
            let node = format!("node{:02}", i + 1);
            assert_eq!(sorted(by_node.get(&node).cloned().unwrap_or_default()), sorted(want), "{node}");
        }
        assert_eq!(recorders, 1, "one recorder step");
    }
    // An allocation smaller than the plan: refused before any step starts.
    let (out, log) = run("node01 node02", None);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("the plan is for 4 nodes; the allocation has 2"), "{err}");
    assert!(log.iter().all(|c| c[0] != "srun"), "{log:?}");
}

#[test]
fn bad_launcher_input_is_one_clear_error_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    std::fs::write(dir.join("taken.sh"), "keep").unwrap();
    let cases: [(&[&str], &str); 7] = [
        (&["--hosts", "3", "--launcher", "pbs", "--out", "new.sh"], "invalid value 'pbs' for '--launcher"),
        (&["--hosts", "3", "--launcher", "shell", "--out", "taken.sh", "--secure", "creds"], "taken.sh` exists"),
        (
            &["--hosts", "3", "--launcher", "ssh", "--out", "new.sh", "--secure", "creds"],
            "give every host's address with --address",
        ),
        (&["--hosts", "3", "--out", "new.sh"], "--launcher"),
        (
            &[
                "--hosts",
                "2",
                "--address",
                "10.1.1.1",
                "--address",
                "10.1.1.2",
                "--launcher",
                "slurm",
                "--out",
                "new.sh",
            ],
            "--address has no meaning",
        ),
        (
            &["--hosts", "3", "--launcher", "shell", "--remote-dir", "x", "--out", "new.sh"],
            "--remote-dir is for --launcher ssh only",
        ),
        (
            &["--hosts", "3", "--launcher", "shell", "--out", "no/such/dir/new.sh", "--secure", "creds"],
            "is not a directory",
        ),
    ];
    for (args, says) in cases {
        let out = plan_in(dir, args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?}: {}", String::from_utf8_lossy(&out.stdout));
        let mut names: Vec<PathBuf> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
        names.sort();
        assert_eq!(names, [dir.join("taken.sh")], "{args:?} wrote something");
        assert_eq!(std::fs::read_to_string(dir.join("taken.sh")).unwrap(), "keep");
    }
}
