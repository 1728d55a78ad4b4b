//! `robot-agent run`: the agent's loop over the driver `--driver` names, until Ctrl-C or
//! SIGTERM, then the exit summary.

use super::args::{lidar_model, RosArgs};
use anyhow::{Context, Result};
use fleet_glue::choice::choice;
use fleet_glue::flags::{parse_pose, parse_xy};
use fleet_glue::ZenohArgs;
use fleet_sim::world::World;
use proto::clock::MonotonicClock;
use proto::lidar::LidarModel;
use proto::{Pose2, RobotId};
use robot_agent::agent::{self, AgentStats};
use robot_agent::drivers::{DriverKind, OpenDriver, SimWorld};
use robot_agent::overrides::{self, AgentOverrides};
use robot_agent::summary::RunSummary;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

/// Where a bare TurtleBot3's devices are; each flag overrides the `[tb3]` table of --settings.
#[derive(clap::Args, Debug, Default)]
pub struct Tb3Args {
    /// tb3 driver: the OpenCR board's serial device [default: /dev/ttyACM0].
    #[arg(long, value_name = "PATH")]
    opencr: Option<String>,
    /// tb3 driver: the LiDAR's serial device [default: /dev/ttyUSB0].
    #[arg(long, value_name = "PATH")]
    lidar: Option<String>,
    /// The robot's LiDAR: `lds-01`, `lds-02` or `lds-03` (`lds01` etc. also). Every scan then
    /// goes to the planner with the model's rated range window (LDS-01 0.12-3.5 m, LDS-02
    /// 0.16-8.0 m, LDS-03 0.05-12 m), returns outside it dropped as no returns, rather than
    /// the window the vendor's driver writes (LDS-02 0.0-100.0, which hides its 0.16 m blind
    /// zone). tb3 driver: also the serial protocol to decode [default: lds-01]. ros2 driver:
    /// optional; without it scans keep the window their ROS driver wrote [default: none].
    #[arg(long, value_name = "MODEL", value_parser = lidar_model(), hide_possible_values = true)]
    lidar_model: Option<LidarModel>,
}

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Where scans and odometry come from and commands go.
    #[arg(long, value_parser = choice::<DriverKind>(), default_value = "sim")]
    pub(super) driver: DriverKind,
    /// The world file (TOML, or a built-in world's name) the sim driver simulates (required with --driver sim; with
    /// --driver ros2 it only supplies the default goal).
    #[arg(long, value_name = "FILE.toml")]
    world: Option<PathBuf>,
    /// This robot's id: its key segment, and its entry in the world file.
    #[arg(long)]
    robot: String,
    /// The robot's goal `X,Y` (world frame, m); by default the world file's goal. The
    /// robot re-announces it so that a restarted planner picks it up.
    #[arg(long, value_name = "X,Y", value_parser = parse_xy, allow_hyphen_values = true)]
    goal: Option<[f64; 2]>,
    /// Agent settings (TOML, see deploy/agent.toml); flags override them.
    #[arg(long, value_name = "FILE.toml")]
    settings: Option<PathBuf>,
    /// Key prefix of the fleet [default: fleet].
    #[arg(long)]
    prefix: Option<String>,
    /// Longest time one command is driven without a fresh one, ms [default: 300].
    #[arg(long)]
    hold_ms: Option<u64>,
    /// Seed of the simulated LiDAR noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// ros2 and tb3 drivers: where the robot's odometry frame sits in the fleet's world frame, i.e.
    /// the robot's world pose when its odometry read zero, `X,Y,THETA` (m, m, rad)
    /// [default: 0,0,0].
    #[arg(long, value_name = "X,Y,THETA", value_parser = parse_pose, allow_hyphen_values = true)]
    initial_pose: Option<Pose2>,
    /// ros2 and tb3 drivers: the LiDAR's pose on the robot, `X,Y,YAW` (m, m, rad) [default: the
    /// Burger's base_scan, -0.032,0,0].
    #[arg(long, value_name = "X,Y,YAW", value_parser = parse_pose, allow_hyphen_values = true)]
    lidar_mount: Option<Pose2>,
    #[command(flatten)]
    ros: RosArgs,
    #[command(flatten)]
    tb3: Tb3Args,
    /// Print the exit summary as JSON (one object: the counts, the latency, and with
    /// --driver ros2 the ROS counters under `ros2`, with --driver tb3 the board's and the
    /// LiDAR's under `tb3`).
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

impl RunArgs {
    /// The flags given, as overrides of `agent.toml`.
    pub(super) fn overrides(&self) -> AgentOverrides {
        AgentOverrides {
            prefix: self.prefix.clone(),
            hold_ms: self.hold_ms,
            initial_pose: self.initial_pose,
            lidar_mount: self.lidar_mount,
            ros2: self.ros.overrides(),
            opencr: self.tb3.opencr.clone(),
            lidar: self.tb3.lidar.clone(),
            lidar_model: self.tb3.lidar_model,
        }
    }
}

pub fn run(args: RunArgs) -> Result<()> {
    let settings = overrides::agent_file(args.settings.as_deref(), &args.overrides())?;
    let robot =
        RobotId::new(args.robot.clone()).with_context(|| format!("--robot `{}`", args.robot))?;
    // A robot's credentials let it use only its own keys: under another robot's, every frame
    // would be dropped at the router without a word.
    if let Some(user) = args.zenoh.user()? {
        anyhow::ensure!(
            user == robot.as_str(),
            "--config authenticates as `{user}` but --robot is `{robot}`: the router would drop all of this robot's traffic; use robot-{robot}.json5"
        );
    }
    let world = match &args.world {
        Some(path) => Some(World::open(path)?),
        None => None,
    };
    let goal = args.goal.or_else(|| {
        let w = world.as_ref()?;
        w.robot_index(robot.as_str()).map(|i| w.robots[i].goal)
    });
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let sim = world
            .as_ref()
            .zip(args.world.as_deref())
            .map(|(world, path)| SimWorld { world, path });
        let mut driver = OpenDriver::open(args.driver, &settings, &robot, sim, args.seed).await?;
        let session = args.zenoh.open().await?;
        let stats = Arc::new(Mutex::new(AgentStats::default()));
        let clock = MonotonicClock::starting_now();
        let report = agent::run_agent(
            &session,
            robot.clone(),
            driver.driver(),
            &settings.agent,
            &clock,
            goal,
            stats,
            fleet_glue::shutdown_signal(),
        )
        .await?;
        let agent_summary = report.summary(&robot);
        let (counters, ros_session) = driver.finish();
        let summary = RunSummary::new(agent_summary, counters);
        if args.json {
            println!("{}", summary.to_json()?);
        } else {
            for line in summary.lines() {
                println!("{line}");
            }
        }
        if let Some(ros) = ros_session {
            let _ = ros.close().await;
        }
        if let Err(e) = session.close().await {
            tracing::warn!(error = %e, "closing the zenoh session");
        }
        Ok(())
    })
}
