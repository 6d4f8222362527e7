//! Theorem 1 (eq. 22 / 36 / 45) for a scenario's gains, delay bounds and graph, with margins.
//!
//! With P = p I and Q = q I the two master/leader matrix inequalities become scalar. For each
//! vertex two damping conditions are reported, labelled:
//! - `paper (45)`: beta_i > (delta+eps) k_c / 2 * l_ii + 1/(2 delta) sum_j w_ij Tbar_ji^2 - k_v
//! - `conservative`: beta_i > (k_c / 2) sum_j a_ij (Tbar_ij + Tbar_ji), re-derived from the
//!   position-coupling part of the proof without the unjustified -k_v term (ERRATA).
//!
//! Delay indices follow ERRATA: agent i uses samples sent by j, so its delay is the j -> i link's.
//!
//! The conditions are evaluated for the law as flown: in the `default` variant the leader's
//! damping -beta (v_1 - r_s) is relative to its command, so it adds to the tracking gain (k_s +
//! beta in (22.2)) and leaves the leader no absolute damping (beta_1 = 0 in its vertex
//! condition). Whether the proof covers the run at all is config/src/coverage.rs.

use crate::{ControllerVariant, FormationLaw, Scenario};
use teleswarm_proto::PeerId;

#[derive(Clone, Debug, PartialEq)]
pub struct MasterCondition {
    pub label: &'static str,
    /// The left-hand side; the condition holds when it is < 0. The margin is its negation.
    pub value: f64,
}

