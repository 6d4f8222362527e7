//! Every bad input the scenario loader must refuse gets one message that names the file, the key
//! and what is allowed; good input round-trips through the resolved form.

use std::path::Path;
use teleswarm_config::{DEFAULT_SCENARIO_TOML, default_scenario, load_file, load_str};

/// Loads the default scenario with `from` replaced by `to` (exactly once) and returns the error.
fn error_after(from: &str, to: &str) -> String {
    assert_eq!(DEFAULT_SCENARIO_TOML.matches(from).count(), 1, "`{from}` must occur once in paper.toml");
    let text = DEFAULT_SCENARIO_TOML.replacen(from, to, 1);
    match load_str(&text, "bad.toml", Path::new(".")) {
        Ok(_) => panic!("accepted a scenario with `{from}` -> `{to}`"),
        Err(e) => e.to_string(),
    }
}

fn assert_mentions(msg: &str, parts: &[&str]) {
    assert!(msg.starts_with("bad.toml: "), "message does not name the file: {msg}");
    assert_eq!(msg.lines().count(), 1, "one message, one line: {msg}");
    for p in parts {
        assert!(msg.contains(p), "message `{msg}` lacks `{p}`");
    }
}

#[test]
fn the_embedded_default_is_the_paper_file_and_is_valid() {
    let on_disk = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/paper.toml")).unwrap();
    assert_eq!(on_disk, DEFAULT_SCENARIO_TOML);
    let s = default_scenario();
    assert_eq!(s.uavs.len(), 5);
    assert_eq!(s.formation.template_m.len(), 5);
}

#[test]
fn the_resolved_scenario_round_trips_with_every_default_written() {
    let s = default_scenario();
    let resolved = s.to_toml();
    for key in ["physics_step_ms", "inertia_kg_m2", "roll_pitch_bandwidth_rad_s", "link_lengths_m", "final_hover_s"] {
        assert!(resolved.contains(key), "resolved scenario lacks the default `{key}`");
    }
    assert_eq!(load_str(&resolved, "resolved.toml", Path::new(".")).unwrap(), s);
}

#[test]
fn the_pyramid_matches_the_papers_distance_matrix() {
    let s = default_scenario();
    let six = 6f64.sqrt();
    for j in 2..=5 {
        assert!((s.desired_distance(1, j) - six).abs() < 1e-12);
    }
    assert!((s.desired_distance(2, 3) - 2.0 * 2f64.sqrt()).abs() < 1e-12);
    assert!((s.desired_distance(4, 5) - 2.0 * 2f64.sqrt()).abs() < 1e-12);
    for (i, j) in [(2, 4), (2, 5), (3, 4), (3, 5)] {
        assert!((s.desired_distance(i, j) - 2.0).abs() < 1e-12);
    }
}

#[test]
fn unknown_key() {
    let m = error_after("k_v = 0.25\n", "k_vv = 0.25\n");
    assert_mentions(&m, &["gains.k_vv", "unknown field", "k_v"]);
}

#[test]
fn unknown_key_inside_a_tagged_delay_process() {
    let m = error_after("max_s = 0.3, hold_s", "max_s = 0.3, jitter_s = 1.0, hold_s");
    assert_mentions(&m, &["network.master_to_leader.delay", "jitter_s"]);
}

#[test]
fn wrong_type() {
    let m = error_after("k_c = 0.08", "k_c = \"stiff\"");
    assert_mentions(&m, &["gains.k_c", "expected f64"]);
}

#[test]
fn nan_and_infinity() {
    assert_mentions(&error_after("k_c = 0.08", "k_c = nan"), &["gains.k_c", "finite"]);
    assert_mentions(&error_after("duration_s = 170.0", "duration_s = inf"), &["duration_s", "finite"]);
    let m = error_after("initial_position_m = [0.0, 5.0, 0.0]", "initial_position_m = [0.0, -inf, 0.0]");
    assert_mentions(&m, &["uavs[3].initial_position_m[1]", "finite"]);
}

#[test]
fn negative_delay_bound() {
    let m = error_after("delay_bound_s = 0.7", "delay_bound_s = -0.7");
    assert_mentions(&m, &["network.master_to_leader.delay_bound_s", ">= 0"]);
}

#[test]
fn missing_delay_bound() {
    let m = error_after("delay_bound_s = 0.7\n", "\n");
    assert_mentions(&m, &["network.master_to_leader", "missing field `delay_bound_s`"]);
}

