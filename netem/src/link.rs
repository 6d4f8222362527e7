//! One directed link: its delay process, its loss model and its counters.

use crate::delay::TraceCache;
use crate::draw_cache::DrawCache;
use crate::faults::FaultEffect;
use crate::{DelayModel, LinkLoss, LossModel, NetemError};
use serde::{Deserialize, Serialize};
use teleswarm_config::LinkSpec;
use teleswarm_proto::histogram::{DelayHistogram, HistogramSummary};
use teleswarm_proto::{PeerId, SimTime, stream_seed};

/// What a link does to one message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fate {
    Delivered {
        due: SimTime,
    },
    /// Lost to the link's own loss model.
    Lost,
    /// Dropped by a link fault in force at its send time (an outage or burst loss).
    DroppedByFault,
}

#[derive(Clone, Debug)]
pub struct LinkModel {
    from: PeerId,
    to: PeerId,
    delay: DelayModel,
    loss: LinkLoss,
    sent: u64,
    delivered: u64,
    lost: u64,
    dropped_by_fault: u64,
    reordered: u64,
    highest_delivered_seq: Option<u64>,
    delays: DelayHistogram,
    /// The delay process's draws, shared by the fates of the messages and the lookahead.
    draws: DrawCache,
}

/// The label of a link's delay stream, `"<src>-><dst>"`, e.g. `"uav1->uav2"`.
pub fn delay_stream_label(from: PeerId, to: PeerId) -> String {
    format!("{from}->{to}")
}

/// The label of a link's loss stream, `"<src>-><dst>/loss"`.
pub fn loss_stream_label(from: PeerId, to: PeerId) -> String {
    format!("{from}->{to}/loss")
}

impl LinkModel {
    /// The link `from -> to` with impairments `spec`, its streams seeded from the scenario seed
    /// and the link's labels.
    pub fn new(from: PeerId, to: PeerId, spec: &LinkSpec, scenario_seed: u64) -> Result<Self, NetemError> {
        Self::build(from, to, spec, scenario_seed, &mut TraceCache::default())
    }

    pub(crate) fn build(
        from: PeerId,
        to: PeerId,
        spec: &LinkSpec,
        scenario_seed: u64,
        traces: &mut TraceCache,
    ) -> Result<Self, NetemError> {
        let on_link = |e: NetemError| e.on_link(from, to);
        let delay_seed = stream_seed(scenario_seed, &delay_stream_label(from, to));
        let delay = DelayModel::build(&spec.delay, spec.delay_bound_s, delay_seed, traces).map_err(on_link)?;
        let loss_seed = stream_seed(scenario_seed, &loss_stream_label(from, to));
        let loss = LossModel::try_from(&spec.loss).and_then(|m| LinkLoss::new(m, loss_seed)).map_err(on_link)?;
        Ok(Self::from_parts(from, to, delay, loss))
    }

    pub fn from_parts(from: PeerId, to: PeerId, delay: DelayModel, loss: LinkLoss) -> Self {
        LinkModel {
            from,
            to,
            delay,
            loss,
            sent: 0,
            delivered: 0,
            lost: 0,
            dropped_by_fault: 0,
            reordered: 0,
            highest_delivered_seq: None,
            delays: DelayHistogram::default(),
            draws: DrawCache::default(),
        }
    }

    pub fn from(&self) -> PeerId {
        self.from
    }

    pub fn to(&self) -> PeerId {
        self.to
    }

    pub fn delay_model(&self) -> &DelayModel {
        &self.delay
    }

    pub fn loss(&self) -> &LinkLoss {
        &self.loss
    }

    /// Decides the fate of the message `seq` sent at `sent_at`, and counts it as sent (and lost).
    /// Without Gilbert-Elliott loss, a pure function of (seed, link, sent_at, seq): calling order
    /// does not matter; with it, call it in the link's order (see the `loss` module).
    pub fn fate(&mut self, sent_at: SimTime, seq: u64) -> Fate {
        self.fate_under(sent_at, seq, FaultEffect::NONE)
    }

    /// [`Self::fate`] under the link faults in force at `sent_at`. The link's own loss model runs
    /// for every message (a fault never shifts its chain or its streams); a message the faults
    /// drop counts as `dropped_by_fault`, not as `lost`, even if the link would have lost it too.
    pub fn fate_under(&mut self, sent_at: SimTime, seq: u64, faults: FaultEffect) -> Fate {
        self.sent += 1;
        let lost = self.loss.is_lost(seq);
        if faults.drop {
            self.dropped_by_fault += 1;
            return Fate::DroppedByFault;
        }
        if lost {
            self.lost += 1;
            return Fate::Lost;
        }
        let delay = self.delay.delay_at_cached(sent_at, &mut self.draws);
        let delay = delay.as_nanos().saturating_add(faults.extra_delay.as_nanos());
        Fate::Delivered { due: SimTime::from_nanos(sent_at.as_nanos().saturating_add(delay)) }
    }

    /// The earliest delivery on the grid of step `h` of a message sent at or after `from`, or
    /// `until` if none arrives before it ([`DelayModel::earliest_delivery`], with the link's draws).
    pub fn earliest_delivery(&mut self, from: SimTime, h: SimTime, until: SimTime) -> SimTime {
        self.delay.earliest_delivery(from, h, until, &mut self.draws)
    }

