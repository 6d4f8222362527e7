//! The WebSocket side: a listener, one task per client (the handshake, which must select
//! `foxglove.websocket.v1`; then the client's outbox out and its subscriptions in), and the task
//! that turns the run's observations into messages. All of it runs on a small runtime of its own,
//! beside the run; the run only ever pushes into a [`DropOldest`] queue.

use crate::hub::{Frame, Hub, HubStats};
use crate::protocol::SUBPROTOCOL;
use crate::ring::{DropOldest, Lossy};
use crate::view::LiveView;
use anyhow::{Context, Result};
use futures_util::{SinkExt, StreamExt};
use std::net::SocketAddr;
use std::sync::Arc;
use teleswarm_config::Scenario;
use teleswarm_proto::{Observation, SimTime};
use tokio::net::{TcpListener, TcpStream};
use tokio_tungstenite::tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tokio_tungstenite::tungstenite::{Message, http};

/// The run's observations wait for the view in a queue of at most this many samples.
pub const INPUT_SAMPLES: usize = 65_536;

/// How long the view and each client's sender wait after a wake-up before taking what came.
const BATCH_PAUSE: std::time::Duration = std::time::Duration::from_millis(10);

/// One observation sample at its simulated time.
pub struct Sample(pub SimTime, pub Observation);

impl Lossy for Sample {}

/// Where a run hands its observations: never waits, drops the oldest when the view lags.
#[derive(Clone)]
pub struct LiveSink {
    input: Arc<DropOldest<Sample>>,
    period_ns: u64,
}

impl std::fmt::Debug for LiveSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "LiveSink(every {} ns)", self.period_ns)
    }
}

impl LiveSink {
    /// Hands over one observation at `t`; only those at the view's instants are kept.
    pub fn offer(&self, t: SimTime, obs: Observation) {
        if t.as_nanos().is_multiple_of(self.period_ns) {
            self.input.push(Sample(t, obs));
        }
    }

    /// Whether `t` is one of the view's instants (a caller may skip building what is not).
    pub fn wants(&self, t: SimTime) -> bool {
        t.as_nanos().is_multiple_of(self.period_ns)
    }
}

/// What the view served, for the end of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LiveStats {
    /// Data frames queued to clients.
    pub queued: u64,
    /// Data frames dropped because a client was slow.
    pub dropped_frames: u64,
    /// Observation samples dropped because the view was slow.
    pub dropped_samples: u64,
}

/// What the view shows and how it introduces itself.
pub struct LiveOptions<'a> {
    /// Where to listen, `HOST:PORT` (port 0: any free one).
    pub listen: &'a str,
    /// With the scenario: the obstacles and every peer's channels from the start.
    pub scenario: Option<&'a Scenario>,
    /// The view's instants: the multiples of this (run.mcap's are the trace instants).
    pub period_ns: u64,
    /// serverInfo's `metadata` (the run's name, ...).
    pub metadata: serde_json::Map<String, serde_json::Value>,
}

/// A running live view.
pub struct LiveServer {
    addr: SocketAddr,
    hub: Arc<Hub>,
    input: Arc<DropOldest<Sample>>,
    period_ns: u64,
    builder: tokio::task::JoinHandle<()>,
    runtime: tokio::runtime::Runtime,
}

