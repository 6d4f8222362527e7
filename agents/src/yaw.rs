//! The yaw consensus: eqs (20)-(21) as corrected in ERRATA, at the control rate.
//!
//! Eq. (21) as printed sets an angular acceleration equal to an inverse inertia times a force,
//! which is dimensionally inconsistent. Implemented instead, per UAV i (ERRATA):
//!
//! ```text
//!   J_psi psi_ddot_r,i = tau_s,i + tau_e,i                                         (eq. 20)
//!   tau_s,i = -k_psi sum_{j in N_i} wrap(psi_r,i - psi_j(t - T_ij))
//!             - [leader] k_psi^L wrap(psi_r,i - psi_L) - b_psi psi_dot_r,i
//!   tau_e,i = l e3 . (b1_i x f_i^e)                                                (eq. 21, corrected)
//! ```
//!
//! * psi_r,i is UAV i's yaw reference; the attitude loop (attitude.rs) tracks it as the heading
//!   b1c, so the airframe's own yaw axis, J_psi psi_ddot = tau_psi of the rotors (eq. 67), follows
//!   it within the loop's yaw bandwidth. psi_j is neighbour j's measured yaw as it last reported it
//!   (UavState.yaw_rad, sent at t - T_ij): the same delayed samples eq. (19) uses.
//! * wrap takes a difference into (-pi, pi]: a yaw of 3.1 and one of -3.1 are 0.083 rad apart.
//! * The leader's reference psi_L is `attitude.yaw_reference_rad`: the Omni's rotational part is
//!   unilateral (section 5.1), so no yaw comes from the operator.
//! * tau_e: f_i^e, the avoidance field's force (virtual, a control term like in eq. 19), is taken
//!   to act at a point l ahead of the centre on the body x axis b1 = R e1. A force through the
//!   centre has no moment; with the lever arm the nose turns toward the field's push, i.e. away
//!   from the obstacle (|tau_e| <= l |f^e|, so the yaw stays bounded while the field acts).
//! * With every yaw equal, no leader offset and no field, tau_s = tau_e = 0 and psi_r stays put
//!   exactly: the law cannot move a formation that already agrees.
//!
//! Integrated by semi-implicit Euler at the control period (validated stable, config/src/yaw.rs).

use nalgebra::Vector3;
use std::f64::consts::{PI, TAU};
use teleswarm_config::{Scenario, YawConsensus};

/// `a` as an angle in (-pi, pi].
pub fn wrap(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w <= -PI { w + TAU } else { w }
}

/// tau_e of eq. (21) as corrected: the yaw moment of `force` (inertial, N) applied `lever_arm_m`
/// ahead of the centre along the body x axis `b1` (inertial, unit), e3 . (l b1 x f).
pub fn environment_torque(lever_arm_m: f64, b1: &Vector3<f64>, force: &Vector3<f64>) -> f64 {
    lever_arm_m * (b1.x * force.y - b1.y * force.x)
}

/// One UAV's yaw reference and its law.
#[derive(Clone, Debug)]
pub struct YawLaw {
    inertia_kg_m2: f64,
    gains: YawConsensus,
    /// psi_L; it steers only while this UAV leads.
    leader_reference_rad: f64,
    is_leader: bool,
    psi_rad: f64,
    rate_rad_s: f64,
}

impl YawLaw {
    /// UAV `id` of `scenario`: its reference starts at its initial yaw, at rest.
    pub fn new(scenario: &Scenario, id: u16) -> Self {
        let initial = scenario.uavs.iter().find(|u| u.id == id).map_or(0.0, |u| u.initial_yaw_rad);
        let mut law = Self::from_gains(&scenario.yaw, scenario.airframe.inertia_kg_m2[2], initial);
        law.leader_reference_rad = scenario.attitude.yaw_reference_rad;
        law.is_leader = id == scenario.formation.leader;
        law
    }

    /// A follower with `gains`, yaw inertia `inertia_kg_m2`, starting at `psi_rad` at rest.
    pub fn from_gains(gains: &YawConsensus, inertia_kg_m2: f64, psi_rad: f64) -> Self {
        YawLaw {
            inertia_kg_m2,
            gains: gains.clone(),
            leader_reference_rad: 0.0,
            is_leader: false,
            psi_rad: wrap(psi_rad),
            rate_rad_s: 0.0,
        }
    }

    /// From now on this UAV leads (after a hand-over too) and holds `psi_l_rad`, or follows.
    pub fn set_leader(&mut self, leader: bool, psi_l_rad: f64) {
        self.is_leader = leader;
        self.leader_reference_rad = psi_l_rad;
    }

