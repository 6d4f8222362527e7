//! Watching a run until it ends: the progress from what the recorder hears, the process faults
//! when their time comes, and the children's exits. A peer that fails ends the run naming it
//! (failure.rs); a netem killed by a fault ends it once every peer has noticed.

use super::failure::{failure_report, tail};
use super::faults::{FaultSchedule, Kills};
use super::recorder::Recorder;
use super::spawn::Supervised;
use anyhow::{Result, bail};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};
use teleswarm_proto::{PeerId, SimTime};
use teleswarm_runner::ClockMode;

/// How long the peers have to notice that netem was killed (Zenoh's default lease, 10 s, plus margin).
const NETEM_LOSS_LIMIT: Duration = Duration::from_secs(15);

/// What a supervision watches.
pub(super) struct Watch<'a> {
    pub peers: &'a [PeerId],
    pub kills: &'a Kills,
    pub clock: ClockMode,
    pub end: SimTime,
}

/// Supervises `children` until every one has exited; returns the simulated time reached. The
/// children are stopped (dropped) on the way out, whatever the outcome.
pub(super) async fn supervise(
    mut children: Vec<Supervised>,
    recorder: &mut Recorder,
    faults: &mut FaultSchedule,
    w: &Watch<'_>,
    progress: &mut impl FnMut(f64),
) -> Result<SimTime> {
    let mut sim_now = SimTime::ZERO;
    let mut shown = Progress::new(w.end);
    let started = Instant::now();
    loop {
        while let Ok((peer, t)) = recorder.samples.try_recv() {
            if !w.kills.alive_at(peer, t) {
                continue; // a killed peer's samples from its last instants
            }
            shown.heard(peer, t);
            if w.clock == ClockMode::Wall {
                sim_now = sim_now.max(t);
            }
        }
        while let Ok(t) = recorder.grants.try_recv() {
            sim_now = sim_now.max(t);
        }
        while let Ok(t) = recorder.passed.try_recv() {
            shown.passed(t);
        }
        faults.apply(sim_now, &mut children)?;
        if let Some(f) = shown.advance(w) {
            progress(f);
        }
        let (all_done, failed) = poll(&mut children, faults)?;
        if let Some((what, at)) = &faults.netem_killed {
            if let Some(report) = netem_loss(&mut children, what, *at) {
                drop(children);
                bail!("{report}");
            }
        } else if failed {
            let report = failure_report(&mut children).await;
            drop(children);
            bail!("{report}");
        }
        if all_done {
            return Ok(sim_now);
        }
        if started.elapsed() > Duration::from_secs(24 * 3600) {
            bail!("the run did not end within a day");
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// (every child has exited, one has failed): a killed peer's exit is no failure, unless it is
/// netem's, which netem_loss handles.
fn poll(children: &mut [Supervised], faults: &FaultSchedule) -> Result<(bool, bool)> {
    let mut all_done = true;
    let mut failed = false;
    for c in children.iter_mut() {
        let expected_death = faults.death_expected(c.peer);
        match c.child.try_wait()? {
            None => all_done = false,
            Some(status) if status.success() => {}
            Some(_) if expected_death && c.peer != PeerId::Netem => {}
            Some(_) => failed = true,
        }
    }
    Ok((all_done, failed))
}

/// Netem was killed by the fault `what` at `at`: every peer must notice (its liveliness token)
/// and stop on its own, within the lease. Once they have, or the lease is over, the run's error.
fn netem_loss(children: &mut [Supervised], what: &str, at: Instant) -> Option<String> {
    let others_done =
        children.iter_mut().filter(|c| c.peer != PeerId::Netem).all(|c| !matches!(c.child.try_wait(), Ok(None)));
    if !others_done && at.elapsed() <= NETEM_LOSS_LIMIT {
        return None;
    }
    let stopped = at.elapsed().as_secs_f64();
    let mut lines = Vec::new();
    for c in children.iter_mut().filter(|c| c.peer != PeerId::Netem) {
        let last = tail(&c.log, 1);
        match c.child.try_wait() {
            Ok(Some(status)) => lines.push(format!("  {} exited with {status}: {last}", c.peer)),
            _ => lines.push(format!("  {} was still running and is stopped now", c.peer)),
        }
    }
    let verdict = if others_done {
        format!("every peer stopped within {stopped:.3} s of the kill")
    } else {
        format!("not every peer stopped within {stopped:.3} s of the kill")
    };
    Some(format!("netem is gone (the scenario's fault `{what}`); {verdict}:\n{}", lines.join("\n")))
}

/// The progress shown: the further of two instants every live peer has reached. One is netem's
/// word in virtual time (`clock/passed`, the conductor's low water); the other is the slowest
/// live peer's latest sample on `obs`, once every peer has been heard. Both streams drop under
/// load (Drop congestion control); netem's is one small message every 50 ms whatever the swarm's
/// size, while the samples must come from every peer, so a large or loaded run moves on netem's
/// word. Neither waits for a lost message: the next one names a later instant.
pub(super) struct Progress {
    latest: BTreeMap<PeerId, SimTime>,
    passed: SimTime,
    shown: SimTime,
    end: f64,
}

impl Progress {
    pub fn new(end: SimTime) -> Self {
        Progress {
            latest: BTreeMap::new(),
            passed: SimTime::ZERO,
            shown: SimTime::ZERO,
            end: end.as_secs_f64().max(1e-9),
        }
    }

    /// Netem says every live peer has stepped every instant before `t`.
    pub fn passed(&mut self, t: SimTime) {
        self.passed = self.passed.max(t);
    }

    pub fn heard(&mut self, peer: PeerId, t: SimTime) {
        let l = self.latest.entry(peer).or_insert(t);
        *l = (*l).max(t);
    }

    /// The fraction to show, when it has moved.
    pub fn advance(&mut self, w: &Watch<'_>) -> Option<f64> {
        let reached = self.slowest_heard(w).unwrap_or(SimTime::ZERO).max(self.passed);
        if reached > self.shown {
            self.shown = reached;
            return Some((reached.as_secs_f64() / self.end).min(1.0));
        }
        None
    }

    /// The slowest live peer's latest sample, once every peer alive at the shown time has been
    /// heard from.
    fn slowest_heard(&self, w: &Watch<'_>) -> Option<SimTime> {
        let expected = w.peers.iter().filter(|&&p| w.kills.alive_at(p, self.shown)).count();
        let slowest = self.latest.iter().filter(|&(&p, &t)| w.kills.alive_at(p, t)).map(|(_, &t)| t).min()?;
        (self.latest.len() >= expected).then_some(slowest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Netem's word moves the bar before every peer is heard from; then whichever is further
    /// ahead shows, never past the end, and never backwards.
    #[test]
    fn the_progress_is_netems_passed_instant_or_the_slowest_peers_sample() {
        let peers = [PeerId::Operator, PeerId::Uav(1)];
        let kills = Kills(Vec::new());
        let w = Watch { peers: &peers, kills: &kills, clock: ClockMode::Virtual, end: SimTime::from_millis(10_000) };
        let mut p = Progress::new(w.end);
        p.heard(PeerId::Operator, SimTime::from_millis(5_000));
        assert_eq!(p.advance(&w), None, "one peer of two heard, and no word from netem");
        p.passed(SimTime::from_millis(3_000));
        assert_eq!(p.advance(&w), Some(0.3));
        p.heard(PeerId::Uav(1), SimTime::from_millis(4_000));
        assert_eq!(p.advance(&w), Some(0.4), "every peer heard: the slowest, ahead of netem's word");
        p.passed(SimTime::from_millis(2_000));
        assert_eq!(p.advance(&w), None, "an older word from netem moves nothing");
        p.passed(SimTime::from_millis(10_005));
        assert_eq!(p.advance(&w), Some(1.0), "netem's low water after the last instant is the end");
    }
}
