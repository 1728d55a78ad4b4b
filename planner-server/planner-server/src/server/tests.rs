//! The tests longer than the code they test: reading, checking and resolving the settings,
//! the pose a scan is planned from, and the neighbours it is planned with.

use super::admission::admit_odom;
use super::planning::pose_at;
use super::state::{PlannerState, RobotSlot};
use super::ServerSettings;
use fleet_glue::flags::{Mode, ZenohArgs};
use fleet_glue::lock_unpoisoned;
use planner_core::footprint::FootprintSpec;
use planner_core::safety::SafetySettings;
use proto::msg::{Message, Odom, Scan};
use proto::{LaserScan, Pose2, RobotId};
use std::collections::VecDeque;
use std::sync::Arc;
use std::time::{Duration, Instant};

#[test]
fn settings_read_from_toml_and_name_bad_fields() {
    let s: ServerSettings = toml::from_str(
        "deadline_ms = 120\n[perception]\nmodel = \"circle-min\"\n[safety]\ncruise_speed_mps = 0.15\n",
    )
    .expect("valid toml");
    assert_eq!(s.deadline_ms, 120);
    assert_eq!(s.safety.cruise_speed_mps, 0.15);
    s.validate().expect("valid");
    let err = toml::from_str::<ServerSettings>("deadline_msec = 1\n").expect_err("unknown");
    assert!(err.to_string().contains("deadline_msec"), "{err}");
    let bad = ServerSettings {
        scan_budget_ms: 0,
        ..Default::default()
    };
    let err = bad.validate().expect_err("refused");
    assert!(err.to_string().contains("scan_budget_ms"), "{err}");
    let bad = ServerSettings {
        queue_wait_ms: 150,
        ..Default::default()
    };
    let err = bad.validate().expect_err("refused");
    assert!(err.to_string().contains("queue_wait_ms"), "{err}");
    let err =
        toml::from_str::<ServerSettings>("[safety]\ncruise_speed = 0.1\n").expect_err("unknown");
    assert!(
        err.to_string().contains("cruise_speed") && err.to_string().contains("safety"),
        "{err}"
    );
}

#[test]
fn the_footprint_is_named_once_and_resolved_into_safety() {
    let disc = |s: &ServerSettings| (s.safety.footprint_offset_m, s.safety.footprint_radius_m);
    // Not named: the Burger, safety's defaults.
    let mut s = ServerSettings::default();
    s.resolve().expect("valid");
    assert_eq!(s.safety, SafetySettings::default());
    let mut s: ServerSettings = toml::from_str("footprint = \"burger\"\n").expect("valid");
    s.resolve().expect("valid");
    assert_eq!(s.safety, SafetySettings::default());

    let mut s: ServerSettings =
        toml::from_str("footprint = \"waffle\"\n[safety]\ncruise_speed_mps = 0.15\n")
            .expect("valid");
    assert_eq!(s.footprint, Some(FootprintSpec::Waffle));
    assert_eq!(disc(&s), (-0.0233, 0.1054), "resolved only when validated");
    s.resolve().expect("valid");
    assert_eq!(disc(&s), (-0.064, 0.1881));
    assert_eq!(s.safety.cruise_speed_mps, 0.15);
    s.resolve().expect("resolving twice changes nothing");
    assert_eq!(disc(&s), (-0.064, 0.1881));

    let mut s: ServerSettings = toml::from_str("footprint = { radius_m = 0.25 }\n").expect("valid");
    s.resolve().expect("valid");
    assert_eq!(disc(&s), (0.0, 0.25));

    // The [safety] keys alone name a disc.
    let s: ServerSettings = toml::from_str("[safety]\nfootprint_radius_m = 0.2\n").expect("valid");
    assert_eq!(
        s.footprint,
        Some(FootprintSpec::Disc {
            offset_m: -0.0233,
            radius_m: 0.2
        })
    );
    assert_eq!(s.resolved_safety(), s.safety);

    // Both: refused, naming both.
    for key in ["footprint_radius_m", "footprint_offset_m"] {
        let err = toml::from_str::<ServerSettings>(&format!(
            "footprint = \"waffle\"\n[safety]\n{key} = 0.01\n"
        ))
        .expect_err("both")
        .to_string();
        assert!(
            err.contains("`footprint`") && err.contains(&format!("[safety] {key}")),
            "{err}"
        );
    }
    let err = toml::from_str::<ServerSettings>(
        "footprint = { polygon = [[0.1, 0.0], [0.0, 0.1], [nan, 0.0]] }\n",
    )
    .expect_err("not finite")
    .to_string();
    assert!(err.contains("vertex 2"), "{err}");
    let err = toml::from_str::<ServerSettings>("[safety]\nfootprint_radius_m = -0.2\n")
        .expect_err("negative")
        .to_string();
    assert!(err.contains("[safety] footprint_radius_m"), "{err}");

    // Made in code: checked by validate, naming the field.
    let bad = ServerSettings {
        footprint: Some(FootprintSpec::Polygon {
            vertices: vec![[0.1, 0.0], [0.0, 0.1]],
        }),
        ..ServerSettings::default()
    };
    let err = bad.validate().expect_err("two vertices").to_string();
    assert!(
        err.contains("`footprint`") && err.contains("3 vertices"),
        "{err}"
    );
}

