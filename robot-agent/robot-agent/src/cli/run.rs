//! `robot-agent run`: the agent's loop over the driver `--driver` names, until Ctrl-C or
//! SIGTERM, then the exit summary.

use super::args::DriverArgs;
use anyhow::{Context, Result};
use fleet_glue::choice::choice;
use fleet_glue::flags::parse_xy;
use fleet_glue::ZenohArgs;
use fleet_record::RecordOptions;
use fleet_sim::world::World;
use proto::clock::MonotonicClock;
use proto::RobotId;
use robot_agent::agent::{self, AgentMode, AgentObserver, AgentStats, NoObserver};
use robot_agent::drivers::{DriverKind, OpenDriver, SimWorld};
use robot_agent::overrides::{self, AgentEnvironment, AgentOverrides};
use robot_agent::record::{AgentRecord, AgentRecorder};
use robot_agent::summary::RunSummary;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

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
    /// Key prefix of the fleet [default: fleet].
    #[arg(long)]
    prefix: Option<String>,
    /// Longest time one command is driven without a fresh one, ms [default: 300].
    #[arg(long)]
    hold_ms: Option<u64>,
    /// `goal`: the planner steers the robot to its goal. `filter`: a safety filter for
    /// whatever else drives the robot (Nav2's controller, teleop): nominal commands come on
    /// the ROS 2 driver's --ros-cmd-in topic or on the robot's `<prefix>/<robot>/nominal`
    /// key, each scan carries the newest, and the base gets the safe command closest to it
    /// [default: goal]. (`-m/--mode` is Zenoh's session mode, as in every zenoh tool.)
    #[arg(long = "agent-mode", value_name = "MODE", value_parser = choice::<AgentMode>())]
    agent_mode: Option<AgentMode>,
    /// In filter mode, a nominal older than this is a stop, ms [default: 500].
    #[arg(long, value_name = "MS")]
    nominal_timeout_ms: Option<u64>,
    /// Seed of the simulated LiDAR noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    hardware: DriverArgs,
    /// Print the exit summary as JSON (one object: the counts, the latency, and with
    /// --driver ros2 the ROS counters under `ros2`, with --driver tb3 the board's and the
    /// LiDAR's under `tb3`).
    #[arg(long)]
    json: bool,
    /// Record what the robot saw and did to FILE (MCAP, ROS 2 types, for Foxglove, `ros2 bag`
    /// or `planner-server inspect --mcap`): every scan and odometry published, /tf, the
    /// velocity given to the base (`cmd_vel`), and per command received the gate's verdict
    /// (`gate`, JSON). Written on a thread of its own, never waited for by the control loop;
    /// finished cleanly on Ctrl-C or SIGTERM.
    #[arg(long, value_name = "FILE.mcap")]
    record: Option<PathBuf>,
    /// With --record: start a new file (FILE-0001.mcap, ...) once one reaches this many MiB,
    /// as `planner-server serve --record` does [default: 512].
    #[arg(long, value_name = "MIB", requires = "record", default_value_t = 512.0)]
    record_max_mib: f64,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

impl RunArgs {
    /// The flags given, as overrides of `agent.toml`.
    pub(super) fn overrides(&self) -> AgentOverrides {
        AgentOverrides {
            prefix: self.prefix.clone(),
            hold_ms: self.hold_ms,
            mode: self.agent_mode,
            nominal_timeout_ms: self.nominal_timeout_ms,
            ..self.hardware.overrides()
        }
    }
}

pub fn run(args: RunArgs) -> Result<()> {
    // Flag, then environment (ROS_DOMAIN_ID, FLEET_ROUTER), then file, then default.
    let environment = AgentEnvironment::from_process()?;
    let settings = overrides::agent_file(
        args.hardware.settings(),
        &environment.under(args.overrides()),
    )?;
    let zenoh = args.zenoh.clone().with_environment()?;
    let robot =
        RobotId::new(args.robot.clone()).with_context(|| format!("--robot `{}`", args.robot))?;
    // A robot's credentials let it use only its own keys: under another robot's, every frame
    // would be dropped at the router without a word.
    if let Some(user) = zenoh.user()? {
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
        let recorder = match &args.record {
            None => None,
            Some(path) => {
                let options =
                    RecordOptions::of_mib(args.record_max_mib).context("--record-max-mib")?;
                // Every driver hands its scans over as seen from the Burger's base_scan
                // (`base::LidarMount::reexpress`), whatever --lidar-mount says.
                let m = proto::burger::ROBOT_FROM_SENSOR;
                let header = AgentRecord {
                    robot: robot.to_string(),
                    driver: args.driver.to_string(),
                    hold_ms: settings.agent.hold_ms,
                    max_command_age_ms: settings.agent.max_command_age_ms,
                    robot_from_sensor: [m.x_m, m.y_m, m.theta_rad],
                };
                Some(
                    AgentRecorder::start(path, options, &header)
                        .with_context(|| format!("--record {}", path.display()))?,
                )
            }
        };
        let mut driver = OpenDriver::open(args.driver, &settings, &robot, sim, args.seed).await?;
        let session = zenoh.open().await?;
        let stats = Arc::new(Mutex::new(AgentStats::default()));
        let clock = MonotonicClock::starting_now();
        let observer: &dyn AgentObserver = match &recorder {
            Some(r) => r,
            None => &NoObserver,
        };
        let report = agent::run_agent_observed(
            &session,
            robot.clone(),
            driver.driver(),
            &settings.agent,
            &clock,
            goal,
            stats,
            fleet_glue::shutdown_signal(),
            observer,
        )
        .await;
        // Finished whatever ended the loop, so that the file is readable.
        let recording = match recorder.map(AgentRecorder::finish).transpose() {
            Ok(r) => r,
            Err(e) => {
                tracing::error!(error = %e, "--record: the recording is incomplete");
                None
            }
        };
        let report = report?;
        let agent_summary = report.summary(&robot);
        let (counters, ros_session) = driver.finish();
        let summary = RunSummary::new(agent_summary, counters).with_recording(recording);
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
