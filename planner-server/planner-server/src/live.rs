//! The live view: the channels a recording holds ([`crate::record`]), served while the planner
//! runs over the Foxglove WebSocket protocol, so that the Foxglove app (or Lichtblick, its open
//! fork) on a laptop can watch every robot, its models and its barrier values.
//!
//! The protocol (github.com/foxglove/ws-protocol, `docs/spec.md`): the client asks for the
//! subprotocol `foxglove.websocket.v1` (the Foxglove SDK's name for the same messages is
//! `foxglove.sdk.v1`; both are accepted); the server sends `serverInfo` and `advertise` (JSON
//! text), the client `subscribe`s to channels by id, and each message then goes out as a binary
//! frame: opcode 1, the subscription's id (u32), the message's time (u64, ns), the payload, all
//! little-endian. Channels are those of [`PlanRecorder`](crate::record::PlanRecorder): ROS 2
//! types in CDR with `ros2msg` schemas, and JSON with JSON schemas.
//!
//! The planner never waits for a viewer. [`LiveSink::write`] only queues: each client has a
//! bounded queue of data frames, and a frame that finds it full is dropped and counted
//! ([`LiveStats::dropped`]). Advertisements go through a queue of their own, which is never
//! full, so that a slow client still learns every channel. Nothing is encoded for a channel
//! no client subscribes to ([`Sink::wants`]), so a server nobody watches costs nearly
//! nothing.

use fleet_glue::lock_unpoisoned;
use fleet_record::{ChannelSpec, RecordError, Sink};
use futures_util::{SinkExt, StreamExt};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{mpsc, watch};
use tokio_tungstenite::tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tokio_tungstenite::tungstenite::http::{HeaderValue, StatusCode};
use tokio_tungstenite::tungstenite::Message;

/// The subprotocols this server speaks, in the order it prefers them.
pub const SUBPROTOCOLS: [&str; 2] = ["foxglove.websocket.v1", "foxglove.sdk.v1"];

/// The address `--foxglove` binds without one: loopback, Foxglove's default port.
pub const DEFAULT_ADDRESS: &str = "127.0.0.1:8765";

/// The binary opcode of a message frame.
const MESSAGE_DATA: u8 = 1;

/// Data frames a client may have queued before new ones are dropped: about 3 MB of scans and
/// markers, some seconds of a small fleet.
const CLIENT_QUEUE_FRAMES: usize = 1024;

/// Why the live view could not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error("cannot listen for Foxglove on {address}: {source} (is another server on that port? try another, or port 0 for any free one)")]
    Bind {
        address: SocketAddr,
        source: std::io::Error,
    },
}

/// What the live view has sent and dropped.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LiveStats {
    /// Clients connected now.
    pub clients: usize,
    /// Channels advertised.
    pub channels: usize,
    /// Data frames queued for a client.
    pub sent: u64,
    /// Data frames dropped because a client's queue was full.
    pub dropped: u64,
}

/// One advertised channel.
#[derive(Debug)]
struct Channel {
    advertised: Advertised,
    /// The last message of a latched channel, sent to each new subscriber.
    latched: Option<(u64, Arc<[u8]>)>,
}

/// A channel as `advertise` describes it.
#[derive(Clone, Debug, Serialize)]
#[serde(rename_all = "camelCase")]
struct Advertised {
    id: u32,
    topic: String,
    encoding: &'static str,
    schema_name: &'static str,
    schema: String,
    schema_encoding: &'static str,
}

/// A connected client: its queues and its subscriptions (channel id -> subscription id).
#[derive(Debug)]
struct Client {
    control: mpsc::UnboundedSender<String>,
    data: mpsc::Sender<Vec<u8>>,
    subscriptions: HashMap<u32, u32>,
}

#[derive(Debug, Default)]
struct State {
    channels: Vec<Channel>,
    by_topic: HashMap<String, u32>,
    clients: HashMap<u64, Client>,
    next_client: u64,
    sent: u64,
    dropped: u64,
}

impl State {
    fn channel(&self, id: u32) -> Option<&Channel> {
        self.channels.get(id.checked_sub(1)? as usize)
    }

    /// Queues `frame` for `client`, or counts it dropped.
    fn queue(data: &mpsc::Sender<Vec<u8>>, frame: Vec<u8>, sent: &mut u64, dropped: &mut u64) {
        match data.try_send(frame) {
            Ok(()) => *sent += 1,
            Err(_) => *dropped += 1,
        }
    }
}

#[derive(Debug)]
struct Shared {
    state: Mutex<State>,
    server_info: String,
}

/// A message frame for subscription `subscription`.
fn frame(subscription: u32, time_ns: u64, payload: &[u8]) -> Vec<u8> {
    let mut f = Vec::with_capacity(13 + payload.len());
    f.push(MESSAGE_DATA);
    f.extend_from_slice(&subscription.to_le_bytes());
    f.extend_from_slice(&time_ns.to_le_bytes());
    f.extend_from_slice(payload);
    f
}

