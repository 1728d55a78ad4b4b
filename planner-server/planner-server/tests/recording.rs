//! `--record`: the MCAP a run writes, read back with the `mcap` crate (and, where `.ci/run` has
//! set it up, with the `mcap` Python package and its ROS 2 decoder, which share no code with
//! the writer) and checked against the run itself.

use fleet_record::RecordOptions;
use fleet_sim::world::World;
use planner_server::replay::{self, ReplayOverrides};
use planner_server::runs::{self, RunTransport, Written};
use planner_server::sim::{RobotRun, SimConfig};
use ros_msgs::cdr::CdrMessage;
use ros_msgs::msgs::{LaserScan, Odometry, Twist};
use ros_msgs::viz::{MarkerArray, Path, TfMessage};
use std::collections::BTreeMap;
use std::path::{Path as FsPath, PathBuf};

/// The built-in world `three` (three robots crossing a room), recorded in process.
fn recorded(dir: &FsPath, options: RecordOptions) -> (Vec<RobotRun>, Vec<PathBuf>) {
    let world = World::open(FsPath::new("three")).expect("built-in world");
    let config = SimConfig {
        max_time_s: 30.0,
        ..SimConfig::default()
    };
    let mut written = Written::default();
    let runs = runs::simulate_into(
        &world,
        &config,
        dir,
        &RunTransport::InProcess,
        &runs::Observe::recording(Some(options)),
        &mut written,
    )
    .expect("the run");
    let mcaps = written
        .0
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    (runs, mcaps)
}

/// Every message of a file: (topic, schema name, schema encoding, message encoding, bytes).
fn messages(path: &FsPath) -> Vec<(String, String, String, String, Vec<u8>)> {
    let bytes = std::fs::read(path).expect("the recording");
    mcap::MessageStream::new(&bytes)
        .expect("an MCAP file")
        .map(|m| {
            let m = m.expect("a readable message");
            let schema = m
                .channel
                .schema
                .as_ref()
                .expect("every channel has a schema");
            assert_eq!(
                schema.data.as_ref(),
                expected_schema(&schema.name, &schema.encoding).as_bytes(),
                "{}",
                schema.name
            );
            (
                m.channel.topic.clone(),
                schema.name.clone(),
                schema.encoding.clone(),
                m.channel.message_encoding.clone(),
                m.data.into_owned(),
            )
        })
        .collect()
}

fn expected_schema(name: &str, encoding: &str) -> String {
    match encoding {
        "ros2msg" => ros_msgs::schema::ros2msg(name).expect("a schema of ours"),
        "jsonschema" if name == "fleet_safety/PlanStep" => {
            planner_server::record::DECISION_SCHEMA.to_owned()
        }
        "jsonschema" => {
            assert_eq!(name, "fleet_safety/PlannerSettings");
            planner_server::record::PLANNER_SCHEMA.to_owned()
        }
        other => panic!("unexpected schema encoding {other}"),
    }
}

fn by_topic(all: &[(String, String, String, String, Vec<u8>)], topic: &str) -> Vec<Vec<u8>> {
    all.iter()
        .filter(|m| m.0 == topic)
        .map(|m| m.4.clone())
        .collect()
}

