//! Starting the peers: netem, the operator and every agent, each a child process of this
//! executable (`teleswarm netem|operator|agent`), behind its launcher if it has one. The
//! supervisor owns each child until it is waited for, so that none is ever left behind.

use super::endpoints::Endpoints;
use super::{PeerFiles, ZenohRun};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use teleswarm_config::Scenario;
use teleswarm_netem::conductor::Window;
use teleswarm_proto::PeerId;
use teleswarm_runner::ClockMode;

/// A peer's process, killed and waited for when dropped if it is still running.
pub(super) struct Supervised {
    pub peer: PeerId,
    pub child: Child,
    /// Its stderr.
    pub log: PathBuf,
}

impl Drop for Supervised {
    fn drop(&mut self) {
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        crate::interrupt::forget_peer(self.child.id());
    }
}

/// Starts netem, then the operator, then the agents in id order. On an error the ones already
/// started are stopped (dropped).
pub(super) fn spawn_peers(
    s: &Scenario,
    z: &ZenohRun,
    exe: &Path,
    ep: &Endpoints,
    run_name: &str,
) -> Result<Vec<Supervised>> {
    let clock = match z.clock {
        ClockMode::Virtual => "virtual",
        ClockMode::Wall => "wall",
    };
    std::fs::create_dir_all(&z.log_dir)?;
    let common: Vec<String> = vec![
        "--scenario".into(),
        z.scenario_file.display().to_string(),
        "--run".into(),
        run_name.to_string(),
        "--clock".into(),
        clock.into(),
        "--trace-dir".into(),
        z.trace_dir.display().to_string(),
        // Every peer exits when this process's liveliness token goes (runner/src/watchdog.rs).
        "--supervisor".into(),
        ep.recorder.clone(),
    ];
    let files = PeerFiles(&z.log_dir);
    let start = |peer: PeerId, role: &str, extra: &[String]| -> Result<Supervised> {
        let log = files.stderr(peer);
        let child = spawn(z.launchers.get(&peer), exe, role, extra, &common, &log)?;
        Ok(Supervised { peer, child, log })
    };
    let mut children = Vec::new();
    let mut netem_args = vec!["--report".into(), z.netem_report.display().to_string(), "--await-recorder".into()];
    if z.window == Window::Step {
        netem_args.extend(["--window".to_string(), "step".to_string()]);
    }
    netem_args.extend(ep.peer_args(s, PeerId::Netem, &z.observers));
    children.push(start(PeerId::Netem, "netem", &netem_args)?);
    let op = PeerId::Operator;
    children.push(start(op, "operator", &[ep.peer_args(s, op, &z.observers), files.report_args(op)].concat())?);
    for id in s.uav_ids() {
        let peer = PeerId::Uav(id);
        let mut args = vec!["--id".to_string(), id.to_string()];
        args.extend(ep.peer_args(s, peer, &z.observers));
        args.extend(files.report_args(peer));
        children.push(start(peer, "agent", &args)?);
    }
    Ok(children)
}

impl PeerFiles<'_> {
    /// The flags that tell a peer where to write its report, observation log and events log.
    fn report_args(&self, p: PeerId) -> Vec<String> {
        vec![
            "--report".to_string(),
            self.report(p).display().to_string(),
            "--obs-log".to_string(),
            self.obs_log(p).display().to_string(),
            "--events-log".to_string(),
            self.events_log(p).display().to_string(),
        ]
    }
}

/// Starts `[LAUNCHER...] EXE ROLE EXTRA... COMMON...` with its stderr into `log`.
fn spawn(
    launcher: Option<&Vec<String>>,
    exe: &Path,
    role: &str,
    extra: &[String],
    common: &[String],
    log: &Path,
) -> Result<Child> {
    let err = std::fs::File::create(log).with_context(|| format!("cannot create {}", log.display()))?;
    let mut cmd = match launcher.and_then(|l| l.split_first()) {
        Some((first, rest)) => {
            let mut c = Command::new(first);
            c.args(rest).arg(exe);
            c
        }
        None => Command::new(exe),
    };
    die_with_parent(&mut cmd);
    let child = cmd
        .arg(role)
        .args(extra)
        .args(common)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(err)
        .spawn()
        .with_context(|| format!("cannot start `{} {role}`", exe.display()))?;
    // SIGINT/SIGTERM kill it (src/interrupt.rs).
    crate::interrupt::register_peer(child.id());
    Ok(child)
}

/// Makes the child get SIGKILL when its parent dies, however it dies (PR_SET_PDEATHSIG). Linux
/// ties it to the thread that spawned the child, which here is the one that runs the whole
/// supervision. A launcher that forks instead of exec'ing is not covered: the peer's watchdog
/// (`--supervisor`) is.
fn die_with_parent(cmd: &mut Command) {
    use std::os::unix::process::CommandExt;
    // SAFETY: getpid before the fork; prctl and getppid are async-signal-safe, as pre_exec needs.
    let parent = unsafe { libc::getpid() };
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The parent died before the prctl: the signal will never come.
            if libc::getppid() != parent {
                return Err(std::io::Error::other("the supervisor is gone"));
            }
            Ok(())
        });
    }
}
