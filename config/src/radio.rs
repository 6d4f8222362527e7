//! `[radio]`: the first-order radio model of the energy ledger (eqs 48-49 as corrected in ERRATA), how
//! messages go on the air, and where the operator's ground station is.

use serde::{Deserialize, Serialize};
use teleswarm_proto::{Radio, RadioMode, RadioModel};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RadioConfig {
    /// `unicast`: one transmission per destination; `broadcast`: the messages of one step with the
    /// same body are one transmission, costed at the farthest recipient.
    pub mode: RadioMode,
    /// l, the length of every message in bits (the paper uses 400). Absent: the real encoded size
    /// of each envelope (docs/wire.md).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub message_bits: Option<u64>,
    /// E_elec (ERRATA: 50 nJ/bit).
    pub e_elec_j_per_bit: f64,
    /// eps_fs, the free-space amplifier (ERRATA: 10 pJ/bit/m^2; the paper's "10 J" is a typo).
    pub eps_fs_j_per_bit_m2: f64,
    /// eps_mp, the multipath amplifier (ERRATA: 0.0013 pJ/bit/m^4), used from d0 = sqrt(eps_fs/eps_mp).
    pub eps_mp_j_per_bit_m4: f64,
    /// Where the operator's radio is (world frame). The paper does not say; the origin of the world
    /// frame, near where the formation starts, is the default.
    pub ground_station_m: [f64; 3],
    /// The radio range, if there is one: `teleswarm topology --scenario` screens out longer edges,
    /// and the ledger charges it for a destination whose distance is not known yet. Absent: no limit,
    /// and an unknown distance is charged as 0 m (electronics only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub range_m: Option<f64>,
}

impl Default for RadioConfig {
    fn default() -> Self {
        let m = RadioModel::PAPER;
        RadioConfig {
            mode: RadioMode::Unicast,
            message_bits: None,
            e_elec_j_per_bit: m.e_elec_j_per_bit,
            eps_fs_j_per_bit_m2: m.eps_fs_j_per_bit_m2,
            eps_mp_j_per_bit_m4: m.eps_mp_j_per_bit_m4,
            ground_station_m: [0.0; 3],
            range_m: None,
        }
    }
}

impl RadioConfig {
    pub fn model(&self) -> RadioModel {
        RadioModel {
            e_elec_j_per_bit: self.e_elec_j_per_bit,
            eps_fs_j_per_bit_m2: self.eps_fs_j_per_bit_m2,
            eps_mp_j_per_bit_m4: self.eps_mp_j_per_bit_m4,
        }
    }

    /// The radio every peer's energy meter uses.
    pub fn radio(&self) -> Radio {
        Radio {
            model: self.model(),
            mode: self.mode,
            message_bits: self.message_bits,
            unknown_distance_m: self.range_m.unwrap_or(0.0),
        }
    }

    /// The first invalid key, as (key, what is allowed).
    pub(crate) fn validate(&self) -> Result<(), (String, String)> {
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err((format!("radio.{key}"), format!("must be a finite number > 0 (got {v})")))
            }
        };
        positive("e_elec_j_per_bit", self.e_elec_j_per_bit)?;
        positive("eps_fs_j_per_bit_m2", self.eps_fs_j_per_bit_m2)?;
        positive("eps_mp_j_per_bit_m4", self.eps_mp_j_per_bit_m4)?;
        if let Some(r) = self.range_m {
            positive("range_m", r)?;
        }
        if self.message_bits == Some(0) {
            return Err(("radio.message_bits".into(), "must be a whole number of bits >= 1 (got 0)".into()));
        }
        for (i, x) in self.ground_station_m.iter().enumerate() {
            if !x.is_finite() {
                return Err((format!("radio.ground_station_m[{i}]"), format!("must be a finite number (got {x})")));
            }
        }
        Ok(())
    }
}