#[test]
fn a_recorded_run_holds_every_step_as_ros_messages() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (runs, files) = recorded(dir.path(), RecordOptions::default());
    assert_eq!(files, [dir.path().join("run.mcap")]);
    let all = messages(&files[0]);
    let mut steps_total = 0;
    for run in &runs {
        let robot = &run.summary.id;
        let steps = run.trace.len();
        assert!(steps > 20, "{robot}: {steps} steps");
        steps_total += steps;
        let topic = |name: &str| format!("/{robot}/{name}");
        // One scan, odometry, command, marker array, way and decision per planning step.
        for name in ["scan", "odom", "cmd_vel", "obstacles", "plan", "decision"] {
            assert_eq!(by_topic(&all, &topic(name)).len(), steps, "{robot} {name}");
        }
        // The planner's settings, once.
        assert_eq!(by_topic(&all, &topic("planner")).len(), 1, "{robot}");
        let scans = by_topic(&all, &topic("scan"));
        for bytes in &scans {
            let scan = LaserScan::decode(bytes).expect("a scan");
            assert_eq!(scan.header.frame_id, format!("{robot}/base_scan"));
            assert_eq!(scan.ranges.len(), 360);
        }
        // The commands are the run's, step for step.
        for (bytes, row) in by_topic(&all, &topic("cmd_vel")).iter().zip(&run.trace) {
            let twist = Twist::decode(bytes).expect("a twist");
            assert_eq!((twist.linear.x, twist.angular.z), (row.v, row.omega));
        }
        // The odometry is the pose the planner was given.
        for (bytes, row) in by_topic(&all, &topic("odom")).iter().zip(&run.trace) {
            let odom = Odometry::decode(bytes).expect("odometry");
            let p = &odom.pose.pose.position;
            assert!((p.x - row.odom_x).abs() < 1e-9 && (p.y - row.odom_y).abs() < 1e-9);
        }
        // As many outlines as the step had models, and its decision says so too.
        let decisions = by_topic(&all, &topic("decision"));
        let mut models_seen = 0;
        for ((markers, decision), row) in by_topic(&all, &topic("obstacles"))
            .iter()
            .zip(&decisions)
            .zip(&run.trace)
        {
            let markers = MarkerArray::decode(markers).expect("markers");
            assert_eq!(
                markers.markers[0].action,
                ros_msgs::viz::marker_action::DELETEALL
            );
            let outlines = markers.markers.iter().filter(|m| m.ns == "models").count();
            let decision: serde_json::Value =
                serde_json::from_slice(decision).expect("JSON decision");
            assert_eq!(decision["models"].as_array().map(Vec::len), Some(outlines));
            assert_eq!(decision["robot"], robot.as_str());
            assert_eq!(decision["status"], row.status);
            models_seen += outlines;
        }
        assert!(models_seen > 0, "{robot} saw no obstacle");
        for bytes in by_topic(&all, &topic("plan")) {
            Path::decode(&bytes).expect("a way");
        }
    }
    // /tf: every robot's step.
    let tf = by_topic(&all, "/tf");
    assert_eq!(tf.len(), steps_total);
    for bytes in &tf {
        assert_eq!(TfMessage::decode(bytes).expect("tf").transforms.len(), 2);
    }
    if let Some(python) = std::env::var_os("MCAP_PYTHON") {
        read_back_in_python(&python, &files[0], &all);
    } else {
        eprintln!("MCAP_PYTHON is not set: the Python reader's check is skipped (.ci/run sets it)");
    }
}

