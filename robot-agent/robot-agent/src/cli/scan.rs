//! `robot-agent scan`: one LiDAR scan from the simulated driver, as a scan file.

use anyhow::{Context, Result};
use fleet_glue::flags::parse_pose;
use fleet_sim::world::World;
use proto::scan_file::ScanFile;
use proto::{burger, Pose2};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct ScanArgs {
    /// The world file (TOML), or a built-in world's name (`paper`, `room`, `structured/<name>`).
    #[arg(long, value_name = "FILE.toml")]
    world: PathBuf,
    /// Robot id in the world; the scan is taken at its start pose unless --pose is given.
    #[arg(long)]
    robot: String,
    /// Robot pose in the world, `X,Y,THETA` in metres and radians.
    #[arg(long, value_name = "X,Y,THETA", value_parser = parse_pose, allow_hyphen_values = true)]
    pose: Option<Pose2>,
    /// Seed of the range noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output file; standard output if absent.
    #[arg(long, value_name = "FILE.json")]
    out: Option<PathBuf>,
}

pub fn run(args: ScanArgs) -> Result<()> {
    let ScanArgs {
        world,
        robot,
        pose,
        seed,
        out,
    } = args;
    let w = World::open(&world)?;
    let index = w
        .robot_index(&robot)
        .with_context(|| format!("{}: no robot with id `{robot}`", world.display()))?;
    let world_from_robot = pose.unwrap_or(w.robots[index].start);
    let scan = fleet_sim::snapshot_scan(&w, index, &world_from_robot, seed);
    let file = ScanFile::new(&scan, &world_from_robot, &burger::ROBOT_FROM_SENSOR);
    let json = serde_json::to_string(&file)?;
    match out {
        Some(path) => std::fs::write(&path, json + "\n")
            .with_context(|| format!("writing {}", path.display()))?,
        None => println!("{json}"),
    }
    tracing::info!(world = %w.name, robot, seed, beams = scan.ranges_m.len(), "scan captured");
    Ok(())
}