impl LiveServer {
    /// Listens on `o.listen` and starts serving; the error names the address.
    pub fn start(o: LiveOptions<'_>) -> Result<LiveServer> {
        let listener = std::net::TcpListener::bind(o.listen).with_context(|| {
            format!("the live view cannot listen on {} (expected HOST:PORT, e.g. 127.0.0.1:8765)", o.listen)
        })?;
        listener.set_nonblocking(true)?;
        let addr = listener.local_addr()?;
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("live-view")
            .enable_io()
            .enable_time()
            .build()
            .context("cannot start the live view's runtime")?;
        let hub = Arc::new(Hub::new("teleswarm", o.metadata));
        let input = Arc::new(DropOldest::new(INPUT_SAMPLES));
        let mut view = LiveView::new(Arc::clone(&hub), o.scenario);
        let listener = {
            let _guard = runtime.enter();
            TcpListener::from_std(listener)?
        };
        runtime.spawn(accept(listener, Arc::clone(&hub)));
        let queue = Arc::clone(&input);
        let builder = runtime.spawn(async move {
            let mut batch = Vec::new();
            loop {
                let closed = queue.is_closed();
                queue.drain_into(&mut batch);
                for Sample(t, obs) in batch.drain(..) {
                    view.observe(t, &obs);
                }
                if closed {
                    view.finish();
                    return;
                }
                queue.wait().await;
                // Woken by the first sample, take the next few with it: one wake-up per batch,
                // not per sample, keeps the view's share of the run's cores small.
                tokio::time::sleep(BATCH_PAUSE).await;
            }
        });
        Ok(LiveServer { addr, hub, input, period_ns: o.period_ns.max(1), builder, runtime })
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The run's handle.
    pub fn sink(&self) -> LiveSink {
        LiveSink { input: Arc::clone(&self.input), period_ns: self.period_ns }
    }

    /// The counts so far.
    pub fn stats(&self) -> LiveStats {
        let h: HubStats = self.hub.stats();
        LiveStats { queued: h.queued, dropped_frames: h.dropped, dropped_samples: self.input.dropped() }
    }

    /// The run is over: the samples still queued are shown, each client is sent what it has
    /// queued (for at most `grace`), and the server stops. Call it outside any async context.
    pub fn finish(self, grace: std::time::Duration) -> LiveStats {
        self.input.close();
        let _ = self.runtime.block_on(self.builder);
        self.hub.close_all();
        let until = std::time::Instant::now() + grace;
        while self.hub.stats().clients > 0 && std::time::Instant::now() < until {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        let h = self.hub.stats();
        let stats = LiveStats { queued: h.queued, dropped_frames: h.dropped, dropped_samples: self.input.dropped() };
        self.runtime.shutdown_background();
        stats
    }
}

async fn accept(listener: TcpListener, hub: Arc<Hub>) {
    loop {
        // A failed accept (no file descriptors left, ...) costs that client only.
        if let Ok((stream, _)) = listener.accept().await {
            tokio::spawn(serve(stream, Arc::clone(&hub)));
        }
    }
}

/// The handshake: the client must offer `foxglove.websocket.v1`, which the answer selects.
#[allow(clippy::result_large_err)]
fn select_subprotocol(req: &Request, mut resp: Response) -> Result<Response, ErrorResponse> {
    let offered = req
        .headers()
        .get_all(http::header::SEC_WEBSOCKET_PROTOCOL)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .any(|v| v.split(',').any(|p| p.trim() == SUBPROTOCOL));
    if !offered {
        let mut err =
            ErrorResponse::new(Some(format!("this server speaks the WebSocket subprotocol {SUBPROTOCOL} only\n")));
        *err.status_mut() = http::StatusCode::BAD_REQUEST;
        return Err(err);
    }
    resp.headers_mut().insert(http::header::SEC_WEBSOCKET_PROTOCOL, http::HeaderValue::from_static(SUBPROTOCOL));
    Ok(resp)
}

async fn serve(stream: TcpStream, hub: Arc<Hub>) {
    let _ = stream.set_nodelay(true);
    let Ok(ws) = tokio_tungstenite::accept_hdr_async(stream, select_subprotocol).await else { return };
    let (client, outbox) = hub.connect();
    let (mut tx, mut rx) = ws.split();
    let mut batch = Vec::new();
    loop {
        let closed = outbox.is_closed();
        outbox.drain_into(&mut batch);
        if batch.is_empty() {
            if closed {
                let _ = tx.close().await;
                break;
            }
            tokio::select! {
                m = rx.next() => match m {
                    Some(Ok(Message::Text(text))) => hub.handle(client, text.as_str()),
                    Some(Ok(Message::Close(_))) | Some(Err(_)) | None => break,
                    Some(Ok(_)) => {}
                },
                () = outbox.wait() => tokio::time::sleep(BATCH_PAUSE).await,
            }
            continue;
        }
        let mut failed = false;
        for f in batch.drain(..) {
            let m = match f {
                Frame::Text(t) => Message::text(t),
                Frame::Binary(b) => Message::binary(b),
            };
            if tx.feed(m).await.is_err() {
                failed = true;
                break;
            }
        }
        if failed || tx.flush().await.is_err() {
            break;
        }
    }
    hub.disconnect(client);
}
