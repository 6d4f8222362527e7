//! What the operator's feedback force is built from (`operator.feedback`,
//! `[operator.swarm_force]`; docs/scenario.md, "Feeling the swarm's environment").

use crate::{Channel, Scenario};
use serde::{Deserialize, Serialize};

/// The feedback force's source (`operator.feedback`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Feedback {
    /// Eq. (18) as the paper writes it: f_m from q_m and the leader's velocity v_1 only.
    #[default]
    LeaderVelocity,
    /// Eq. (18) plus gain x the sum of the avoidance-field forces every UAV reports to the
    /// operator (EnvironmentReport messages, through netem): Fig. 18(d)'s f_s on the hand.
    SwarmForce,
}

impl Feedback {
    pub fn name(self) -> &'static str {
        match self {
            Feedback::LeaderVelocity => "leader-velocity",
            Feedback::SwarmForce => "swarm-force",
        }
    }
}

/// The swarm-force term's parameters (`[operator.swarm_force]`; used with
/// `operator.feedback = "swarm-force"`, checked whatever the feedback).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SwarmForceFeedback {
    /// k_e: newtons on the hand per newton of summed environment force on the swarm (>= 0).
    pub gain: f64,
    /// How often each UAV sends its environment force to the operator, Hz.
    pub report_rate_hz: u32,
    /// A report sent longer ago than this no longer counts (its UAV adds nothing), s: so a UAV
    /// whose reports stop (loss, a dead link, a crash) stops pushing on the hand. The default,
    /// 1.5 s, exceeds the default delay bound to the operator (1.2 s) plus one report period, so
    /// that on a lossless link within its bound no report of a live UAV ever expires.
    pub max_age_s: f64,
}

impl Default for SwarmForceFeedback {
    fn default() -> Self {
        SwarmForceFeedback { gain: 1.0, report_rate_hz: 50, max_age_s: 1.5 }
    }
}

/// `operator.feedback` and `[operator.swarm_force]`: a finite gain >= 0, a report rate within the
/// control rate (the force changes no faster), an age limit longer than one report period; and
/// `swarm-force` only on the local-damping channel.
pub fn validate(s: &Scenario) -> Result<(), (String, String)> {
    let f = &s.operator.swarm_force;
    let fail = |key: &str, problem: String| Err((format!("operator.swarm_force.{key}"), problem));
    if !(f.gain >= 0.0 && f.gain.is_finite()) {
        return fail("gain", format!("must be a finite gain >= 0 (N on the hand per N on the swarm; got {})", f.gain));
    }
    let control = s.time.control_rate_hz;
    if f.report_rate_hz == 0 || f.report_rate_hz > control {
        return fail(
            "report_rate_hz",
            format!("must be 1 ..= time.control_rate_hz = {control} Hz (got {})", f.report_rate_hz),
        );
    }
    let period = 1.0 / f.report_rate_hz as f64;
    if f.max_age_s.is_nan() || f.max_age_s <= period {
        return fail(
            "max_age_s",
            format!(
                "must exceed one report period, 1 / report_rate_hz = {period} s, or every report expires \
                 before the next is sent (got {})",
                f.max_age_s
            ),
        );
    }
    if s.operator.feedback == Feedback::SwarmForce && s.operator.channel == Channel::Wave {
        return Err((
            "operator.feedback".into(),
            "\"swarm-force\" needs operator.channel = \"local-damping\": on the wave channel the force on the \
             hand is decoded from the returned wave, and an added force would break the channel's energy \
             books; use operator.feedback = \"leader-velocity\" with the wave channel"
                .into(),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::load::default_with as load;

    #[test]
    fn the_default_feedback_is_the_leader_velocity() {
        let s = load(&[]).unwrap();
        assert_eq!(s.operator.feedback, Feedback::LeaderVelocity);
        assert_eq!(s.operator.swarm_force, SwarmForceFeedback::default());
        let w = load(&["operator.feedback=\"swarm-force\"", "operator.swarm_force.gain=0.5"]).unwrap();
        assert_eq!((w.operator.feedback, w.operator.swarm_force.gain), (Feedback::SwarmForce, 0.5));
        assert_eq!(load(&["operator.feedback=\"leader-velocity\""]).unwrap(), s);
    }

    #[test]
    fn bad_swarm_force_settings_name_the_key_and_what_is_allowed() {
        for (set, allowed) in [
            (&["operator.swarm_force.gain=-1"][..], "finite gain >= 0"),
            (&["operator.swarm_force.report_rate_hz=0"], "1 ..= time.control_rate_hz = 200 Hz"),
            (&["operator.swarm_force.report_rate_hz=201"], "1 ..= time.control_rate_hz = 200 Hz"),
            (&["operator.swarm_force.max_age_s=0.02"], "must exceed one report period, 1 / report_rate_hz = 0.02 s"),
            (&["operator.feedback=\"swarm-force\"", "operator.channel=\"wave\""], "needs operator.channel"),
            (&["operator.feedback=\"everything\""], "operator.feedback"),
        ] {
            let e = load(set).unwrap_err();
            let key = set[0].split('=').next().unwrap();
            assert!(e.contains(key) && e.contains(allowed), "{set:?}: {e}");
        }
        assert!(load(&["operator.channel=\"wave\""]).is_ok(), "the wave channel with the paper's feedback");
        assert!(load(&["operator.swarm_force.max_age_s=0.021", "operator.swarm_force.gain=0"]).is_ok());
    }
}
