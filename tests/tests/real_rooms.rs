//! The default configuration on the situations that break robots: every hand-made world of
//! `deploy/worlds/structured/` (rooms whose walls meet, doorways, wall ends, L and U
//! furniture, a pole, a chair, robot swaps and passes) must be driven without touching
//! anything, every robot to its goal. Judged by the simulator's exact geometry (the Burger's
//! outline against the obstacles and the other robots), not by the planner's own models.
//!
//! Each world here once failed: contacts at a partition's end, a doorway's frame and between
//! robots under the paper's controller; under the first clearance controller, a robot pacing
//! behind a U desk, two robots frozen face to face in a corridor and one wedged between a
//! chair's legs.

use planner_core::perception::{ModelKind, PerceptionSettings};
use planner_core::safety::{Controller, SafetySettings};
use planner_server::eval::suite_worlds;
use planner_server::sim::{run, SimConfig};
use std::path::Path;

use proto::clock::NoClock;

fn structured_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/worlds/structured")
}

#[test]
fn the_default_configuration_drives_every_structured_world_without_contact() {
    let worlds = suite_worlds(&structured_dir()).expect("the suite loads");
    assert!(worlds.len() >= 15, "{} worlds", worlds.len());
    let runs_total: usize = worlds.iter().map(|w| w.robots.len()).sum();
    assert!(runs_total >= 30, "{runs_total} robot runs");
    let config = SimConfig {
        max_time_s: 90.0,
        ..SimConfig::default()
    };
    assert_eq!(config.safety.controller, Controller::Clearance);
    let mut failures = Vec::new();
    for world in &worlds {
        let runs = run(world, &config, &NoClock).expect("valid settings");
        for r in &runs {
            let s = &r.summary;
            if s.collided || !s.reached {
                failures.push(format!(
                    "{}/{}: reached {}, collided {}, min clearance {:.3} m, time {:.1} s",
                    world.name, s.id, s.reached, s.collided, s.min_clearance_m, s.time_s
                ));
            }
            assert!(!s.collided, "{}/{}: contact: {s:?}", world.name, s.id);
        }
    }
    assert!(failures.is_empty(), "not reached:\n{}", failures.join("\n"));
}

/// The paper's controller on the closed room: its convex model of the walls holds the robot,
/// every QP is infeasible and the robot turns in place: the failure the default was built to
/// remove, kept visible so that the comparison stays honest.
#[test]
fn the_papers_controller_is_stuck_in_the_closed_room() {
    let world = fleet_sim::world::World::from_file(&structured_dir().join("closed_room.toml"))
        .expect("world loads");
    let config = SimConfig {
        max_time_s: 20.0,
        perception: PerceptionSettings {
            model: ModelKind::EllipseMvee,
            pieces: planner_core::perception::PieceSettings {
                enabled: false,
                ..Default::default()
            },
            ..PerceptionSettings::default()
        },
        safety: SafetySettings::paper(),
        ..SimConfig::default()
    };
    let runs = run(&world, &config, &NoClock).expect("valid settings");
    let s = &runs[0].summary;
    assert!(!s.reached, "{s:?}");
    assert!(s.fallbacks * 2 > s.steps, "{s:?}");
}
