//! The run's Zenoh access control, the one place that says who may publish what (docs/wire.md,
//! "Who may publish what"). Every session of an `mtls` run enforces it on what it receives from
//! each other session, which is named by the common name of its certificate.
//!
//! Zenoh applies a rule to the remote session in both flows: on ingress it is the sender, on
//! egress the receiver. So the grants are ingress rules (a session takes from `uav3` only what
//! `uav3` publishes), and egress is open to every authenticated participant: a session's own
//! process decides what it sends, and every receiver checks it. Anything not granted is denied,
//! and a session without a certificate of the run's CA never gets a link at all.

use serde_json::{Value, json};

/// Every kind of message Zenoh's access control filters.
const ALL_MESSAGES: [&str; 9] = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
];

/// Any run: the grants name peers, not runs, so one configuration serves every run name.
const RUN: &str = "teleswarm/*";

/// The certificate names of the participants that are not peers: `teleswarm run`'s recorder and
/// any observer (a viewer, `docs/examples/decode.py`).
pub const RECORDER: &str = "recorder";
pub const OBSERVER: &str = "observer";
/// The certificate name of a live input device (`teleswarm input keyboard`, a bridge to a real
/// device): it may publish the operator's stylus target and nothing else.
pub const INPUT: &str = "input";

fn keys(forms: &[String]) -> Vec<String> {
    forms.iter().map(|f| format!("{RUN}/{f}")).collect()
}

fn rule(id: &str, messages: &[&str], key_exprs: Vec<String>) -> Value {
    json!({ "id": id, "messages": messages, "flows": ["ingress"], "permission": "allow", "key_exprs": key_exprs })
}

/// What `peer` (the operator or a UAV) may send: its own `tx`, Done, observations and their copy,
/// its liveliness token, its queryable and the replies from it, its queries to netem.
fn peer_rules(peer: &str) -> Vec<Value> {
    let mut publications =
        vec![format!("tx/{peer}/*"), format!("clock/done/{peer}"), format!("obs/{peer}"), format!("view/done/{peer}")];
    if peer == "operator" {
        // The force to feel, for a live input device.
        publications.push("feedback/operator".into());
    }
    vec![
        rule(&format!("publish-{peer}"), &["put"], keys(&publications)),
        rule(&format!("alive-{peer}"), &["liveliness_token"], keys(&[format!("alive/*/{peer}")])),
        rule(&format!("answer-{peer}"), &["declare_queryable", "reply"], keys(&[format!("ctl/{peer}/topology")])),
        rule(&format!("ask-{peer}"), &["query"], keys(&[format!("net/{peer}/*")])),
    ]
    .into_iter()
    .chain(handover_rules(peer))
    .collect()
}

/// What any peer (netem too) may send to hand its files over to `teleswarm record`
/// (handover.rs): its handover tokens, its failure, its files' queryable and their replies.
fn handover_rules(peer: &str) -> Vec<Value> {
    vec![
        rule(
            &format!("handover-alive-{peer}"),
            &["liveliness_token"],
            keys(&[
                format!("handover/alive/*/{peer}"),
                format!("handover/ready/{peer}"),
                format!("handover/failed/{peer}"),
            ]),
        ),
        rule(&format!("handover-failed-{peer}"), &["put"], keys(&[format!("handover/failed/{peer}")])),
        rule(
            &format!("handover-files-{peer}"),
            &["declare_queryable", "reply"],
            keys(&[format!("handover/files/{peer}")]),
        ),
    ]
}

/// What netem may send: every delivery and every clock message, its proxies' queryable and
/// replies, its forwarded queries.
fn netem_rules() -> Vec<Value> {
    let publications = ["rx/*", "clock/tick/*", "view/grant/*", "clock/passed", "clock/start", "clock/end"];
    vec![
        rule("publish-netem", &["put"], keys(&publications.map(String::from))),
        rule("alive-netem", &["liveliness_token"], keys(&["alive/netem/netem".into()])),
        rule("proxy-netem", &["declare_queryable", "reply"], keys(&["net/*/*".into()])),
        rule("forward-netem", &["query"], keys(&["ctl/*/topology".into()])),
    ]
    .into_iter()
    .chain(handover_rules("netem"))
    .collect()
}

