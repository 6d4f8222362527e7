//! The optional `[network.endpoints.<peer>]` tables: strict, validated, and what each peer gets.

use std::path::Path;
use teleswarm_config::{DEFAULT_SCENARIO_TOML, load_str};

fn with(section: &str) -> Result<teleswarm_config::Scenario, String> {
    load_str(&format!("{DEFAULT_SCENARIO_TOML}\n{section}"), "hosts.toml", Path::new(".")).map_err(|e| e.to_string())
}

const THREE_HOSTS: &str = r#"
[network.endpoints.netem]
listen = ["tcp/10.0.0.1:7447"]
[network.endpoints.operator]
connect = ["tcp/10.0.0.1:7447"]
[network.endpoints.uav2]
listen = ["tcp/10.0.0.3:7448"]
"#;

#[test]
fn peers_take_their_endpoints_or_netems() {
    let s = with(THREE_HOSTS).unwrap();
    assert_eq!(s.peer_endpoints("netem").listen, ["tcp/10.0.0.1:7447"]);
    assert!(s.peer_endpoints("netem").connect.is_empty());
    assert_eq!(s.peer_endpoints("operator").connect, ["tcp/10.0.0.1:7447"]);
    // Not named, or no connect: netem's listen endpoints.
    assert_eq!(s.peer_endpoints("uav4").connect, ["tcp/10.0.0.1:7447"]);
    let uav2 = s.peer_endpoints("uav2");
    assert_eq!(
        (uav2.listen.as_slice(), uav2.connect.as_slice()),
        (&["tcp/10.0.0.3:7448".to_string()][..], &["tcp/10.0.0.1:7447".to_string()][..])
    );
    // The resolved scenario keeps them.
    let again = load_str(&s.to_toml(), "resolved.toml", Path::new(".")).unwrap();
    assert_eq!(again, s);
}

#[test]
fn netem_on_every_address_is_reached_on_loopback_from_its_own_host() {
    let s = with("[network.endpoints.netem]\nlisten = [\"tcp/0.0.0.0:7447\"]\n").unwrap();
    assert_eq!(s.peer_endpoints("uav1").connect, ["tcp/127.0.0.1:7447"]);
}

#[test]
fn without_the_section_nothing_is_written_and_no_peer_has_endpoints() {
    let s = with("").unwrap();
    assert!(!s.to_toml().contains("endpoints"));
    assert!(s.peer_endpoints("uav1").connect.is_empty() && s.peer_endpoints("netem").listen.is_empty());
}

#[test]
fn bad_sections_name_the_key() {
    let cases = [
        ("[network.endpoints.uav9]\nconnect = [\"tcp/10.0.0.1:7447\"]\n", "network.endpoints.uav9", "not a peer"),
        (
            "[network.endpoints.netem]\nlisten = [\"10.0.0.1:7447\"]\n",
            "network.endpoints.netem.listen[0]",
            "not a Zenoh endpoint",
        ),
        (
            "[network.endpoints.netem]\nlisten = [\"udp/10.0.0.1:7447\"]\n",
            "network.endpoints.netem.listen[0]",
            "only tcp",
        ),
        ("[network.endpoints.netem]\nlisten = [\"tcp/10.0.0.1\"]\n", "network.endpoints.netem.listen[0]", "port"),
        (
            "[network.endpoints.operator]\nconnect = [\"tcp/10.0.0.1:7447\"]\n",
            "network.endpoints.netem.listen",
            "at least one",
        ),
        (
            "[network.endpoints.netem]\nlisten = [\"tcp/10.0.0.1:7447\"]\nport = 3\n",
            "network.endpoints.netem",
            "unknown field",
        ),
        (
            "[network.endpoints.netem]\nlisten = [\"tcp/10.0.0.1:7447\"]\n[network.endpoints.uav1]\nlisten = [\"tcp/10.0.0.1:7447\"]\n",
            "network.endpoints.uav1.listen",
            "also where `netem` listens",
        ),
    ];
    for (section, key, what) in cases {
        let e = with(section).expect_err(section);
        assert!(e.starts_with("hosts.toml: ") && e.contains(key) && e.contains(what), "{section}: {e}");
    }
}
