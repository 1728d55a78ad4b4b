//! `robot-agent`: a thin command line over the `robot_agent` library.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use proto::scan_file::ScanFile;
use proto::{Pose2, BURGER_ROBOT_FROM_SENSOR};
use robot_agent::agent::{self, AgentSettings, AgentStats, Driver, MonotonicClock, SimDriver};
use robot_agent::ros2::driver::{Ros2Driver, Ros2Stats};
use robot_agent::ros2::graph::Distro;
use robot_agent::ros2::link::{GraphSettings, Transport};
use robot_agent::ros2::tb3_sim::{run_tb3_sim, LidarModel, Tb3SimSettings, Tb3SimStats};
use robot_agent::transport::{parse_pose, parse_xy, Mode, ZenohArgs};
use robot_agent::world::World;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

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
    /// Run the agent: publish scans and odometry, apply fresh commands, stop the robot
    /// when they stop coming. Runs until Ctrl-C or SIGTERM.
    Run(RunArgs),
    /// Load generator: N light virtual robots replaying a recorded scan to a running
    /// planner; reports scans/s, scan-to-command latency, deadline misses and the raw
    /// Zenoh round trip of the same frame size.
    Swarm(SwarmArgs),
    /// A simulated TurtleBot3 speaking ROS 2 over Zenoh as a real one does: one robot of a
    /// world file behind turtlebot3_node's `scan`, `odom` and `cmd_vel`, for trying
    /// `run --driver ros2` without hardware. Runs until Ctrl-C or SIGTERM.
    Tb3Sim(Tb3SimArgs),
}

/// Where the robot's ROS 2 graph is; each flag overrides the `[ros2]` table of --settings.
#[derive(clap::Args, Debug, Default)]
struct RosArgs {
    /// ROS 2 distro on the robot: `jazzy` (cmd_vel is TwistStamped) or `humble` (Twist)
    /// [default: jazzy].
    #[arg(long, value_name = "DISTRO")]
    ros_distro: Option<Distro>,
    /// `rmw-zenoh` (the robot runs rmw_zenoh_cpp and rmw_zenohd) or `bridge` (the robot runs
    /// zenoh-bridge-ros2dds) [default: rmw-zenoh].
    #[arg(long, value_name = "TRANSPORT")]
    ros_transport: Option<Transport>,
    /// ROS_DOMAIN_ID [default: 0].
    #[arg(long, value_name = "N")]
    ros_domain: Option<u32>,
    /// The robot's ROS namespace, e.g. /tb3_1 [default: none].
    #[arg(long, value_name = "NS")]
    ros_namespace: Option<String>,
    /// The robot's Zenoh router [default: tcp/127.0.0.1:7447].
    #[arg(long, value_name = "ENDPOINT")]
    ros_connect: Option<String>,
    /// Topic names, relative to the namespace [defaults: scan, odom, cmd_vel].
    #[arg(long, value_name = "TOPIC")]
    ros_scan_topic: Option<String>,
    #[arg(long, value_name = "TOPIC")]
    ros_odom_topic: Option<String>,
    #[arg(long, value_name = "TOPIC")]
    ros_cmd_vel_topic: Option<String>,
}

impl RosArgs {
    /// `graph` with these flags applied.
    fn apply(&self, mut graph: GraphSettings) -> GraphSettings {
        if let Some(d) = self.ros_distro {
            graph.distro = d;
        }
        if let Some(t) = self.ros_transport {
            graph.transport = t;
        }
        if let Some(d) = self.ros_domain {
            graph.domain = d;
        }
        let set = |field: &mut String, flag: &Option<String>| {
            if let Some(v) = flag {
                field.clone_from(v);
            }
        };
        set(&mut graph.namespace, &self.ros_namespace);
        set(&mut graph.connect, &self.ros_connect);
        set(&mut graph.scan_topic, &self.ros_scan_topic);
        set(&mut graph.odom_topic, &self.ros_odom_topic);
        set(&mut graph.cmd_vel_topic, &self.ros_cmd_vel_topic);
        graph
    }
}