#[test]
fn delay_process_that_can_exceed_its_bound() {
    let m = error_after("max_s = 0.3", "max_s = 0.9");
    assert_mentions(&m, &["network.master_to_leader.delay.max_s", "0.9", "delay_bound_s = 0.7"]);
    let m = error_after(
        "delay = { process = \"uniform\", min_s = 0.0, max_s = 0.3, hold_s = 0.01 }",
        "delay = { process = \"constant\", value_s = 1.0 }",
    );
    assert_mentions(&m, &["network.master_to_leader.delay.value_s", "within the bound"]);
}

#[test]
fn delay_trace_that_exceeds_its_bound() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("d.csv"), "t_s,delay_s\n0.0,0.1\n1.0,0.9\n").unwrap();
    let text = DEFAULT_SCENARIO_TOML.replacen(
        "delay = { process = \"uniform\", min_s = 0.0, max_s = 0.3, hold_s = 0.01 }",
        "delay = { process = \"trace\", file = \"d.csv\" }",
        1,
    );
    let path = dir.path().join("s.toml");
    std::fs::write(&path, &text).unwrap();
    let m = load_file(&path).unwrap_err().to_string();
    assert!(m.contains("network.master_to_leader.delay.file") && m.contains("0.9"), "{m}");
    std::fs::write(dir.path().join("d.csv"), "t_s,delay_s\n0.0,0.1\n1.0,0.2\n").unwrap();
    let s = load_file(&path).expect("a trace within its bound is accepted");
    assert!(
        s.to_toml().contains(&dir.path().canonicalize().unwrap().display().to_string()),
        "trace path made absolute"
    );
}

#[test]
fn non_positive_gains() {
    assert_mentions(&error_after("beta = 1.3", "beta = 0.0"), &["gains.beta", "> 0"]);
    assert_mentions(&error_after("k_s = 1.0", "k_s = -1.0"), &["gains.k_s", "> 0"]);
    assert_mentions(&error_after("k_obs = 60.0", "k_obs = 0.0"), &["obstacles.flux_field.k_obs", "> 0"]);
}

#[test]
fn duplicate_uav_id() {
    let m = error_after("id = 3\n", "id = 2\n");
    assert_mentions(&m, &["uavs[2].id", "duplicate UAV id 2", "1..=5"]);
}

#[test]
fn missing_uav_id() {
    let m = error_after("id = 3\n", "id = 7\n");
    assert_mentions(&m, &["`uavs`", "UAV id 3 is missing"]);
}

#[test]
fn template_that_does_not_match_the_uav_count() {
    let m = error_after("  [1.0, -1.0, 0.0],\n", "");
    assert_mentions(&m, &["formation.template_m", "4 positions", "one per UAV (5)"]);
}

#[test]
fn stylus_script_outside_the_workspace() {
    let m =
        error_after("{ t_s = 20.0, position_m = [0.05, 0.0, 0.0] }", "{ t_s = 20.0, position_m = [0.5, 0.0, 0.0] }");
    assert_mentions(&m, &["operator.script.waypoints[2].position_m[0]", "workspace"]);
}

#[test]
fn syntax_error_names_the_file() {
    let m = load_str("name = \n", "bad.toml", Path::new(".")).unwrap_err().to_string();
    assert!(m.starts_with("bad.toml: "), "{m}");
}

