//! Naming the peer that failed first, and what followed. One death brings down others within
//! milliseconds (netem sees the peer go and stops, then the peers see netem go), faster than the
//! supervisor polls, so the cause is chosen by evidence, not by poll order.

use super::spawn::Supervised;
use std::path::Path;
use std::time::{Duration, Instant};
use teleswarm_proto::PeerId;

/// How long the supervisor waits, after the first failed exit, for the others that fall with it.
const FAILURE_GRACE: Duration = Duration::from_millis(1500);

/// The failure, as the run's error. A peer that is stopped (frozen) when the others fail is the
/// cause, since they fail for want of it; then a peer killed by a signal, hit from outside;
/// otherwise the first failed exit seen.
pub(super) async fn failure_report(children: &mut [Supervised]) -> String {
    use std::os::unix::process::ExitStatusExt;
    // Before the grace period: the frozen peer is still there, stopped, while the others fail.
    let frozen: Vec<PeerId> = children.iter().filter(|c| is_stopped(c.child.id())).map(|c| c.peer).collect();
    let mut failed = failed_exits(children).await;
    // Stable: among equals the first seen stays first.
    failed.sort_by_key(|(_, status)| status.signal().is_none());
    let describe = |status: &std::process::ExitStatus| match status.signal() {
        Some(9) => "was killed by signal 9 (SIGKILL)".to_string(),
        Some(sig) => format!("was killed by signal {sig}"),
        None => format!("exited with {status}"),
    };
    if let Some(first) = frozen.first() {
        let then: Vec<String> =
            failed.iter().map(|(i, st)| format!("{} {}", children[*i].peer, describe(st))).collect();
        let mut msg = format!(
            "peer {first} is frozen (stopped by SIGSTOP or a debugger, never resumed), and the run cannot go on without it"
        );
        if frozen.len() > 1 {
            let others: Vec<String> = frozen[1..].iter().map(|p| p.to_string()).collect();
            msg.push_str(&format!("\nalso frozen: {}", others.join(", ")));
        }
        msg.push_str(&format!("\nthen: {}", then.join(", ")));
        if let Some((i, _)) = failed.first() {
            let c = &children[*i];
            msg.push_str(&format!("\nthe last lines of {}'s stderr:\n{}", c.peer, tail(&c.log, 12)));
        }
        return msg;
    }
    let Some((cause, status)) = failed.first() else {
        return "a peer failed but its exit status could not be read".to_string();
    };
    let c = &children[*cause];
    let mut msg = format!("peer {} {}; the last lines of its stderr:\n{}", c.peer, describe(status), tail(&c.log, 12));
    if failed.len() > 1 {
        let then: Vec<String> =
            failed[1..].iter().map(|(i, st)| format!("{} {}", children[*i].peer, describe(st))).collect();
        msg.push_str(&format!("\nthen: {}", then.join(", ")));
    }
    // Netem carries every message: when it failed too, its own words are the other half.
    if c.peer != PeerId::Netem
        && let Some((i, _)) = failed.iter().find(|(i, _)| children[*i].peer == PeerId::Netem)
    {
        msg.push_str(&format!("\nthe last lines of netem's stderr:\n{}", tail(&children[*i].log, 12)));
    }
    msg
}

/// The failed exits, (index in `children`, status) in the order seen, until every child has
/// exited or the grace period is over.
async fn failed_exits(children: &mut [Supervised]) -> Vec<(usize, std::process::ExitStatus)> {
    let mut failed: Vec<(usize, std::process::ExitStatus)> = Vec::new();
    let since = Instant::now();
    loop {
        for (i, c) in children.iter_mut().enumerate() {
            if failed.iter().any(|(j, _)| *j == i) {
                continue;
            }
            if let Ok(Some(status)) = c.child.try_wait()
                && !status.success()
            {
                failed.push((i, status));
            }
        }
        let all_exited = children.iter_mut().all(|c| !matches!(c.child.try_wait(), Ok(None)));
        if all_exited || since.elapsed() > FAILURE_GRACE {
            return failed;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// Whether `pid` is stopped (SIGSTOP, SIGTSTP, a debugger): state `T` or `t` in /proc/<pid>/stat.
fn is_stopped(pid: u32) -> bool {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    // The state follows the command name, which is in parentheses and may hold anything.
    stat.rsplit_once(')').is_some_and(|(_, rest)| matches!(rest.trim_start().chars().next(), Some('T' | 't')))
}

/// The last `lines` lines of a peer's stderr.
pub(super) fn tail(path: &Path, lines: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let all: Vec<&str> = text.lines().collect();
    all[all.len().saturating_sub(lines)..].join("\n")
}
