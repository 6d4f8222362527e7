//! Semantic checks after parsing. The first failure is returned as (key, what is allowed).

use crate::limits::{MAX_COORDINATE_M, MAX_DURATION_S};
use crate::{Scenario, ShapeSpec};
use std::collections::BTreeSet;

mod network;
mod obstacles;
mod operator;
use network::network;
use obstacles::obstacles;
use operator::{live_input, operator};

type Check = Result<(), (String, String)>;

fn fail(key: impl Into<String>, problem: impl Into<String>) -> Check {
    Err((key.into(), problem.into()))
}

fn positive(key: &str, v: f64) -> Check {
    if v > 0.0 { Ok(()) } else { fail(key, format!("must be > 0 (got {v})")) }
}

fn non_negative(key: &str, v: f64) -> Check {
    if v >= 0.0 { Ok(()) } else { fail(key, format!("must be >= 0 (got {v})")) }
}

fn positive3(key: &str, v: [f64; 3]) -> Check {
    for (i, x) in v.iter().enumerate() {
        positive(&format!("{key}[{i}]"), *x)?;
    }
    Ok(())
}

pub fn validate(s: &Scenario) -> Check {
    // The run directory is runs/<name>: one path component that stays inside runs/.
    let n = &s.name;
    if n.is_empty() || n.contains(['/', '\\', '\0']) || n.contains("..") || n.starts_with('.') {
        return fail(
            "name",
            format!(
                "must be one path component (the run goes to runs/<name>): not empty, no `/`, `\\` or `..`, not starting with `.` (got {n:?})"
            ),
        );
    }
    rates(s)?;
    duration(s)?;
    airframe(s)?;
    uavs_and_formation(s)?;
    crate::yaw::validate(s)?;
    gains(s)?;
    positions(s)?;
    obstacles(s)?;
    operator(s)?;
    crate::channel::validate(s)?;
    crate::feedback::validate(s)?;
    network(s)?;
    negotiation(s)?;
    failsafe(s)?;
    let at_hover = s.airframe.mass_kg * s.airframe.gravity_m_s2 * s.attitude.max_tilt_rad.tan();
    s.avoidance.validate(at_hover, s.time.control_rate_hz)?;
    live_input(s)?;
    crate::endpoints::validate(s)?;
    crate::security::validate(s)?;
    s.radio.validate()?;
    let mut peers = vec!["operator".to_string()];
    peers.extend(s.uav_ids().iter().map(|id| format!("uav{id}")));
    crate::faults::validate(&s.faults, &peers, s.duration_s)?;
    let m = &s.metrics;
    if m.pass_axis.iter().all(|&x| x == 0.0) {
        return fail("metrics.pass_axis", "must be a non-zero direction");
    }
    if !(m.final_hover_s > 0.0 && m.final_hover_s <= s.duration_s) {
        return fail("metrics.final_hover_s", format!("must be in (0, duration_s = {}]", s.duration_s));
    }
    // Non-finite numbers are refused at load: this is every value that is not > 0.
    if m.neighbourhood_m <= 0.0 {
        return fail("metrics.neighbourhood_m", format!("must be > 0 m (got {})", m.neighbourhood_m));
    }
    Ok(())
}

fn rates(s: &Scenario) -> Check {
    let t = &s.time;
    if t.physics_step_ms == 0 || 1000 % t.physics_step_ms != 0 {
        return fail("time.physics_step_ms", "must be a whole divisor of 1000 ms (1, 2, 4, 5, 10, ...)");
    }
    let physics = t.physics_rate_hz();
    for (key, r) in [
        ("time.control_rate_hz", t.control_rate_hz),
        ("time.command_rate_hz", t.command_rate_hz),
        ("time.feedback_rate_hz", t.feedback_rate_hz),
        ("time.haptic_rate_hz", t.haptic_rate_hz),
        ("time.trace_rate_hz", t.trace_rate_hz),
    ] {
        if r == 0 || r > physics {
            return fail(key, format!("must be in 1..={physics} Hz (the physics rate)"));
        }
    }
    Ok(())
}