#[test]
fn negotiation_timeouts_are_checked_against_the_delay_bounds() {
    // The round trip to a member and back may take 1.2 + 1.2 s: a 2 s vote timeout would declare
    // healthy members failed.
    let msg = error_after("vote_timeout_s = 2.5", "vote_timeout_s = 2.0");
    assert_mentions(&msg, &["negotiation.vote_timeout_s", "must be > 2.400 s", "round-trip"]);
    let msg = error_after("switch_delay_s = 3.8", "switch_delay_s = 3.0");
    assert_mentions(&msg, &["negotiation.switch_delay_s", "must be > 3.700 s"]);
    let msg = error_after("member_timeout_s = 2.5", "member_timeout_s = 2.0");
    assert_mentions(&msg, &["negotiation.member_timeout_s", "must be > 2.200 s"]);
    let msg = error_after("silent_link_timeout_s = 1.5", "silent_link_timeout_s = 1.0");
    assert_mentions(&msg, &["negotiation.silent_link_timeout_s", "must be > 1.200 s"]);
    // The failsafes against the delays they must not mistake for silence.
    let msg = error_after("command_timeout_s = 1.0", "command_timeout_s = 0.7");
    assert_mentions(&msg, &["failsafe.command_timeout_s", "must be > 0.733 s", "one command period", "got 0.7"]);
    let msg = error_after("neighbour_timeout_s = 1.5", "neighbour_timeout_s = 1.2");
    assert_mentions(&msg, &["failsafe.neighbour_timeout_s", "must be > 1.205 s", "one control period"]);
    let msg = error_after("vote_retries = 2", "vote_retries = 11");
    assert_mentions(&msg, &["negotiation.vote_retries", "0..=10", "11"]);
    let msg = error_after("vote_retries = 2", "vote_retries = -1");
    assert_mentions(&msg, &["negotiation.vote_retries"]);
    let msg = error_after("hysteresis = 0.1", "hysteresis = 1.0");
    assert_mentions(&msg, &["negotiation.hysteresis", "[0, 1)"]);
    let msg = error_after("report_period_s = 1.0", "report_period_s = 0.0");
    assert_mentions(&msg, &["negotiation.report_period_s", "must be > 0"]);
    // `full` negotiates nothing: its timeouts need not fit the delays.
    let text = DEFAULT_SCENARIO_TOML.replacen("vote_timeout_s = 2.5", "vote_timeout_s = 2.0", 1).replacen(
        "topology = \"persistent\"",
        "topology = \"full\"",
        1,
    );
    assert!(load_str(&text, "full.toml", Path::new(".")).is_ok());
}

#[test]
fn unknown_topology_mode() {
    let msg = error_after("topology = \"persistent\"", "topology = \"ring\"");
    assert_mentions(&msg, &["formation.topology", "full", "min-weighted", "persistent"]);
}

#[test]
fn radio_defaults_are_the_papers_and_bad_radio_values_are_named() {
    // Without [radio]: ERRATA's constants, unicast, real encoded sizes, the ground station at the origin.
    let start = DEFAULT_SCENARIO_TOML.find("[radio]").unwrap();
    let end = start + DEFAULT_SCENARIO_TOML[start..].find("\n\n").unwrap();
    let without = format!("{}{}", &DEFAULT_SCENARIO_TOML[..start], &DEFAULT_SCENARIO_TOML[end..]);
    let r = load_str(&without, "no-radio.toml", Path::new(".")).unwrap().radio;
    assert_eq!((r.e_elec_j_per_bit, r.eps_fs_j_per_bit_m2, r.eps_mp_j_per_bit_m4), (50e-9, 10e-12, 0.0013e-12));
    assert_eq!((r.message_bits, r.range_m, r.ground_station_m), (None, None, [0.0; 3]));
    assert_eq!(default_scenario().radio.message_bits, Some(400), "paper.toml: l = 400 bit");

    for (from, to, key) in [
        ("e_elec_j_per_bit = 50e-9", "e_elec_j_per_bit = 0.0", "radio.e_elec_j_per_bit"),
        ("eps_fs_j_per_bit_m2 = 10e-12", "eps_fs_j_per_bit_m2 = -1e-12", "radio.eps_fs_j_per_bit_m2"),
        ("eps_mp_j_per_bit_m4 = 0.0013e-12", "eps_mp_j_per_bit_m4 = 0.0", "radio.eps_mp_j_per_bit_m4"),
        ("mode = \"unicast\"", "mode = \"unicast\"\nrange_m = 0.0", "radio.range_m"),
    ] {
        assert_mentions(&error_after(from, to), &[key, "finite number > 0"]);
    }
    assert_mentions(&error_after("message_bits = 400", "message_bits = 0"), &["radio.message_bits", ">= 1"]);
    assert_mentions(&error_after("message_bits = 400", "message_bits = -4"), &["radio.message_bits"]);
    assert_mentions(
        &error_after("e_elec_j_per_bit = 50e-9", "e_elec_j_per_bit = inf"),
        &["radio.e_elec_j_per_bit", "finite"],
    );
    assert_mentions(
        &error_after("mode = \"unicast\"", "mode = \"multicast\""),
        &["radio.mode", "unicast", "broadcast"],
    );
    assert_mentions(
        &error_after("mode = \"unicast\"", "mode = \"unicast\"\nwatts = 1"),
        &["radio", "unknown field `watts`"],
    );
    let ok = DEFAULT_SCENARIO_TOML.replacen("mode = \"unicast\"", "mode = \"broadcast\"\nrange_m = 30.0", 1);
    let s = load_str(&ok, "ok.toml", Path::new(".")).unwrap();
    assert_eq!(s.radio.radio().unknown_distance_m, 30.0);
    assert!(s.to_toml().contains("range_m = 30.0"), "the resolved scenario keeps the range");
}

