//! Per-link message loss, from the link's own stream (label `"<src>-><dst>/loss"`).
//!
//! The random numbers of the message with sequence number `seq` come from the counter-based stream
//! `seq`. Bernoulli loss is then a function of the link, the seed and the message alone, never of
//! the order in which netem happened to receive messages. Gilbert-Elliott loss has a memory: its
//! chain is stepped once per message on the link, in the order the relay is handed them, which is
//! the source's sequence order in every driver (a source's envelopes to one destination reach the
//! relay in the order it sent them: lockstep in process, per tick sorted by sequence in the Zenoh
//! conductor, one publisher per link in wall time).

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
    /// A two-state (good, bad) Markov chain stepped once per message ([`GilbertElliott`]).
    GilbertElliott(GeParams),
}

/// The parameters of a Gilbert-Elliott chain, all probabilities in [0, 1].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GeParams {
    pub p_good_to_bad: f64,
    pub p_bad_to_good: f64,
    /// Loss probability of a message sent in the good state.
    pub loss_good: f64,
    /// Loss probability of a message sent in the bad state.
    pub loss_bad: f64,
}

impl GeParams {
    pub fn check(&self) -> Result<(), NetemError> {
        for (name, p) in [
            ("p_good_to_bad", self.p_good_to_bad),
            ("p_bad_to_good", self.p_bad_to_good),
            ("loss_good", self.loss_good),
            ("loss_bad", self.loss_bad),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(NetemError::Loss(format!("{name}: a probability must be in [0, 1] (got {p})")));
            }
        }
        Ok(())
    }

    /// The stationary probability of the bad state, p_gb / (p_gb + p_bg) (0 if the chain never moves).
    pub fn stationary_bad(&self) -> f64 {
        let moves = self.p_good_to_bad + self.p_bad_to_good;
        if moves > 0.0 { self.p_good_to_bad / moves } else { 0.0 }
    }

    /// The stationary loss rate, pi_B loss_bad + pi_G loss_good.
    pub fn stationary_loss(&self) -> f64 {
        let bad = self.stationary_bad();
        bad * self.loss_bad + (1.0 - bad) * self.loss_good
    }
}

/// A Gilbert-Elliott chain: the state of the message about to be sent decides its loss, then
/// the chain moves. It starts in the good state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GilbertElliott {
    params: GeParams,
    bad: bool,
}

impl GilbertElliott {
    pub fn new(params: GeParams) -> Result<Self, NetemError> {
        params.check()?;
        Ok(GilbertElliott { params, bad: false })
    }

    pub fn params(&self) -> GeParams {
        self.params
    }

    pub fn is_bad(&self) -> bool {
        self.bad
    }

    /// One message: whether it is lost, from two uniform draws of `rng` (loss, then transition).
    pub fn step(&mut self, rng: &mut impl rand::Rng) -> bool {
        let p = &self.params;
        // random::<f64>() is in [0, 1): a probability of 0 never fires, 1 always does.
        let lost = rng.random::<f64>() < if self.bad { p.loss_bad } else { p.loss_good };
        let leave = if self.bad { p.p_bad_to_good } else { p.p_good_to_bad };
        if rng.random::<f64>() < leave {
            self.bad = !self.bad;
        }
        lost
    }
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
            teleswarm_config::LossModel::GilbertElliott { p_good_to_bad, p_bad_to_good, loss_good, loss_bad } => {
                let params = GeParams { p_good_to_bad, p_bad_to_good, loss_good, loss_bad };
                params.check()?;
                Ok(LossModel::GilbertElliott(params))
            }
        }
    }
}

/// A loss model with its random stream.
#[derive(Clone, Debug)]
pub struct LinkLoss {
    model: LossModel,
    streams: CounterStreams,
    /// The chain of a Gilbert-Elliott model.
    chain: Option<GilbertElliott>,
}

impl LinkLoss {
    /// `seed` is normally `stream_seed(scenario_seed, "<src>-><dst>/loss")`.
    pub fn new(model: LossModel, seed: u64) -> Result<Self, NetemError> {
        if let LossModel::Bernoulli { p } = model
            && !(0.0..=1.0).contains(&p)
        {
            return Err(NetemError::Loss(format!("a probability must be in [0, 1] (got {p})")));
        }
        let chain = match model {
            LossModel::GilbertElliott(params) => Some(GilbertElliott::new(params)?),
            _ => None,
        };
        Ok(LinkLoss { model, streams: CounterStreams::new(seed), chain })
    }

    pub fn model(&self) -> LossModel {
        self.model
    }

    /// Whether the message with sequence number `seq` is lost. Call it once per message sent on
    /// the link, in the link's order (a Gilbert-Elliott chain steps on each call).
    pub fn is_lost(&mut self, seq: u64) -> bool {
        match self.model {
            LossModel::None => false,
            // random::<f64>() is in [0, 1): p = 0 never loses, p = 1 always does.
            LossModel::Bernoulli { p } => self.streams.at(seq).random::<f64>() < p,
            LossModel::GilbertElliott(_) => {
                let chain = self.chain.as_mut().expect("a Gilbert-Elliott model has its chain");
                chain.step(&mut self.streams.at(seq))
            }
        }
    }
}