/// `duration_s` within [one control period, [`MAX_DURATION_S`]] (which bounds the step count,
/// see `limits.rs`). A run shorter than one control period never measures anything.
fn duration(s: &Scenario) -> Check {
    let d = s.duration_s;
    positive("duration_s", d)?;
    if d > MAX_DURATION_S {
        return fail(
            "duration_s",
            format!("must be at most {MAX_DURATION_S:e} s (got {d:e} s; see docs/scenario.md, Limits)"),
        );
    }
    let period = 1.0 / s.time.control_rate_hz as f64;
    if d < period {
        return fail(
            "duration_s",
            format!("must be at least one control period, 1 / time.control_rate_hz = {period} s (got {d} s)"),
        );
    }
    Ok(())
}

/// A position whose every coordinate lies within [`MAX_COORDINATE_M`].
fn coordinates(key: &str, p: [f64; 3]) -> Check {
    for (k, x) in p.iter().enumerate() {
        if x.abs() > MAX_COORDINATE_M {
            return fail(
                format!("{key}[{k}]"),
                format!("must be within +-{MAX_COORDINATE_M:e} m (got {x:e}; see docs/scenario.md, Limits)"),
            );
        }
    }
    Ok(())
}

/// Every position and size within the coordinate limit; UAVs apart from each other (two
/// airframes closer than twice the arm length would overlap) and outside every obstacle.
fn positions(s: &Scenario) -> Check {
    for (i, u) in s.uavs.iter().enumerate() {
        coordinates(&format!("uavs[{i}].initial_position_m"), u.initial_position_m)?;
    }
    for (i, p) in s.formation.template_m.iter().enumerate() {
        coordinates(&format!("formation.template_m[{i}]"), *p)?;
    }
    coordinates("radio.ground_station_m", s.radio.ground_station_m)?;
    for (i, ob) in s.obstacles.list.iter().enumerate() {
        for (j, part) in ob.parts.iter().enumerate() {
            let pk = format!("obstacles.list[{i}].parts[{j}]");
            let (center, sizes) = match part {
                ShapeSpec::Cuboid { center_m, half_extents_m } => (center_m, half_extents_m.to_vec()),
                ShapeSpec::Cylinder { center_m, radius_m, half_height_m } => {
                    (center_m, vec![*radius_m, *half_height_m])
                }
                ShapeSpec::Ball { center_m, radius_m } => (center_m, vec![*radius_m]),
            };
            coordinates(&format!("{pk}.center_m"), *center)?;
            if let Some(x) = sizes.iter().find(|x| x.abs() > MAX_COORDINATE_M) {
                return fail(pk, format!("sizes must be at most {MAX_COORDINATE_M:e} m (got {x:e})"));
            }
        }
    }
    let min_gap = 2.0 * s.airframe.arm_length_m;
    for (i, a) in s.uavs.iter().enumerate() {
        for (j, b) in s.uavs.iter().enumerate().take(i) {
            let d: f64 =
                (0..3).map(|k| (a.initial_position_m[k] - b.initial_position_m[k]).powi(2)).sum::<f64>().sqrt();
            if d < min_gap {
                return fail(
                    format!("uavs[{i}].initial_position_m"),
                    format!(
                        "uav{} starts {d:.3} m from uav{} (uavs[{j}]); UAVs must start at least 2 x airframe.arm_length_m = {min_gap} m apart",
                        a.id, b.id
                    ),
                );
            }
        }
        for (k, ob) in s.obstacles.list.iter().enumerate() {
            if let Some(j) = ob.parts.iter().position(|p| p.contains(a.initial_position_m)) {
                return fail(
                    format!("uavs[{i}].initial_position_m"),
                    format!(
                        "{:?} lies inside obstacle `{}` (obstacles.list[{k}].parts[{j}]); a UAV must start outside every obstacle",
                        a.initial_position_m, ob.name
                    ),
                );
            }
        }
    }
    let axis = s.metrics.pass_axis;
    let norm = axis.iter().map(|x| x * x).sum::<f64>().sqrt();
    if !(norm.is_finite() && norm > 1e-9) {
        return fail(
            "metrics.pass_axis",
            format!("must be a direction of length in (1e-9, {MAX_COORDINATE_M:e}] (got {axis:?})"),
        );
    }
    Ok(())
}