/// The default scenario with `faults` appended as `[[faults]]` tables.
fn with_faults(faults: &str) -> Result<teleswarm_config::Scenario, String> {
    let text = format!("{DEFAULT_SCENARIO_TOML}\n{faults}\n");
    load_str(&text, "bad.toml", Path::new(".")).map_err(|e| e.to_string())
}

#[test]
fn faults_parse_round_trip_and_describe_themselves() {
    let s = with_faults(
        "[[faults]]\nkind = \"kill\"\npeer = \"uav3\"\nat_s = 60.0\n\n\
         [[faults]]\nkind = \"partition\"\nside_a = [\"operator\", \"uav1\", \"uav2\"]\nside_b = [\"uav3\", \"uav4\", \"uav5\"]\nat_s = 40.0\nuntil_s = 50.0\n\n\
         [[faults]]\nkind = \"burst-loss\"\nfrom = \"uav1\"\np_good_to_bad = 0.05\np_bad_to_good = 0.5\nat_s = 10.0\n",
    )
    .unwrap();
    assert_eq!(s.faults.len(), 3);
    assert_eq!(s.faults[0].describe(), "kill uav3 at 60 s");
    assert_eq!(s.faults[1].describe(), "partition operator,uav1,uav2 | uav3,uav4,uav5 40 s .. 50 s");
    assert!(s.faults[1].active_at(40.0) && s.faults[1].active_at(49.99) && !s.faults[1].active_at(50.0));
    assert_eq!(s.faults[2].describe(), "burst-loss uav1->* at 10 s");
    let again = load_str(&s.to_toml(), "resolved.toml", Path::new(".")).unwrap();
    assert_eq!(again.faults, s.faults, "faults survive the resolved scenario");
}

#[test]
fn bad_faults_are_named() {
    let cases: &[(&str, &[&str])] = &[
        ("kind = \"explode\"\npeer = \"uav3\"\nat_s = 1.0", &["faults", "explode"]),
        ("kind = \"kill\"\npeer = \"uav9\"\nat_s = 1.0", &["faults[0].peer", "uav9", "netem"]),
        ("kind = \"kill\"\npeer = \"uav3\"\nat_s = 500.0", &["faults[0].at_s", "[0, duration_s"]),
        ("kind = \"freeze\"\npeer = \"uav3\"\nat_s = 5.0\nuntil_s = 4.0", &["faults[0].until_s", "after at_s"]),
        ("kind = \"link-down\"\nfrom = \"uav2\"\nto = \"uav2\"\nat_s = 5.0", &["faults[0]", "same peer"]),
        ("kind = \"link-down\"\nfrom = \"netem\"\nto = \"uav2\"\nat_s = 5.0", &["faults[0].from", "not a peer"]),
        (
            "kind = \"partition\"\nside_a = [\"uav1\"]\nside_b = [\"uav1\", \"uav2\"]\nat_s = 5.0",
            &["faults[0]", "uav1", "both sides"],
        ),
        ("kind = \"partition\"\nside_a = []\nside_b = [\"uav2\"]\nat_s = 5.0", &["faults[0].side_a", "at least one"]),
        (
            "kind = \"burst-loss\"\np_good_to_bad = 1.5\np_bad_to_good = 0.5\nat_s = 5.0",
            &["faults[0].p_good_to_bad", "[0, 1]"],
        ),
        ("kind = \"delay-spike\"\nextra_s = -0.1\nat_s = 5.0", &["faults[0].extra_s", "> 0"]),
        ("kind = \"kill\"\npeer = \"uav3\"\nat_s = 1.0\ncolour = \"red\"", &["faults", "colour"]),
    ];
    for (body, parts) in cases {
        let msg = with_faults(&format!("[[faults]]\n{body}\n")).expect_err(body);
        assert_mentions(&msg, parts);
    }
    let msg = with_faults(
        "[[faults]]\nkind = \"kill\"\npeer = \"uav3\"\nat_s = 10.0\n\n[[faults]]\nkind = \"freeze\"\npeer = \"uav3\"\nat_s = 20.0\n",
    )
    .unwrap_err();
    assert_mentions(&msg, &["faults[1].peer", "already killed"]);
}