impl MasterCondition {
    pub fn holds(&self) -> bool {
        self.value < 0.0
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct VertexCondition {
    pub id: u16,
    /// l_ii: the number of neighbours i hears.
    pub degree: usize,
    pub beta: f64,
    pub paper_required: f64,
    pub conservative_required: f64,
}

impl VertexCondition {
    pub fn paper_margin(&self) -> f64 {
        self.beta - self.paper_required
    }
    pub fn conservative_margin(&self) -> f64 {
        self.beta - self.conservative_required
    }
    pub fn holds(&self) -> bool {
        self.paper_margin() > 0.0 && self.conservative_margin() > 0.0
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct StabilityReport {
    pub master: Vec<MasterCondition>,
    pub vertices: Vec<VertexCondition>,
    /// The position gain used in the vertex conditions, and where it comes from.
    pub position_gain: f64,
    pub position_gain_note: &'static str,
    /// The leader's velocity-tracking gain as flown (k_s of eq. 19, plus beta in the `default`
    /// variant), and where it comes from.
    pub tracking_gain: f64,
    pub tracking_gain_note: &'static str,
}

impl StabilityReport {
    pub fn all_hold(&self) -> bool {
        self.master.iter().all(MasterCondition::holds) && self.vertices.iter().all(VertexCondition::holds)
    }
}

/// The graph the formation uses: for each UAV id, the ids it hears. `full`: everyone.
pub fn full_graph(s: &Scenario) -> Vec<(u16, Vec<u16>)> {
    let ids = s.uav_ids();
    ids.iter().map(|&i| (i, ids.iter().copied().filter(|&j| j != i).collect())).collect()
}

/// The conditions of Theorem 1 for `s` on `graph` (for each UAV, the UAVs it hears), for the law
/// as flown ([`leader_as_flown`]).
pub fn theorem1(s: &Scenario, graph: &[(u16, Vec<u16>)]) -> StabilityReport {
    let g = &s.gains;
    let st = &s.stability;
    let leader = PeerId::Uav(s.formation.leader);
    let t_m1 = s.link_spec(PeerId::Operator, leader).delay_bound_s;
    let t_1m = s.link_spec(leader, PeerId::Operator).delay_bound_s;
    let m = s.airframe.mass_kg;
    let (k_s, k_s_note, leader_beta) = leader_as_flown(s);
    let c1 = -g.alpha_m + t_m1 * st.q + t_1m * g.k_m * g.k_m / (4.0 * st.p);
    let c2 = -(m + g.alpha_s) / (g.k_n * k_s) + t_1m * st.p + t_m1 * g.k_m * g.k_m / (4.0 * st.q);
    let (k_c, note) = match s.formation.law {
        FormationLaw::Displacement => (g.k_c, "k_c (displacement law)"),
        FormationLaw::Distance => {
            let dmax = graph
                .iter()
                .flat_map(|(i, ns)| ns.iter().map(move |&j| (*i, j)))
                .map(|(i, j)| s.desired_distance(i, j))
                .fold(0.0, f64::max);
            (2.0 * g.k_d * dmax * dmax, "2 k_d max|d_ij|^2 (distance law linearised at the desired shape)")
        }
    };
    let vertices = graph
        .iter()
        .map(|(i, ns)| {
            let bound = |a: u16, b: u16| s.link_spec(PeerId::Uav(a), PeerId::Uav(b)).delay_bound_s;
            // `+ 0.0`: an empty f64 sum is -0.0, which would print as "-0.000".
            let sum_sq: f64 = ns.iter().map(|&j| bound(j, *i).powi(2)).sum::<f64>() + 0.0;
            let sum_rt: f64 = ns.iter().map(|&j| bound(*i, j) + bound(j, *i)).sum::<f64>() + 0.0;
            let l_ii = ns.len() as f64;
            VertexCondition {
                id: *i,
                degree: ns.len(),
                beta: if *i == s.formation.leader { leader_beta } else { g.beta },
                paper_required: (st.delta + st.epsilon) * k_c / 2.0 * l_ii + sum_sq / (2.0 * st.delta) - g.k_v,
                conservative_required: k_c / 2.0 * sum_rt,
            }
        })
        .collect();
    StabilityReport {
        master: vec![
            MasterCondition { label: "(22.1) -alpha_m + Tbar_m1 q + Tbar_1m k_m^2 / (4 p) < 0", value: c1 },
            MasterCondition {
                label: "(22.2) -(m + alpha_s)/(k_n k_s) + Tbar_1m p + Tbar_m1 k_m^2 / (4 q) < 0",
                value: c2,
            },
        ],
        vertices,
        position_gain: k_c,
        position_gain_note: note,
        tracking_gain: k_s,
        tracking_gain_note: k_s_note,
    }
}

/// The leader's law as flown, in the proof's terms: its tracking gain (the k_s of (22.2)), where
/// that comes from, and its absolute damping (the beta_1 of its vertex condition, eq. 45).
/// `default` variant: -k_s (v_1 - r_s) - beta (v_1 - r_s) = -(k_s + beta)(v_1 - r_s), no absolute
/// damping; `paper` variant: -k_s (v_1 - r_s) - beta v_1, as eq. (19) has it.
pub fn leader_as_flown(s: &Scenario) -> (f64, &'static str, f64) {
    let g = &s.gains;
    match s.formation.variant {
        ControllerVariant::Default => {
            (g.k_s + g.beta, "k_s + beta (the default variant's damping -beta (v_1 - r_s) tracks r_s)", 0.0)
        }
        ControllerVariant::Paper => (g.k_s, "k_s (the paper variant damps v_1 itself)", g.beta),
    }
}

/// Whether some P = p I, Q = q I (p, q > 0) satisfies both (22.1) and (22.2), for the gains as
/// flown: writing a = Tbar_m1, b = Tbar_1m, c = k_m^2 / 4, A = alpha_m, B = (m + alpha_s)/(k_n k)
/// (k the tracking gain), the two read a q + b c / p < A and b p + a c / q < B. Eliminating q
/// leaves (A - b c / p)(B - b p) > a^2 c, whose left side peaks at p = sqrt(c B / A) at
/// (sqrt(A B) - b sqrt(c))^2: feasible iff sqrt(A B) > (a + b) sqrt(c), i.e.
/// alpha_m (m + alpha_s) > k_n k (Tbar_m1 + Tbar_1m)^2 k_m^2 / 4.
#[derive(Clone, Debug, PartialEq)]
pub struct MasterFeasibility {
    /// alpha_m (m + alpha_s), kg N s/m.
    pub have: f64,
    /// k_n k (Tbar_m1 + Tbar_1m)^2 k_m^2 / 4: `have` must exceed it.
    pub need: f64,
    /// The p at which (22.2)'s room is largest once (22.1) is met, sqrt(c B / A).
    pub best_p: f64,
}

impl MasterFeasibility {
    /// Some P = p I, Q = q I meets both (22.1) and (22.2).
    pub fn feasible(&self) -> bool {
        self.have > self.need
    }
}

/// [`MasterFeasibility`] of the scenario's gains and delay bounds, for the law as flown.
pub fn master_feasibility(s: &Scenario) -> MasterFeasibility {
    let g = &s.gains;
    let leader = PeerId::Uav(s.formation.leader);
    let a = s.link_spec(PeerId::Operator, leader).delay_bound_s;
    let b = s.link_spec(leader, PeerId::Operator).delay_bound_s;
    let (k, _, _) = leader_as_flown(s);
    let mass = s.airframe.mass_kg + g.alpha_s;
    let c = g.k_m * g.k_m / 4.0;
    MasterFeasibility {
        have: g.alpha_m * mass,
        need: g.k_n * k * (a + b).powi(2) * c,
        best_p: (c * mass / (g.k_n * k) / g.alpha_m).sqrt(),
    }
}