    /// Counts the delivery of message `seq` after `delay`; a delivery that follows one of a
    /// higher sequence number on this link counts as reordered.
    pub fn record_delivery(&mut self, seq: u64, delay: SimTime) {
        self.delivered += 1;
        self.delays.record(delay);
        match self.highest_delivered_seq {
            Some(h) if seq < h => self.reordered += 1,
            _ => self.highest_delivered_seq = Some(seq),
        }
    }

    /// Messages handed to this link so far.
    pub fn sent(&self) -> u64 {
        self.sent
    }

    pub fn stats(&self) -> LinkStats {
        let s = |t: Option<SimTime>| t.map(SimTime::as_secs_f64);
        let h = &self.delays;
        LinkStats {
            sent: self.sent,
            delivered: self.delivered,
            lost: self.lost,
            dropped_by_fault: self.dropped_by_fault,
            in_flight: self.sent - self.delivered - self.lost - self.dropped_by_fault,
            reordered: self.reordered,
            delay_bound_s: self.delay.bound().as_secs_f64(),
            delay_min_s: s(h.min()),
            delay_mean_s: s(h.mean()),
            delay_p50_s: s(h.percentile(0.50)),
            delay_p95_s: s(h.percentile(0.95)),
            delay_p99_s: s(h.percentile(0.99)),
            delay_max_s: s(h.max()),
            delay_histogram: h.summary(),
            wall_delay_error_ms: None,
        }
    }
}

/// One link's account, as written to summary.json. Delay statistics are over delivered messages
/// (`None` before the first delivery); percentiles are nearest-rank at the histogram's 1 ms
/// resolution, never below the true value.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinkStats {
    pub sent: u64,
    pub delivered: u64,
    /// Lost to the link's own loss model (`network.*.loss`).
    pub lost: u64,
    /// Dropped by a link fault (`[[faults]]`: an outage in force at the send time, or burst loss).
    #[serde(default)]
    pub dropped_by_fault: u64,
    /// sent - delivered - lost - dropped_by_fault: queued in the relay, due later.
    pub in_flight: u64,
    /// Deliveries that came after a delivery of a higher sequence number on the same link.
    pub reordered: u64,
    pub delay_bound_s: f64,
    pub delay_min_s: Option<f64>,
    pub delay_mean_s: Option<f64>,
    pub delay_p50_s: Option<f64>,
    pub delay_p95_s: Option<f64>,
    pub delay_p99_s: Option<f64>,
    pub delay_max_s: Option<f64>,
    pub delay_histogram: HistogramSummary,
    /// Wall time only (`null` in virtual time): measured minus modelled delay of the delivered
    /// messages, as netem measures it when it publishes them (see [`DelayError`]).
    #[serde(default)]
    pub wall_delay_error_ms: Option<DelayError>,
}

/// Wall time: how far the delays a link really imposed were from its model's, per message.
///
/// Measured where netem can be honest with one clock: on netem's monotonic clock, the message's
/// nominal send instant is `start + sent_at` (simulated time 0 is the instant netem announced in
/// `clock/start`), so its measured delay is `published - (start + sent_at)`, where `published` is
/// when netem's `put` of it on `rx/<dst>` returned; the model's delay is `due - sent_at`. The
/// error, measured minus modelled, is `published - (start + due)`: the delivery thread's lateness,
/// plus, when a message reached netem only after its due instant, the sender's lateness and the
/// hop to netem. It leaves out the hop from netem to the receiver and the receiver's wait for its
/// next control instant (a sampled controller's, present in virtual time too).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DelayError {
    pub count: u64,
    /// Nearest-rank percentiles and the maximum of measured - modelled delay, in milliseconds.
    pub p50_ms: f64,
    pub p90_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

impl DelayError {
    /// From per-message errors in nanoseconds (negative: delivered early); `None` if empty.
    pub fn from_errors_ns(errors: &mut [i64]) -> Option<Self> {
        if errors.is_empty() {
            return None;
        }
        errors.sort_unstable();
        let n = errors.len();
        let rank = |q: f64| errors[((q * n as f64).ceil() as usize).clamp(1, n) - 1] as f64 * 1e-6;
        Some(DelayError {
            count: n as u64,
            p50_ms: rank(0.50),
            p90_ms: rank(0.90),
            p99_ms: rank(0.99),
            max_ms: rank(1.0),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::DelayError;

    #[test]
    fn delay_error_percentiles_are_nearest_rank_in_ms() {
        // -1 ms, then 1..=99 ms: 100 values.
        let mut e: Vec<i64> = (1..=99).map(|ms| ms * 1_000_000).collect();
        e.push(-1_000_000);
        let d = DelayError::from_errors_ns(&mut e).unwrap();
        assert_eq!((d.count, d.p50_ms, d.p90_ms, d.p99_ms, d.max_ms), (100, 49.0, 89.0, 98.0, 99.0));
        assert_eq!(DelayError::from_errors_ns(&mut []), None);
    }
}