#[test]
fn gilbert_elliott_loss_parses_with_defaults_and_bad_values_are_named() {
    let from = "hold_s = 0.01 }\ndelay_bound_s = 1.2\nloss = { model = \"none\" }\n\n#";
    let ge = |body: &str| {
        DEFAULT_SCENARIO_TOML.replacen(
            from,
            &format!("hold_s = 0.01 }}\ndelay_bound_s = 1.2\nloss = {{ {body} }}\n\n#"),
            1,
        )
    };
    assert_eq!(DEFAULT_SCENARIO_TOML.matches(from).count(), 1, "the uav_to_uav loss must occur once");
    let ok = ge("model = \"gilbert-elliott\", p_good_to_bad = 0.01, p_bad_to_good = 0.25");
    let s = load_str(&ok, "ok.toml", Path::new(".")).unwrap();
    assert_eq!(
        s.network.uav_to_uav.loss,
        teleswarm_config::LossModel::GilbertElliott {
            p_good_to_bad: 0.01,
            p_bad_to_good: 0.25,
            loss_good: 0.0,
            loss_bad: 1.0
        },
        "loss_good defaults to 0 and loss_bad to 1"
    );
    assert_eq!(load_str(&s.to_toml(), "resolved.toml", Path::new(".")).unwrap(), s);
    let cases: &[(&str, &[&str])] = &[
        (
            "model = \"gilbert-elliott\", p_good_to_bad = 1.01, p_bad_to_good = 0.25",
            &["network.uav_to_uav.loss.p_good_to_bad", "[0, 1]"],
        ),
        (
            "model = \"gilbert-elliott\", p_good_to_bad = 0.1, p_bad_to_good = -0.5",
            &["network.uav_to_uav.loss.p_bad_to_good", "[0, 1]"],
        ),
        (
            "model = \"gilbert-elliott\", p_good_to_bad = 0.1, p_bad_to_good = 0.5, loss_good = nan",
            &["network.uav_to_uav.loss.loss_good", "finite"],
        ),
        (
            "model = \"gilbert-elliott\", p_good_to_bad = 0.1, p_bad_to_good = 0.5, loss_bad = 2.0",
            &["network.uav_to_uav.loss.loss_bad", "[0, 1]"],
        ),
        (
            "model = \"gilbert-elliott\", p_good_to_bad = 0.1, p_bad_to_good = 0.0",
            &["network.uav_to_uav.loss.p_bad_to_good", "> 0"],
        ),
        ("model = \"gilbert-elliott\", p_good_to_bad = 0.1", &["p_bad_to_good"]),
        ("model = \"gilbert-elliott\", p_good_to_bad = 0.1, p_bad_to_good = 0.5, p = 0.1", &["unknown field", "`p`"]),
    ];
    for (body, parts) in cases {
        let msg = match load_str(&ge(body), "bad.toml", Path::new(".")) {
            Ok(_) => panic!("accepted `{body}`"),
            Err(e) => e.to_string(),
        };
        assert_mentions(&msg, parts);
    }
}

/// `[avoidance]`: each bad value gets one message naming the key and the allowed range.
#[test]
fn avoidance_keys_are_validated() {
    let load =
        |set: &str| teleswarm_config::load_str_with(DEFAULT_SCENARIO_TOML, "bad.toml", Path::new("."), &[set.into()]);
    for (set, parts) in [
        ("avoidance.radius_m=0.0", &["avoidance.radius_m", "(0, 100] m", "got 0"][..]),
        ("avoidance.radius_m=-1.0", &["avoidance.radius_m", "got -1"]),
        ("avoidance.radius_m=101.0", &["avoidance.radius_m", "(0, 100] m"]),
        ("avoidance.max_force_n=0.0", &["avoidance.max_force_n", "(0, 2.926] N", "tan(attitude.max_tilt_rad)"]),
        ("avoidance.max_force_n=3.0", &["avoidance.max_force_n", "got 3"]),
        ("avoidance.beacon_rate_hz=0", &["avoidance.beacon_rate_hz", "1..=200 Hz", "got 0"]),
        ("avoidance.beacon_rate_hz=201", &["avoidance.beacon_rate_hz", "time.control_rate_hz"]),
        ("avoidance.sensing=\"radar\"", &["avoidance", "neighbours", "beacon"]),
        ("avoidance.radius=1.0", &["avoidance", "radius"]),
    ] {
        let msg = load(set).expect_err(set).to_string();
        assert_eq!(msg.lines().count(), 1, "{set}: one message, one line: {msg}");
        for p in parts {
            assert!(msg.contains(p), "{set}: message `{msg}` lacks `{p}`");
        }
    }
    // Off by default; on, with beacons by default; `neighbours` sends none.
    let off = load("avoidance.sensing=\"beacon\"").unwrap();
    assert!(!off.avoidance.active() && !off.avoidance.beacons());
    let on = load("avoidance.enabled=true").unwrap();
    assert!(on.avoidance.active() && on.avoidance.beacons());
    let sets = ["avoidance.enabled=true".to_string(), "avoidance.sensing=\"neighbours\"".to_string()];
    let quiet = teleswarm_config::load_str_with(DEFAULT_SCENARIO_TOML, "t.toml", Path::new("."), &sets).unwrap();
    assert!(quiet.avoidance.active() && !quiet.avoidance.beacons());
}

