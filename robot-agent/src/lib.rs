//! The agent that runs on each robot and, for simulation, the world it drives in.
//!
//! Pure parts: world files, true geometry, the ray-cast LiDAR, unicycle physics with contact
//! detection, and the command gate (deadlines, hold, watchdog). The Zenoh glue: the agent
//! loop over a [`agent::Driver`] and the Zenoh flags both binaries share.

pub mod agent;
pub mod base;
pub mod gate;
pub mod geometry;
pub mod lidar;
pub mod ros2;
pub mod sim;
pub mod swarm;
pub mod transport;
pub mod world;

use proto::Pose2;
use sim::Simulator;
use world::World;

/// The scan robot `robot` of `world` sees at `world_from_robot`, with the other robots at
/// their start poses and the noise drawn from `seed`: the simulator's first scan with that
/// one robot moved.
pub fn snapshot_scan(
    world: &World,
    robot: usize,
    world_from_robot: &Pose2,
    seed: u64,
) -> proto::LaserScan {
    // The physics step plays no part in a single scan.
    let mut sim = Simulator::new(world.clone(), seed, 0.01);
    sim.robots[robot].pose = *world_from_robot;
    sim.scan(robot)
}

/// Logs to standard error through `tracing`, filtered by `RUST_LOG` (default `info`), with
/// colours only on a terminal.
pub fn init_tracing() {
    use std::io::IsTerminal;
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
}
