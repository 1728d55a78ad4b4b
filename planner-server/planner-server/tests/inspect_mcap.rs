//! `planner-server inspect --mcap` on a recording of `sim --record`: the clusters and models
//! of the scan it picks are those `inspect --scan` gives on the same scan, written as a scan
//! file by this test from the recording read with the `mcap` crate alone.

use planner_core::safety::Odometry;
use proto::scan_file::ScanFile;
use proto::{LaserScan, Pose2};
use ros_msgs::cdr::CdrMessage;
use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_planner-server"))
        .args(args)
        .output()
        .expect("runs")
}

fn json_of(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON")
}

/// The scan file of `robot`'s scan stamped `stamp_ns` in `mcap`, from its messages alone: the
/// ranges of `/robot/scan`, the angles and odometry of `/robot/decision` (its pose at the
/// stamp), the mount of `/robot/planner`.
fn scan_file_of(mcap: &Path, robot: &str, stamp_ns: u64) -> (ScanFile, Vec<u64>) {
    let bytes = std::fs::read(mcap).expect("the recording");
    let (mut ranges, mut decision, mut mount, mut stamps) = (None, None, None, Vec::new());
    for m in mcap::MessageStream::new(&bytes).expect("MCAP") {
        let m = m.expect("a message");
        let topic = m.channel.topic.as_str();
        if topic == format!("/{robot}/scan") {
            stamps.push(m.log_time);
            if m.log_time == stamp_ns {
                ranges = Some(ros_msgs::msgs::LaserScan::decode(&m.data).expect("a scan"));
            }
        } else if topic == format!("/{robot}/decision") {
            let d: Value = serde_json::from_slice(&m.data).expect("JSON");
            if d["stamp_ns"] == stamp_ns {
                decision = Some(d);
            }
        } else if topic == format!("/{robot}/planner") {
            let p: Value = serde_json::from_slice(&m.data).expect("JSON");
            mount = Some(p["robot_from_sensor"].clone());
        }
    }
    let (s, d, mount) = (
        ranges.expect("the scan"),
        decision.expect("its decision"),
        mount.expect("the planner's settings"),
    );
    let f = |v: &Value| v.as_f64().expect("a number");
    let o = &d["odometry"];
    let odometry = Odometry {
        pose: Pose2::new(f(&o["x_m"]), f(&o["y_m"]), f(&o["theta_rad"])),
        v_mps: f(&o["v_mps"]),
        omega_radps: f(&o["omega_radps"]),
        stamp_ns: o["stamp_ns"].as_u64().expect("a stamp"),
    };
    let scan = LaserScan {
        angle_min_rad: f(&d["scan_angle_min_rad"]),
        angle_increment_rad: f(&d["scan_angle_increment_rad"]),
        range_min_m: s.range_min,
        range_max_m: s.range_max,
        ranges_m: s.ranges,
    };
    let mount = Pose2::new(f(&mount[0]), f(&mount[1]), f(&mount[2]));
    (
        ScanFile::new(&scan, &odometry.pose_at(stamp_ns), &mount),
        stamps,
    )
}

#[test]
fn a_recorded_scan_inspects_as_the_same_scan_from_a_scan_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().display().to_string();
    let sim = run(&[
        "sim",
        "--world",
        "paper",
        "--out",
        &out,
        "--record",
        "--max-time",
        "6",
    ]);
    assert!(
        sim.status.success(),
        "sim: {}",
        String::from_utf8_lossy(&sim.stderr)
    );
    let mcap = dir.path().join("run.mcap");
    let mcap_arg = mcap.display().to_string();
    let at_s = 3.0;
    let inspected = json_of(&run(&[
        "inspect",
        "--mcap",
        &mcap_arg,
        "--robot",
        "tb3_0",
        "--at",
        "3",
        "--compact",
    ]));
    let recorded = &inspected["recorded_scan"];
    let stamp_ns = recorded["stamp_ns"].as_u64().expect("the scan's stamp");
    assert_eq!(recorded["pose_from"], "decision");
    assert_eq!(recorded["mount_from"], "planner");
    let (file, stamps) = scan_file_of(&mcap, "tb3_0", stamp_ns);
    // The scan at or just before 3 s after the first message.
    let first = *stamps.first().expect("scans");
    let expected = stamps
        .iter()
        .copied()
        .filter(|&t| t <= first + (at_s * 1e9) as u64)
        .max()
        .expect("a scan before 3 s");
    assert_eq!(stamp_ns, expected);
    let at = recorded["at_s"].as_f64().expect("the scan's time");
    assert!(at <= at_s && at > at_s - 0.25, "{recorded}");

    let scan_path = dir.path().join("scan.json");
    std::fs::write(&scan_path, serde_json::to_string(&file).expect("JSON")).expect("written");
    let from_file = json_of(&run(&[
        "inspect",
        "--scan",
        &scan_path.display().to_string(),
        "--compact",
    ]));
    assert!(
        from_file["clusters"]
            .as_array()
            .is_some_and(|c| !c.is_empty()),
        "the paper world has obstacles in view: {from_file}"
    );
    for key in ["clusters", "labels", "points"] {
        assert_eq!(inspected[key], from_file[key], "{key}");
    }
    let mut without = inspected.clone();
    without
        .as_object_mut()
        .expect("an object")
        .remove("recorded_scan");
    assert_eq!(without, from_file, "the whole report");

    // A robot the recording does not have, and a time before its first scan, are named.
    let err = run(&[
        "inspect", "--mcap", &mcap_arg, "--robot", "nobody", "--at", "1",
    ]);
    assert!(!err.status.success());
    let stderr = String::from_utf8_lossy(&err.stderr);
    assert!(
        stderr.contains("nobody") && stderr.contains("tb3_0"),
        "{stderr}"
    );
}
