//! Theorem 1 (eq. 22 / 36 / 45) for a scenario's gains, delay bounds and graph, with margins.
//!
//! With P = p I and Q = q I the two master/leader matrix inequalities become scalar. For each
//! vertex two damping conditions are reported, labelled:
//! - `paper (45)`: beta_i > (delta+eps) k_c / 2 * l_ii + 1/(2 delta) sum_j w_ij Tbar_ji^2 - k_v
//! - `conservative`: beta_i > (k_c / 2) sum_j a_ij (Tbar_ij + Tbar_ji), re-derived from the
//!   position-coupling part of the proof without the unjustified -k_v term (ERRATA).
//!
//! Delay indices follow ERRATA: agent i uses samples sent by j, so its delay is the j -> i link's.

use crate::{FormationLaw, Scenario};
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

pub fn theorem1(s: &Scenario, graph: &[(u16, Vec<u16>)]) -> StabilityReport {
    let g = &s.gains;
    let st = &s.stability;
    let leader = PeerId::Uav(s.formation.leader);
    let t_m1 = s.link_spec(PeerId::Operator, leader).delay_bound_s;
    let t_1m = s.link_spec(leader, PeerId::Operator).delay_bound_s;
    let m = s.airframe.mass_kg;
    let c1 = -g.alpha_m + t_m1 * st.q + t_1m * g.k_m * g.k_m / (4.0 * st.p);
    let c2 = -(m + g.alpha_s) / (g.k_n * g.k_s) + t_1m * st.p + t_m1 * g.k_m * g.k_m / (4.0 * st.q);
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
            let sum_sq: f64 = ns.iter().map(|&j| bound(j, *i).powi(2)).sum();
            let sum_rt: f64 = ns.iter().map(|&j| bound(*i, j) + bound(j, *i)).sum();
            let l_ii = ns.len() as f64;
            VertexCondition {
                id: *i,
                degree: ns.len(),
                beta: g.beta,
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
    }
}