#[derive(clap::Args, Debug)]
struct Tb3SimArgs {
    /// The world file (TOML).
    #[arg(long, value_name = "FILE.toml")]
    world: PathBuf,
    /// The robot of the world file to simulate; it starts at its start pose, its odometry at
    /// zero.
    #[arg(long)]
    robot: String,
    /// `lds01` (360 beams, 0.0 for no echo) or `lds02` (a varying beam count, NaN for no
    /// echo).
    #[arg(long, default_value = "lds01", value_name = "MODEL")]
    lidar_model: LidarModel,
    /// Be the robot's Zenoh router, listening here (standing in for rmw_zenohd or the
    /// bridge), e.g. tcp/127.0.0.1:7447. Without it, connect to --ros-connect as a client.
    #[arg(long, value_name = "ENDPOINT")]
    ros_listen: Option<String>,
    /// Agent settings (TOML): its `[ros2]` table is read; flags override it.
    #[arg(long, value_name = "FILE.toml")]
    settings: Option<PathBuf>,
    /// Seed of the simulated LiDAR noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    ros: RosArgs,
}

#[derive(clap::Args, Debug)]
struct SwarmArgs {
    /// Virtual robots.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..))]
    robots: u32,
    /// Scans per second per robot.
    #[arg(long, default_value_t = 10.0)]
    rate: f64,
    /// Measured seconds (after a 3 s warm-up).
    #[arg(long, default_value_t = 10.0)]
    duration: f64,
    /// The scan every robot replays (a scan file, JSON).
    #[arg(
        long,
        value_name = "FILE.json",
        default_value = "deploy/scans/paper_360.json"
    )]
    scan: PathBuf,
    /// Key prefix of the fleet.
    #[arg(long, default_value = "fleet")]
    prefix: String,
    /// Zenoh sessions the robots are spread over.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..))]
    sessions: u32,
    /// The planner's process id: its CPU use and peak memory are read from /proc.
    #[arg(long)]
    planner_pid: Option<u32>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

/// CPU seconds (user + system) and peak resident memory (KiB) of `pid`, from /proc.
fn proc_usage(pid: u32) -> Option<(f64, u64)> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name, which is in parentheses and may hold spaces.
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let hwm_kib = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())?;
    // USER_HZ is 100 on every Linux this runs on.
    Some((ticks / 100.0, hwm_kib))
}

fn swarm(args: SwarmArgs) -> Result<()> {
    anyhow::ensure!(
        args.rate.is_finite() && args.rate > 0.0,
        "--rate must be a positive number of scans per second, got {}",
        args.rate
    );
    anyhow::ensure!(
        args.duration.is_finite() && args.duration > 0.0,
        "--duration must be a positive number of seconds, got {}",
        args.duration
    );
    let text = std::fs::read_to_string(&args.scan)
        .with_context(|| format!("reading {}", args.scan.display()))?;
    let file: ScanFile =
        serde_json::from_str(&text).with_context(|| format!("{}", args.scan.display()))?;
    let record = file
        .check()
        .map_err(|e| anyhow::anyhow!("{}: `{}`: {}", args.scan.display(), e.field, e.reason))?;
    let settings = robot_agent::swarm::SwarmSettings {
        robots: args.robots as usize,
        rate_hz: args.rate,
        duration_s: args.duration,
        prefix: args.prefix.clone(),
        sessions: args.sessions as usize,
        ..Default::default()
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let before = args.planner_pid.and_then(proc_usage);
    let started = Instant::now();
    let report = runtime.block_on(robot_agent::swarm::run_swarm(
        &args.zenoh,
        &settings,
        record.scan,
        record.world_from_robot,
    ))?;
    let wall_s = started.elapsed().as_secs_f64();
    let after = args.planner_pid.and_then(proc_usage);
    let planner = match (before, after) {
        (Some((cpu0, _)), Some((cpu1, hwm))) => Some((100.0 * (cpu1 - cpu0) / wall_s, hwm)),
        _ => None,
    };
    if args.json {
        let mut v = serde_json::to_value(&report)?;
        if let (Some((cpu, hwm)), Some(o)) = (planner, v.as_object_mut()) {
            o.insert("planner_cpu_percent".into(), cpu.into());
            o.insert("planner_peak_rss_kib".into(), hwm.into());
        }
        println!("{v}");
    } else {
        println!(
            "{} robots at {} Hz for {} s: {} scans ({:.0}/s), {} commands; scan to command p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms; {} deadline misses ({} unanswered)",
            report.robots, report.rate_hz, report.duration_s, report.scans_sent, report.scans_per_s,
            report.commands_received, report.latency_p50_ms, report.latency_p99_ms,
            report.latency_max_ms, report.deadline_misses, report.unanswered
        );
        println!(
            "raw zenoh round trip, {}-byte frame: back to back p50 {:.2} ms, p99 {:.2} ms; one scan period apart p50 {:.2} ms, p99 {:.2} ms",
            report.frame_bytes, report.raw_rtt_p50_ms, report.raw_rtt_p99_ms,
            report.raw_rtt_paced_p50_ms, report.raw_rtt_paced_p99_ms
        );
        if let Some((cpu, hwm)) = planner {
            println!(
                "planner: {cpu:.1}% of one core over the run, peak RSS {:.1} MiB",
                hwm as f64 / 1024.0
            );
        }
    }
    Ok(())
}

/// The robot's hardware interface.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum DriverKind {
    /// The built-in simulator: the robot alone in the world file, in real time.
    Sim,
    /// A robot's own ROS 2 graph over Zenoh (a TurtleBot3 with rmw_zenoh or
    /// zenoh-bridge-ros2dds): its scan and odom in, cmd_vel out.
    Ros2,
}

