//! `teleswarm bench virtual` (also `bench lockstep`): what virtual time costs, windowed against
//! the lockstep, beside what Zenoh itself costs.
//!
//! 1. The raw Zenoh round trip with the session options every peer uses (peer mode, explicit
//!    loopback endpoints, no multicast scouting, Block + RealTime like the clock): two sessions in
//!    this process, one publishes a ping, the other's callback hands it to a task that publishes the
//!    pong (the peers' callback -> channel -> task pattern), N round trips after a warm-up.
//! 2. For each window mode (lookahead, step), the conducted run `teleswarm run --transport zenoh
//!    --clock virtual` with N agents (a grid formation, generated) and of the default scenario,
//!    timed between 20 % and 80 % of simulated time on the recorder's progress, so that process
//!    start-up and shutdown are left out; with netem's window counts (`netem.json` `windows`).
//! 3. The same grids in process (lookahead), and the default scenario in process, both modes, whole
//!    runs.

use crate::driver::Transport;
use crate::run::{RunMode, run_scenario};
use anyhow::{Context, Result};
use serde::Serialize;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use teleswarm_config::{Scenario, UavSpec, default_scenario};
use teleswarm_netem::conductor::{Window, WindowStats};
use teleswarm_runner::{ClockMode, ZenohEndpoints, open_session, runtime};
use zenoh::qos::{CongestionControl, Priority};

#[derive(Clone, Debug)]
pub struct LockstepOptions {
    pub round_trips: usize,
    pub agents: Vec<usize>,
    /// Simulated seconds per agent count [default: 200 / N, clamped to 2..=10].
    pub sim_s: Option<f64>,
    /// Simulated seconds of the default scenario's run.
    pub default_sim_s: f64,
    /// The executable with the peer subcommands.
    pub peer_exe: PathBuf,
}

