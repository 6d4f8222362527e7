//! `teleswarm bench lockstep`: what the virtual-time lockstep costs against what Zenoh itself costs.
//!
//! 1. The raw Zenoh round trip with the session options every peer uses (peer mode, explicit
//!    loopback endpoints, no multicast scouting, Block + RealTime like the clock): two sessions in
//!    this process, one publishes a ping, the other's callback hands it to a task that publishes the
//!    pong (the peers' callback -> channel -> task pattern), N round trips after a warm-up.
//! 2. The conducted step rate of `teleswarm run --transport zenoh --clock virtual` with N agents
//!    (a grid formation, generated) and of the default scenario, timed between 20 % and 80 % of
//!    simulated time on the recorder's progress, so that process start-up and shutdown are left out.

use crate::run::{RunMode, run_scenario};
use anyhow::{Context, Result};
use serde::Serialize;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use teleswarm_config::{Scenario, UavSpec, default_scenario};
use teleswarm_proto::driver::{ClockMode, ZenohEndpoints, open_session, runtime};
use zenoh::qos::{CongestionControl, Priority};

#[derive(Clone, Debug)]
pub struct LockstepOptions {
    pub round_trips: usize,
    pub agents: Vec<usize>,
    /// Simulated seconds per agent count [default: 50 / N, clamped to 1..=10].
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
    pub agents: usize,
    pub sim_s: f64,
    /// Steps (of `time.physics_step_ms`) inside the timed window.
    pub steps: u64,
    pub window_wall_s: f64,
    pub steps_per_s: f64,
    pub step_ms: f64,
    /// Step time over the raw round trip's median.
    pub step_over_round_trip: f64,
    /// Simulated seconds per wall second inside the window.
    pub real_time_factor: f64,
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

/// The default scenario with `n` UAVs on a grid 2 m apart (rows of up to 8, from the origin, away
/// from the obstacles), the formation template the same grid, `sim_s` simulated seconds.
pub fn grid_scenario(n: usize, sim_s: f64) -> Scenario {
    let mut s = default_scenario();
    let cols = n.clamp(1, 8);
    let at = |k: usize| [2.0 * (k % cols) as f64, 2.0 * (k / cols) as f64, 0.0];
    s.name = format!("grid{n}");
    s.duration_s = sim_s;
    s.metrics.final_hover_s = sim_s;
    s.uavs = (0..n).map(|k| UavSpec { id: k as u16 + 1, initial_position_m: at(k) }).collect();
    s.formation.leader = 1;
    s.formation.template_m = (0..n).map(at).collect();
    s
}

/// Steps per second of a zenoh virtual-time run of `s`.
fn step_rate(s: &Scenario, peer_exe: &std::path::Path, rtt_us: f64) -> Result<StepRate> {
    // The supervisor's own checks run through the loader: a generated scenario must validate.
    let s = teleswarm_config::load_str(&s.to_toml(), &format!("<bench {}>", s.name), std::path::Path::new("."))
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let tmp = std::env::temp_dir().join(format!("teleswarm-bench-{}-{}", std::process::id(), s.name));
    let _ = std::fs::remove_dir_all(&tmp);
    let mode = RunMode { peer_exe: Some(peer_exe.to_path_buf()), ..RunMode::zenoh(ClockMode::Virtual) };
    let (mut t20, mut t80) = (None, None);
    let started = Instant::now();
    let result = run_scenario(&s, &tmp, mode, |f| {
        if f >= 0.2 && t20.is_none() {
            t20 = Some((Instant::now(), f));
        }
        if f >= 0.8 && t80.is_none() {
            t80 = Some((Instant::now(), f));
        }
    });
    let total_wall_s = started.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&tmp);
    result.with_context(|| format!("the {} run failed", s.name))?;
    let ((a, fa), (b, fb)) = (t20.context("no progress seen")?, t80.context("no progress seen")?);
    let step_s = s.physics_step().as_secs_f64();
    let sim = (fb - fa) * s.duration_s;
    let steps = (sim / step_s).round() as u64;
    let window = b.duration_since(a).as_secs_f64().max(1e-9);
    let steps_per_s = steps as f64 / window;
    let step_ms = 1e3 / steps_per_s;
    Ok(StepRate {
        scenario: s.name.clone(),
        agents: s.uavs.len(),
        sim_s: s.duration_s,
        steps,
        window_wall_s: window,
        steps_per_s,
        step_ms,
        step_over_round_trip: step_ms * 1e3 / rtt_us,
        real_time_factor: sim / window,
        total_wall_s,
    })
}

pub fn lockstep(o: &LockstepOptions, mut progress: impl FnMut(&str)) -> Result<LockstepReport> {
    progress(&format!("raw zenoh round trip x {}", o.round_trips));
    let round_trip = round_trip(o.round_trips)?;
    let mut runs = Vec::new();
    for &n in &o.agents {
        let sim_s = o.sim_s.unwrap_or((50.0 / n as f64).clamp(1.0, 10.0));
        progress(&format!("{n} agents, {sim_s} s simulated"));
        runs.push(step_rate(&grid_scenario(n, sim_s), &o.peer_exe, round_trip.median_us)?);
    }
    progress(&format!("the default scenario, {} s simulated", o.default_sim_s));
    let mut paper = default_scenario();
    paper.duration_s = o.default_sim_s;
    paper.metrics.final_hover_s = paper.metrics.final_hover_s.min(o.default_sim_s);
    runs.push(step_rate(&paper, &o.peer_exe, round_trip.median_us)?);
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
        "{:<10} {:>6} {:>6} {:>7} {:>9} {:>9} {:>8} {:>9} {:>6} {:>8}\n",
        "scenario", "agents", "sim s", "steps", "window s", "steps/s", "step ms", "step/rtt", "rtf", "total s"
    ));
    for x in &r.runs {
        out.push_str(&format!(
            "{:<10} {:>6} {:>6.1} {:>7} {:>9.2} {:>9.1} {:>8.3} {:>9.1} {:>6.3} {:>8.1}\n",
            x.scenario,
            x.agents,
            x.sim_s,
            x.steps,
            x.window_wall_s,
            x.steps_per_s,
            x.step_ms,
            x.step_over_round_trip,
            x.real_time_factor,
            x.total_wall_s
        ));
    }
    out.push_str(&format!("({} cores; rtf: simulated seconds per wall second)\n", r.cores));
    out
}
