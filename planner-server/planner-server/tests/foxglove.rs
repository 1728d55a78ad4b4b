//! `--foxglove`: the live view, watched as the Foxglove app would watch it. The client here is
//! written from the protocol's specification (github.com/foxglove/ws-protocol, docs/spec.md),
//! not from the server's code: it asks for the subprotocol, reads `serverInfo` and
//! `advertise`, subscribes by channel id and decodes the binary message frames.

mod common;

use common::{planner_bin, spawn};
use futures_util::{SinkExt, StreamExt};
use planner_server::live::LiveServer;
use ros_msgs::cdr::CdrMessage;
use ros_msgs::msgs::LaserScan;
use ros_msgs::viz::MarkerArray;
use std::collections::{BTreeMap, HashMap};
use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::time::Duration;
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::http::HeaderValue;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};

type Ws = WebSocketStream<MaybeTlsStream<TcpStream>>;

/// Longest wait for anything the test expects.
const PATIENCE: Duration = Duration::from_secs(90);

/// An advertised channel, as the client keeps it.
#[derive(Clone, Debug)]
struct Advertised {
    topic: String,
    encoding: String,
    schema_name: String,
    schema: String,
    schema_encoding: String,
}

async fn connect(address: SocketAddr, subprotocol: &'static str) -> Ws {
    let mut request = format!("ws://{address}/")
        .into_client_request()
        .expect("a request");
    request.headers_mut().insert(
        "sec-websocket-protocol",
        HeaderValue::from_static(subprotocol),
    );
    let (ws, response) = tokio::time::timeout(PATIENCE, tokio_tungstenite::connect_async(request))
        .await
        .expect("connected in time")
        .expect("the handshake");
    assert_eq!(
        response.headers().get("sec-websocket-protocol"),
        Some(&HeaderValue::from_static(subprotocol))
    );
    ws
}

/// What a client has seen.
#[derive(Default)]
struct Seen {
    server_info: Option<serde_json::Value>,
    channels: BTreeMap<u64, Advertised>,
    /// Subscription id -> channel id.
    subscriptions: HashMap<u32, u64>,
    /// Per topic: (time, payload) of each message frame, in order.
    messages: BTreeMap<String, Vec<(u64, Vec<u8>)>>,
}

impl Seen {
    fn take(&mut self, message: Message) {
        match message {
            Message::Text(text) => {
                let v: serde_json::Value = serde_json::from_str(text.as_str()).expect("JSON");
                match v["op"].as_str() {
                    Some("serverInfo") => self.server_info = Some(v),
                    Some("advertise") => {
                        for c in v["channels"].as_array().expect("channels") {
                            let s = |k: &str| c[k].as_str().unwrap_or_default().to_owned();
                            self.channels.insert(
                                c["id"].as_u64().expect("an id"),
                                Advertised {
                                    topic: s("topic"),
                                    encoding: s("encoding"),
                                    schema_name: s("schemaName"),
                                    schema: s("schema"),
                                    schema_encoding: s("schemaEncoding"),
                                },
                            );
                        }
                    }
                    Some("status") => panic!("the server said {v}"),
                    other => panic!("an op the test did not ask for: {other:?}"),
                }
            }
            Message::Binary(frame) => {
                assert!(frame.len() >= 13, "a frame of {} bytes", frame.len());
                assert_eq!(frame[0], 1, "opcode: message data");
                let subscription = u32::from_le_bytes(frame[1..5].try_into().expect("4 bytes"));
                let time_ns = u64::from_le_bytes(frame[5..13].try_into().expect("8 bytes"));
                let channel = self
                    .subscriptions
                    .get(&subscription)
                    .expect("a frame for a subscription this client made");
                let topic = self.channels[channel].topic.clone();
                self.messages
                    .entry(topic)
                    .or_default()
                    .push((time_ns, frame[13..].to_vec()));
            }
            _ => {}
        }
    }

    fn count(&self, topic: &str) -> usize {
        self.messages.get(topic).map_or(0, Vec::len)
    }

    fn channel_of(&self, topic: &str) -> Option<u64> {
        self.channels
            .iter()
            .find(|(_, c)| c.topic == topic)
            .map(|(&id, _)| id)
    }
}

/// Reads until `done` says the client has seen enough.
async fn read_until(ws: &mut Ws, seen: &mut Seen, mut done: impl FnMut(&Seen) -> bool) {
    tokio::time::timeout(PATIENCE, async {
        while !done(seen) {
            let message = ws
                .next()
                .await
                .expect("the server stays connected")
                .expect("a message");
            seen.take(message);
        }
    })
    .await
    .expect("seen in time");
}

