//! Wall time: the peer stepped on the physics grid of a monotonic clock whose zero is netem's
//! start instant, its envelopes published as they are sent.

use super::*;

pub(super) async fn run_wall(
    session: &Session,
    keys: &Keys,
    peer: &mut (dyn Peer + Send),
    opts: &PeerRunOptions,
    w: &mut Wiring,
    trace: &mut TraceWriter,
) -> Result<PeerReport, DriverError> {
    let me = peer.id();
    let mut report = PeerReport::default();
    // Wait for netem's start instant (simulated time 0), in ns since the UNIX epoch.
    let start_unix = loop {
        match tokio::time::timeout(opts.netem_timeout, w.events.recv()).await {
            Ok(Some(Event::Start(t))) => break t,
            Ok(Some(Event::NetemLost)) => return Err(DriverError::LostNetem(format!("{me} lost netem before start"))),
            Ok(Some(Event::End)) | Ok(None) => return Ok(report),
            Ok(Some(_)) => {}
            Err(_) => return Err(DriverError::Timeout(format!("{me}: netem never announced the start"))),
        }
    };
    let now_unix = unix_now_ns() as i128;
    report.start_heard_unix_ns = u64::try_from(now_unix).ok();
    let offset = start_unix as i128 - now_unix;
    let start = if offset >= 0 {
        Instant::now() + Duration::from_nanos(offset as u64)
    } else {
        Instant::now().checked_sub(Duration::from_nanos((-offset) as u64)).unwrap_or_else(Instant::now)
    };
    let mut stamper = Stamper { src: me, run_id: opts.run_id, seq: 0 };
    let mut schedules =
        (RateSchedule::new(opts.control_rate_hz, opts.step), RateSchedule::new(opts.trace_rate_hz, opts.step));
    let h = opts.step.as_nanos();
    let steps = opts.end.as_nanos() / h;
    let mut out = Vec::new();
    let mut inbox = Vec::new();
    let mut held = Vec::new();
    let mut metronome = crate::metronome::Metronome::start(start, Duration::from_nanos(h), steps)?;
    let mut k = 0u64;
    while k <= steps {
        let due = start + Duration::from_nanos(k * h);
        if !metronome.until(k).await {
            break;
        }
        report.max_step_lag = report.max_step_lag.max(Instant::now().saturating_duration_since(due));
        // Everything that arrived so far is handed at this tick; the rest waits for the next.
        inbox.clear();
        while let Ok(ev) = w.events.try_recv() {
            match ev {
                Event::Rx(env) => inbox.push(env),
                Event::Request(env, query) => {
                    held.push(HeldRequest { src: env.src, request: env.body.clone(), query });
                    inbox.push(env);
                }
                Event::Input(payload) => {
                    if let Some(live) = peer.live_input() {
                        live.offer_input(&payload);
                    }
                }
                Event::NetemLost => return Err(DriverError::LostNetem(format!("{me} lost netem at tick {k}"))),
                Event::End => return Ok(report),
                Event::Grant(_) | Event::Start(_) => {}
            }
        }
        // Catch up on ticks the scheduler made us miss (with nothing delivered), then step the
        // current one with everything that arrived.
        let elapsed = Instant::now().saturating_duration_since(start).as_nanos() as u64;
        let target = (elapsed / h).clamp(k, steps);
        while k <= target {
            // The requests go with their deliveries, to the last step.
            let mut none = Vec::new();
            let (delivered, requests): (&[Envelope], _) =
                if k == target { (&inbox, &mut held) } else { (&[], &mut none) };
            report.late_steps += u64::from(k < target);
            step_and_publish(
                session,
                keys,
                peer,
                w,
                trace,
                &mut stamper,
                &mut schedules,
                SimTime::from_nanos(k * h),
                delivered,
                requests,
                &mut out,
                None,
                &mut report,
            )
            .await?;
            k += 1;
        }
    }
    Ok(report)
}

/// Now, in ns since the UNIX epoch (0 before it).
pub(super) fn unix_now_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}
