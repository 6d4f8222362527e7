//! `teleswarm input keyboard`: the terminal as a live input device (docs/viewing.md, "Steering a
//! live run"). Arrow keys or WASD move the stylus target forward, back, left and right, R and F
//! up and down, space recentres it; Q, Esc or Ctrl-C quit. The target is published on
//! `input/operator` at a fixed rate whether a key is pressed or not, so that the operator's
//! timeout means "the keyboard is gone", and the force to feel heard on `feedback/operator` is
//! shown on the status line.

use anyhow::{Context, Result, bail};
use crossterm::event::{Event, KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use std::io::{IsTerminal, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, SystemTime, UNIX_EPOCH};
use teleswarm_proto::{Keys, LiveSample};
use teleswarm_runner::TlsIdentity;

/// What a key does.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Action {
    /// One step along a world axis (0 forward, 1 left, 2 up), in the direction of the sign.
    Nudge(usize, f64),
    Recentre,
    Quit,
}

/// The action of a key press, if it has one.
pub fn action_of(key: &KeyEvent) -> Option<Action> {
    if key.kind == KeyEventKind::Release {
        return None;
    }
    let ctrl_c = key.modifiers.contains(KeyModifiers::CONTROL) && key.code == KeyCode::Char('c');
    Some(match key.code {
        _ if ctrl_c => Action::Quit,
        KeyCode::Up | KeyCode::Char('w' | 'W') => Action::Nudge(0, 1.0),
        KeyCode::Down | KeyCode::Char('s' | 'S') => Action::Nudge(0, -1.0),
        KeyCode::Left | KeyCode::Char('a' | 'A') => Action::Nudge(1, 1.0),
        KeyCode::Right | KeyCode::Char('d' | 'D') => Action::Nudge(1, -1.0),
        KeyCode::Char('r' | 'R') | KeyCode::PageUp => Action::Nudge(2, 1.0),
        KeyCode::Char('f' | 'F') | KeyCode::PageDown => Action::Nudge(2, -1.0),
        KeyCode::Char(' ') | KeyCode::Home => Action::Recentre,
        KeyCode::Char('q' | 'Q') | KeyCode::Esc => Action::Quit,
        _ => return None,
    })
}

/// The stylus target the keys move, kept inside the workspace box.
#[derive(Clone, Debug, PartialEq)]
pub struct KeyboardTarget {
    workspace_half_m: [f64; 3],
    step_m: f64,
    target: [f64; 3],
}

impl KeyboardTarget {
    /// `step_m` in (0, the smallest half-width]; the box is `operator.workspace_half_m`.
    pub fn new(workspace_half_m: [f64; 3], step_m: f64) -> Result<Self> {
        let smallest = workspace_half_m.iter().copied().fold(f64::INFINITY, f64::min);
        if !(step_m > 0.0 && step_m <= smallest) {
            bail!(
                "--step-mm {}: must be > 0 and at most the workspace's smallest half-width, {} mm",
                step_m * 1e3,
                smallest * 1e3
            );
        }
        Ok(KeyboardTarget { workspace_half_m, step_m, target: [0.0; 3] })
    }

    pub fn target(&self) -> [f64; 3] {
        self.target
    }

    /// Applies a nudge or a recentre (a quit changes nothing).
    pub fn apply(&mut self, action: Action) {
        match action {
            Action::Nudge(axis, sign) => {
                let h = self.workspace_half_m[axis];
                self.target[axis] = (self.target[axis] + sign * self.step_m).clamp(-h, h);
            }
            Action::Recentre => self.target = [0.0; 3],
            Action::Quit => {}
        }
    }
}

/// Puts the terminal in raw mode, and back when dropped (also on an error or a panic).
struct RawMode;

impl RawMode {
    fn enter() -> Result<RawMode> {
        crossterm::terminal::enable_raw_mode().context("cannot put the terminal in raw mode")?;
        Ok(RawMode)
    }
}

impl Drop for RawMode {
    fn drop(&mut self) {
        let _ = crossterm::terminal::disable_raw_mode();
    }
}

/// The latest force to feel, written by the feedback callback without locking.
#[derive(Default)]
struct LatestForce([AtomicU64; 3]);

impl LatestForce {
    fn store(&self, f: [f64; 3]) {
        for (a, v) in self.0.iter().zip(f) {
            a.store(v.to_bits(), Ordering::Relaxed);
        }
    }
    fn load(&self) -> [f64; 3] {
        [0, 1, 2].map(|i| f64::from_bits(self.0[i].load(Ordering::Relaxed)))
    }
}