async fn subscribe(ws: &mut Ws, seen: &mut Seen, topics: &[String]) {
    let mut subscriptions = Vec::new();
    for topic in topics {
        let channel = seen.channel_of(topic).expect("advertised");
        let id = 100 + seen.subscriptions.len() as u32;
        seen.subscriptions.insert(id, channel);
        subscriptions.push(serde_json::json!({"id": id, "channelId": channel}));
    }
    let text = serde_json::json!({"op": "subscribe", "subscriptions": subscriptions}).to_string();
    ws.send(Message::text(text)).await.expect("subscribed");
}

/// `sim --realtime --foxglove` on the paper's world: a client that connects while the robot
/// drives sees every channel advertised with its ROS 2 schema, gets the latched planner
/// settings although they were sent before it came, and decodes scans and markers: one model
/// marker per model the step's decision names.
#[test]
fn a_live_client_decodes_scans_and_markers_of_a_real_time_run() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("run");
    let mut sim = spawn(
        &planner_bin(),
        &[
            "sim".as_ref(),
            "--world".as_ref(),
            "paper".as_ref(),
            "--realtime".as_ref(),
            "--max-time".as_ref(),
            "40".as_ref(),
            "--foxglove".as_ref(),
            "127.0.0.1:0".as_ref(),
            "--out".as_ref(),
            out.as_os_str(),
        ],
        &dir.path().join("sim.log"),
    );
    let stdout = sim.0.stdout.take().expect("stdout");
    let mut line = String::new();
    BufReader::new(stdout)
        .read_line(&mut line)
        .expect("a first line");
    let address: SocketAddr = line
        .trim()
        .strip_prefix("foxglove: ws://")
        .unwrap_or_else(|| panic!("the address first, got {line:?}"))
        .parse()
        .expect("an address");

    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    runtime.block_on(async {
        let mut ws = connect(address, "foxglove.websocket.v1").await;
        let mut seen = Seen::default();
        let robot = "tb3_0";
        let topics: Vec<String> = [
            "planner",
            "scan",
            "odom",
            "cmd_vel",
            "obstacles",
            "plan",
            "decision",
        ]
        .iter()
        .map(|t| format!("/{robot}/{t}"))
        .collect();
        read_until(&mut ws, &mut seen, |s| {
            topics.iter().all(|t| s.channel_of(t).is_some()) && s.channel_of("/tf").is_some()
        })
        .await;
        let info = seen.server_info.as_ref().expect("serverInfo first");
        assert!(info["name"]
            .as_str()
            .is_some_and(|n| n.contains("planner-server")));

        // Each channel as a ROS 2 tool expects it.
        let expect = [
            ("scan", "cdr", "sensor_msgs/msg/LaserScan", "ros2msg"),
            (
                "obstacles",
                "cdr",
                "visualization_msgs/msg/MarkerArray",
                "ros2msg",
            ),
            ("plan", "cdr", "nav_msgs/msg/Path", "ros2msg"),
            ("decision", "json", "fleet_safety/PlanStep", "jsonschema"),
        ];
        for (t, encoding, schema_name, schema_encoding) in expect {
            let c = &seen.channels[&seen
                .channel_of(&format!("/{robot}/{t}"))
                .expect("advertised")];
            assert_eq!(
                (
                    c.encoding.as_str(),
                    c.schema_name.as_str(),
                    c.schema_encoding.as_str()
                ),
                (encoding, schema_name, schema_encoding),
                "{}",
                c.topic
            );
            assert!(!c.schema.is_empty(), "{} has its schema", c.topic);
        }
        let scan_schema = &seen.channels[&seen.channel_of(&topics[1]).expect("scan")].schema;
        assert!(scan_schema.contains("float32[] ranges"), "{scan_schema}");

        subscribe(&mut ws, &mut seen, &topics).await;
        read_until(&mut ws, &mut seen, |s| {
            s.count(&topics[0]) >= 1 && s.count(&topics[6]) >= 10 && s.count(&topics[1]) >= 10
        })
        .await;
        assert_eq!(seen.count(&topics[0]), 1, "the latched settings, once");
        let settings: serde_json::Value =
            serde_json::from_slice(&seen.messages[&topics[0]][0].1).expect("JSON");
        assert!(settings["safety"].is_object() && settings["perception"].is_object());

        for (time_ns, bytes) in &seen.messages[&topics[1]] {
            let scan = LaserScan::decode(bytes).expect("a LaserScan");
            assert_eq!(scan.header.frame_id, format!("{robot}/base_scan"));
            assert!(scan.ranges.len() >= 180, "{} beams", scan.ranges.len());
            assert_eq!(scan.header.stamp.as_ns(), *time_ns as i64);
        }
        // The markers of each step against its decision, paired by time.
        let decisions: HashMap<u64, serde_json::Value> = seen.messages[&topics[6]]
            .iter()
            .map(|(t, b)| (*t, serde_json::from_slice(b).expect("JSON")))
            .collect();
        let mut paired = 0;
        let mut with_models = 0;
        for (time_ns, bytes) in &seen.messages[&topics[4]] {
            let markers = MarkerArray::decode(bytes).expect("a MarkerArray");
            let Some(d) = decisions.get(time_ns) else {
                continue;
            };
            let models = markers.markers.iter().filter(|m| m.ns == "models").count();
            assert_eq!(
                models,
                d["models"].as_array().expect("models").len(),
                "at {time_ns}"
            );
            assert!(markers.markers.iter().all(|m| m.header.frame_id == "world"));
            paired += 1;
            with_models += usize::from(models > 0);
        }
        assert!(paired >= 5, "{paired} steps paired");
        assert!(with_models > 0, "the paper's world has obstacles in view");
        let _ = ws.close(None).await;
    });
}