#[derive(Clone, Debug, Serialize)]
pub struct RoundTrip {
    pub count: usize,
    pub median_us: f64,
    pub p99_us: f64,
    pub min_us: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct StepRate {
    pub scenario: String,
    /// `zenoh` or `inproc`.
    pub transport: String,
    /// `lookahead` or `step`.
    pub window: String,
    pub agents: usize,
    pub sim_s: f64,
    /// Physics steps (of `time.physics_step_ms`) inside the timed part of the run.
    pub steps: u64,
    /// Wall time of the timed part (20 % to 80 % of simulated time over Zenoh, the whole run in
    /// process).
    pub timed_wall_s: f64,
    pub steps_per_s: f64,
    /// Rounds of grants per simulated second, over the whole run.
    pub rounds_per_sim_s: f64,
    /// Physics steps per grant, over the whole run.
    pub mean_window_steps: f64,
    /// Clock messages per round over the whole run: a Grant and a Done per granted peer. Over
    /// Zenoh these carry every envelope but the negotiation's queries and replies.
    pub clock_messages_per_round: f64,
    /// Envelopes per round over the whole run: delivered plus sent.
    pub envelopes_per_round: f64,
    /// Round time over the raw round trip's median (Zenoh only).
    pub round_over_round_trip: Option<f64>,
    /// Simulated seconds per wall second in the timed part.
    pub real_time_factor: f64,
    /// Wall time of the timed part per envelope sent in it, us (every cost of the run charged to
    /// its envelopes; `check`'s estimate takes grid50's in process, src/check/cost.rs).
    pub us_per_envelope: f64,
    /// The whole run, start-up and shutdown included.
    pub total_wall_s: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct LockstepReport {
    pub command: String,
    pub cores: usize,
    pub round_trip: RoundTrip,
    pub runs: Vec<StepRate>,
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    let n = sorted.len();
    sorted[((q * n as f64).ceil() as usize).clamp(1, n) - 1]
}

/// N ping-pong round trips between two sessions on loopback.
pub fn round_trip(n: usize) -> Result<RoundTrip> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let rt = runtime()?;
    let mut us: Vec<f64> = rt.block_on(async {
        let a = open_session(&ZenohEndpoints { listen: vec![ep.clone()], ..Default::default() })
            .await
            .map_err(anyhow::Error::msg)?;
        let b = open_session(&ZenohEndpoints { connect: vec![ep.clone()], ..Default::default() })
            .await
            .map_err(anyhow::Error::msg)?;
        let ping = a
            .declare_publisher("teleswarm/bench/ping")
            .congestion_control(CongestionControl::Block)
            .priority(Priority::RealTime)
            .await
            .map_err(anyhow::Error::msg)?;
        let pong = b
            .declare_publisher("teleswarm/bench/pong")
            .congestion_control(CongestionControl::Block)
            .priority(Priority::RealTime)
            .await
            .map_err(anyhow::Error::msg)?;
        let (to_b, mut at_b) = tokio::sync::mpsc::unbounded_channel();
        let _sb = b
            .declare_subscriber("teleswarm/bench/ping")
            .callback(move |s| {
                let _ = to_b.send(s.payload().to_bytes().into_owned());
            })
            .await
            .map_err(anyhow::Error::msg)?;
        let (to_a, mut at_a) = tokio::sync::mpsc::unbounded_channel();
        let _sa = a
            .declare_subscriber("teleswarm/bench/pong")
            .callback(move |s| {
                let _ = to_a.send(s.payload().to_bytes().into_owned());
            })
            .await
            .map_err(anyhow::Error::msg)?;
        let echo = tokio::spawn(async move {
            while let Some(p) = at_b.recv().await {
                if pong.put(p).await.is_err() {
                    break;
                }
            }
        });
        // Until the routes are up, a ping may go unanswered: retry the first one.
        let up = Instant::now();
        loop {
            ping.put(vec![0u8; 14]).await.map_err(anyhow::Error::msg)?;
            if tokio::time::timeout(Duration::from_millis(100), at_a.recv()).await.is_ok() {
                break;
            }
            anyhow::ensure!(up.elapsed() < Duration::from_secs(10), "the bench sessions never connected");
        }
        while at_a.try_recv().is_ok() {}
        let mut times = Vec::with_capacity(n);
        for i in 0..(n + n / 10 + 10) {
            let t0 = Instant::now();
            ping.put(vec![1u8; 14]).await.map_err(anyhow::Error::msg)?;
            tokio::time::timeout(Duration::from_secs(5), at_a.recv()).await.context("a pong never came")?;
            // The first tenth warms up.
            if i >= n / 10 + 10 {
                times.push(t0.elapsed().as_secs_f64() * 1e6);
            }
        }
        echo.abort();
        let _ = a.close().await;
        let _ = b.close().await;
        anyhow::Ok(times)
    })?;
    us.sort_by(f64::total_cmp);
    Ok(RoundTrip { count: us.len(), median_us: percentile(&us, 0.5), p99_us: percentile(&us, 0.99), min_us: us[0] })
}

/// How long a grid run of `n` agents simulates by default: long enough that its timed 20-80 %
/// spans seconds of wall time even at the lockstep's pace (a 2.5 s run timed about 0.3 s, and
/// its factor moved 2.5-fold between runs), short enough that the whole bench stays near 3 min.
pub fn default_grid_sim_s(n: usize) -> f64 {
    (200.0 / n as f64).clamp(2.0, 10.0)
}

/// The default scenario with `n` UAVs on a grid 2 m apart (rows of up to 8, from the origin, away
/// from the obstacles), the formation template the same grid, `sim_s` simulated seconds.
pub fn grid_scenario(n: usize, sim_s: f64) -> Scenario {
    let cols = n.clamp(1, 8);
    let points = (0..n).map(|k| [2.0 * (k % cols) as f64, 2.0 * (k / cols) as f64, 0.0]).collect();
    formation_scenario(&format!("grid{n}"), points, sim_s)
}

/// The default scenario with one UAV at each of `points` (ids from 1, the first the leader), the
/// formation template the same points, hovering for all of its `sim_s` simulated seconds.
pub fn formation_scenario(name: &str, points: Vec<[f64; 3]>, sim_s: f64) -> Scenario {
    let mut s = default_scenario();
    s.name = name.to_string();
    s.duration_s = sim_s;
    s.metrics.final_hover_s = sim_s;
    s.uavs = points
        .iter()
        .enumerate()
        .map(|(k, &p)| UavSpec { id: k as u16 + 1, initial_position_m: p, initial_yaw_rad: 0.0 })
        .collect();
    s.formation.leader = 1;
    s.formation.template_m = points;
    s
}

/// A virtual-time run of `s` with `transport` and `window`, timed.
fn step_rate(
    s: &Scenario,
    transport: Transport,
    window: Window,
    peer_exe: &std::path::Path,
    rtt_us: f64,
) -> Result<StepRate> {
    // The supervisor's own checks run through the loader: a generated scenario must validate.
    let s = teleswarm_config::load_str(&s.to_toml(), &format!("<bench {}>", s.name), std::path::Path::new("."))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let tmp = std::env::temp_dir().join(format!("teleswarm-bench-{}-{}", std::process::id(), s.name));
    let _ = std::fs::remove_dir_all(&tmp);
    let mode = RunMode {
        peer_exe: Some(peer_exe.to_path_buf()),
        transport,
        window,
        // Timed and deleted: nobody looks at it.
        views: false,
        ..RunMode::zenoh(ClockMode::Virtual)
    };
    let (mut first, mut last, mut t20, mut t80) = (None, None, None, None);
    let started = Instant::now();
    let windows = match transport {
        // The driver itself, without a run directory: the run alone is timed.
        Transport::Inproc => {
            std::fs::create_dir_all(&tmp)?;
            let r = crate::InProcessDriver::new(&s)?.with_window(window).run(&tmp, |_| {});
            let _ = std::fs::remove_dir_all(&tmp);
            r.with_context(|| format!("the {} run failed", s.name))?.windows
        }
        Transport::Zenoh => {
            let result = run_scenario(&s, &tmp, mode, |f| {
                if first.is_none() {
                    first = Some((Instant::now(), f));
                }
                last = Some((Instant::now(), f));
                if f >= 0.2 && t20.is_none() {
                    t20 = Some((Instant::now(), f));
                }
                if f >= 0.8 && t80.is_none() {
                    t80 = Some((Instant::now(), f));
                }
            });
            let windows = result.as_ref().ok().and_then(|(_, dir)| read_windows(dir));
            let _ = std::fs::remove_dir_all(&tmp);
            result.with_context(|| format!("the {} run failed", s.name))?;
            windows
        }
    };
    let ended = Instant::now();
    let total_wall_s = ended.duration_since(started).as_secs_f64();
    let w = windows.context("the run reported no window counts")?;
    let step_s = s.physics_step().as_secs_f64();
    let (sim, timed) = match transport {
        // From 20 % to 80 % of the run, away from start-up and collection; a run so quick that
        // its progress reports are coarser than that is timed from its first report to its last,
        // or, with a single report, to its end (collection included: a lower bound), or with none
        // the whole run.
        Transport::Zenoh => {
            let span = |(a, fa): (Instant, f64), (b, fb): (Instant, f64)| {
                (fb - fa >= 0.3).then(|| ((fb - fa) * s.duration_s, b.duration_since(a).as_secs_f64().max(1e-9)))
            };
            match first {
                Some((a, fa)) => t20
                    .zip(t80)
                    .and_then(|(x, y)| span(x, y))
                    .or_else(|| span((a, fa), last?))
                    .unwrap_or(((1.0 - fa) * s.duration_s, ended.duration_since(a).as_secs_f64().max(1e-9))),
                // Over before its first progress report: the whole run, start-up included.
                None => (s.duration_s, total_wall_s),
            }
        }
        Transport::Inproc => (s.duration_s, total_wall_s),
    };
    let steps = (sim / step_s).round() as u64;
    let rounds_per_sim_s = w.rounds as f64 / s.duration_s;
    let round_ms = 1e3 * timed / (rounds_per_sim_s * sim).max(1e-9);
    Ok(StepRate {
        scenario: s.name.clone(),
        transport: format!("{transport:?}").to_lowercase(),
        window: format!("{window:?}").to_lowercase(),
        agents: s.uavs.len(),
        sim_s: s.duration_s,
        steps,
        timed_wall_s: timed,
        steps_per_s: steps as f64 / timed,
        rounds_per_sim_s,
        mean_window_steps: w.steps as f64 / w.grants.max(1) as f64,
        clock_messages_per_round: (2 * w.grants) as f64 / w.rounds.max(1) as f64,
        envelopes_per_round: (w.deliveries + w.sent) as f64 / w.rounds.max(1) as f64,
        round_over_round_trip: (transport == Transport::Zenoh).then(|| round_ms * 1e3 / rtt_us),
        real_time_factor: sim / timed,
        us_per_envelope: timed * 1e6 / (w.sent as f64 * sim / s.duration_s).max(1.0),
        total_wall_s,
    })
}

/// The conductor's counts of a finished Zenoh run, from netem's report.
fn read_windows(dir: &std::path::Path) -> Option<WindowStats> {
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("netem.json")).ok()?).ok()?;
    serde_json::from_value(json.get("windows")?.clone()).ok()
}