#[derive(clap::Args, Debug)]
struct RunArgs {
    /// Where scans and odometry come from and commands go.
    #[arg(long, value_enum, default_value = "sim")]
    driver: DriverKind,
    /// The world file (TOML) the sim driver simulates (required with --driver sim; with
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
    /// ros2 driver: where the robot's odometry frame sits in the fleet's world frame, i.e.
    /// the robot's world pose when its odometry read zero, `X,Y,THETA` (m, m, rad)
    /// [default: 0,0,0].
    #[arg(long, value_name = "X,Y,THETA", value_parser = parse_pose, allow_hyphen_values = true)]
    initial_pose: Option<Pose2>,
    /// ros2 driver: the LiDAR's pose on the robot, `X,Y,YAW` (m, m, rad) [default: the
    /// Burger's base_scan, -0.032,0,0].
    #[arg(long, value_name = "X,Y,YAW", value_parser = parse_pose, allow_hyphen_values = true)]
    lidar_mount: Option<Pose2>,
    #[command(flatten)]
    ros: RosArgs,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

/// The settings file at `path`, or the defaults.
fn read_settings(path: Option<&Path>) -> Result<AgentSettings> {
    Ok(match path {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            toml::from_str(&text).with_context(|| format!("{}", p.display()))?
        }
        None => AgentSettings::default(),
    })
}

/// Settings from `path` (or the defaults), then the flags.
fn agent_settings(path: Option<&Path>, args: &RunArgs) -> Result<AgentSettings> {
    let mut settings = read_settings(path)?;
    if let Some(prefix) = &args.prefix {
        settings.prefix = prefix.clone();
    }
    if let Some(hold_ms) = args.hold_ms {
        settings.hold_ms = hold_ms;
    }
    let triple = |p: &Pose2| [p.x_m, p.y_m, p.theta_rad];
    if let Some(p) = &args.initial_pose {
        settings.base.initial_pose = triple(p);
    }
    if let Some(p) = &args.lidar_mount {
        settings.base.lidar_mount = triple(p);
    }
    settings.ros2 = args.ros.apply(settings.ros2);
    settings.validate()?;
    Ok(settings)
}

/// A client session on the robot's own Zenoh router: separate from the fleet's.
async fn robot_router_session(graph: &GraphSettings) -> Result<zenoh::Session> {
    let args = ZenohArgs {
        mode: Some(Mode::Client),
        connect: vec![graph.connect.clone()],
        no_multicast_scouting: true,
        ..Default::default()
    };
    args.open().await.with_context(|| {
        format!(
            "the robot's Zenoh router at {} (--ros-connect): is rmw_zenohd or zenoh-bridge-ros2dds running there?",
            graph.connect
        )
    })
}

