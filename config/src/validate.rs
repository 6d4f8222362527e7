//! Semantic checks after parsing. The first failure is returned as (key, what is allowed).

use crate::limits::{MAX_CHARGE_ESTIMATE, MAX_COORDINATE_M, MAX_DURATION_S};
use crate::{Scenario, ShapeSpec};
use std::collections::BTreeSet;

mod network;
use network::network;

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

fn obstacles(s: &Scenario) -> Check {
    let o = &s.obstacles;
    positive("obstacles.flux_field.k_obs", o.flux_field.k_obs)?;
    positive("obstacles.flux_field.charge_spacing_m", o.flux_field.charge_spacing_m)?;
    positive("obstacles.flux_field.softening_m", o.flux_field.softening_m)?;
    if let Some(t) = o.flux_field.far_field_tolerance_n.filter(|t| !(t.is_finite() && *t > 0.0)) {
        return fail(
            "obstacles.flux_field.far_field_tolerance_n",
            format!("must be a force > 0 N (got {t}); leave it out for the exact sum"),
        );
    }
    positive("obstacles.potential_field.eta", o.potential_field.eta)?;
    positive("obstacles.potential_field.influence_m", o.potential_field.influence_m)?;
    positive("obstacles.potential_field.min_clearance_m", o.potential_field.min_clearance_m)?;
    if o.potential_field.min_clearance_m >= o.potential_field.influence_m {
        return fail(
            "obstacles.potential_field.min_clearance_m",
            format!("must be below influence_m = {}", o.potential_field.influence_m),
        );
    }
    // A coarse bound on the flux field's surface charges (area / spacing^2): far past it, even
    // counting the charges exactly takes minutes (one cap ring per spacing of a cylinder's
    // radius). The exact limit is the agents' (2,000,000), which `check` and `run` test by building
    // the field; this guard only keeps absurd spacings from hanging them first.
    if o.field == crate::FieldKind::Flux {
        let h = o.flux_field.charge_spacing_m;
        let area: f64 = o.list.iter().flat_map(|ob| &ob.parts).map(ShapeSpec::surface_area_m2).sum();
        let estimate = area / (h * h);
        // Too big even at the default spacing: the obstacle is to blame, not the spacing.
        if area / (0.25 * 0.25) > MAX_CHARGE_ESTIMATE {
            let parts =
                o.list.iter().enumerate().flat_map(|(i, ob)| ob.parts.iter().enumerate().map(move |(j, p)| (i, j, p)));
            let (i, j, p) =
                parts.max_by(|a, b| a.2.surface_area_m2().total_cmp(&b.2.surface_area_m2())).expect("area > 0");
            return fail(
                format!("obstacles.list[{i}].parts[{j}]"),
                format!(
                    "{:.3e} m^2 of surface: even at charge_spacing_m = 0.25 m the flux field would need about {:.3e} charges, over {MAX_CHARGE_ESTIMATE:.0e}; make it smaller",
                    p.surface_area_m2(),
                    p.surface_area_m2() / 0.0625
                ),
            );
        }
        if estimate > MAX_CHARGE_ESTIMATE {
            return fail(
                "obstacles.flux_field.charge_spacing_m",
                format!(
                    "{h} m is too fine for {area:.1} m^2 of obstacle surface: about {estimate:.3e} surface charges, over {MAX_CHARGE_ESTIMATE:.0e}; raise it (the default is 0.25 m)"
                ),
            );
        }
    }
    let mut names = BTreeSet::new();
    for (i, ob) in o.list.iter().enumerate() {
        let key = format!("obstacles.list[{i}]");
        if !names.insert(ob.name.as_str()) {
            return fail(format!("{key}.name"), format!("duplicate obstacle name `{}`", ob.name));
        }
        positive(&format!("{key}.flux"), ob.flux)?;
        if ob.parts.is_empty() {
            return fail(format!("{key}.parts"), "an obstacle needs at least one part");
        }
        for (j, p) in ob.parts.iter().enumerate() {
            let pk = format!("{key}.parts[{j}]");
            match p {
                ShapeSpec::Cuboid { half_extents_m, .. } => {
                    positive3(&format!("{pk}.half_extents_m"), *half_extents_m)?
                }
                ShapeSpec::Cylinder { radius_m, half_height_m, .. } => {
                    positive(&format!("{pk}.radius_m"), *radius_m)?;
                    positive(&format!("{pk}.half_height_m"), *half_height_m)?;
                }
                ShapeSpec::Ball { radius_m, .. } => positive(&format!("{pk}.radius_m"), *radius_m)?,
            }
        }
    }
    Ok(())
}