/// A client that never reads cannot hold the planner back: writes keep returning, and what
/// its queue cannot take is dropped and counted. A client asking for no Foxglove subprotocol
/// is refused; one asking for the SDK's name of the protocol is served.
#[test]
fn a_client_that_never_reads_costs_dropped_frames_not_time() {
    use fleet_record::{Sink, Sinks, WriteMessages};
    let server = LiveServer::start("127.0.0.1:0".parse().expect("addr"), "test").expect("started");
    let address = server.local_addr();
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    let mut sinks = Sinks::new(vec![Box::new(server.sink())]);
    let payload = vec![7u8; 64 * 1024];
    let topic = "/r/blob";
    let channel = fleet_record::JsonChannel {
        schema_name: "test/Blob",
        json_schema: r#"{"type":"array"}"#,
        latched: false,
    };
    sinks
        .write_json(topic, channel, 1, &[0u8; 1])
        .expect("advertised");
    let _ws = runtime.block_on(async {
        // Refused without the subprotocol.
        let refused = tokio::time::timeout(
            PATIENCE,
            tokio_tungstenite::connect_async(format!("ws://{address}/")),
        )
        .await
        .expect("answered in time");
        assert!(refused.is_err(), "served without a Foxglove subprotocol");

        let mut ws = connect(address, "foxglove.sdk.v1").await;
        let mut seen = Seen::default();
        read_until(&mut ws, &mut seen, |s| s.channel_of(topic).is_some()).await;
        subscribe(&mut ws, &mut seen, &[topic.to_owned()]).await;
        let mut sink = server.sink();
        let spec_schema = || Some(channel.json_schema.to_owned());
        let spec = fleet_record::ChannelSpec {
            topic,
            message_encoding: "json",
            schema_name: channel.schema_name,
            schema_encoding: "jsonschema",
            schema: &spec_schema,
            latched: false,
        };
        // The subscription reaches the server some time after it was sent: write until a
        // first frame arrives.
        tokio::time::timeout(PATIENCE, async {
            loop {
                sink.write(&spec, 3, b"[1]").expect("written");
                tokio::select! {
                    m = ws.next() => { seen.take(m.expect("open").expect("a message")); }
                    _ = tokio::time::sleep(Duration::from_millis(20)) => {}
                }
                if seen.count(topic) > 0 {
                    break;
                }
            }
        })
        .await
        .expect("a first frame");
        ws
    });
    // The client now reads nothing more: 4000 frames of 64 KiB (250 MB) fill its socket and
    // its queue; the rest are dropped, and every write returns.
    let (done_tx, done_rx) = std::sync::mpsc::channel();
    let mut sink = server.sink();
    std::thread::spawn(move || {
        let schema = || None;
        let spec = fleet_record::ChannelSpec {
            topic,
            message_encoding: "json",
            schema_name: "test/Blob",
            schema_encoding: "jsonschema",
            schema: &schema,
            latched: false,
        };
        for i in 0..4000 {
            sink.write(&spec, 10 + i, &payload).expect("written");
        }
        let _ = done_tx.send(());
    });
    done_rx
        .recv_timeout(PATIENCE)
        .expect("4000 writes returned although the client reads nothing");
    let stats = server.stats();
    assert_eq!(stats.clients, 1);
    assert!(stats.dropped > 0, "{stats:?}");
    assert!(stats.sent + stats.dropped >= 4000, "{stats:?}");
}
