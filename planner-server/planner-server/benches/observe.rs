//! What showing a plan step costs the planner: the recorder's work for one step of the built-in
//! scenes, into an MCAP recording (`--record`), into the live view with nobody watching
//! (`--foxglove`, no client) and with one client subscribed to every channel (`--foxglove`,
//! watched). The plan step itself is `--bench step`.
//!
//! `cargo bench -p planner-server --bench observe`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use fleet_record::{RecordOptions, Sinks};
use futures_util::{SinkExt, StreamExt};
use planner_core::perception::PerceptionSettings;
use planner_core::planner::RobotPlanner;
use planner_core::safety::{Odometry, Reference, SafetySettings};
use planner_server::bench::{scene, BenchInput, SCENES};
use planner_server::live::LiveServer;
use planner_server::record::{PlanRecorder, StepRecord};
use proto::clock::NoClock;
use std::net::SocketAddr;
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::http::HeaderValue;
use tokio_tungstenite::tungstenite::Message;

/// A client on its own thread that subscribes to every channel it is told of and reads all.
fn watch(address: SocketAddr) {
    std::thread::spawn(move || {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("a runtime");
        runtime.block_on(async move {
            let mut request = format!("ws://{address}/")
                .into_client_request()
                .expect("a request");
            request.headers_mut().insert(
                "sec-websocket-protocol",
                HeaderValue::from_static("foxglove.websocket.v1"),
            );
            let Ok((mut ws, _)) = tokio_tungstenite::connect_async(request).await else {
                return;
            };
            let mut next_id = 0u32;
            while let Some(Ok(message)) = ws.next().await {
                let Message::Text(text) = message else {
                    continue;
                };
                let v: serde_json::Value = serde_json::from_str(text.as_str()).unwrap_or_default();
                if v["op"] != "advertise" {
                    continue;
                }
                let subscriptions: Vec<_> = v["channels"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .map(|c| {
                        next_id += 1;
                        serde_json::json!({"id": next_id, "channelId": c["id"]})
                    })
                    .collect();
                let op = serde_json::json!({"op": "subscribe", "subscriptions": subscriptions});
                if ws.send(Message::text(op.to_string())).await.is_err() {
                    return;
                }
            }
        });
    });
}

fn observe(c: &mut Criterion) {
    let mut group = c.benchmark_group("observe");
    let dir = tempfile::tempdir().expect("a temporary folder");
    for name in SCENES {
        let Some((
            BenchInput::Scan {
                scan,
                world_from_robot,
                ..
            },
            goal,
        )) = fleet_sim::builtin::world(name).and_then(|text| scene(name, text))
        else {
            continue;
        };
        let Ok(mut planner) =
            RobotPlanner::new(PerceptionSettings::default(), SafetySettings::default())
        else {
            panic!("the default settings are valid");
        };
        let stamp_ns = 1_000_000_000;
        let odometry = Odometry {
            pose: world_from_robot,
            v_mps: 0.1,
            omega_radps: 0.0,
            stamp_ns,
        };
        let step = planner.plan(&scan, &odometry, goal, &[], stamp_ns, &NoClock);
        let record = StepRecord {
            robot: "tb3_0",
            stamp_ns,
            scan: &scan,
            odometry: &odometry,
            reference: Reference::Goal(goal),
            neighbours: &[],
            step: &step,
            sent: true,
        };
        let options = RecordOptions {
            max_file_bytes: Some(256 << 20),
        };
        let mut recording = PlanRecorder::create_in(dir.path(), &format!("{name}.mcap"), options)
            .expect("a recording");
        group.bench_function(BenchmarkId::new("record", name), |b| {
            b.iter(|| recording.record(&record, &planner).expect("recorded"))
        });
        let _ = recording.finish();

        let any_port: SocketAddr = "127.0.0.1:0".parse().expect("an address");
        let unwatched = LiveServer::start(any_port, "bench").expect("a live view");
        let mut live = PlanRecorder::new(Sinks::new(vec![Box::new(unwatched.sink())]));
        group.bench_function(BenchmarkId::new("live-unwatched", name), |b| {
            b.iter(|| live.record(&record, &planner).expect("shown"))
        });

        let watched = LiveServer::start(any_port, "bench").expect("a live view");
        let mut live = PlanRecorder::new(Sinks::new(vec![Box::new(watched.sink())]));
        live.record(&record, &planner).expect("advertised");
        watch(watched.local_addr());
        let subscribed = Instant::now();
        while watched.stats().sent == 0 && subscribed.elapsed() < Duration::from_secs(10) {
            live.record(&record, &planner).expect("shown");
            std::thread::sleep(Duration::from_millis(5));
        }
        assert!(watched.stats().sent > 0, "the client did not subscribe");
        group.bench_function(BenchmarkId::new("live-watched", name), |b| {
            b.iter(|| live.record(&record, &planner).expect("shown"))
        });
        let stats = watched.stats();
        println!(
            "observe/live-watched/{name}: {} messages sent, {} dropped",
            stats.sent, stats.dropped
        );
    }
    group.finish();
}

criterion_group!(benches, observe);
criterion_main!(benches);
