//! `run --record` as a user runs it: the agent binary on the simulator, a Zenoh router of the
//! test's own on a free loopback port (no scouting), and a planner played by the test that
//! answers every scan with a command and, now and then, a duplicate, a late one and a frame
//! that is no command. The agent is stopped with SIGTERM; its recording is read back with
//! the `mcap` crate and checked against the summary the agent printed.

use fleet_glue::flags::{open_on_free_loopback_port, Mode, ZenohArgs};
use proto::keys::Keys;
use proto::msg::{self, Command, Message};
use proto::{PlannerId, RobotId};
use robot_agent::record::{GateRow, AGENT_SCHEMA, GATE_SCHEMA};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::Duration;

const MS: u64 = 1_000_000;

/// Kills the agent if the test ends before it exits.
struct Agent(Child);

impl Drop for Agent {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Answers every scan of `robot` on `session`: a fresh command; every third scan also a
/// duplicate, every fifth a late one (deadline at the scan's stamp), every seventh a frame
/// that does not decode.
async fn play_planner(session: zenoh::Session, keys: Keys, robot: RobotId) {
    let scans = session
        .declare_subscriber(keys.scan(&robot))
        .await
        .expect("scan subscriber");
    let commands = session
        .declare_publisher(keys.cmd(&robot))
        .await
        .expect("command publisher");
    let planner = PlannerId::new("test").expect("id");
    while let Ok(sample) = scans.recv_async().await {
        let Ok(Message::Scan(scan)) = msg::decode(&sample.payload().to_bytes()) else {
            continue;
        };
        let cmd = Command {
            robot: robot.clone(),
            planner: planner.clone(),
            epoch: scan.epoch,
            scan_seq: scan.seq,
            scan_stamp_ns: scan.stamp_ns,
            deadline_ns: scan.stamp_ns + 150 * MS,
            v_mps: 0.05,
            omega_radps: 0.01 * scan.seq as f64,
            release: false,
        };
        let put = |m: &Command| msg::encode(&Message::Command(m.clone())).expect("encodes");
        commands.put(put(&cmd)).await.expect("put");
        if scan.seq % 3 == 0 {
            commands.put(put(&cmd)).await.expect("put");
        }
        if scan.seq % 5 == 0 {
            let late = Command {
                deadline_ns: scan.stamp_ns,
                ..cmd.clone()
            };
            commands.put(put(&late)).await.expect("put");
        }
        if scan.seq % 7 == 0 {
            commands.put(vec![0xff, 0x00, 0x13]).await.expect("put");
        }
    }
}

/// Runs the agent on the paper world with `--record file` and `extra` flags for `for_`, then
/// SIGTERM: its `--json` summary.
fn record_run(file: &Path, extra: &[&str], for_: Duration) -> Value {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    let (router, endpoint) = runtime
        .block_on(async {
            tokio::time::timeout(
                Duration::from_secs(20),
                open_on_free_loopback_port(&ZenohArgs::loopback(Mode::Router, &[], &[])),
            )
            .await
        })
        .expect("router in time")
        .expect("router opens");
    let prefix = format!("rec{}", std::process::id());
    let keys = Keys::new(&prefix).expect("prefix");
    let robot = RobotId::new("tb3_0").expect("id");
    let planner = runtime
        .block_on(async {
            tokio::time::timeout(
                Duration::from_secs(20),
                ZenohArgs::loopback(Mode::Client, std::slice::from_ref(&endpoint), &[]).open(),
            )
            .await
        })
        .expect("planner session in time")
        .expect("planner session");
    let answering = runtime.spawn(play_planner(planner, keys, robot));
    let record = file.display().to_string();
    let mut args = vec![
        "run",
        "--driver",
        "sim",
        "--world",
        "paper",
        "--robot",
        "tb3_0",
        "--prefix",
        &prefix,
        "--json",
        "--record",
        &record,
        "-m",
        "client",
        "-e",
        &endpoint,
        "--no-multicast-scouting",
    ];
    args.extend_from_slice(extra);
    let mut agent = Agent(
        std::process::Command::new(env!("CARGO_BIN_EXE_robot-agent"))
            .args(&args)
            .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("../.."))
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("the agent starts"),
    );
    std::thread::sleep(for_);
    let term = std::process::Command::new("kill")
        .args(["-TERM", &agent.0.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(term.success());
    let start = std::time::Instant::now();
    let status = loop {
        if let Some(status) = agent.0.try_wait().expect("wait") {
            break status;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "the agent ignores SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(status.success(), "agent exit {status:?}");
    let mut stdout = String::new();
    std::io::Read::read_to_string(
        &mut agent.0.stdout.take().expect("stdout piped"),
        &mut stdout,
    )
    .expect("the summary");
    answering.abort();
    runtime.block_on(async {
        let _ = tokio::time::timeout(Duration::from_secs(5), router.close()).await;
    });
    serde_json::from_str(&stdout)
        .unwrap_or_else(|e| panic!("the summary is one JSON object ({e}): {stdout}"))
}

/// A file's messages: topic -> (schema name, schema encoding, message encoding, schema text,
/// payloads in order).
type Channels = BTreeMap<String, (String, String, String, String, Vec<Vec<u8>>)>;

fn channels(files: &[PathBuf]) -> Channels {
    let mut all = Channels::new();
    for path in files {
        let bytes = std::fs::read(path).expect("the recording");
        for m in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
            let m = m.expect("a readable message (the file was finished)");
            let schema = m
                .channel
                .schema
                .as_ref()
                .expect("every channel has a schema");
            let entry = all.entry(m.channel.topic.clone()).or_insert_with(|| {
                (
                    schema.name.clone(),
                    schema.encoding.clone(),
                    m.channel.message_encoding.clone(),
                    String::from_utf8_lossy(&schema.data).into_owned(),
                    Vec::new(),
                )
            });
            entry.4.push(m.data.into_owned());
        }
    }
    all
}

fn files_of(summary: &Value) -> Vec<PathBuf> {
    summary["recording"]["files"]
        .as_array()
        .expect("the summary names the files")
        .iter()
        .map(|f| PathBuf::from(f.as_str().expect("a path")))
        .collect()
}

fn count(v: &Value) -> usize {
    usize::try_from(v.as_u64().expect("a count")).expect("fits")
}

#[test]
fn a_recorded_run_holds_every_scan_odometry_command_and_verdict_the_summary_counts() {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("agent.mcap");
    let summary = record_run(&file, &[], Duration::from_secs(6));
    let files = files_of(&summary);
    assert_eq!(files, [file], "one file below the default size");
    assert_eq!(summary["recording"]["dropped"], 0, "{summary}");
    let all = channels(&files);
    let ros = |topic: &str, type_name: &str| {
        let (name, schema_encoding, encoding, text, payloads) = all
            .get(topic)
            .unwrap_or_else(|| panic!("no {topic} in {:?}", all.keys()));
        assert_eq!(
            (name.as_str(), schema_encoding.as_str(), encoding.as_str()),
            (type_name, "ros2msg", "cdr"),
            "{topic}"
        );
        assert_eq!(
            Some(text.clone()),
            ros_msgs::schema::ros2msg(type_name),
            "{topic}"
        );
        payloads.clone()
    };
    let scans = ros("/tb3_0/scan", "sensor_msgs/msg/LaserScan");
    let odom = ros("/tb3_0/odom", "nav_msgs/msg/Odometry");
    let tf = ros("/tf", "tf2_msgs/msg/TFMessage");
    let cmd_vel = ros("/tb3_0/cmd_vel", "geometry_msgs/msg/Twist");
    let json = |topic: &str, name: &str, schema: &str| {
        let (n, schema_encoding, encoding, text, payloads) =
            all.get(topic).unwrap_or_else(|| panic!("no {topic}"));
        assert_eq!(
            (
                n.as_str(),
                schema_encoding.as_str(),
                encoding.as_str(),
                text.as_str()
            ),
            (name, "jsonschema", "json", schema),
            "{topic}"
        );
        payloads.clone()
    };
    let agent = json("/tb3_0/agent", "fleet_safety/Agent", AGENT_SCHEMA);
    let gate = json("/tb3_0/gate", "fleet_safety/GateVerdict", GATE_SCHEMA);
    assert_eq!(agent.len(), 1);
    let agent: Value = serde_json::from_slice(&agent[0]).expect("JSON");
    assert_eq!(agent["driver"], "sim");
    assert_eq!(agent["hold_ms"], 300);

    let published = count(&summary["scans_published"]);
    assert!(published >= 15, "{summary}");
    assert_eq!(scans.len(), published, "a scan message per scan published");
    assert_eq!(tf.len(), published, "a /tf per scan");
    assert_eq!(odom.len(), count(&summary["odom_published"]));
    let g = &summary["gate"];
    let (applied, rejected) = (count(&g["applied"]), count(&summary["rejected"]));
    assert_eq!(
        gate.len(),
        applied + rejected,
        "a gate row per frame received"
    );
    assert_eq!(
        cmd_vel.len(),
        applied + count(&g["watchdog_stops"]) + 1,
        "cmd_vel: each applied command, each watchdog stop, the last stop"
    );

    let rows: Vec<GateRow> = gate
        .iter()
        .map(|r| serde_json::from_slice(r).expect("a gate row"))
        .collect();
    let mut verdicts = BTreeMap::<&str, usize>::new();
    for r in &rows {
        *verdicts.entry(r.verdict.as_str()).or_default() += 1;
    }
    for name in ["applied", "duplicate", "late", "undecodable"] {
        assert!(verdicts.contains_key(name), "no {name} in {verdicts:?}");
        assert_eq!(
            verdicts[name],
            count(&g[name]),
            "{name}: {verdicts:?} vs {g}"
        );
    }
    assert_eq!(verdicts.values().sum::<usize>(), applied + rejected);
    for r in &rows {
        match r.verdict.as_str() {
            "applied" => {
                assert_eq!(
                    (Some(r.applied_v_mps), Some(r.applied_omega_radps)),
                    (r.command_v_mps, r.command_omega_radps),
                    "an applied command is what the base is given: {r:?}"
                );
                assert!(r.age_ms.is_some_and(|a| (0.0..200.0).contains(&a)), "{r:?}");
                assert!(r.deadline_margin_ms.is_some_and(|m| m >= 0.0), "{r:?}");
                assert_eq!(r.following.as_deref(), Some("test"));
            }
            "late" => assert!(r.deadline_margin_ms.is_some_and(|m| m < 0.0), "{r:?}"),
            "undecodable" => assert_eq!((r.scan_seq, r.planner.as_deref()), (None, None)),
            _ => {}
        }
    }
    // The last cmd_vel is the stop on the way out.
    use ros_msgs::cdr::CdrMessage;
    let last = ros_msgs::msgs::Twist::decode(cmd_vel.last().expect("one")).expect("a Twist");
    assert_eq!((last.linear.x, last.angular.z), (0.0, 0.0));
}

#[test]
fn a_small_record_max_mib_rotates_files_and_loses_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("small.mcap");
    let summary = record_run(&file, &["--record-max-mib", "0.02"], Duration::from_secs(8));
    let files = files_of(&summary);
    assert!(files.len() >= 2, "{summary}");
    assert_eq!(files[1], dir.path().join("small-0001.mcap"));
    let max = (0.02 * 1024.0 * 1024.0) as u64;
    for (i, f) in files.iter().enumerate() {
        let size = std::fs::metadata(f).expect("a file").len();
        // A file is closed at the first chunk that takes it past the limit: a quarter more
        // at most (and its summary).
        assert!(size < max * 2, "{} is {size} bytes", f.display());
        if i + 1 < files.len() {
            assert!(size >= max, "{} is {size} bytes", f.display());
        }
    }
    let all = channels(&files);
    assert_eq!(
        all["/tb3_0/scan"].4.len(),
        count(&summary["scans_published"]),
        "every scan in one file or another"
    );
    assert_eq!(
        all["/tb3_0/odom"].4.len(),
        count(&summary["odom_published"])
    );
}
