//! The simulated world a robot drives in when there is no hardware: world files
//! ([`world`]), true geometry ([`geometry`]), a ray-cast LiDAR ([`lidar`]) and unicycle
//! physics with contact detection against the Burger's outline ([`sim`]); the worlds and scans
//! it carries by name ([`builtin`]). Pure and
//! deterministic for a seed; used by the agent's simulator driver, the planner's simulated
//! runs and the tests.

pub mod builtin;
pub mod geometry;
pub mod lidar;
pub mod profile;
pub mod sim;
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
