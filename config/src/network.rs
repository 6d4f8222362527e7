//! Per-link network impairments: bounded time-varying delay and loss.

use crate::PeerEndpoints;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// A bounded, time-varying delay process, a function of the send time. The random processes
/// redraw every `hold_s`: a message sent at t gets the draw of the hold interval containing t.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "process", rename_all = "kebab-case", deny_unknown_fields)]
pub enum DelayProcess {
    Constant {
        value_s: f64,
    },
    /// The paper's `T = max * rand()` draws (section 5.2), generalised to [min, max].
    Uniform {
        min_s: f64,
        max_s: f64,
        #[serde(default = "default_hold")]
        hold_s: f64,
    },
    /// Normal(mean, std) truncated to [min, max] by rejection.
    TruncatedNormal {
        mean_s: f64,
        std_s: f64,
        min_s: f64,
        max_s: f64,
        #[serde(default = "default_hold")]
        hold_s: f64,
    },
    /// A recorded delay trace: CSV with header `t_s,delay_s`, held piecewise constant (each sample
    /// until the next, the first one before it starts, the last one for the spacing before it).
    /// A relative path is relative to the scenario file.
    Trace {
        file: PathBuf,
        /// Replay from the first sample when the trace ends, i.e. loop over
        /// [first t_s, last t_s + last spacing) (otherwise the last value holds for ever).
        #[serde(default)]
        repeat: bool,
    },
}

fn default_hold() -> f64 {
    0.01
}

/// How a link loses messages. Parsed through [`LossModelRepr`], so that every model, `none`
/// included, refuses keys it does not have.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields, from = "LossModelRepr")]
pub enum LossModel {
    None,
    /// Each message is lost independently with probability `p`.
    Bernoulli {
        p: f64,
    },
    /// Gilbert-Elliott burst loss: a two-state Markov chain (good, bad) stepped once per message
    /// sent on the link, starting good at t = 0; a message is lost with `loss_good` in the good
    /// state and `loss_bad` in the bad one. The stationary loss rate is
    /// (p_bad_to_good loss_good + p_good_to_bad loss_bad) / (p_good_to_bad + p_bad_to_good), and
    /// with loss_good = 0, loss_bad = 1 a burst lasts 1 / p_bad_to_good messages on average.
    GilbertElliott {
        p_good_to_bad: f64,
        p_bad_to_good: f64,
        #[serde(default)]
        loss_good: f64,
        #[serde(default = "one")]
        loss_bad: f64,
    },
}

/// The parsed form of [`LossModel`]. serde lets a unit variant of an internally tagged enum
/// ignore extra keys (`{ model = "none", p = 0.1 }` would lose `p` silently); an empty struct
/// variant under `deny_unknown_fields` refuses them.
#[derive(Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
enum LossModelRepr {
    None {},
    Bernoulli {
        p: f64,
    },
    GilbertElliott {
        p_good_to_bad: f64,
        p_bad_to_good: f64,
        #[serde(default)]
        loss_good: f64,
        #[serde(default = "one")]
        loss_bad: f64,
    },
}

impl From<LossModelRepr> for LossModel {
    fn from(r: LossModelRepr) -> Self {
        match r {
            LossModelRepr::None {} => LossModel::None,
            LossModelRepr::Bernoulli { p } => LossModel::Bernoulli { p },
            LossModelRepr::GilbertElliott { p_good_to_bad, p_bad_to_good, loss_good, loss_bad } => {
                LossModel::GilbertElliott { p_good_to_bad, p_bad_to_good, loss_good, loss_bad }
            }
        }
    }
}

fn one() -> f64 {
    1.0
}

fn default_loss() -> LossModel {
    LossModel::None
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSpec {
    pub delay: DelayProcess,
    /// T-bar of Assumption 2: the delay never exceeds it (checked at load).
    pub delay_bound_s: f64,
    #[serde(default = "default_loss")]
    pub loss: LossModel,
}

/// A per-link override of the class defaults below.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkOverride {
    /// `operator` or `uav<N>`.
    pub from: String,
    pub to: String,
    pub delay: DelayProcess,
    pub delay_bound_s: f64,
    #[serde(default = "default_loss")]
    pub loss: LossModel,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Network {
    /// T_m1: operator -> leader.
    pub master_to_leader: LinkSpec,
    /// T_1m: leader -> operator.
    pub leader_to_master: LinkSpec,
    /// T_ij: every UAV -> UAV link.
    pub uav_to_uav: LinkSpec,
    #[serde(default)]
    pub links: Vec<LinkOverride>,
    /// Optional: each peer's Zenoh endpoints, keyed `netem`, `operator`, `uav<N>` (config/src/endpoints.rs).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub endpoints: BTreeMap<String, PeerEndpoints>,
}
