//! Virtual time: the Grant / Done exchange with netem's conductor (the module doc of
//! [`super`]), one window at a time.

use super::*;

pub(super) async fn run_virtual(
    session: &Session,
    keys: &Keys,
    peer: &mut (dyn Peer + Send),
    opts: &PeerRunOptions,
    w: &mut Wiring,
    trace: &mut TraceWriter,
) -> Result<PeerReport, DriverError> {
    let me = peer.id();
    let mut state = VirtualState {
        stamper: Stamper { src: me, run_id: opts.run_id, seq: 0 },
        schedules: (
            RateSchedule::new(opts.control_rate_hz, opts.step),
            RateSchedule::new(opts.trace_rate_hz, opts.step),
        ),
        pending: BTreeMap::new(),
        open: HashMap::new(),
        window_end: SimTime::ZERO,
        report: PeerReport::default(),
    };
    // The last instant of the grid at or before the end, as the conductor steps it.
    let last = SimTime::from_nanos(opts.end.as_nanos() / opts.step.as_nanos() * opts.step.as_nanos());
    let mut last_tick: Option<SimTime> = None;
    loop {
        let ev = tokio::time::timeout(opts.netem_timeout, w.events.recv())
            .await
            .map_err(|_| DriverError::Timeout(format!("{me}: no grant from netem for {:?}", opts.netem_timeout)))?;
        let Some(ev) = ev else { return Ok(state.report) };
        match state.arrived(ev) {
            None => {}
            Some(Event::End) => return Ok(state.report),
            // Netem leaving after the last grant is the end of the run, whichever news comes first.
            Some(Event::NetemLost) if last_tick == Some(last) => return Ok(state.report),
            Some(Event::NetemLost) => {
                return Err(DriverError::LostNetem(format!("{me} lost netem's liveliness token")));
            }
            Some(Event::Start(_)) | Some(Event::Rx(_)) | Some(Event::Request(..)) | Some(Event::Input(_)) => {}
            Some(Event::Grant(grant)) => {
                let mut batch = Vec::new();
                let sent = step_window(session, keys, peer, opts, w, trace, &mut state, grant, &mut batch).await?;
                let to = state.window_end;
                let queried = sent - batch.len() as u32;
                let done = encode_done(&Done { t: to, next_send: peer.next_send(), queried, sent: batch });
                w.done.put(done.clone()).await.map_err(DriverError::zenoh)?;
                if let Some(view) = &w.view {
                    view.put(done).await.map_err(DriverError::zenoh)?;
                }
                last_tick = Some(to);
            }
        }
    }
}

/// What a virtual-time runner keeps between grants.
struct VirtualState {
    stamper: Stamper,
    schedules: (RateSchedule, RateSchedule),
    /// Deliveries that arrived as queries or replies, by (source, sequence), until their grant
    /// hands them over.
    pending: BTreeMap<(PeerId, u64), Envelope>,
    /// The open queries of forwarded requests in `pending`, by the same key.
    open: HashMap<(PeerId, u64), Query>,
    /// The last instant of the latest grant.
    window_end: SimTime,
    report: PeerReport,
}

impl VirtualState {
    fn arrived(&mut self, ev: Event) -> Option<Event> {
        match ev {
            Event::Rx(env) => {
                self.pending.insert((env.src, env.seq), env);
                None
            }
            Event::Request(env, query) => {
                self.open.insert((env.src, env.seq), query);
                self.pending.insert((env.src, env.seq), env);
                None
            }
            other => Some(other),
        }
    }
}

/// Waits for a grant's queried deliveries, then steps the peer through its window; returns how
/// many envelopes it sent (those not sent as queries or replies are in `batch`).
#[allow(clippy::too_many_arguments)]
async fn step_window(
    session: &Session,
    keys: &Keys,
    peer: &mut (dyn Peer + Send),
    opts: &PeerRunOptions,
    w: &mut Wiring,
    trace: &mut TraceWriter,
    st: &mut VirtualState,
    grant: Grant,
    batch: &mut Vec<(PeerId, Envelope)>,
) -> Result<u32, DriverError> {
    let me = peer.id();
    st.window_end = grant.to;
    let queried = |what: &Handed| match what {
        Handed::Queried { src, seq } => Some((*src, *seq)),
        Handed::Carried(_) => None,
    };
    // The queried deliveries may still be on their way as forwarded requests or replies.
    while !grant.deliveries.iter().filter_map(|d| queried(&d.what)).all(|k| st.pending.contains_key(&k)) {
        let ev = tokio::time::timeout(opts.netem_timeout, w.events.recv()).await.map_err(|_| {
            DriverError::Timeout(format!("{me}: deliveries of the grant from {} s never came", grant.from))
        })?;
        let Some(ev) = ev else { return Err(DriverError::Protocol(format!("{me}: the event channel closed"))) };
        match st.arrived(ev) {
            None => {}
            Some(Event::NetemLost) => {
                return Err(DriverError::LostNetem(format!("{me} lost netem during the grant from {} s", grant.from)));
            }
            Some(Event::End) => return Err(DriverError::Protocol(format!("{me}: the run ended inside a grant"))),
            Some(_) => {}
        }
    }
    let (mut inbox, mut held, mut out) = (Vec::new(), Vec::new(), Vec::new());
    let mut deliveries = grant.deliveries.into_iter().peekable();
    let mut sent = 0;
    let mut now = grant.from;
    while now <= grant.to {
        inbox.clear();
        while let Some(d) = deliveries.next_if(|d| d.at == now) {
            match d.what {
                Handed::Carried(env) => match carried_cause(&env, me, opts.run_id) {
                    None => inbox.push(env),
                    Some(cause) => w.rejects.count(KeyFamily::Tick, cause),
                },
                Handed::Queried { src, seq } => {
                    let env = st.pending.remove(&(src, seq)).expect("waited for above");
                    if let Some(query) = st.open.remove(&(src, seq)) {
                        held.push(HeldRequest { src, request: env.body.clone(), query });
                    }
                    inbox.push(env);
                }
            }
        }
        sent += step_and_publish(
            session,
            keys,
            peer,
            w,
            trace,
            &mut st.stamper,
            &mut st.schedules,
            now,
            &inbox,
            &mut held,
            &mut out,
            Some(batch),
            &mut st.report,
        )
        .await?;
        now = now + opts.step;
    }
    Ok(sent)
}

/// Why an envelope carried in a Grant is not for this peer, if it is not: another run's, or the
/// peer's own (netem never hands a peer its own).
fn carried_cause(env: &Envelope, me: PeerId, run_id: u64) -> Option<Cause> {
    if env.run_id != run_id {
        Some(Cause::WrongRun)
    } else if env.src == me {
        Some(Cause::WrongKey)
    } else {
        None
    }
}
