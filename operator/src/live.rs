//! The live target (`operator.input = "zenoh"`): the point the hand pulls the stylus to, from
//! the samples a device sends, held at home (q_m = 0, so that the leader holds still) while the
//! input is silent or has never come.
//!
//! "Wrong rate" means two things here. Slower than `operator.live.timeout_s` between valid
//! samples (or stopped): the input is lost, the target goes home and an `input_lost` event is
//! raised; the next valid sample brings it back with an `input_live` event. Faster than the
//! physics rate: more than one valid sample is handed at one step, the newest is taken and the
//! others are counted as `superseded` (harmless, so no hold). Timing is by the steps at which
//! samples are handed, not by the sender's timestamp: the sender's clock is not the run's.

use crate::OperatorError;
use crate::error::positive;
use nalgebra::Vector3;
use teleswarm_config::Scenario;
use teleswarm_proto::live_input::{LIVE_SAMPLE_LEN, LiveSample, LiveTally, Refusal};
use teleswarm_proto::{PeerEvent, RateSchedule, SimTime};

#[derive(Clone, Debug)]
pub struct LiveTarget {
    workspace_half_m: Vector3<f64>,
    timeout: SimTime,
    /// Payloads handed since the last step, in arrival order.
    pending: Vec<Vec<u8>>,
    last_seq: Option<u64>,
    /// The step at which the last valid sample was taken.
    last_taken: Option<SimTime>,
    live: bool,
    target: Vector3<f64>,
    tally: LiveTally,
    feedback: RateSchedule,
    feedback_due: bool,
    feedback_seq: u64,
}

impl LiveTarget {
    /// From `operator.live` and `operator.workspace_half_m`; the target starts at home.
    pub fn new(scenario: &Scenario) -> Result<Self, OperatorError> {
        let op = &scenario.operator;
        positive("operator.live.timeout_s", &[op.live.timeout_s])?;
        positive("operator.workspace_half_m", &op.workspace_half_m)?;
        if op.live.feedback_rate_hz == 0 {
            return Err(OperatorError::invalid("operator.live.feedback_rate_hz", "must be >= 1 Hz"));
        }
        let step = SimTime::from_millis(scenario.time.physics_step_ms as u64);
        Ok(LiveTarget {
            workspace_half_m: Vector3::from(op.workspace_half_m),
            timeout: SimTime::from_nanos((op.live.timeout_s * 1e9).round() as u64),
            pending: Vec::new(),
            last_seq: None,
            last_taken: None,
            live: false,
            target: Vector3::zeros(),
            tally: LiveTally::default(),
            feedback: RateSchedule::new(op.live.feedback_rate_hz, step),
            feedback_due: false,
            feedback_seq: 0,
        })
    }

    /// The target the hand pulls toward, world axes (the stylus frame of the script), m.
    pub fn target(&self) -> Vector3<f64> {
        self.target
    }

    /// Whether a valid sample came within the timeout.
    pub fn is_live(&self) -> bool {
        self.live
    }

    pub fn tally(&self) -> &LiveTally {
        &self.tally
    }

    /// A payload from `input/operator`, taken in at the next [`LiveTarget::step`].
    pub fn offer(&mut self, payload: &[u8]) {
        self.pending.push(payload.to_vec());
    }

    /// The sample's target, or why it is refused.
    fn check(&self, payload: &[u8]) -> Result<(u64, Vector3<f64>), Refusal> {
        let s = LiveSample::decode(payload)?;
        let p = Vector3::from(s.xyz);
        if (0..3).any(|k| p[k].abs() > self.workspace_half_m[k]) {
            return Err(Refusal::OutOfRange);
        }
        if self.last_seq.is_some_and(|last| s.seq <= last) {
            return Err(Refusal::Stale);
        }
        Ok((s.seq, p))
    }

    /// At the step `now`: takes in what was offered, then goes home if the input has been silent
    /// for longer than the timeout. Raises `input_live` and `input_lost` into `events`.
    pub fn step(&mut self, now: SimTime, events: &mut Vec<PeerEvent>) {
        let mut newest = None;
        for payload in std::mem::take(&mut self.pending) {
            match self.check(&payload) {
                Ok((seq, p)) => {
                    self.tally.superseded += u64::from(newest.is_some());
                    self.last_seq = Some(seq);
                    newest = Some(p);
                }
                Err(why) => self.tally.refuse(why),
            }
        }
        if let Some(p) = newest {
            self.tally.accepted += 1;
            self.target = p;
            self.last_taken = Some(now);
            if !self.live {
                self.live = true;
                let detail = format!("target=[{:.4},{:.4},{:.4}] m", p.x, p.y, p.z);
                events.push(PeerEvent { time: now, kind: "input_live".into(), detail });
            }
        } else if self.live && self.last_taken.is_some_and(|t| now.as_nanos() - t.as_nanos() > self.timeout.as_nanos())
        {
            self.live = false;
            self.target = Vector3::zeros();
            self.tally.losses += 1;
            let detail = format!(
                "no valid sample for {:.3} s (operator.live.timeout_s); target home",
                self.timeout.as_secs_f64()
            );
            events.push(PeerEvent { time: now, kind: "input_lost".into(), detail });
        }
        self.feedback_due |= self.feedback.fire(now);
    }