/// The access control of the session of `me` in a run of `peers` (`netem`, `operator`,
/// `uav<N>`), as Zenoh's `access_control` configuration.
///
/// Netem's session also takes `rx` and `clock/tick` publications from anyone: it publishes those
/// keys itself and nobody else may, so it hears every forgery there and reports it (netem-peer's
/// `forgery.rs`); nobody else receives them from a forger.
pub fn access_control(me: &str, peers: &[String]) -> Value {
    let everyone: Vec<String> = peers.iter().cloned().chain([RECORDER, OBSERVER, INPUT].map(String::from)).collect();
    let subjects: Vec<Value> = everyone.iter().map(|id| json!({ "id": id, "cert_common_names": [id] })).collect();
    let mut rules = Vec::new();
    let mut policies = Vec::new();
    let mut grant = |rules_of: Vec<Value>, subjects: Vec<String>| {
        let ids: Vec<Value> = rules_of.iter().map(|r| r["id"].clone()).collect();
        rules.extend(rules_of);
        policies.push(json!({ "rules": ids, "subjects": subjects }));
    };
    for p in peers {
        let own = if p == "netem" { netem_rules() } else { peer_rules(p) };
        grant(own, vec![p.clone()]);
    }
    grant(
        vec![
            rule("alive-recorder", &["liveliness_token"], keys(&["alive/recorder/recorder".into()])),
            rule("collect-recorder", &["query"], keys(&["handover/files/*".into()])),
        ],
        vec![RECORDER.into()],
    );
    grant(vec![rule("steer-input", &["put"], keys(&["input/operator".into()]))], vec![INPUT.into()]);
    grant(
        vec![rule(
            "subscribe",
            &["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
            vec!["teleswarm/**".into()],
        )],
        everyone.clone(),
    );
    if me == "netem" {
        grant(vec![rule("hear-forgeries", &["put"], keys(&["rx/*".into(), "clock/tick/*".into()]))], everyone.clone());
    }
    let send = json!({
        "id": "send", "messages": ALL_MESSAGES, "flows": ["egress"], "permission": "allow", "key_exprs": ["**"]
    });
    grant(vec![send], everyone);
    json!({ "enabled": true, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies })
}

/// The access control of a client session in a run of `peers` (`view --connect`, `record
/// --connect`, `input keyboard`, the supervisor's watchdog). Everything reaches a client through
/// the one peer it connects to, so Zenoh names that router as the sender of every sample: the
/// client takes from any peer of the run (or the recorder) what any of them may send. That opens
/// nothing: the router's own access control took each sample only from its publisher.
pub fn client_access_control(me: &str, peers: &[String]) -> Value {
    let mut acl = access_control(me, peers);
    let routers: Vec<Value> = peers.iter().map(String::as_str).chain([RECORDER]).map(Value::from).collect();
    for policy in acl["policies"].as_array_mut().into_iter().flatten() {
        let subjects = policy["subjects"].as_array_mut().expect("a policy names its subjects");
        if subjects.iter().any(|s| routers.contains(s)) {
            subjects.extend(routers.iter().filter(|r| !subjects.contains(r)).cloned().collect::<Vec<_>>());
        }
    }
    acl
}

#[cfg(test)]
mod tests {
    use super::*;

    fn granted(acl: &Value, subject: &str, message: &str) -> Vec<String> {
        let mut out = Vec::new();
        for p in acl["policies"].as_array().unwrap() {
            if !p["subjects"].as_array().unwrap().iter().any(|s| s == subject) {
                continue;
            }
            for id in p["rules"].as_array().unwrap() {
                let r = acl["rules"].as_array().unwrap().iter().find(|r| r["id"] == *id).unwrap();
                if r["flows"][0] == "ingress" && r["messages"].as_array().unwrap().iter().any(|m| m == message) {
                    out.extend(r["key_exprs"].as_array().unwrap().iter().map(|k| k.as_str().unwrap().to_string()));
                }
            }
        }
        out.sort();
        out
    }

    fn peers() -> Vec<String> {
        ["netem", "operator", "uav1", "uav2"].map(String::from).to_vec()
    }

    /// Only netem may publish deliveries and clock messages; a UAV only on its own keys; an
    /// observer nothing; and every rule id is unique (Zenoh refuses duplicates).
    #[test]
    fn publications_are_granted_to_their_publishers_only() {
        let acl = access_control("uav1", &peers());
        assert_eq!(
            granted(&acl, "uav2", "put"),
            [
                "teleswarm/*/clock/done/uav2",
                "teleswarm/*/handover/failed/uav2",
                "teleswarm/*/obs/uav2",
                "teleswarm/*/tx/uav2/*",
                "teleswarm/*/view/done/uav2"
            ]
        );
        assert!(granted(&acl, "netem", "put").contains(&"teleswarm/*/rx/*".to_string()));
        for who in ["operator", "uav2", RECORDER, OBSERVER] {
            assert!(
                granted(&acl, who, "put").iter().all(|k| !k.contains("/rx/") && !k.contains("clock/tick")),
                "{who}"
            );
        }
        assert!(granted(&acl, OBSERVER, "put").is_empty());
        // The live input: the device publishes the target, the operator alone the force to feel.
        assert_eq!(granted(&acl, INPUT, "put"), ["teleswarm/*/input/operator"]);
        for who in ["netem", "uav2", RECORDER, OBSERVER] {
            let put = granted(&acl, who, "put");
            assert!(put.iter().all(|k| !k.contains("/input/") && !k.contains("/feedback/")), "{who}: {put:?}");
        }
        assert!(granted(&acl, "operator", "put").contains(&"teleswarm/*/feedback/operator".to_string()));
        assert!(granted(&acl, OBSERVER, "query").is_empty());
        // Only the recorder collects a peer's files, and only the peer serves them.
        assert_eq!(granted(&acl, RECORDER, "query"), ["teleswarm/*/handover/files/*"]);
        assert_eq!(
            granted(&acl, "uav2", "declare_queryable"),
            ["teleswarm/*/ctl/uav2/topology", "teleswarm/*/handover/files/uav2"]
        );
        assert_eq!(granted(&acl, OBSERVER, "declare_subscriber"), ["teleswarm/**"]);
        let ids: Vec<&Value> = acl["rules"].as_array().unwrap().iter().map(|r| &r["id"]).collect();
        let unique: std::collections::BTreeSet<String> = ids.iter().map(|v| v.to_string()).collect();
        assert_eq!(unique.len(), ids.len());
    }

    /// A client hears every peer's publications through the peer it connects to, and still
    /// takes nothing from a participant that is not a peer (an observer, an input device).
    #[test]
    fn a_client_takes_every_peers_publications_from_its_router() {
        let acl = client_access_control(OBSERVER, &peers());
        for router in ["netem", "uav1", RECORDER] {
            let put = granted(&acl, router, "put");
            for key in ["obs/uav2", "clock/end", "feedback/operator", "tx/uav2/*"] {
                assert!(put.contains(&format!("teleswarm/*/{key}")), "{router}: {key} not in {put:?}");
            }
        }
        assert!(granted(&acl, OBSERVER, "put").is_empty());
        assert_eq!(granted(&acl, INPUT, "put"), ["teleswarm/*/input/operator"]);
        // The peers' own sessions are unchanged.
        assert!(!granted(&access_control(OBSERVER, &peers()), "netem", "put").contains(&"teleswarm/*/obs/uav2".into()));
    }

    /// Netem alone hears forgeries of its keys.
    #[test]
    fn netem_hears_forgeries_of_its_keys() {
        let (netem, uav) = (access_control("netem", &peers()), access_control("uav1", &peers()));
        assert!(granted(&netem, "uav2", "put").contains(&"teleswarm/*/rx/*".to_string()));
        assert!(!granted(&uav, "uav2", "put").contains(&"teleswarm/*/rx/*".to_string()));
    }
}