fn operator(s: &Scenario) -> Check {
    let op = &s.operator;
    positive("operator.hand.stiffness_n_m", op.hand.stiffness_n_m)?;
    non_negative("operator.hand.damping_n_s_m", op.hand.damping_n_s_m)?;
    positive("operator.hand.max_force_n", op.hand.max_force_n)?;
    positive3("operator.workspace_half_m", op.workspace_half_m)?;
    let d = &op.device;
    positive("operator.device.link_lengths_m[0]", d.link_lengths_m[0])?;
    positive("operator.device.link_lengths_m[1]", d.link_lengths_m[1])?;
    for (i, k) in d.inertia_k.iter().enumerate() {
        positive(&format!("operator.device.inertia_k[{i}]"), *k)?;
    }
    for i in 0..3 {
        if d.joint_min_rad[i] >= d.joint_max_rad[i] {
            return fail(format!("operator.device.joint_max_rad[{i}]"), "must exceed joint_min_rad");
        }
        if !(d.joint_min_rad[i]..=d.joint_max_rad[i]).contains(&d.home_joint_rad[i]) {
            return fail(format!("operator.device.home_joint_rad[{i}]"), "must lie within the joint limits");
        }
        non_negative(&format!("operator.device.joint_damping_n_m_s[{i}]"), d.joint_damping_n_m_s[i])?;
    }
    positive("operator.device.max_joint_difference_rad", d.max_joint_difference_rad)?;
    if (d.home_joint_rad[1] - d.home_joint_rad[2]).abs() >= d.max_joint_difference_rad {
        return fail("operator.device.home_joint_rad", "|theta_2 - theta_3| must stay below max_joint_difference_rad");
    }
    let w = &op.script.waypoints;
    if w.is_empty() {
        return fail("operator.script.waypoints", "needs at least one waypoint");
    }
    for (i, p) in w.iter().enumerate() {
        let key = format!("operator.script.waypoints[{i}]");
        non_negative(&format!("{key}.t_s"), p.t_s)?;
        if i > 0 && p.t_s <= w[i - 1].t_s {
            return fail(format!("{key}.t_s"), "waypoint times must be strictly increasing");
        }
        for k in 0..3 {
            let lim = op.workspace_half_m[k];
            if p.position_m[k].abs() > lim {
                return fail(
                    format!("{key}.position_m[{k}]"),
                    format!("must lie within the stylus workspace, |x| <= {lim} m (operator.workspace_half_m)"),
                );
            }
        }
    }
    Ok(())
}

/// The live input's timeout below the leader's command timeout, and its feedback rate within the
/// haptic rate (used or not, so that switching `operator.input` never uncovers an error).
fn live_input(s: &Scenario) -> Check {
    let l = &s.operator.live;
    let limit = s.failsafe.command_timeout_s;
    if !(l.timeout_s > 0.0 && l.timeout_s < limit) {
        return fail(
            "operator.live.timeout_s",
            format!(
                "must be > 0 and below failsafe.command_timeout_s = {limit} s, so that the target goes home before the leader's own failsafe trips (got {})",
                l.timeout_s
            ),
        );
    }
    let haptic = s.time.haptic_rate_hz;
    if l.feedback_rate_hz == 0 || l.feedback_rate_hz > haptic {
        return fail(
            "operator.live.feedback_rate_hz",
            format!("must be 1 ..= time.haptic_rate_hz = {haptic} Hz (got {})", l.feedback_rate_hz),
        );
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
