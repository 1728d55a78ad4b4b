//! Perception per scan: scan -> points -> DBSCAN -> hull -> model, on the shipped scans.
//!
//! `cargo bench -p planner-core --bench perception`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use planner_core::perception::{
    perceive_scan, scan_to_points, DbscanWorkspace, ModelKind, Perceiver, PerceptionSettings,
    ScanPoints,
};
use std::hint::black_box;
use std::path::PathBuf;

fn load(
    name: &str,
) -> (
    proto::LaserScan,
    proto::Pose2,
    planner_core::perception::SensorMount,
) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../proto/fleet-sim/scans")
        .join(name);
    let text = std::fs::read_to_string(&path).expect("shipped scan");
    let file: proto::scan_file::ScanFile = serde_json::from_str(&text).expect("scan JSON");
    let r = file.check().expect("valid scan");
    (
        r.scan,
        r.world_from_robot,
        planner_core::perception::SensorMount::or_burger(r.robot_from_sensor),
    )
}

fn perception(c: &mut Criterion) {
    let scenes = [
        ("paper_360", "paper_360.json"),
        ("room_2048", "room_2048.json"),
    ];
    let mut group = c.benchmark_group("perceive_scan");
    for (label, file) in scenes {
        let (scan, pose, mount) = load(file);
        for kind in ModelKind::ALL {
            let settings = PerceptionSettings {
                model: kind,
                ..PerceptionSettings::default()
            };
            // As a planner runs it: one perceiver per robot, kept from scan to scan.
            let mut perceiver = Perceiver::default();
            group.bench_with_input(BenchmarkId::new(kind.name(), label), &scan, |b, scan| {
                b.iter(|| {
                    perceiver
                        .perceive_scan(black_box(scan), &pose, &mount, &settings)
                        .expect("valid")
                })
            });
        }
    }
    group.finish();

    // The one-shot call, which sets up every buffer afresh: what `inspect` pays.
    let mut group = c.benchmark_group("perceive_scan_one_shot");
    for (label, file) in scenes {
        let (scan, pose, mount) = load(file);
        let settings = PerceptionSettings::default();
        group.bench_with_input(BenchmarkId::new("ellipse-mvee", label), &scan, |b, scan| {
            b.iter(|| perceive_scan(black_box(scan), &pose, &mount, &settings).expect("valid"))
        });
    }
    group.finish();

    // Where the time of the full step goes.
    let mut group = c.benchmark_group("stages");
    for (label, file) in scenes {
        let (scan, pose, mount) = load(file);
        let mut points = ScanPoints::default();
        group.bench_function(BenchmarkId::new("scan_to_points", label), |b| {
            b.iter(|| scan_to_points(black_box(&scan), &pose, &mount, &mut points))
        });
        scan_to_points(&scan, &pose, &mount, &mut points);
        let settings = PerceptionSettings::default();
        let mut workspace = DbscanWorkspace::default();
        group.bench_function(BenchmarkId::new("dbscan", label), |b| {
            b.iter(|| {
                workspace
                    .run(black_box(&points.points_in_world), &settings.dbscan)
                    .expect("valid")
            })
        });
    }
    group.finish();
}

criterion_group!(benches, perception);
criterion_main!(benches);