pub fn lockstep(o: &LockstepOptions, mut progress: impl FnMut(&str)) -> Result<LockstepReport> {
    progress(&format!("raw zenoh round trip x {}", o.round_trips));
    let round_trip = round_trip(o.round_trips)?;
    let rtt = round_trip.median_us;
    let mut runs = Vec::new();
    let mut paper = default_scenario();
    paper.duration_s = o.default_sim_s;
    paper.metrics.final_hover_s = paper.metrics.final_hover_s.min(o.default_sim_s);
    for window in [Window::Lookahead, Window::Step] {
        for &n in &o.agents {
            let sim_s = o.sim_s.unwrap_or(default_grid_sim_s(n));
            progress(&format!("{n} agents, {sim_s} s simulated, window {window:?}"));
            runs.push(step_rate(&grid_scenario(n, sim_s), Transport::Zenoh, window, &o.peer_exe, rtt)?);
        }
        progress(&format!("the default scenario, {} s simulated, window {window:?}", o.default_sim_s));
        runs.push(step_rate(&paper, Transport::Zenoh, window, &o.peer_exe, rtt)?);
    }
    for &n in &o.agents {
        let sim_s = o.sim_s.unwrap_or(default_grid_sim_s(n));
        progress(&format!("{n} agents in process, {sim_s} s simulated"));
        runs.push(step_rate(&grid_scenario(n, sim_s), Transport::Inproc, Window::Lookahead, &o.peer_exe, rtt)?);
    }
    let mut whole = default_scenario();
    whole.name = "paper-170".into();
    for window in [Window::Lookahead, Window::Step] {
        progress(&format!("the default scenario in process, {} s simulated, window {window:?}", whole.duration_s));
        runs.push(step_rate(&whole, Transport::Inproc, window, &o.peer_exe, rtt)?);
    }
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    Ok(LockstepReport { command, cores, round_trip, runs })
}