fn airframe(s: &Scenario) -> Check {
    let a = &s.airframe;
    positive("airframe.mass_kg", a.mass_kg)?;
    positive3("airframe.inertia_kg_m2", a.inertia_kg_m2)?;
    positive("airframe.arm_length_m", a.arm_length_m)?;
    positive("airframe.thrust_coeff_n_s2", a.thrust_coeff_n_s2)?;
    positive("airframe.drag_torque_coeff_n_m_s2", a.drag_torque_coeff_n_m_s2)?;
    positive("airframe.motor_time_constant_s", a.motor_time_constant_s)?;
    non_negative("airframe.rotor_speed_min_rad_s", a.rotor_speed_min_rad_s)?;
    if a.rotor_speed_max_rad_s <= a.rotor_speed_min_rad_s {
        return fail("airframe.rotor_speed_max_rad_s", "must exceed airframe.rotor_speed_min_rad_s");
    }
    for (i, c) in a.linear_drag_n_s_m.iter().enumerate() {
        non_negative(&format!("airframe.linear_drag_n_s_m[{i}]"), *c)?;
    }
    positive("airframe.gravity_m_s2", a.gravity_m_s2)?;
    let max_thrust = 4.0 * a.thrust_coeff_n_s2 * a.rotor_speed_max_rad_s.powi(2);
    if max_thrust < 1.2 * a.mass_kg * a.gravity_m_s2 {
        return fail(
            "airframe.rotor_speed_max_rad_s",
            format!("the rotors give at most {max_thrust:.2} N; at least 1.2 x the weight is needed"),
        );
    }
    let att = &s.attitude;
    positive("attitude.roll_pitch_bandwidth_rad_s", att.roll_pitch_bandwidth_rad_s)?;
    positive("attitude.yaw_bandwidth_rad_s", att.yaw_bandwidth_rad_s)?;
    positive("attitude.damping_ratio", att.damping_ratio)?;
    if !(att.max_tilt_rad > 0.0 && att.max_tilt_rad < std::f64::consts::FRAC_PI_2) {
        return fail("attitude.max_tilt_rad", "must be in (0, pi/2)");
    }
    Ok(())
}

fn uavs_and_formation(s: &Scenario) -> Check {
    let n = s.uavs.len();
    if n < 2 {
        return fail("uavs", format!("a formation needs at least 2 UAVs (got {n})"));
    }
    let mut seen = BTreeSet::new();
    for (i, u) in s.uavs.iter().enumerate() {
        if !seen.insert(u.id) {
            return fail(format!("uavs[{i}].id"), format!("duplicate UAV id {}; ids must be 1..={n}, each once", u.id));
        }
    }
    for id in 1..=n as u16 {
        if !seen.contains(&id) {
            return fail("uavs", format!("UAV id {id} is missing; ids must be 1..={n}, each once"));
        }
    }
    if !seen.contains(&s.formation.leader) {
        return fail("formation.leader", format!("must be one of the UAV ids 1..={n}"));
    }
    let m = s.formation.template_m.len();
    if m != n {
        return fail("formation.template_m", format!("has {m} positions; it needs one per UAV ({n})"));
    }
    for i in 0..n {
        for j in 0..i {
            let (a, b) = (s.formation.template_m[i], s.formation.template_m[j]);
            let d2: f64 = (0..3).map(|k| (a[k] - b[k]).powi(2)).sum();
            if d2 < 1e-6 {
                return fail(
                    format!("formation.template_m[{i}]"),
                    format!("coincides with template_m[{j}]; positions must be distinct"),
                );
            }
        }
    }
    Ok(())
}

fn gains(s: &Scenario) -> Check {
    let g = &s.gains;
    for (k, v) in [
        ("gains.k_n", g.k_n),
        ("gains.k_s", g.k_s),
        ("gains.k_m", g.k_m),
        ("gains.k_v", g.k_v),
        ("gains.k_c", g.k_c),
        ("gains.k_d", g.k_d),
        ("gains.alpha_m", g.alpha_m),
        ("gains.alpha_s", g.alpha_s),
        ("gains.beta", g.beta),
        ("gains.max_feedback_force_n", g.max_feedback_force_n),
        ("stability.p", s.stability.p),
        ("stability.q", s.stability.q),
        ("stability.delta", s.stability.delta),
        ("stability.epsilon", s.stability.epsilon),
    ] {
        positive(k, v)?;
    }
    Ok(())
}

