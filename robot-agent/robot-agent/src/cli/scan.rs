//! `robot-agent scan`: one LiDAR scan, from the simulator or from a real robot's driver
//! (`--driver ros2|tb3`, with the connection flags `run` takes), and the pose it was taken
//! at, as a scan file.

use super::args::DriverArgs;
use anyhow::{Context, Result};
use fleet_glue::choice::choice;
use fleet_glue::flags::parse_pose;
use fleet_sim::world::World;
use proto::clock::{Clock, MonotonicClock};
use proto::scan_file::ScanFile;
use proto::{burger, LaserScan, Pose2, RobotId};
use robot_agent::drivers::{DriverKind, OpenDriver};
use robot_agent::overrides;
use robot_agent::settings::AgentFile;
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(clap::Args, Debug)]
pub struct ScanArgs {
    /// Where the scan comes from: `sim` (the world file's ray cast), `ros2` (the robot's ROS 2
    /// graph: its scan and odom topics) or `tb3` (a bare TurtleBot3's LiDAR and OpenCR board).
    #[arg(long, value_parser = choice::<DriverKind>(), default_value = "sim", hide_possible_values = true)]
    driver: DriverKind,
    /// sim: the world file (TOML), or a built-in world's name (`paper`, `room`,
    /// `structured/<name>`); required with --driver sim.
    #[arg(long, value_name = "FILE.toml")]
    world: Option<PathBuf>,
    /// sim: the robot id in the world; the scan is taken at its start pose unless --pose is
    /// given (required with --driver sim). ros2 and tb3: only named in the log.
    #[arg(long)]
    robot: Option<String>,
    /// sim: the robot's pose in the world, `X,Y,THETA` in metres and radians.
    #[arg(long, value_name = "X,Y,THETA", value_parser = parse_pose, allow_hyphen_values = true)]
    pose: Option<Pose2>,
    /// sim: seed of the range noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// ros2 and tb3: how long to wait for a scan (with fresh odometry) once the driver is
    /// open, s.
    #[arg(long, value_name = "SECONDS", default_value_t = 10.0)]
    timeout_s: f64,
    /// Output file; standard output if absent.
    #[arg(long, value_name = "FILE.json")]
    out: Option<PathBuf>,
    #[command(flatten)]
    hardware: DriverArgs,
}

pub fn run(args: ScanArgs) -> Result<()> {
    let (scan, world_from_robot) = match args.driver {
        DriverKind::Sim => simulated(&args)?,
        DriverKind::Ros2 | DriverKind::Tb3 => from_driver(&args)?,
    };
    // Scans come as seen from the Burger's base_scan: the simulator's, and every driver's
    // (`base::LidarMount::reexpress`).
    let file = ScanFile::new(&scan, &world_from_robot, &burger::ROBOT_FROM_SENSOR);
    let json = serde_json::to_string(&file)?;
    match &args.out {
        Some(path) => std::fs::write(path, json + "\n")
            .with_context(|| format!("writing {} (--out)", path.display()))?,
        None => println!("{json}"),
    }
    tracing::info!(driver = %args.driver, beams = scan.ranges_m.len(), "scan captured");
    Ok(())
}

/// The simulator's scan of `--robot` in `--world`.
fn simulated(args: &ScanArgs) -> Result<(LaserScan, Pose2)> {
    let (Some(world), Some(robot)) = (&args.world, &args.robot) else {
        anyhow::bail!("--driver sim needs --world FILE.toml and --robot ID");
    };
    let w = World::open(world)?;
    let index = w
        .robot_index(robot)
        .with_context(|| format!("{}: no robot with id `{robot}`", world.display()))?;
    let world_from_robot = args.pose.unwrap_or(w.robots[index].start);
    let scan = fleet_sim::snapshot_scan(&w, index, &world_from_robot, args.seed);
    Ok((scan, world_from_robot))
}

/// What the scan waited for, for the timeout's message.
fn waited_for(kind: DriverKind, settings: &AgentFile) -> String {
    match kind {
        DriverKind::Ros2 => {
            let g = &settings.ros2;
            format!(
                "a scan on `{}` with fresh odometry on `{}` (namespace `{}`) through the robot's router at {} (--ros-connect): is the robot's LiDAR driver and turtlebot3_node running, and are --ros-namespace, --ros-domain and --ros-distro the robot's?",
                g.scan_topic, g.odom_topic, g.namespace, g.connect
            )
        }
        _ => {
            let t = &settings.tb3;
            format!(
                "a full LiDAR revolution on {} (--lidar, decoded as {}) with fresh odometry from the OpenCR board on {} (--opencr): is the LiDAR spinning, and is --lidar-model the robot's?",
                t.lidar,
                t.lidar_model.name(),
                t.opencr
            )
        }
    }
}

/// One scan from the ros2 or tb3 driver, and the pose its odometry gives.
fn from_driver(args: &ScanArgs) -> Result<(LaserScan, Pose2)> {
    anyhow::ensure!(
        args.timeout_s.is_finite() && args.timeout_s > 0.0,
        "--timeout-s must be a positive number of seconds, got {}",
        args.timeout_s
    );
    let environment = overrides::AgentEnvironment::from_process()?;
    let settings = overrides::agent_file(
        args.hardware.settings(),
        &environment.under(args.hardware.overrides()),
    )?;
    let name = args.robot.clone().unwrap_or_else(|| "robot".into());
    let robot = RobotId::new(name.clone()).with_context(|| format!("--robot `{name}`"))?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let mut open = OpenDriver::open(args.driver, &settings, &robot, None, 0).await?;
        let clock = MonotonicClock::starting_now();
        let deadline = Instant::now() + Duration::from_secs_f64(args.timeout_s);
        let captured = loop {
            let driver = open.driver();
            if let Some(scan) = driver.advance(clock.now_ns())? {
                break Some((scan, driver.odometry().pose));
            }
            if Instant::now() >= deadline {
                break None;
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        };
        let (_, ros_session) = open.finish();
        if let Some(session) = ros_session {
            let _ = session.close().await;
        }
        captured.with_context(|| {
            format!(
                "no scan from the {} driver within {} s (--timeout-s): waited for {}",
                args.driver,
                args.timeout_s,
                waited_for(args.driver, &settings)
            )
        })
    })
}