    /// The force to feel (world axes, N) as a feedback sample, when one is due since the last call.
    pub fn feedback(&mut self, f_m: &Vector3<f64>, now_unix_ns: u64) -> Option<[u8; LIVE_SAMPLE_LEN]> {
        if !std::mem::take(&mut self.feedback_due) {
            return None;
        }
        let sample = LiveSample { seq: self.feedback_seq, sent_unix_ns: now_unix_ns, xyz: [f_m.x, f_m.y, f_m.z] };
        self.feedback_seq += 1;
        Some(sample.encode())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn live() -> LiveTarget {
        let mut s = teleswarm_config::default_scenario();
        s.operator.live.timeout_s = 0.25;
        LiveTarget::new(&s).unwrap()
    }

    fn at(ms: u64) -> SimTime {
        SimTime::from_millis(ms)
    }

    fn sample(seq: u64, xyz: [f64; 3]) -> Vec<u8> {
        LiveSample { seq, sent_unix_ns: 0, xyz }.encode().to_vec()
    }

    fn kinds(events: &[PeerEvent]) -> Vec<(u64, &str)> {
        events.iter().map(|e| (e.time.as_nanos() / 1_000_000, e.kind.as_str())).collect()
    }

    #[test]
    fn holds_home_until_the_first_sample_then_follows_it() {
        let (mut l, mut ev) = (live(), Vec::new());
        l.step(at(0), &mut ev);
        l.step(at(900), &mut ev);
        assert_eq!((l.target(), l.is_live()), (Vector3::zeros(), false), "no input yet: home, and no loss");
        l.offer(&sample(1, [0.02, -0.01, 0.005]));
        l.step(at(901), &mut ev);
        assert_eq!(l.target(), Vector3::new(0.02, -0.01, 0.005));
        assert_eq!(kinds(&ev), [(901, "input_live")]);
    }

    #[test]
    fn goes_home_after_the_timeout_and_comes_back() {
        let (mut l, mut ev) = (live(), Vec::new());
        l.offer(&sample(1, [0.03, 0.0, 0.0]));
        l.step(at(100), &mut ev);
        // 250 ms of silence is still within the timeout; 251 ms is not.
        l.step(at(350), &mut ev);
        assert_eq!(l.target().x, 0.03);
        l.step(at(351), &mut ev);
        assert_eq!((l.target(), l.is_live()), (Vector3::zeros(), false));
        l.step(at(2000), &mut ev);
        l.offer(&sample(2, [0.0, 0.01, 0.0]));
        l.step(at(2001), &mut ev);
        assert_eq!(l.target(), Vector3::new(0.0, 0.01, 0.0));
        assert_eq!(kinds(&ev), [(100, "input_live"), (351, "input_lost"), (2001, "input_live")]);
        assert_eq!((l.tally().losses, l.tally().accepted), (1, 2));
    }

    #[test]
    fn refuses_bad_samples_and_they_do_not_keep_the_input_alive() {
        let (mut l, mut ev) = (live(), Vec::new());
        l.offer(&sample(5, [0.01, 0.0, 0.0]));
        l.step(at(0), &mut ev);
        let half = l.workspace_half_m;
        let mut wrong_version = sample(6, [0.0; 3]);
        wrong_version[0] = 9;
        // One of each refusal, every 50 ms from 100 ms: none is taken, so the input is lost at the
        // first step more than 250 ms after the last valid sample.
        let bad = [
            sample(6, [half.x + 1e-6, 0.0, 0.0]),
            sample(7, [0.0, -half.y - 1e-3, 0.0]),
            sample(5, [0.0; 3]),
            sample(8, [0.0; 3])[..40].to_vec(),
            wrong_version,
            sample(9, [0.0, 0.0, f64::NAN]),
        ];
        for (i, b) in bad.iter().enumerate() {
            l.offer(b);
            l.step(at(100 + 50 * i as u64), &mut ev);
        }
        assert_eq!(l.target(), Vector3::zeros());
        let t = l.tally();
        assert_eq!(
            (t.refused_out_of_range, t.refused_stale, t.refused_length, t.refused_version, t.refused_non_finite),
            (2, 1, 1, 1, 1)
        );
        assert_eq!((t.refused(), t.accepted), (6, 1));
        assert_eq!(kinds(&ev), [(0, "input_live"), (300, "input_lost")]);
        // The edge of the box is inside it.
        l.offer(&sample(10, [half.x, -half.y, half.z]));
        l.step(at(500), &mut ev);
        assert_eq!(l.target(), half.component_mul(&Vector3::new(1.0, -1.0, 1.0)));
    }

    #[test]
    fn takes_the_newest_of_a_step_and_counts_the_rest() {
        let (mut l, mut ev) = (live(), Vec::new());
        for seq in 1..=3 {
            l.offer(&sample(seq, [0.001 * seq as f64, 0.0, 0.0]));
        }
        l.step(at(0), &mut ev);
        assert_eq!(l.target().x, 0.003);
        assert_eq!((l.tally().accepted, l.tally().superseded), (1, 2));
    }

    #[test]
    fn feedback_comes_at_its_rate_with_the_force() {
        let mut l = live();
        let rate = 100; // operator.live.feedback_rate_hz of the default scenario
        let f = Vector3::new(0.5, -1.0, 2.0);
        let mut got = Vec::new();
        for ms in 0..1000 {
            l.step(at(ms), &mut Vec::new());
            if let Some(b) = l.feedback(&f, ms) {
                got.push(LiveSample::decode(&b).unwrap());
            }
        }
        assert_eq!(got.len(), rate);
        assert!(got.iter().enumerate().all(|(i, s)| s.seq == i as u64 && s.xyz == [0.5, -1.0, 2.0]));
        assert_eq!(got[1].sent_unix_ns, 10, "at 100 Hz on the 1 ms grid the second is due at 10 ms");
    }
}