/// Publishes the keyboard's target to run `run` through `connect` at `rate_hz` until a quit key;
/// in an `mtls` run as `tls` (the `input` identity: the access control lets it publish the
/// stylus target and nothing else).
pub fn steer(
    connect: &str,
    tls: Option<TlsIdentity>,
    run: &str,
    mut target: KeyboardTarget,
    rate_hz: u32,
) -> Result<()> {
    if !std::io::stdin().is_terminal() {
        bail!("teleswarm input keyboard reads keys from a terminal, and standard input is not one");
    }
    let keys = Keys::new(run).map_err(anyhow::Error::msg)?;
    let rt = teleswarm_runner::runtime().context("cannot start the runtime")?;
    rt.block_on(async {
        let session = teleswarm_runner::open_client_session(connect, tls).await?;
        let publisher = session.declare_publisher(keys.input_operator()).await.map_err(anyhow::Error::msg)?;
        let force = Arc::new(LatestForce::default());
        let f = Arc::clone(&force);
        let _feedback = session
            .declare_subscriber(keys.feedback_operator())
            .callback(move |s| {
                if let Ok(sample) = LiveSample::decode(&s.payload().to_bytes()) {
                    f.store(sample.xyz);
                }
            })
            .await
            .map_err(anyhow::Error::msg)?;
        eprintln!("steering run `{run}` at {connect}: arrows/WASD move, R/F up/down, space recentres, Q quits");
        let (tx, mut key_rx) = tokio::sync::mpsc::unbounded_channel();
        let raw = RawMode::enter()?;
        // crossterm's reads block: they get a thread of their own.
        std::thread::spawn(move || {
            while let Ok(event) = crossterm::event::read() {
                if let Event::Key(k) = event
                    && let Some(a) = action_of(&k)
                    && tx.send(a).is_err()
                {
                    break;
                }
            }
        });
        let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / f64::from(rate_hz)));
        let mut seq = 0u64;
        'run: loop {
            tick.tick().await;
            while let Ok(a) = key_rx.try_recv() {
                if a == Action::Quit {
                    break 'run;
                }
                target.apply(a);
            }
            seq += 1;
            let now = SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64);
            let sample = LiveSample { seq, sent_unix_ns: now, xyz: target.target() };
            publisher.put(sample.encode().to_vec()).await.map_err(anyhow::Error::msg)?;
            let (p, f) = (target.target(), force.load());
            eprint!(
                "\r  target [{:+6.1} {:+6.1} {:+6.1}] mm   force to feel [{:+5.2} {:+5.2} {:+5.2}] N ",
                p[0] * 1e3,
                p[1] * 1e3,
                p[2] * 1e3,
                f[0],
                f[1],
                f[2]
            );
            let _ = std::io::stderr().flush();
        }
        drop(raw);
        eprintln!();
        let _ = session.close().await;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn press(code: KeyCode) -> Option<Action> {
        action_of(&KeyEvent::new(code, KeyModifiers::NONE))
    }

    #[test]
    fn keys_move_the_target_in_steps_inside_the_box() {
        let mut t = KeyboardTarget::new([0.08, 0.06, 0.035], 0.005).unwrap();
        for code in [KeyCode::Up, KeyCode::Char('w'), KeyCode::Left, KeyCode::Char('f')] {
            t.apply(press(code).unwrap());
        }
        assert_eq!(t.target(), [0.01, 0.005, -0.005]);
        // Right, on and on: it stops at the box's edge (y = -0.06 m).
        for _ in 0..100 {
            t.apply(press(KeyCode::Char('d')).unwrap());
        }
        assert_eq!(t.target()[1], -0.06);
        t.apply(press(KeyCode::Char(' ')).unwrap());
        assert_eq!(t.target(), [0.0; 3]);
    }

    #[test]
    fn quit_keys_and_unmapped_keys() {
        assert_eq!(press(KeyCode::Esc), Some(Action::Quit));
        assert_eq!(press(KeyCode::Char('q')), Some(Action::Quit));
        assert_eq!(action_of(&KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL)), Some(Action::Quit));
        assert_eq!(press(KeyCode::Char('x')), None);
        let release = KeyEvent { kind: KeyEventKind::Release, ..KeyEvent::new(KeyCode::Up, KeyModifiers::NONE) };
        assert_eq!(action_of(&release), None);
    }

    #[test]
    fn a_step_outside_the_box_is_refused() {
        assert!(KeyboardTarget::new([0.08, 0.06, 0.035], 0.0).is_err());
        assert!(KeyboardTarget::new([0.08, 0.06, 0.035], 0.04).is_err());
    }
}