    /// psi_r, the yaw the attitude loop holds, rad in (-pi, pi].
    pub fn reference(&self) -> f64 {
        self.psi_rad
    }

    /// psi_dot_r, rad/s.
    pub fn rate(&self) -> f64 {
        self.rate_rad_s
    }

    /// tau_s of eq. (20): the consensus over the neighbours' reported yaws, the leader's pull
    /// toward psi_L, and the damping.
    pub fn control_torque(&self, neighbour_yaws: impl IntoIterator<Item = f64>) -> f64 {
        let g = &self.gains;
        let mut tau: f64 =
            neighbour_yaws.into_iter().map(|psi_j| -g.consensus_gain_n_m_rad * wrap(self.psi_rad - psi_j)).sum();
        if self.is_leader {
            tau -= g.leader_gain_n_m_rad * wrap(self.psi_rad - self.leader_reference_rad);
        }
        tau - g.damping_n_m_s_rad * self.rate_rad_s
    }

    /// Advances the reference by `h_s` under tau_s + tau_e (`tau_e_n_m`), eq. (20).
    pub fn step(&mut self, h_s: f64, neighbour_yaws: impl IntoIterator<Item = f64>, tau_e_n_m: f64) {
        let tau = self.control_torque(neighbour_yaws) + tau_e_n_m;
        self.rate_rad_s += h_s * tau / self.inertia_kg_m2;
        self.psi_rad = wrap(self.psi_rad + h_s * self.rate_rad_s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::VecDeque;

    const J: f64 = 4.8e-3;
    const H: f64 = 0.005;

    fn gains() -> YawConsensus {
        YawConsensus::default()
    }

    /// Agents on `arcs` (listener, source, constant delay in steps), stepped together for `t_s`;
    /// each hears its sources' yaws `delay` steps old (the first yaw before the history starts).
    /// `observe` sees every agent's reference after every step.
    fn simulate(agents: &mut [YawLaw], arcs: &[(usize, usize, usize)], t_s: f64, mut observe: impl FnMut(&[YawLaw])) {
        let mut history: Vec<VecDeque<f64>> = agents.iter().map(|a| VecDeque::from([a.reference()])).collect();
        for _ in 0..(t_s / H).round() as usize {
            let heard: Vec<Vec<f64>> = (0..agents.len())
                .map(|i| {
                    let h = |&(_, s, d): &(usize, usize, usize)| {
                        let past = &history[s];
                        past[past.len().saturating_sub(1 + d)]
                    };
                    arcs.iter().filter(|a| a.0 == i).map(h).collect()
                })
                .collect();
            for (a, yaws) in agents.iter_mut().zip(heard) {
                a.step(H, yaws, 0.0);
            }
            for (past, a) in history.iter_mut().zip(agents.iter()) {
                past.push_back(a.reference());
            }
            observe(agents);
        }
    }

    #[test]
    fn wrap_takes_the_short_way_round() {
        assert!((wrap(3.1 - (-3.1)) - (6.2 - TAU)).abs() < 1e-12);
        assert_eq!(wrap(PI), PI);
        assert_eq!(wrap(-PI), PI);
        assert_eq!(wrap(0.0), 0.0);
        assert!((wrap(7.0 * PI + 0.25) - (-PI + 0.25)).abs() < 1e-12);
        // A yaw of 3.1 hearing one of -3.1 is pulled up, across pi, by k 0.083 rad.
        let a = YawLaw::from_gains(&gains(), J, 3.1);
        let tau = a.control_torque([-3.1]);
        assert!((tau - gains().consensus_gain_n_m_rad * (TAU - 6.2)).abs() < 1e-15, "{tau}");
    }

    #[test]
    fn the_average_is_preserved_on_a_symmetric_graph_without_delay() {
        // A ring of four, both directions, no leader, no field: sum_i J psi_dot_i decays as
        // exp(-b t / J) from 0, so sum_i psi_i is constant, and everyone meets at the mean.
        let start = [0.9, -0.4, 0.3, -1.1];
        let mean = start.iter().sum::<f64>() / 4.0;
        let mut agents: Vec<YawLaw> = start.iter().map(|&p| YawLaw::from_gains(&gains(), J, p)).collect();
        let arcs: Vec<(usize, usize, usize)> =
            (0..4).flat_map(|i| [(i, (i + 1) % 4, 0), ((i + 1) % 4, i, 0)]).collect();
        let mut drift = 0.0f64;
        simulate(&mut agents, &arcs, 150.0, |a| {
            drift = drift.max((a.iter().map(YawLaw::reference).sum::<f64>() / 4.0 - mean).abs());
        });
        assert!(drift < 1e-12, "the mean moved by {drift:e}");
        for a in &agents {
            assert!((a.reference() - mean).abs() < 1e-6, "{} vs the mean {mean}", a.reference());
        }
    }

    #[test]
    fn two_agents_with_constant_delays_agree_and_the_leader_sets_the_yaw() {
        // The delay bound of the paper, 1.2 s, one way; 0.8 s the other.
        let (d12, d21) = ((1.2 / H) as usize, (0.8 / H) as usize);
        let arcs = [(0, 1, d12), (1, 0, d21)];
        // Without a leader: they meet somewhere.
        let mut pair = [YawLaw::from_gains(&gains(), J, 1.5), YawLaw::from_gains(&gains(), J, -2.0)];
        simulate(&mut pair, &arcs, 300.0, |_| {});
        let gap = wrap(pair[0].reference() - pair[1].reference()).abs();
        assert!(gap < 1e-6 && pair[0].rate().abs() < 1e-6, "gap {gap:e}");
        // With agent 0 leading toward psi_L = 1.0: both end there, and on the way neither
        // leaves the arc [-1.0, 1.5] of the starts and psi_L by more than 0.05 rad (the default
        // gains are overdamped).
        let mut pair = [YawLaw::from_gains(&gains(), J, 1.5), YawLaw::from_gains(&gains(), J, -1.0)];
        pair[0].set_leader(true, 1.0);
        let (mut low, mut high) = (0.0f64, 0.0f64);
        simulate(&mut pair, &arcs, 300.0, |a| {
            for l in a {
                (low, high) = (low.min(l.reference()), high.max(l.reference()));
            }
        });
        for a in &pair {
            assert!((a.reference() - 1.0).abs() < 1e-6, "{} vs psi_L = 1", a.reference());
        }
        assert!(low > -1.05 && high < 1.55, "the yaws left the arc [-1, 1.5]: [{low}, {high}]");
    }

    #[test]
    fn yaws_either_side_of_pi_meet_across_it_not_through_zero() {
        let mut pair = [YawLaw::from_gains(&gains(), J, 3.1), YawLaw::from_gains(&gains(), J, -3.1)];
        let mut nearest_zero = PI;
        simulate(&mut pair, &[(0, 1, 0), (1, 0, 0)], 60.0, |a| {
            nearest_zero = a.iter().map(|l| l.reference().abs()).fold(nearest_zero, f64::min);
        });
        assert!(nearest_zero > 3.09, "a yaw swung through zero: |psi| fell to {nearest_zero}");
        assert!(wrap(pair[0].reference() - pair[1].reference()).abs() < 1e-6);
        assert!((pair[0].reference().abs() - PI).abs() < 1e-6, "they meet at pi: {}", pair[0].reference());
    }

    #[test]
    fn a_side_force_turns_the_nose_to_the_closed_form_equilibrium() {
        // tau_e = l e3 . (b1 x f): nose along x, force along +y: positive (turns toward +y).
        let f = Vector3::new(0.0, 0.8, 0.0);
        assert!((environment_torque(0.02, &Vector3::x(), &f) - 0.016).abs() < 1e-15);
        assert_eq!(environment_torque(0.02, &Vector3::x(), &Vector3::new(3.0, 0.0, -2.0)), 0.0);
        // A lone leader (psi_L = 0) under that constant force settles where
        // k_L psi = l F cos(psi), solved here by bisection.
        let g = gains();
        let (l, k) = (g.lever_arm_m, g.leader_gain_n_m_rad);
        let (mut lo, mut hi) = (0.0, PI / 2.0);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if k * mid < l * f.y * mid.cos() { lo = mid } else { hi = mid }
        }
        let mut leader = YawLaw::from_gains(&g, J, 0.0);
        leader.set_leader(true, 0.0);
        for _ in 0..(60.0 / H) as usize {
            let b1 = Vector3::new(leader.reference().cos(), leader.reference().sin(), 0.0);
            leader.step(H, [], environment_torque(l, &b1, &f));
        }
        assert!((leader.reference() - lo).abs() < 1e-9, "{} vs {lo}", leader.reference());
        assert!(lo > 0.05, "the field turns the nose measurably: {lo}");
    }

    #[test]
    fn an_agreeing_formation_stays_exactly_put() {
        let mut a = YawLaw::from_gains(&gains(), J, 0.0);
        a.set_leader(true, 0.0);
        for _ in 0..1000 {
            a.step(H, [0.0, 0.0, 0.0], 0.0);
        }
        assert_eq!((a.reference(), a.rate()), (0.0, 0.0));
    }
}
