//! `teleswarm plan --hosts N`: one section per host, every peer started exactly once, on its host,
//! with commands that connect to netem's endpoint and hand their files over to `record`, which the
//! plan says how to start; `--write-scenario` writes a loadable scenario.

mod common;

fn plan(args: &[&str]) -> (String, std::process::ExitStatus) {
    let out = common::teleswarm().arg("plan").args(args).output().unwrap();
    (String::from_utf8(out.stdout).unwrap(), out.status)
}

#[test]
fn the_plan_has_one_section_per_host_and_every_peer_once() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("scenario.toml");
    let (text, status) = plan(&[
        "--hosts",
        "3",
        "--address",
        "192.168.1.10",
        "--address",
        "192.168.1.11",
        "--address",
        "192.168.1.12",
        "--write-scenario",
        file.to_str().unwrap(),
    ]);
    assert!(status.success(), "{text}");
    let sections: Vec<&str> = text.split("\n## host ").skip(1).collect();
    assert_eq!(sections.len(), 3, "{text}");
    assert!(sections[0].starts_with("1 (192.168.1.10): netem\n"), "{}", sections[0]);
    assert!(sections[1].starts_with("2 (192.168.1.11): operator, uav1\n"), "{}", sections[1]);
    assert!(sections[2].starts_with("3 (192.168.1.12): uav2, uav3, uav4, uav5\n"), "{}", sections[2]);
    let commands: Vec<&str> = text.lines().filter(|l| l.starts_with("teleswarm ")).collect();
    assert_eq!(commands.len(), 7, "{text}");
    assert!(commands[0].starts_with("teleswarm netem ") && commands[0].contains("--listen tcp/192.168.1.10:7447"));
    for (i, peer) in
        ["operator", "agent --id 1", "agent --id 2", "agent --id 3", "agent --id 4", "agent --id 5"].iter().enumerate()
    {
        let c = commands[i + 1];
        assert!(c.starts_with(&format!("teleswarm {peer} ")), "{c}");
        assert!(c.contains("--connect tcp/192.168.1.10:7447") && c.contains("--scenario scenario.toml"), "{c}");
        assert!(c.contains("--run paper") && c.contains("--trace-dir trace") && c.ends_with(" &"), "{c}");
    }
    assert!(text.contains("--write-scenario scenario.toml"), "step 0 says how to write the scenario");
    for (i, c) in commands.iter().enumerate() {
        assert!(
            c.contains(" --connect tcp/192.168.1.10:7448 --hand-over --host-label host"),
            "hands over to record: {c}"
        );
        assert_eq!(c.contains("--await-recorder"), i == 0, "netem alone waits for the recorder: {c}");
    }
    assert!(
        text.contains("#   teleswarm record scenario.toml --connect tcp/192.168.1.10:7447 --listen tcp/192.168.1.10:7448 --run paper --timeout-s 600"),
        "and how to record the run: {text}"
    );
    let s = teleswarm_config::load_file(&file).unwrap();
    assert_eq!(s.peer_endpoints("uav4").connect, ["tcp/192.168.1.10:7447"]);
}

#[test]
fn a_wrong_number_of_addresses_is_refused() {
    // Too few (an index past the end, were it not checked) and too many: a usage error (2), one
    // line that says what is wanted, and no plan.
    for (given, addresses) in [(1, vec!["10.1.1.1"]), (4, vec!["10.1.1.1", "10.1.1.2", "10.1.1.3", "10.1.1.4"])] {
        let mut args = vec!["plan", "--hosts", "3"];
        args.extend(addresses.iter().flat_map(|a| ["--address", a]));
        let out = common::teleswarm().args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err, format!("error: --address: give one per host, 3 in all (got {given})\n"), "{args:?}");
        assert!(out.stdout.is_empty(), "{args:?}: {}", String::from_utf8_lossy(&out.stdout));
    }
}

#[test]
fn plan_secure_writes_every_participants_credentials_once_and_never_overwrites() {
    let tmp = tempfile::tempdir().unwrap();
    let (dir, file) = (tmp.path().join("creds"), tmp.path().join("scenario.toml"));
    let args = ["--hosts", "3", "--secure", dir.to_str().unwrap(), "--write-scenario", file.to_str().unwrap()];
    let (text, status) = plan(&args);
    assert!(status.success(), "{text}");
    let mut names: Vec<String> =
        std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    let mut expected = vec!["ca.key".to_string(), "ca.pem".to_string()];
    for p in ["input", "netem", "observer", "operator", "recorder", "uav1", "uav2", "uav3", "uav4", "uav5"] {
        expected.extend([format!("{p}.key"), format!("{p}.pem")]);
    }
    expected.sort();
    assert_eq!(names, expected);
    // Each host's section names the files it needs: the CA and its own peers' pairs.
    let sections: Vec<&str> = text.split("\n## host ").skip(1).collect();
    assert!(sections[1].contains("#   ca.pem operator.pem operator.key uav1.pem uav1.key\n"), "{}", sections[1]);
    // The scenario written is mtls, with each host's credentials beside it.
    let written = std::fs::read_to_string(&file).unwrap();
    assert!(written.contains("[security]\nmode = \"mtls\"\ncredentials = \"credentials\""), "{written}");
    // A second plan into the same directory changes nothing there and says why.
    let before = std::fs::read(dir.join("uav1.key")).unwrap();
    let out = common::teleswarm().arg("plan").args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("exists") && err.contains("never overwritten"), "{err}");
    assert_eq!(std::fs::read(dir.join("uav1.key")).unwrap(), before, "a key was overwritten");
}
