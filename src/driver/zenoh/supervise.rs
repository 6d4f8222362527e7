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

/// The progress shown is the slowest live peer's latest sample, not the last complete instant:
/// the obs stream drops samples under load (Drop congestion control), and one lost sample must
/// not freeze the progress until the end.
pub(super) struct Progress {
    latest: BTreeMap<PeerId, SimTime>,
    shown: SimTime,
    end: f64,
}

impl Progress {
    pub fn new(end: SimTime) -> Self {
        Progress { latest: BTreeMap::new(), shown: SimTime::ZERO, end: end.as_secs_f64().max(1e-9) }
    }

    pub fn heard(&mut self, peer: PeerId, t: SimTime) {
        let l = self.latest.entry(peer).or_insert(t);
        *l = (*l).max(t);
    }

    /// The fraction to show, when it has moved: once every peer alive at the shown time has
    /// been heard from.
    pub fn advance(&mut self, w: &Watch<'_>) -> Option<f64> {
        let expected = w.peers.iter().filter(|&&p| w.kills.alive_at(p, self.shown)).count();
        let slowest = self.latest.iter().filter(|&(&p, &t)| w.kills.alive_at(p, t)).map(|(_, &t)| t).min()?;
        if self.latest.len() >= expected && slowest > self.shown {
            self.shown = slowest;
            return Some(slowest.as_secs_f64() / self.end);
        }
        None
    }
}
