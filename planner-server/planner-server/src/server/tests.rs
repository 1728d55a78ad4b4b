//! The tests longer than the code they test: reading, checking and resolving the settings,
//! and the pose a scan is planned from.

use super::planning::pose_at;
use super::ServerSettings;
use planner_core::footprint::FootprintSpec;
use planner_core::safety::SafetySettings;
use proto::msg::Odom;
use proto::{Pose2, RobotId};
use std::collections::VecDeque;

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