#[test]
fn a_settings_file_with_both_footprints_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("planner.toml");
    std::fs::write(
        &path,
        "footprint = \"waffle-pi\"\n[safety]\nfootprint_offset_m = 0.0\nfootprint_radius_m = 0.2\n",
    )
    .expect("write");
    let err = fleet_glue::settings_file::<ServerSettings>(Some(&path))
        .expect_err("both")
        .to_string();
    assert!(
        err.contains("planner.toml")
            && err.contains("`footprint`")
            && err.contains("footprint_offset_m` and `footprint_radius_m"),
        "{err}"
    );
}

#[test]
fn a_scan_is_planned_from_the_pose_of_its_instant() {
    let robot = RobotId::new("r").expect("id");
    let odom = |stamp_ns: u64| Odom {
        robot: robot.clone(),
        seq: stamp_ns,
        stamp_ns,
        pose: Pose2::new(stamp_ns as f64, 0.0, 0.0),
        v_mps: 0.0,
        omega_radps: 0.0,
        base: None,
    };
    let history: VecDeque<Odom> = [10, 20, 30].into_iter().map(odom).collect();
    let stamp = |s: u64| pose_at(&history, s).map(|o| o.stamp_ns);
    assert_eq!(stamp(25), Some(20));
    assert_eq!(stamp(30), Some(30));
    assert_eq!(stamp(99), Some(30));
    assert_eq!(stamp(5), Some(10), "older than all: the oldest");
    assert_eq!(pose_at(&VecDeque::new(), 5), None);
}

/// Two robots' odometry through admission, on clocks 995 s apart, and a scan that was held up:
/// the neighbour comes at its pose of the scan's instant, aged from its stamp; after the
/// neighbour's agent restarts (a new clock from 0), at its new pose with a small age.
#[test]
fn neighbours_are_aged_from_their_stamps_on_clocks_learned_from_odometry() {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .expect("runtime");
    let session = runtime
        .block_on(ZenohArgs::loopback(Mode::Peer, &[], &[]).open())
        .expect("session");
    let state = PlannerState::new(session.clone(), ServerSettings::default(), None).expect("state");
    let (a, b) = (
        RobotId::new("a").expect("id"),
        RobotId::new("b").expect("id"),
    );
    for id in [&a, &b] {
        lock_unpoisoned(&state.robots).insert(id.clone(), Arc::new(RobotSlot::new(id.clone(), 8)));
    }
    let start = Instant::now();
    let since_s = || start.elapsed().as_secs_f64();
    // Each robot at x = the true time its frame was taken, s, stamped on its own clock.
    let admit = |id: &RobotId, seq: u64, clock_s: f64, taken_s: f64| {
        let odom = Odom {
            robot: id.clone(),
            seq,
            stamp_ns: ((clock_s + taken_s) * 1e9) as u64,
            pose: Pose2::new(taken_s, if id == &a { 0.0 } else { 0.5 }, 0.0),
            v_mps: 0.0,
            omega_radps: 0.0,
            base: None,
        };
        admit_odom(&state, Some(id), Message::Odom(odom)).expect("admitted");
    };
    let (clock_a, clock_b) = (5.0, 1000.0);
    for seq in 0..10 {
        admit(&a, seq, clock_a, since_s());
        admit(&b, seq, clock_b, since_s());
        std::thread::sleep(Duration::from_millis(20));
    }
    let scan = |taken_s: f64| Scan {
        robot: a.clone(),
        epoch: 1,
        seq: 0,
        stamp_ns: ((clock_a + taken_s) * 1e9) as u64,
        scan: LaserScan::default(),
        lidar_fault: None,
        nominal: None,
    };
    // Taken 70 ms ago.
    let taken_s = since_s() - 0.070;
    let here = Pose2::new(0.0, 0.0, 0.0);
    let near = state.neighbours(&a, &here, &scan(taken_s), Instant::now());
    assert_eq!(near.len(), 1);
    let n = near[0];
    // Not b's newest pose (taken after the scan): the one of the scan's instant.
    assert!(
        n.pose.x_m <= taken_s && taken_s - n.pose.x_m < 0.2,
        "{n:?} for {taken_s}"
    );
    assert!(
        (n.age_s - (taken_s - n.pose.x_m)).abs() < 0.002,
        "{n:?} for {taken_s}"
    );
    // b restarts: a new clock from 0, and its history starts over.
    let restart_s = since_s();
    for seq in 0..2 {
        admit(&b, seq, -restart_s, since_s());
        admit(&a, 10 + seq, clock_a, since_s());
        std::thread::sleep(Duration::from_millis(20));
    }
    let taken_s = since_s();
    let near = state.neighbours(&a, &here, &scan(taken_s), Instant::now());
    let n = near[0];
    assert!(
        n.pose.x_m > restart_s && n.age_s >= 0.0 && n.age_s < 0.2,
        "{n:?} for {taken_s}"
    );
    assert!(
        (n.age_s - (taken_s - n.pose.x_m)).abs() < 0.002,
        "{n:?} for {taken_s}"
    );
    runtime
        .block_on(async { session.close().await })
        .expect("session closes");
}
