//! What the master-leader channel carries (`operator.channel`, `[operator.wave]`;
//! docs/scenario.md, "The wave-variable channel").

use crate::Scenario;
use serde::{Deserialize, Serialize};

/// The master-leader channel (`operator.channel`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Channel {
    /// The paper's scheme: the stylus position q_m goes to the leader (eq. 14, r_s = k_n q_m),
    /// the leader's velocity v_1 comes back into eq. (18).
    #[default]
    LocalDamping,
    /// Niemeyer-Slotine wave variables both ways, with impedance `operator.wave.impedance_n_s_m`.
    Wave,
}

impl Channel {
    pub fn name(self) -> &'static str {
        match self {
            Channel::LocalDamping => "local-damping",
            Channel::Wave => "wave",
        }
    }
}

/// The wave channel's parameters (`[operator.wave]`; used with `operator.channel = "wave"`,
/// checked whatever the channel).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WaveChannel {
    /// The wave impedance b, N s/m (> 0). The default, 2.3 N s/m, is the leader's tracking gain
    /// as the default scenario flies it, k_s + beta: a leader that cannot move then terminates
    /// the channel in its own impedance and reflects no wave back (docs/scenario.md).
    pub impedance_n_s_m: f64,
    /// The wave-energy reservoir that keeps the channel passive under time-varying delays (each
    /// end puts out no more wave energy than arrived); `false` flies plain wave variables.
    pub energy_reservoir: bool,
}

impl Default for WaveChannel {
    fn default() -> Self {
        WaveChannel { impedance_n_s_m: 2.3, energy_reservoir: true }
    }
}

/// `[operator.wave]`: the impedance is > 0 (non-finite numbers are refused at load).
pub fn validate(s: &Scenario) -> Result<(), (String, String)> {
    let b = s.operator.wave.impedance_n_s_m;
    if !(b > 0.0 && b.is_finite()) {
        return Err((
            "operator.wave.impedance_n_s_m".into(),
            format!("must be a finite wave impedance > 0 N s/m (got {b})"),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::load::default_with as load;

    #[test]
    fn the_default_channel_is_local_damping() {
        let s = load(&[]).unwrap();
        assert_eq!(s.operator.channel, Channel::LocalDamping);
        assert_eq!(s.operator.wave, WaveChannel::default());
        let w = load(&["operator.channel=\"wave\"", "operator.wave.impedance_n_s_m=0.7"]).unwrap();
        assert_eq!((w.operator.channel, w.operator.wave.impedance_n_s_m), (Channel::Wave, 0.7));
        assert_eq!(load(&["operator.channel=\"local-damping\""]).unwrap(), s);
    }

    /// Theorem 1 is about eqs (14) and (18): a scenario that the proof covers on local damping is
    /// not covered on the wave channel, and `check` says why.
    #[test]
    fn the_wave_channel_is_not_covered_by_theorem_1() {
        let paper = ["formation.variant=\"paper\"", "formation.topology=\"full\""];
        assert!(crate::coverage::not_covered(&load(&paper).unwrap(), &[]).is_empty());
        let wave = load(&[paper[0], paper[1], "operator.channel=\"wave\""]).unwrap();
        let why = crate::coverage::not_covered(&wave, &[]);
        assert!(why.len() == 1 && why[0].contains("operator.channel = \"wave\""), "{why:?}");
    }

    #[test]
    fn a_bad_channel_or_impedance_is_refused_by_name() {
        for (set, key, allowed) in [
            ("operator.wave.impedance_n_s_m=0", "operator.wave.impedance_n_s_m", "> 0 N s/m"),
            ("operator.wave.impedance_n_s_m=-2", "operator.wave.impedance_n_s_m", "> 0 N s/m"),
            ("operator.wave.impedance_n_s_m=nan", "operator.wave.impedance_n_s_m", ""),
            ("operator.channel=\"waves\"", "operator.channel", "local-damping"),
            ("operator.wave.b=1", "operator.wave", "impedance_n_s_m"),
        ] {
            let e = load(&[set]).unwrap_err();
            assert!(e.contains(key) && e.contains(allowed), "{set}: {e}");
        }
    }
}