/// The independent reader finds the same topics, schemas and counts, and decodes from the
/// schema text the same markers and commands.
fn read_back_in_python(
    python: &std::ffi::OsStr,
    file: &FsPath,
    all: &[(String, String, String, String, Vec<u8>)],
) {
    let script = FsPath::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/read_mcap.py");
    let out = std::process::Command::new(python)
        .arg(&script)
        .arg(file)
        .output()
        .expect("the Python reader runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let found: serde_json::Value = serde_json::from_slice(&out.stdout).expect("its JSON");
    assert_eq!(found["profile"], "ros2");
    let mut counts: BTreeMap<&str, (u64, &str, &str, &str)> = BTreeMap::new();
    for m in all {
        let e = counts.entry(&m.0).or_insert((0, &m.1, &m.2, &m.3));
        e.0 += 1;
    }
    let topics = found["topics"].as_object().expect("topics");
    assert_eq!(topics.len(), counts.len());
    for (topic, (count, schema, schema_encoding, message_encoding)) in counts {
        let t = &topics[topic];
        assert_eq!(t["count"], count, "{topic}");
        assert_eq!(t["schema"], schema, "{topic}");
        assert_eq!(t["schema_encoding"], schema_encoding, "{topic}");
        assert_eq!(t["message_encoding"], message_encoding, "{topic}");
    }
    for (robot, per_step) in found["models"].as_object().expect("models") {
        assert_eq!(per_step, &found["decision_models"][robot], "{robot}");
        let cmds = by_topic(all, &format!("/{robot}/cmd_vel"));
        let theirs = found["cmd_vel"][robot].as_array().expect("commands");
        assert_eq!(cmds.len(), theirs.len());
        for (bytes, their) in cmds.iter().zip(theirs) {
            let t = Twist::decode(bytes).expect("a twist");
            assert_eq!(their[0].as_f64(), Some(t.linear.x));
            assert_eq!(their[1].as_f64(), Some(t.angular.z));
        }
    }
}

/// How many channels' topics end with `suffix`.
fn by_topic_suffix(all: &[(String, String, String, String, Vec<u8>)], suffix: &str) -> usize {
    let topics: std::collections::BTreeSet<&str> = all
        .iter()
        .filter(|m| m.0.ends_with(suffix))
        .map(|m| m.0.as_str())
        .collect();
    topics.len()
}

#[test]
fn a_recording_rotated_by_size_loses_nothing() {
    let whole_dir = tempfile::tempdir().expect("tempdir");
    let (_, whole) = recorded(whole_dir.path(), RecordOptions::default());
    let whole = messages(&whole[0]);
    let dir = tempfile::tempdir().expect("tempdir");
    let max = 40 * 1024;
    let (_, files) = recorded(
        dir.path(),
        RecordOptions {
            max_file_bytes: Some(max),
        },
    );
    assert!(files.len() >= 3, "{files:?}");
    assert_eq!(files[1], dir.path().join("run-0001.mcap"));
    let robots = by_topic_suffix(&whole, "/planner");
    let mut rotated = Vec::new();
    for (i, f) in files.iter().enumerate() {
        let size = std::fs::metadata(f).expect("a file").len();
        if i + 1 < files.len() {
            assert!(size >= max, "{} is {size} bytes", f.display());
        }
        // Each file stands alone: its own schemas and channels, and, latched, the planner
        // settings of every robot seen before it, first, so that it replays alone.
        let mut m = messages(f);
        if i > 0 {
            let repeated = m.iter().take_while(|m| m.0.ends_with("/planner")).count();
            assert_eq!(repeated, robots, "{}", f.display());
            m.drain(..repeated);
        }
        rotated.extend(m);
    }
    let last = replay::replay(
        files.last().expect("files"),
        &ReplayOverrides::default(),
        None,
    )
    .expect("a rotated file replays without --settings");
    assert_eq!(last.len(), robots);
    assert_eq!(rotated.len(), whole.len());
    // The same messages in the same order; a decision's timings are the only thing that
    // differs from run to run.
    let timeless = |m: &(String, String, String, String, Vec<u8>)| {
        let mut m = m.clone();
        if m.3 == "json" {
            let mut v: serde_json::Value = serde_json::from_slice(&m.4).expect("JSON");
            let o = v.as_object_mut().expect("an object");
            o.remove("plan_ns");
            o.remove("qp_ns");
            m.4 = serde_json::to_vec(&v).expect("JSON");
        }
        m
    };
    for (a, b) in rotated.iter().zip(&whole) {
        assert_eq!(timeless(a), timeless(b), "{}", a.0);
    }
}

#[test]
fn a_replay_with_the_recorded_settings_gives_every_command_exactly() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (runs, files) = recorded(dir.path(), RecordOptions::default());
    let out = dir.path().join("again/replay.mcap");
    let report =
        replay::replay(&files[0], &ReplayOverrides::default(), Some(&out)).expect("the replay");
    assert_eq!(report.len(), runs.len());
    for (r, run) in report.iter().zip(&runs) {
        assert_eq!(r.robot, run.summary.id);
        assert_eq!(r.steps, run.trace.len());
        assert_eq!(r.differing, 0, "{r:?}");
        assert_eq!(r.first_parting_s, None);
    }
    // The replay's own recording holds every step again, and replays to itself.
    let again = messages(&out);
    for run in &runs {
        let decisions = by_topic(&again, &format!("/{}/decision", run.summary.id));
        assert_eq!(decisions.len(), run.trace.len());
    }
    let twice = replay::replay(&out, &ReplayOverrides::default(), None).expect("again");
    assert!(twice.iter().all(|r| r.differing == 0), "{twice:?}");
}

#[test]
fn a_replay_with_another_controller_parts_from_the_recording() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (_, files) = recorded(dir.path(), RecordOptions::default());
    // (In `three` no barrier binds the default controller, so another model alone changes
    // no command: the guidance steers by the points, not the models.)
    let overrides = ReplayOverrides {
        controller: Some(planner_core::safety::Controller::Paper),
        ..ReplayOverrides::default()
    };
    let report = replay::replay(&files[0], &overrides, None).expect("the replay");
    let parted: Vec<_> = report.iter().filter(|r| r.differing > 0).collect();
    assert!(!parted.is_empty(), "{report:?}");
    for r in parted {
        assert!(r.first_parting_s.is_some() && r.max_dv_mps + r.max_domega_radps > 0.0);
        assert!(r.differing <= r.steps);
    }
}
