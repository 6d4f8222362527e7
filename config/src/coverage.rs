//! Where the proof of Theorem 1 (eqs 25-45) applies to a scenario, and why not where it does not.
//!
//! The proof assumes: the leader's law -k_s (v_1 - r_s) - alpha_s dv_1/dt (eq. 25) and, for every
//! UAV, eq. (24) with absolute damping -beta_i v_i; the displacement law q_i - q_j - d_ij; the
//! master-leader channel of eqs (14) and (18), with f_m from eq. (18) alone; one fixed undirected graph (H* of eq. 39 is built
//! on its Laplacian L, and the cross terms of eq. 40 cancel only when L is symmetric); delays
//! bounded by Tbar (Assumption 2); and no repulsion between UAVs (`[avoidance]`), a term eq. (19)
//! does not have. A run that breaks
//! one of these is not covered, whatever the conditions of (22) evaluate to.

use crate::{ControllerVariant, FormationLaw, LossModel, Scenario, TopologyMode};
use teleswarm_proto::PeerId;

/// For each UAV id, the ids it hears.
pub type Graph = Vec<(u16, Vec<u16>)>;

/// Why the proof does not cover the scenario flown on `graphs` (every graph it can fly at t = 0,
/// each with a label); empty when it does.
pub fn not_covered(s: &Scenario, graphs: &[(String, Graph)]) -> Vec<String> {
    let mut why = Vec::new();
    if s.formation.variant == ControllerVariant::Default {
        why.push(
            "formation.variant = \"default\": every UAV damps v_i - r_hat_i, relative to a reference relayed \
             down the graph; the proof (eqs 37-45) has absolute damping -beta_i v_i only"
                .to_string(),
        );
    }
    if s.operator.channel == crate::Channel::Wave {
        why.push(
            "operator.channel = \"wave\": the master and the leader exchange wave variables, not q_m and v_1; \
             the proof is for eqs (14) and (18) (conditions 22.1-22.2 are about k_m, which this channel does not use)"
                .to_string(),
        );
    }
    if s.operator.feedback == crate::Feedback::SwarmForce {
        why.push(
            "operator.feedback = \"swarm-force\": f_m adds the UAVs' reported environment force to eq. (18); \
             the proof (eqs 25-45) is for eq. (18) alone, and an added force on the master that comes from \
             the environment through a delayed channel is a term it does not bound"
                .to_string(),
        );
    }
    if s.formation.law == FormationLaw::Distance {
        why.push(
            "formation.law = \"distance\": the proof (eqs 39-45) is for the displacement law; the vertex \
             conditions use the law linearised at the desired shape, a local figure"
                .to_string(),
        );
    }
    for (label, g) in graphs {
        if let Some((i, j)) = one_way_arc(g) {
            why.push(format!(
                "the {label} graph is directed (uav{i} hears uav{j}, uav{j} does not hear uav{i}): \
                 eq. (39) needs the symmetric Laplacian of an undirected graph"
            ));
        }
    }
    if s.formation.topology != TopologyMode::Full {
        why.push(format!(
            "formation.topology = \"{}\": the graph switches in flight (from the bootstrap graph to the \
             negotiated one at the first switch, and at every re-negotiation); the proof holds one graph \
             fixed (H* of eq. 39 is built on its Laplacian)",
            s.formation.topology.name()
        ));
    }
    if let Some(key) = lossy_link(s) {
        why.push(format!(
            "{key} loses messages: the age of the newest sample a controller holds is then not bounded by \
             delay_bound_s (Assumption 2)"
        ));
    }
    if s.avoidance.active() {
        why.push(format!(
            "avoidance.enabled = true: the repulsion between UAVs closer than avoidance.radius_m = {} m is a \
             force eq. (19) does not have, and it can act whenever a pair comes that close; the proof \
             (eqs 25-45) has no such term (avoidance.enabled = false removes it)",
            s.avoidance.radius_m
        ));
    }
    if !s.faults.is_empty() {
        why.push(format!(
            "the scenario has {} [[faults]]: link faults and kills change the graph and the delays the proof bounds",
            s.faults.len()
        ));
    }
    why
}

/// An arc i <- j (i hears j) whose reverse is missing, if any.
pub fn one_way_arc(g: &[(u16, Vec<u16>)]) -> Option<(u16, u16)> {
    let hears = |i: u16, j: u16| g.iter().any(|(k, ns)| *k == i && ns.contains(&j));
    g.iter().flat_map(|(i, ns)| ns.iter().map(move |&j| (*i, j))).find(|&(i, j)| !hears(j, i))
}

/// The dotted key of the first link of the scenario that can lose a message.
fn lossy_link(s: &Scenario) -> Option<String> {
    let lossy = |l: &LossModel| *l != LossModel::None;
    let n = &s.network;
    if let Some(i) = n.links.iter().position(|l| lossy(&l.loss)) {
        return Some(format!("network.links[{i}]"));
    }
    let ids = s.uav_ids();
    let used = |class: &str| match class {
        "master_to_leader" => ids.iter().any(|&i| lossy(&s.link_spec(PeerId::Operator, PeerId::Uav(i)).loss)),
        "leader_to_master" => ids.iter().any(|&i| lossy(&s.link_spec(PeerId::Uav(i), PeerId::Operator).loss)),
        _ => {
            ids.iter().any(|&i| ids.iter().any(|&j| i != j && lossy(&s.link_spec(PeerId::Uav(i), PeerId::Uav(j)).loss)))
        }
    };
    ["master_to_leader", "leader_to_master", "uav_to_uav"].into_iter().find(|c| used(c)).map(|c| format!("network.{c}"))
}
