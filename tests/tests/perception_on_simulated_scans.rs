//! The simulator's LiDAR and the planner's perception, end to end: the points perception
//! builds from a simulated scan must lie on the simulator's true geometry, and every
//! enclosing model must hold the obstacle's visible points.

use fleet_sim::world::World;
use planner_core::perception::{perceive_scan, ModelKind, PerceptionSettings, SensorMount};
use proto::{burger, Pose2};
use std::path::Path;

fn world(name: &str) -> World {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../proto/fleet-sim/worlds")
        .join(name);
    World::from_file(&path).expect("shipped world is valid")
}

#[test]
fn paper_scene_points_lie_on_the_true_obstacles_from_every_pose_along_the_path() {
    let w = world("paper.toml");
    let start = w.robots[0].start;
    let goal = w.robots[0].goal;
    let mount = SensorMount {
        robot_from_sensor: burger::ROBOT_FROM_SENSOR,
    };
    let heading = (goal[1] - start.y_m).atan2(goal[0] - start.x_m);
    let mut clusters_seen = 0;
    // Poses off the straight line too, since the robot will swerve round the obstacles.
    for (k, offset_m) in [(0, 0.0), (1, -0.25), (2, 0.25), (3, 0.0)] {
        let t = k as f64 / 4.0;
        let pose = Pose2::new(
            start.x_m + t * (goal[0] - start.x_m) + offset_m * heading.sin(),
            start.y_m + t * (goal[1] - start.y_m) - offset_m * heading.cos(),
            heading,
        );
        let body = w.footprint.body_at(&pose);
        if w.shapes
            .iter()
            .any(|s| fleet_sim::geometry::shape_distance_m(s, &body) <= 0.0)
        {
            continue;
        }
        let scan = fleet_sim::snapshot_scan(&w, 0, &pose, k);
        for model in ModelKind::ALL {
            let settings = PerceptionSettings {
                model,
                ..PerceptionSettings::default()
            };
            let percept = perceive_scan(&scan, &pose, &mount, &settings).expect("valid settings");
            for p in &percept.points {
                let d = w
                    .shapes
                    .iter()
                    .map(|s| s.distance_m([p.x, p.y]))
                    .fold(f64::INFINITY, f64::min);
                // noise_std = 0.01 m: 5 sigma.
                assert!(
                    d < 0.05,
                    "point {p} is {d} m from every obstacle (pose {pose:?})"
                );
            }
            for c in &percept.clusters {
                // One cluster, one obstacle: at eps = 0.1 m the paper's rectangles stay apart.
                let nearest: Vec<usize> = c
                    .members
                    .iter()
                    .map(|&i| {
                        let p = percept.points[i as usize];
                        (0..w.shapes.len())
                            .min_by(|&a, &b| {
                                w.shapes[a]
                                    .distance_m([p.x, p.y])
                                    .total_cmp(&w.shapes[b].distance_m([p.x, p.y]))
                            })
                            .expect("obstacles")
                    })
                    .collect();
                assert!(
                    nearest.iter().all(|&o| o == nearest[0]),
                    "cluster {} spans obstacles {nearest:?}",
                    c.id
                );
                if model.encloses_all_points() {
                    assert_eq!(c.model.coverage, 1.0, "{model}");
                }
            }
            clusters_seen += percept.clusters.len();
        }
    }
    assert!(clusters_seen > 0);
}

#[test]
fn room_scan_at_2048_beams_has_a_cluster_per_visible_obstacle_and_no_nan() {
    let w = world("room.toml");
    let r = &w.robots[0];
    let scan = fleet_sim::snapshot_scan(&w, 0, &r.start, 3);
    assert_eq!(scan.ranges_m.len(), 2048);
    let percept = perceive_scan(
        &scan,
        &r.start,
        &SensorMount::default(),
        &PerceptionSettings::default(),
    )
    .expect("valid");
    // Every beam hits a wall in a closed room.
    assert!(percept.points.len() > 2000, "{}", percept.points.len());
    assert!(
        percept.clusters.len() >= 10,
        "{} clusters",
        percept.clusters.len()
    );
    for c in &percept.clusters {
        let e = c.model.ellipse;
        assert!(e.a_m.is_finite() && e.b_m.is_finite() && e.center.x.is_finite());
        assert_eq!(c.model.coverage, 1.0);
    }
}

#[test]
fn paper_experiment_every_model_reaches_the_goal_and_ours_encloses_less_than_the_circle() {
    use planner_server::report::area_rows;
    use planner_server::sim::{run, SimConfig};
    use proto::clock::NoClock;
    let w = world("paper.toml");
    let kinds = [
        ModelKind::CircleCentroid,
        ModelKind::EllipsePaper,
        ModelKind::EllipseMvee,
    ];
    for kind in kinds {
        let mut config = SimConfig::default();
        config.perception.model = kind;
        let runs = run(&w, &config, &NoClock).expect("valid settings");
        let s = &runs[0].summary;
        assert!(s.reached && !s.collided, "{kind}: {s:?}");
        assert!(s.min_clearance_m > 0.0, "{kind}: {s:?}");
        if kind == ModelKind::EllipseMvee {
            let rows = area_rows(&w, &runs[0], &kinds, &Default::default());
            assert_eq!(rows.len(), 3, "all three obstacles are seen");
            for row in rows {
                let circle = row.models[0].1.area_m2();
                let ours = row.models[2].1.area_m2();
                assert!(
                    ours < circle,
                    "obstacle {}: mvee {ours} >= circle {circle}",
                    row.obstacle + 1
                );
            }
        }
    }
}