fn advertise_json(channels: &[Advertised]) -> String {
    #[derive(Serialize)]
    struct Advertise<'a> {
        op: &'static str,
        channels: &'a [Advertised],
    }
    serde_json::to_string(&Advertise {
        op: "advertise",
        channels,
    })
    .unwrap_or_default()
}

fn status_json(level: u8, message: &str) -> String {
    serde_json::json!({"op": "status", "level": level, "message": message}).to_string()
}

/// Writes into the live view: a [`Sink`] for [`fleet_record::Sinks`]. Cheap to clone; every
/// clone feeds the same server.
#[derive(Clone, Debug)]
pub struct LiveSink {
    shared: Arc<Shared>,
}

impl LiveSink {
    /// What has been sent and dropped so far.
    pub fn stats(&self) -> LiveStats {
        let state = lock_unpoisoned(&self.shared.state);
        LiveStats {
            clients: state.clients.len(),
            channels: state.channels.len(),
            sent: state.sent,
            dropped: state.dropped,
        }
    }
}

impl Sink for LiveSink {
    fn write(
        &mut self,
        channel: &ChannelSpec<'_>,
        time_ns: u64,
        bytes: &[u8],
    ) -> Result<(), RecordError> {
        let mut state = lock_unpoisoned(&self.shared.state);
        let state = &mut *state;
        let id = match state.by_topic.get(channel.topic) {
            Some(&id) => id,
            None => {
                let id = u32::try_from(state.channels.len() + 1).unwrap_or(u32::MAX);
                let advertised = Advertised {
                    id,
                    topic: channel.topic.to_owned(),
                    encoding: channel.message_encoding,
                    schema_name: channel.schema_name,
                    schema: channel.schema_text()?,
                    schema_encoding: channel.schema_encoding,
                };
                let text = advertise_json(std::slice::from_ref(&advertised));
                for client in state.clients.values() {
                    let _ = client.control.send(text.clone());
                }
                state.channels.push(Channel {
                    advertised,
                    latched: None,
                });
                state.by_topic.insert(channel.topic.to_owned(), id);
                id
            }
        };
        for client in state.clients.values() {
            if let Some(&subscription) = client.subscriptions.get(&id) {
                State::queue(
                    &client.data,
                    frame(subscription, time_ns, bytes),
                    &mut state.sent,
                    &mut state.dropped,
                );
            }
        }
        if channel.latched {
            if let Some(c) = state.channels.get_mut(id as usize - 1) {
                c.latched = Some((time_ns, Arc::from(bytes)));
            }
        }
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<Vec<PathBuf>, RecordError> {
        Ok(Vec::new())
    }

    /// Whether a message on `topic` would reach anyone: its channel is not advertised yet, it
    /// is latched, or a client subscribes to it.
    fn wants(&self, topic: &str) -> bool {
        let state = lock_unpoisoned(&self.shared.state);
        let Some(&id) = state.by_topic.get(topic) else {
            return true;
        };
        state.channel(id).is_some_and(|c| c.latched.is_some())
            || state
                .clients
                .values()
                .any(|c| c.subscriptions.contains_key(&id))
    }
}

/// A running live view, on a thread of its own (so it takes no worker from the planner, and
/// runs the same under `serve`, a simulation over Zenoh or one in process). Dropping it closes
/// the listener and every client's connection.
#[derive(Debug)]
pub struct LiveServer {
    sink: LiveSink,
    address: SocketAddr,
    shutdown: watch::Sender<bool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// How long a stopping server gives its clients to be told, s.
const CLOSE_GRACE: std::time::Duration = std::time::Duration::from_millis(200);

impl LiveServer {
    /// Listens on `address` (port 0: any free port). `name` is what clients are told the
    /// server is.
    pub fn start(address: SocketAddr, name: &str) -> Result<Self, LiveError> {
        let session_id = format!(
            "{}-{}",
            std::process::id(),
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_millis())
        );
        let server_info = serde_json::json!({
            "op": "serverInfo",
            "name": name,
            "capabilities": [],
            "supportedEncodings": [],
            "metadata": {},
            "sessionId": session_id,
        })
        .to_string();
        let shared = Arc::new(Shared {
            state: Mutex::new(State::default()),
            server_info,
        });
        let (shutdown, stop) = watch::channel(false);
        let (bound_tx, bound_rx) = std::sync::mpsc::channel();
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|source| LiveError::Bind { address, source })?;
        let thread_shared = shared.clone();
        let thread = std::thread::Builder::new()
            .name("foxglove-live".into())
            .spawn(move || {
                runtime.block_on(async move {
                    let listener = match TcpListener::bind(address).await {
                        Ok(l) => l,
                        Err(e) => {
                            let _ = bound_tx.send(Err(e));
                            return;
                        }
                    };
                    let _ = bound_tx.send(listener.local_addr());
                    accept_loop(listener, thread_shared, stop).await;
                    tokio::time::sleep(CLOSE_GRACE).await;
                });
            })
            .map_err(|source| LiveError::Bind { address, source })?;
        let bound = bound_rx.recv().unwrap_or_else(|_| {
            Err(std::io::Error::other(
                "the live view's thread ended before it listened",
            ))
        });
        let address = match bound {
            Ok(a) => a,
            Err(source) => {
                let _ = thread.join();
                return Err(LiveError::Bind { address, source });
            }
        };
        tracing::info!(%address, "live view for Foxglove listening");
        Ok(Self {
            sink: LiveSink { shared },
            address,
            shutdown,
            thread: Some(thread),
        })
    }

