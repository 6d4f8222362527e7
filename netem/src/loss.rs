//! Per-link message loss, from the link's own stream (label `"<src>-><dst>/loss"`).
//!
//! The fate of the message with sequence number `seq` is drawn from the counter-based stream
//! `seq`: it depends on the link, the seed and the message, never on the order in which netem
//! happened to receive messages.

use crate::NetemError;
use crate::stream::CounterStreams;
use rand::RngExt;

/// What a link does to messages besides delaying them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LossModel {
    None,
    /// Each message is lost independently with probability `p`.
    Bernoulli {
        p: f64,
    },
}

impl TryFrom<&teleswarm_config::LossModel> for LossModel {
    type Error = NetemError;
    fn try_from(m: &teleswarm_config::LossModel) -> Result<Self, NetemError> {
        match *m {
            teleswarm_config::LossModel::None => Ok(LossModel::None),
            teleswarm_config::LossModel::Bernoulli { p } if (0.0..=1.0).contains(&p) => Ok(LossModel::Bernoulli { p }),
            teleswarm_config::LossModel::Bernoulli { p } => {
                Err(NetemError::Loss(format!("a probability must be in [0, 1] (got {p})")))
            }
        }
    }
}

/// A loss model with its random stream.
#[derive(Clone, Debug)]
pub struct LinkLoss {
    model: LossModel,
    streams: CounterStreams,
}

impl LinkLoss {
    /// `seed` is normally `stream_seed(scenario_seed, "<src>-><dst>/loss")`.
    pub fn new(model: LossModel, seed: u64) -> Result<Self, NetemError> {
        if let LossModel::Bernoulli { p } = model
            && !(0.0..=1.0).contains(&p)
        {
            return Err(NetemError::Loss(format!("a probability must be in [0, 1] (got {p})")));
        }
        Ok(LinkLoss { model, streams: CounterStreams::new(seed) })
    }

    pub fn model(&self) -> LossModel {
        self.model
    }

    /// Whether the message with sequence number `seq` is lost.
    pub fn is_lost(&self, seq: u64) -> bool {
        match self.model {
            LossModel::None => false,
            // random::<f64>() is in [0, 1): p = 0 never loses, p = 1 always does.
            LossModel::Bernoulli { p } => self.streams.at(seq).random::<f64>() < p,
        }
    }
}