/// The failsafe timeouts against the delay bounds they must not mistake for silence (every
/// UAV may lead after a hand-over, so every operator -> UAV link counts).
fn failsafe(s: &Scenario) -> Check {
    use teleswarm_proto::PeerId;
    let f = &s.failsafe;
    positive("failsafe.command_timeout_s", f.command_timeout_s)?;
    positive("failsafe.neighbour_timeout_s", f.neighbour_timeout_s)?;
    let ids = s.uav_ids();
    let command = ids.iter().map(|&i| s.link_spec(PeerId::Operator, PeerId::Uav(i)).delay_bound_s).fold(0.0, f64::max)
        + 1.0 / s.time.command_rate_hz.max(1) as f64;
    above(
        "failsafe.command_timeout_s",
        f.command_timeout_s,
        command,
        "the operator -> leader delay bound plus one command period",
    )?;
    let neighbour = ids
        .iter()
        .flat_map(|&a| ids.iter().filter(move |&&b| b != a).map(move |&b| (a, b)))
        .map(|(a, b)| s.link_spec(PeerId::Uav(a), PeerId::Uav(b)).delay_bound_s)
        .fold(0.0, f64::max)
        + 1.0 / s.time.control_rate_hz.max(1) as f64;
    above(
        "failsafe.neighbour_timeout_s",
        f.neighbour_timeout_s,
        neighbour,
        "the largest UAV link delay bound plus one control period",
    )
}

/// A timeout `v` (s) that must exceed `min`, the delay it must not mistake for silence (`why`).
fn above(key: &str, v: f64, min: f64, why: &str) -> Check {
    if v > min { Ok(()) } else { fail(key, format!("must be > {min:.3} s ({why}; got {v})")) }
}

/// Every timeout of the negotiation against the delay bounds of the coordinator's links: a
/// timeout shorter than a bound would declare healthy members failed.
fn negotiation(s: &Scenario) -> Check {
    let n = &s.negotiation;
    for (key, v) in [
        ("negotiation.report_period_s", n.report_period_s),
        ("negotiation.member_timeout_s", n.member_timeout_s),
        ("negotiation.vote_timeout_s", n.vote_timeout_s),
        ("negotiation.switch_delay_s", n.switch_delay_s),
        ("negotiation.silent_link_timeout_s", n.silent_link_timeout_s),
    ] {
        positive(key, v)?;
    }
    if n.vote_retries > 10 {
        return fail("negotiation.vote_retries", format!("must be in 0..=10 (got {})", n.vote_retries));
    }
    if !(1..=1024).contains(&n.bootstrap_neighbours) {
        return fail(
            "negotiation.bootstrap_neighbours",
            format!("must be in 1..=1024 (got {})", n.bootstrap_neighbours),
        );
    }
    if !(0.0..1.0).contains(&n.hysteresis) {
        return fail("negotiation.hysteresis", format!("must be in [0, 1) (got {})", n.hysteresis));
    }
    if s.formation.topology == crate::TopologyMode::Full {
        return Ok(());
    }
    use teleswarm_proto::PeerId;
    let leader = PeerId::Uav(s.formation.leader);
    let ids = s.uav_ids();
    let bound = |a: PeerId, b: PeerId| s.link_spec(a, b).delay_bound_s;
    let members = ids.iter().map(|&i| PeerId::Uav(i)).filter(|&p| p != leader);
    let up = members.clone().map(|m| bound(m, leader)).fold(0.0, f64::max);
    let down = members.map(|m| bound(leader, m)).fold(0.0, f64::max);
    let any_uav_link = ids
        .iter()
        .flat_map(|&a| ids.iter().filter(move |&&b| b != a).map(move |&b| (a, b)))
        .map(|(a, b)| bound(PeerId::Uav(a), PeerId::Uav(b)))
        .fold(0.0, f64::max);

    above(
        "negotiation.member_timeout_s",
        n.member_timeout_s,
        n.report_period_s + up,
        "the report period plus the members' delay bound to the coordinator",
    )?;
    above(
        "negotiation.vote_timeout_s",
        n.vote_timeout_s,
        up + down,
        "the round-trip delay bound coordinator -> member -> coordinator",
    )?;
    above(
        "negotiation.switch_delay_s",
        n.switch_delay_s,
        n.vote_timeout_s + down,
        "the vote timeout plus the coordinator's delay bound to the members, so that the commit arrives before the switch",
    )?;
    above(
        "negotiation.silent_link_timeout_s",
        n.silent_link_timeout_s,
        any_uav_link,
        "the largest UAV link delay bound",
    )?;
    Ok(())
}
