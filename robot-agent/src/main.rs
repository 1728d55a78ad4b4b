//! `robot-agent`: a thin command line over the `robot_agent` library.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use proto::scan_file::ScanFile;
use proto::{Pose2, BURGER_ROBOT_FROM_SENSOR};
use robot_agent::world::World;
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "robot-agent",
    version,
    about = "The agent on each robot: publishes scans and odometry, applies fresh velocity commands, stops by itself when they go stale."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Capture one LiDAR scan from the simulated driver and write it as a scan file (JSON),
    /// the format `planner-server inspect --scan` reads.
    Scan {
        /// The world file (TOML).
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
    },
}

fn parse_pose(s: &str) -> Result<Pose2, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|f| f.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("`{s}` is not X,Y,THETA"))?;
    match v[..] {
        [x, y, t] if v.iter().all(|f| f.is_finite()) => Ok(Pose2::new(x, y, t)),
        _ => Err(format!("`{s}` is not three finite numbers X,Y,THETA")),
    }
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();
    match Cli::parse().command {
        Command::Scan {
            world,
            robot,
            pose,
            seed,
            out,
        } => {
            let w = World::from_file(&world)?;
            let index = w
                .robot_index(&robot)
                .with_context(|| format!("{}: no robot with id `{robot}`", world.display()))?;
            let world_from_robot = pose.unwrap_or(w.robots[index].start);
            let scan = robot_agent::snapshot_scan(&w, index, &world_from_robot, seed);
            let file = ScanFile::new(&scan, &world_from_robot, &BURGER_ROBOT_FROM_SENSOR);
            let json = serde_json::to_string(&file)?;
            match out {
                Some(path) => std::fs::write(&path, json + "\n")
                    .with_context(|| format!("writing {}", path.display()))?,
                None => println!("{json}"),
            }
            tracing::info!(world = %w.name, robot, seed, beams = scan.ranges_m.len(), "scan captured");
            Ok(())
        }
    }
}