    /// The address it listens on (the port chosen, for port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.address
    }

    /// What to give [`PlanRecorder`](crate::record::PlanRecorder) to serve its channels.
    pub fn sink(&self) -> LiveSink {
        self.sink.clone()
    }

    /// What has been sent and dropped so far.
    pub fn stats(&self) -> LiveStats {
        self.sink.stats()
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        let _ = self.shutdown.send(true);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

async fn accept_loop(listener: TcpListener, shared: Arc<Shared>, mut stop: watch::Receiver<bool>) {
    loop {
        tokio::select! {
            _ = stop.changed() => return,
            accepted = listener.accept() => match accepted {
                Ok((stream, peer)) => {
                    tokio::spawn(serve_client(stream, peer, shared.clone(), stop.clone()));
                }
                Err(e) => {
                    tracing::warn!(error = %e, "live view: accept failed");
                    tokio::time::sleep(std::time::Duration::from_millis(100)).await;
                }
            },
        }
    }
}

/// The subprotocol to answer with: the first the client offers that this server speaks.
fn chosen_subprotocol(request: &Request) -> Option<&'static str> {
    let offered: Vec<String> = request
        .headers()
        .get_all("sec-websocket-protocol")
        .iter()
        .filter_map(|h| h.to_str().ok())
        .flat_map(|h| h.split(',').map(|p| p.trim().to_owned()))
        .collect();
    offered
        .iter()
        .find_map(|p| SUBPROTOCOLS.iter().find(|s| *s == p).copied())
}

/// What a client sends: the operations this server acts on.
#[derive(Debug, Deserialize)]
#[serde(tag = "op", rename_all = "camelCase")]
enum ClientOp {
    Subscribe {
        subscriptions: Vec<Subscription>,
    },
    #[serde(rename_all = "camelCase")]
    Unsubscribe {
        subscription_ids: Vec<u32>,
    },
}

#[derive(Debug, Deserialize)]
#[serde(rename_all = "camelCase")]
struct Subscription {
    id: u32,
    channel_id: u32,
}

async fn serve_client(
    stream: TcpStream,
    peer: SocketAddr,
    shared: Arc<Shared>,
    mut stop: watch::Receiver<bool>,
) {
    let callback = |request: &Request, mut response: Response| -> Result<Response, ErrorResponse> {
        match chosen_subprotocol(request) {
            Some(p) => {
                response
                    .headers_mut()
                    .insert("sec-websocket-protocol", HeaderValue::from_static(p));
                Ok(response)
            }
            None => {
                let mut refusal = ErrorResponse::new(Some(format!(
                    "this is a Foxglove WebSocket server: ask for the subprotocol {}",
                    SUBPROTOCOLS.join(" or ")
                )));
                *refusal.status_mut() = StatusCode::BAD_REQUEST;
                Err(refusal)
            }
        }
    };
    let ws = match tokio_tungstenite::accept_hdr_async(stream, callback).await {
        Ok(ws) => ws,
        Err(e) => {
            tracing::debug!(%peer, error = %e, "live view: handshake refused");
            return;
        }
    };
    let (control_tx, mut control_rx) = mpsc::unbounded_channel::<String>();
    let (data_tx, mut data_rx) = mpsc::channel::<Vec<u8>>(CLIENT_QUEUE_FRAMES);
    let client_id = {
        let mut state = lock_unpoisoned(&shared.state);
        let id = state.next_client;
        state.next_client += 1;
        // Under the lock: a channel added from now on is advertised through this queue, and
        // every earlier one is in this first advertisement.
        let _ = control_tx.send(shared.server_info.clone());
        let channels: Vec<Advertised> = state
            .channels
            .iter()
            .map(|c| c.advertised.clone())
            .collect();
        if !channels.is_empty() {
            let _ = control_tx.send(advertise_json(&channels));
        }
        state.clients.insert(
            id,
            Client {
                control: control_tx,
                data: data_tx,
                subscriptions: HashMap::new(),
            },
        );
        id
    };
    tracing::info!(%peer, "live view: a client connected");
    let (mut out, mut incoming) = ws.split();
    let result: Result<(), tokio_tungstenite::tungstenite::Error> = async {
        loop {
            tokio::select! {
                biased;
                _ = stop.changed() => {
                    out.send(Message::Close(None)).await?;
                    return Ok(());
                }
                Some(text) = control_rx.recv() => out.send(Message::text(text)).await?,
                Some(data) = data_rx.recv() => out.send(Message::binary(data)).await?,
                message = incoming.next() => match message {
                    None => return Ok(()),
                    Some(Err(e)) => return Err(e),
                    Some(Ok(Message::Text(text))) => {
                        if let Some(reply) = on_client_text(&shared, client_id, text.as_str()) {
                            out.send(Message::text(reply)).await?;
                        }
                    }
                    Some(Ok(Message::Close(_))) => return Ok(()),
                    Some(Ok(_)) => {}
                },
            }
        }
    }
    .await;
    lock_unpoisoned(&shared.state).clients.remove(&client_id);
    match result {
        Ok(()) => tracing::info!(%peer, "live view: a client left"),
        Err(e) => tracing::info!(%peer, error = %e, "live view: a client's connection ended"),
    }
}