fn tb3_sim(args: Tb3SimArgs) -> Result<()> {
    let mut graph = args
        .ros
        .apply(read_settings(args.settings.as_deref())?.ros2);
    if let Some(listen) = &args.ros_listen {
        graph.connect.clone_from(listen);
    }
    graph.validate()?;
    let robot = proto::RobotId::new(args.robot.clone())
        .with_context(|| format!("--robot `{}`", args.robot))?;
    let world = World::from_file(&args.world)?;
    let sim = SimDriver::alone(&world, &robot, args.seed, 0.01)
        .with_context(|| format!("{}: no robot with id `{robot}`", args.world.display()))?;
    let settings = Tb3SimSettings {
        lidar: args.lidar_model,
        ..Default::default()
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let session = match &args.ros_listen {
            Some(listen) => ZenohArgs::loopback(Mode::Router, &[], std::slice::from_ref(listen))
                .open()
                .await
                .with_context(|| format!("listening on {listen} (--ros-listen)"))?,
            None => robot_router_session(&graph).await?,
        };
        let stats = Arc::new(Mutex::new(Tb3SimStats::default()));
        let report = run_tb3_sim(
            &session,
            &graph,
            sim,
            &settings,
            Arc::new(MonotonicClock::starting_now()),
            stats,
            robot_agent::transport::shutdown_signal(),
        )
        .await?;
        println!(
            "{robot} (simulated TurtleBot3): {} scans, {} odometry, {} cmd_vel received ({} dropped); {}; closest approach {:.3} m over {:.2} m driven",
            report.scans_published,
            report.odom_published,
            report.cmd_vel_received,
            report.cmd_vel_undecodable,
            if report.collided { "CONTACT" } else { "no contact" },
            report.min_clearance_m,
            report.path_length_m
        );
        let (p50, p99, max) = report.scan_to_cmd_vel_p50_p99_max_ns();
        println!(
            "{robot} (simulated TurtleBot3): scan published to the next cmd_vel received, {} scans: p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
            report.scan_to_cmd_vel_ns.len(),
            p50 as f64 * 1e-6,
            p99 as f64 * 1e-6,
            max as f64 * 1e-6
        );
        let _ = session.close().await;
        Ok(())
    })
}

fn run(args: RunArgs) -> Result<()> {
    let settings = agent_settings(args.settings.as_deref(), &args)?;
    let robot = proto::RobotId::new(args.robot.clone())
        .with_context(|| format!("--robot `{}`", args.robot))?;
    let world = match &args.world {
        Some(path) => Some(World::from_file(path)?),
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
        let ros_stats = Arc::new(Mutex::new(Ros2Stats::default()));
        let mut ros_session = None;
        let mut driver: Box<dyn Driver> = match args.driver {
            DriverKind::Sim => {
                let (Some(w), Some(path)) = (&world, &args.world) else {
                    anyhow::bail!("--driver sim needs --world FILE.toml");
                };
                Box::new(
                    SimDriver::alone(w, &robot, args.seed, 0.01).with_context(|| {
                        format!("{}: no robot with id `{robot}`", path.display())
                    })?,
                )
            }
            DriverKind::Ros2 => {
                let session = robot_router_session(&settings.ros2).await?;
                let driver =
                    Ros2Driver::open(&session, &settings.ros2, &settings.base, ros_stats.clone())
                        .await?;
                ros_session = Some(session);
                Box::new(driver)
            }
        };
        let session = args.zenoh.open().await?;
        let stats = Arc::new(Mutex::new(AgentStats::default()));
        let clock = MonotonicClock::starting_now();
        let report = agent::run_agent(
            &session,
            robot.clone(),
            driver.as_mut(),
            &settings,
            &clock,
            goal,
            stats,
            robot_agent::transport::shutdown_signal(),
        )
        .await?;
        println!(
            "{robot}: {} scans published, {} commands applied, {} rejected (late {}, stale {}, duplicate {}, undecodable {}), {} watchdog stops",
            report.scans_published,
            report.gate.applied,
            report.gate.rejected(),
            report.gate.late,
            report.gate.stale,
            report.gate.duplicate,
            report.gate.undecodable,
            report.gate.watchdog_stops
        );
        let (p50, p99, max) = report.latency_p50_p99_max_ns();
        println!(
            "{robot}: scan published to command received, {} commands: p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
            report.latencies_ns.len(),
            p50 as f64 * 1e-6,
            p99 as f64 * 1e-6,
            max as f64 * 1e-6
        );
        if let Some(ros) = ros_session {
            let r = robot_agent::agent::lock(&ros_stats).clone();
            println!(
                "{robot}: ROS 2: {} scans in ({} undecodable, {} refused, {} held back without fresh odometry), {} odometry in ({} undecodable, {} refused), {} cmd_vel out ({} failed){}",
                r.scans_received, r.scans_undecodable, r.scans_refused, r.scans_without_odometry,
                r.odom_received, r.odom_undecodable, r.odom_refused,
                r.cmd_vel_published, r.cmd_vel_failed,
                r.last_problem.map(|p| format!("; last problem: {p}")).unwrap_or_default()
            );
            drop(driver);
            let _ = ros.close().await;
        }
        if let Err(e) = session.close().await {
            tracing::warn!(error = %e, "closing the zenoh session");
        }
        Ok(())
    })
}

fn main() -> Result<()> {
    robot_agent::init_tracing();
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
        Command::Run(args) => run(args),
        Command::Swarm(args) => swarm(args),
        Command::Tb3Sim(args) => tb3_sim(args),
    }
}