/// `[yaw]`, the initial yaws and the leader's yaw reference: each bad value gets one message
/// naming the key and what is allowed.
#[test]
fn yaw_keys_are_validated() {
    let load =
        |set: &str| teleswarm_config::load_str_with(DEFAULT_SCENARIO_TOML, "bad.toml", Path::new("."), &[set.into()]);
    for (set, parts) in [
        ("yaw.consensus_gain_n_m_rad=0.0", &["yaw.consensus_gain_n_m_rad", "> 0", "got 0"][..]),
        ("yaw.leader_gain_n_m_rad=-1.0", &["yaw.leader_gain_n_m_rad", "> 0", "got -1"]),
        ("yaw.damping_n_m_s_rad=0.0", &["yaw.damping_n_m_s_rad", "> 0"]),
        ("yaw.damping_n_m_s_rad=1.0", &["yaw.damping_n_m_s_rad", "at most 0.4800", "time.control_rate_hz"]),
        ("yaw.consensus_gain_n_m_rad=20.0", &["yaw.consensus_gain_n_m_rad", "4 neighbours", "at most 96.000"]),
        ("yaw.lever_arm_m=-0.01", &["yaw.lever_arm_m", "[0, 0.18] m", "airframe.arm_length_m"]),
        ("yaw.lever_arm_m=0.5", &["yaw.lever_arm_m", "got 0.5"]),
        ("attitude.yaw_reference_rad=3.5", &["attitude.yaw_reference_rad", "[-pi, pi]", "got 3.5"]),
        ("yaw.gain=1.0", &["yaw", "gain"]),
    ] {
        let msg = load(set).expect_err(set).to_string();
        assert_eq!(msg.lines().count(), 1, "{set}: one message, one line: {msg}");
        for p in parts {
            assert!(msg.contains(p), "{set}: message `{msg}` lacks `{p}`");
        }
    }
    let text = DEFAULT_SCENARIO_TOML.replacen(
        "initial_position_m = [0.0, 0.0, 0.0]",
        "initial_position_m = [0.0, 0.0, 0.0]\ninitial_yaw_rad = -4.0",
        1,
    );
    let msg = load_str(&text, "bad.toml", Path::new(".")).expect_err("a yaw beyond pi").to_string();
    assert_mentions(&msg, &["uavs[1].initial_yaw_rad", "[-pi, pi]", "got -4"]);
    let text = DEFAULT_SCENARIO_TOML.replacen(
        "initial_position_m = [0.0, 0.0, 0.0]",
        "initial_position_m = [0.0, 0.0, 0.0]\ninitial_yaw_rad = 3.0",
        1,
    );
    assert_eq!(load_str(&text, "ok.toml", Path::new(".")).unwrap().uavs[1].initial_yaw_rad, 3.0);
}

#[test]
fn the_far_field_tolerance_is_optional_and_must_be_a_positive_force() {
    // Absent by default, and then not written: the resolved default scenario is unchanged.
    assert_eq!(default_scenario().obstacles.flux_field.far_field_tolerance_n, None);
    assert!(!default_scenario().to_toml().contains("far_field_tolerance_n"));
    for bad in ["0.0", "-1e-4"] {
        let msg = error_after("softening_m = 0.25", &format!("softening_m = 0.25\nfar_field_tolerance_n = {bad}"));
        assert_mentions(&msg, &["obstacles.flux_field.far_field_tolerance_n", "> 0 N", "leave it out"]);
    }
    let text =
        DEFAULT_SCENARIO_TOML.replacen("softening_m = 0.25", "softening_m = 0.25\nfar_field_tolerance_n = 1e-4", 1);
    let s = load_str(&text, "far.toml", Path::new(".")).unwrap();
    assert_eq!(s.obstacles.flux_field.far_field_tolerance_n, Some(1e-4));
    assert_eq!(load_str(&s.to_toml(), "resolved.toml", Path::new(".")).unwrap(), s);
}
