//! The agent that runs on each robot and, for simulation, the world it drives in.
//!
//! This release holds the simulator's pure parts: world files, true geometry and the ray-cast
//! LiDAR. The Zenoh agent loop (deadlines, watchdog) builds on them.

pub mod geometry;
pub mod lidar;
pub mod sim;
pub mod world;

use proto::Pose2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use world::World;

/// The scan robot `robot` of `world` sees at `world_from_robot`, with the other robots at
/// their start poses and the noise drawn from `seed`. The sensor is mounted at
/// `robot_from_sensor`.
pub fn snapshot_scan(
    world: &World,
    robot: usize,
    world_from_robot: &Pose2,
    robot_from_sensor: &Pose2,
    seed: u64,
) -> proto::LaserScan {
    let others: Vec<([f64; 2], f64)> = world
        .robots
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != robot)
        .map(|(_, r)| ([r.start.x_m, r.start.y_m], world.robot_radius_m))
        .collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    lidar::cast_scan(
        &world.lidar,
        &world_from_robot.compose(robot_from_sensor),
        &world.shapes,
        &others,
        &mut rng,
    )
}