/// Acts on a client's text message; what to answer, if anything (a status for what it could
/// not do).
fn on_client_text(shared: &Shared, client_id: u64, text: &str) -> Option<String> {
    let op: ClientOp = match serde_json::from_str(text) {
        Ok(op) => op,
        Err(e) => {
            // Operations this server does not offer (parameters, services...) end here too.
            tracing::debug!(error = %e, "live view: a client message not acted on");
            return None;
        }
    };
    let mut state = lock_unpoisoned(&shared.state);
    let state = &mut *state;
    let mut unknown = Vec::new();
    match op {
        ClientOp::Subscribe { subscriptions } => {
            for s in subscriptions {
                let latched = match state.channel(s.channel_id) {
                    None => {
                        unknown.push(s.channel_id);
                        continue;
                    }
                    Some(c) => c.latched.clone(),
                };
                let client = state.clients.get_mut(&client_id)?;
                client.subscriptions.insert(s.channel_id, s.id);
                if let Some((time_ns, bytes)) = latched {
                    State::queue(
                        &client.data,
                        frame(s.id, time_ns, &bytes),
                        &mut state.sent,
                        &mut state.dropped,
                    );
                }
            }
        }
        ClientOp::Unsubscribe { subscription_ids } => {
            if let Some(client) = state.clients.get_mut(&client_id) {
                client
                    .subscriptions
                    .retain(|_, sub| !subscription_ids.contains(sub));
            }
        }
    }
    (!unknown.is_empty()).then(|| status_json(1, &format!("no channel with id {unknown:?}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(protocols: &[&str]) -> Request {
        let mut b = Request::builder().uri("ws://127.0.0.1/");
        for p in protocols {
            b = b.header("sec-websocket-protocol", *p);
        }
        b.body(()).expect("a request")
    }

    #[test]
    fn either_subprotocol_is_spoken_and_others_are_refused() {
        assert_eq!(
            chosen_subprotocol(&request(&["foxglove.websocket.v1"])),
            Some("foxglove.websocket.v1")
        );
        assert_eq!(
            chosen_subprotocol(&request(&["x.v2, foxglove.sdk.v1"])),
            Some("foxglove.sdk.v1")
        );
        assert_eq!(chosen_subprotocol(&request(&["x.v2"])), None);
        assert_eq!(chosen_subprotocol(&request(&[])), None);
    }

    #[test]
    fn a_message_frame_is_opcode_subscription_time_payload_little_endian() {
        let f = frame(0x0102_0304, 0x1122_3344_5566_7788, b"ab");
        assert_eq!(
            f,
            [1, 4, 3, 2, 1, 0x88, 0x77, 0x66, 0x55, 0x44, 0x33, 0x22, 0x11, b'a', b'b']
        );
    }

    #[test]
    fn subscriptions_parse_as_the_protocol_writes_them() {
        let op: ClientOp =
            serde_json::from_str(r#"{"op":"subscribe","subscriptions":[{"id":7,"channelId":3}]}"#)
                .expect("subscribe");
        assert!(
            matches!(op, ClientOp::Subscribe { subscriptions } if subscriptions[0].id == 7 && subscriptions[0].channel_id == 3)
        );
        let op: ClientOp =
            serde_json::from_str(r#"{"op":"unsubscribe","subscriptionIds":[7]}"#).expect("unsub");
        assert!(
            matches!(op, ClientOp::Unsubscribe { subscription_ids } if subscription_ids == [7])
        );
    }
}
