//! The scenario's process faults, applied from outside as the run's simulated time passes: a kill
//! is a SIGKILL, a freeze a SIGSTOP and, that much wall time later, a SIGCONT. Netem's conductor
//! knows the same schedule (it holds the clock at a kill's tick until the victim is gone); the
//! supervisor is the one with the processes.

use super::spawn::Supervised;
use anyhow::{Context, Result, bail};
use std::process::{Child, Command};
use std::time::{Duration, Instant};
use teleswarm_config::Scenario;
use teleswarm_proto::{PeerEvent, PeerId, SimTime};

/// Killed peers and when: the recorder drops them from then on, as the in-process driver does,
/// and their exits are expected.
#[derive(Clone)]
pub(super) struct Kills(pub Vec<(PeerId, SimTime)>);

impl Kills {
    pub fn alive_at(&self, p: PeerId, t: SimTime) -> bool {
        !self.0.iter().any(|&(k, at)| k == p && t >= at)
    }

    /// When `p` is killed (its first kill), if it is.
    pub fn at(&self, p: PeerId) -> Option<SimTime> {
        self.0.iter().find(|(k, _)| *k == p).map(|&(_, at)| at)
    }
}

/// A process fault of the scenario, as the supervisor applies it.
struct ProcessFault {
    /// On the tick grid (the first tick at or after `at_s`), as netem's conductor places it.
    at: SimTime,
    peer: PeerId,
    /// `Some(duration)` for a freeze (SIGSTOP, then SIGCONT after that long), `None` for a kill.
    freeze_for: Option<Duration>,
    what: String,
    state: FaultState,
}

#[derive(Clone, Copy, PartialEq)]
enum FaultState {
    Pending,
    Frozen(Instant),
    Done,
}

pub(super) struct FaultSchedule {
    /// In time order.
    faults: Vec<ProcessFault>,
    /// `fault_start` and `fault_end`, raised by the driver (the events.csv source `driver`).
    pub events: Vec<PeerEvent>,
    /// Netem was killed by the fault `.0` at `.1`: the run ends, naming it, once every peer has
    /// noticed.
    pub netem_killed: Option<(String, Instant)>,
}

impl FaultSchedule {
    pub fn new(s: &Scenario) -> Self {
        let h = s.physics_step().as_nanos();
        let on_grid = |t: f64| SimTime::from_nanos(SimTime::from_secs_f64(t).as_nanos().div_ceil(h) * h);
        let mut faults: Vec<ProcessFault> = s
            .faults
            .iter()
            .filter_map(|f| {
                let peer: PeerId = f.process_peer()?.parse().ok()?;
                let freeze_for = match f {
                    teleswarm_config::Fault::Freeze { at_s, until_s, .. } => {
                        Some(Duration::from_secs_f64(until_s.unwrap_or(s.duration_s) - at_s))
                    }
                    _ => None,
                };
                Some(ProcessFault {
                    at: on_grid(f.at_s()),
                    peer,
                    freeze_for,
                    what: f.describe(),
                    state: FaultState::Pending,
                })
            })
            .collect();
        faults.sort_by_key(|f| f.at);
        FaultSchedule { faults, events: Vec::new(), netem_killed: None }
    }

    pub fn is_empty(&self) -> bool {
        self.faults.is_empty()
    }

    pub fn kills(&self) -> Kills {
        Kills(self.faults.iter().filter(|f| f.freeze_for.is_none()).map(|f| (f.peer, f.at)).collect())
    }

    /// Whether `peer` is to die and a fault of its has been applied: its failed exit is no failure.
    pub fn death_expected(&self, peer: PeerId) -> bool {
        self.faults.iter().any(|f| f.peer == peer && f.freeze_for.is_none())
            && self.faults.iter().any(|f| f.peer == peer && f.state == FaultState::Done)
    }

    /// Applies what is due at `sim_now`: kills and freezes whose tick has come, thaws whose wall
    /// time has passed.
    pub fn apply(&mut self, sim_now: SimTime, children: &mut [Supervised]) -> Result<()> {
        for f in self.faults.iter_mut() {
            let Some(c) = children.iter_mut().find(|c| c.peer == f.peer) else { continue };
            match f.state {
                FaultState::Pending if sim_now >= f.at => {
                    match f.freeze_for {
                        None => {
                            let _ = c.child.kill(); // SIGKILL
                            if f.peer == PeerId::Netem {
                                self.netem_killed = Some((f.what.clone(), Instant::now()));
                            }
                            f.state = FaultState::Done;
                        }
                        Some(_) => {
                            signal(&c.child, "STOP")?;
                            f.state = FaultState::Frozen(Instant::now());
                        }
                    }
                    self.events.push(PeerEvent { time: f.at, kind: "fault_start".into(), detail: f.what.clone() });
                }
                FaultState::Frozen(since) if since.elapsed() >= f.freeze_for.unwrap_or_default() => {
                    signal(&c.child, "CONT")?;
                    f.state = FaultState::Done;
                    self.events.push(PeerEvent {
                        time: sim_now,
                        kind: "fault_end".into(),
                        detail: format!(
                            "{} (thawed after {:.3} s of wall time)",
                            f.what,
                            since.elapsed().as_secs_f64()
                        ),
                    });
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// Every fault was applied: a run that ended first did not run the scenario.
    pub fn check_applied(&self, sim_now: SimTime) -> Result<()> {
        for f in &self.faults {
            if f.state != FaultState::Done {
                bail!("the fault `{}` was never applied: the run ended at {sim_now} s", f.what);
            }
        }
        Ok(())
    }
}

/// Sends `signal` (`STOP`, `CONT`) to a child through kill(1): std has no portable call for it.
fn signal(child: &Child, signal: &str) -> Result<()> {
    let status = Command::new("kill")
        .arg(format!("-{signal}"))
        .arg(child.id().to_string())
        .status()
        .with_context(|| format!("cannot run `kill -{signal}`"))?;
    if !status.success() {
        bail!("`kill -{signal} {}` failed: {status}", child.id());
    }
    Ok(())
}
