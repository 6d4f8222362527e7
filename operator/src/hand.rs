//! The scripted human: a hand holding the stylus, modelled as a spring-damper that pulls it toward
//! the script, f_h = K (p_ref - q_m) + B (pdot_ref - qdot_m), no stronger than a hand can push.
//! Being a force, not a position, it lets the feedback f_m move the stylus as it would a real hand.

use crate::controller::saturate;
use crate::error::{non_negative, positive};
use crate::{OperatorError, StylusReference};
use nalgebra::Vector3;
use teleswarm_config::{HandParams, StylusScript};

#[derive(Clone, Debug, PartialEq)]
pub struct ScriptedHand {
    stiffness: f64,
    damping: f64,
    max_force: f64,
    reference: StylusReference,
}

impl ScriptedHand {
    pub fn new(params: &HandParams, script: &StylusScript) -> Result<Self, OperatorError> {
        // Zero stiffness is allowed here (a hand that lets go); the scenario loader asks for more.
        non_negative("operator.hand.stiffness_n_m", &[params.stiffness_n_m])?;
        non_negative("operator.hand.damping_n_s_m", &[params.damping_n_s_m])?;
        positive("operator.hand.max_force_n", &[params.max_force_n])?;
        Ok(ScriptedHand {
            stiffness: params.stiffness_n_m,
            damping: params.damping_n_s_m,
            max_force: params.max_force_n,
            reference: StylusReference::new(script)?,
        })
    }

    /// (p_ref, pdot_ref) at `t` seconds, world axes.
    pub fn reference(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        self.reference.sample(t)
    }

    /// The hand's force on the stylus at `t` seconds, world axes, N.
    pub fn force(&self, t: f64, q_m: &Vector3<f64>, q_m_dot: &Vector3<f64>) -> Vector3<f64> {
        let (p, v) = self.reference.sample(t);
        self.force_toward(&p, &v, q_m, q_m_dot)
    }

    /// The same spring-damper toward another reference (p, pdot): a live target (`live.rs`).
    pub fn force_toward(
        &self,
        p: &Vector3<f64>,
        v: &Vector3<f64>,
        q_m: &Vector3<f64>,
        q_m_dot: &Vector3<f64>,
    ) -> Vector3<f64> {
        saturate(self.stiffness * (p - q_m) + self.damping * (v - q_m_dot), self.max_force)
    }
}