pub fn table(r: &LockstepReport) -> String {
    let rt = &r.round_trip;
    let mut out = format!(
        "raw zenoh round trip (2 sessions, loopback, {} round trips): median {:.1} us, p99 {:.1} us, min {:.1} us\n",
        rt.count, rt.median_us, rt.p99_us, rt.min_us
    );
    out.push_str(&format!(
        "{:<10} {:>6} {:>9} {:>6} {:>6} {:>8} {:>8} {:>9} {:>8} {:>8} {:>9} {:>8} {:>7} {:>8}\n",
        "scenario",
        "via",
        "window",
        "agents",
        "sim s",
        "timed s",
        "rounds/s",
        "steps/win",
        "clk/rnd",
        "env/rnd",
        "rnd/rtt",
        "rtf",
        "us/env",
        "total s"
    ));
    for x in &r.runs {
        let per_rtt = x.round_over_round_trip.map_or("-".to_string(), |v| format!("{v:.1}"));
        out.push_str(&format!(
            "{:<10} {:>6} {:>9} {:>6} {:>6.1} {:>8.2} {:>8.1} {:>9.1} {:>8.1} {:>8.1} {:>9} {:>8.3} {:>7.2} {:>8.1}\n",
            x.scenario,
            x.transport,
            x.window,
            x.agents,
            x.sim_s,
            x.timed_wall_s,
            x.rounds_per_sim_s,
            x.mean_window_steps,
            x.clock_messages_per_round,
            x.envelopes_per_round,
            per_rtt,
            x.real_time_factor,
            x.us_per_envelope,
            x.total_wall_s
        ));
    }
    for (scenario, via) in r.runs.iter().filter(|x| x.window == "lookahead").map(|x| (&x.scenario, &x.transport)) {
        let rtf = |w: &str| {
            r.runs
                .iter()
                .find(|x| &x.scenario == scenario && &x.transport == via && x.window == w)
                .map(|x| x.real_time_factor)
        };
        if let (Some(a), Some(b)) = (rtf("lookahead"), rtf("step")) {
            out.push_str(&format!("{scenario} via {via}: lookahead / step real-time factor = {:.2}\n", a / b));
        }
    }
    out.push_str(&format!(
        "({} cores; rounds/s: rounds of grants per simulated second; steps/win: physics steps per grant; \
         clk/rnd: Grants and Dones per round; env/rnd: envelopes delivered and sent per round; \
         rtf: simulated seconds per wall second; us/env: timed wall time per envelope sent)\n",
        r.cores
    ));
    out
}
