//! `robot-agent`: a thin command line over the `robot_agent` library.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use fleet_glue::flags::{parse_pose, parse_xy};
use fleet_glue::{Mode, ZenohArgs};
use fleet_sim::world::World;
use proto::clock::MonotonicClock;
use proto::scan_file::ScanFile;
use proto::{burger, Pose2};
use robot_agent::agent::{self, AgentStats, Driver, SimDriver};
use robot_agent::ros2::driver::{Ros2Driver, Ros2Stats};
use robot_agent::ros2::graph::Distro;
use robot_agent::ros2::link::{GraphSettings, Transport};
use robot_agent::ros2::tb3_sim::{run_tb3_sim, LidarModel, Tb3SimSettings, Tb3SimStats};
use robot_agent::settings::AgentFile;
use robot_agent::tb3::driver::{Tb3Driver, Tb3Stats};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

#[derive(Parser, Debug)]
#[command(
    name = "robot-agent",
    version,
    about = "The agent on each robot: publishes scans and odometry, applies fresh velocity commands, stops by itself when they go stale. Quiet by default: -v for more."
)]
struct Cli {
    /// More log lines: -v this project's info, -vv its debug, -vvv everything (RUST_LOG, when
    /// set, decides instead).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Capture one LiDAR scan from the simulated driver and write it as a scan file (JSON),
    /// the format `planner-server inspect --scan` reads.
    Scan {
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
    },
    /// Run the agent: publish scans and odometry, apply fresh commands, stop the robot
    /// when they stop coming. Runs until Ctrl-C or SIGTERM.
    Run(Box<RunArgs>),
    /// A simulated TurtleBot3 speaking ROS 2 over Zenoh as a real one does: one robot of a
    /// world file behind turtlebot3_node's `scan`, `odom` and `cmd_vel`, for trying
    /// `run --driver ros2` without hardware. Runs until Ctrl-C or SIGTERM.
    Tb3Sim(Tb3SimArgs),
    /// A TurtleBot3 on two pseudo-terminals, for trying `run --driver tb3` without hardware:
    /// one robot of a world file behind an emulated OpenCR board (its control table, clamps,
    /// heartbeat watchdog, wheel ticks from the simulator's physics) and an emulated LiDAR
    /// (packets from the simulator's ray cast). Prints the two device paths to give the
    /// agent; runs until Ctrl-C or SIGTERM.
    Tb3Emulate(Tb3EmulateArgs),
}

#[derive(clap::Args, Debug)]
struct Tb3EmulateArgs {
    /// The world file (TOML), or a built-in world's name (`paper`, `room`, `structured/<name>`).
    #[arg(long, value_name = "FILE.toml")]
    world: PathBuf,
    /// The robot of the world file to emulate; it starts at its start pose, its odometry at
    /// zero.
    #[arg(long)]
    robot: String,
    /// The LiDAR to emulate: `lds-01`, `lds-02` or `lds-03` (`lds01` etc. also)
    /// [default: the world's `[lidar] model`, itself lds-01 by default].
    #[arg(long, value_name = "MODEL")]
    lidar_model: Option<LidarModel>,
    /// Also make DIR/opencr and DIR/lidar, symbolic links to the two devices (stable names,
    /// as udev rules give real ones).
    #[arg(long, value_name = "DIR")]
    link_dir: Option<PathBuf>,
    /// How long the emulated gyro calibration takes, ms (the firmware's is up to 5000).
    #[arg(long, default_value_t = 5000)]
    calibration_ms: u64,
    /// Seed of the simulated LiDAR noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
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
    /// The world file (TOML), or a built-in world's name (`paper`, `room`, `structured/<name>`).
    #[arg(long, value_name = "FILE.toml")]
    world: PathBuf,
    /// The robot of the world file to simulate; it starts at its start pose, its odometry at
    /// zero.
    #[arg(long)]
    robot: String,
    /// Whose driver's scans to publish: `lds-01` (0.0 for no echo, the world's range
    /// window), `lds-02` (a varying beam count, NaN for no echo, range_min 0.0 and range_max
    /// 100.0 as ld08_driver writes them) or `lds-03` (NaN for no echo, 0.10 and 100.0 as
    /// coin_d4_driver writes them) [default: the world's `[lidar] model`, itself lds-01 by
    /// default].
    #[arg(long, value_name = "MODEL")]
    lidar_model: Option<LidarModel>,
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

/// The robot's hardware interface.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum DriverKind {
    /// The built-in simulator: the robot alone in the world file, in real time.
    Sim,
    /// A robot's own ROS 2 graph over Zenoh (a TurtleBot3 with rmw_zenoh or
    /// zenoh-bridge-ros2dds): its scan and odom in, cmd_vel out (--lidar-model names its
    /// LiDAR, so that scans carry the model's rated range window).
    Ros2,
    /// A bare TurtleBot3, no ROS: the OpenCR board and the LiDAR on their serial ports
    /// (--opencr, --lidar, --lidar-model; the `[tb3]` table of --settings).
    Tb3,
}

/// Where a bare TurtleBot3's devices are; each flag overrides the `[tb3]` table of --settings.
#[derive(clap::Args, Debug, Default)]
struct Tb3Args {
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
    #[arg(long, value_name = "MODEL")]
    lidar_model: Option<LidarModel>,
}

#[derive(clap::Args, Debug)]
struct RunArgs {
    /// Where scans and odometry come from and commands go.
    #[arg(long, value_enum, default_value = "sim")]
    driver: DriverKind,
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

/// Settings from `path` (or the defaults), then the flags.
fn agent_settings(path: Option<&Path>, args: &RunArgs) -> Result<AgentFile> {
    let mut settings: AgentFile = fleet_glue::settings_file(path)?;
    if let Some(prefix) = &args.prefix {
        settings.agent.prefix = prefix.clone();
    }
    if let Some(hold_ms) = args.hold_ms {
        settings.agent.hold_ms = hold_ms;
    }
    let triple = |p: &Pose2| [p.x_m, p.y_m, p.theta_rad];
    if let Some(p) = &args.initial_pose {
        settings.base.initial_pose = triple(p);
    }
    if let Some(p) = &args.lidar_mount {
        settings.base.lidar_mount = triple(p);
    }
    settings.ros2 = args.ros.apply(settings.ros2);
    if let Some(p) = &args.tb3.opencr {
        settings.tb3.opencr.clone_from(p);
    }
    if let Some(p) = &args.tb3.lidar {
        settings.tb3.lidar.clone_from(p);
    }
    if let Some(m) = args.tb3.lidar_model {
        settings.tb3.lidar_model = m;
        settings.ros2.lidar_model = Some(m);
    }
    settings.validate()?;
    Ok(settings)
}

/// A client session on the robot's own Zenoh router: separate from the fleet's.
async fn robot_router_session(graph: &GraphSettings) -> Result<zenoh::Session> {
    ZenohArgs::loopback(Mode::Client, std::slice::from_ref(&graph.connect), &[])
        .open().await.with_context(|| {
        format!(
            "the robot's Zenoh router at {} (--ros-connect): is rmw_zenohd or zenoh-bridge-ros2dds running there?",
            graph.connect
        )
    })
}

fn tb3_sim(args: Tb3SimArgs) -> Result<()> {
    let settings: AgentFile = fleet_glue::settings_file(args.settings.as_deref())?;
    let mut graph = args.ros.apply(settings.ros2);
    if let Some(listen) = &args.ros_listen {
        graph.connect.clone_from(listen);
    }
    graph.validate()?;
    let robot = proto::RobotId::new(args.robot.clone())
        .with_context(|| format!("--robot `{}`", args.robot))?;
    let world = World::open(&args.world)?;
    let sim = SimDriver::alone(&world, &robot, args.seed, 0.01)
        .with_context(|| format!("{}: no robot with id `{robot}`", args.world.display()))?;
    let settings = Tb3SimSettings {
        lidar: args.lidar_model.unwrap_or(world.lidar.model),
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
            fleet_glue::shutdown_signal(),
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

#[cfg(not(feature = "emulator"))]
fn tb3_emulate(_: Tb3EmulateArgs) -> Result<()> {
    anyhow::bail!(
        "this robot-agent was built without the TurtleBot3 emulator (the Pi's build leaves it out): build it with `cargo build --release -p robot-agent` (the default features)"
    )
}

#[cfg(feature = "emulator")]
fn tb3_emulate(args: Tb3EmulateArgs) -> Result<()> {
    let world = World::open(&args.world)?;
    let index = world.robot_index(&args.robot).with_context(|| {
        format!(
            "{}: no robot with id `{}`",
            args.world.display(),
            args.robot
        )
    })?;
    let start = world.robots[index].start;
    let lidar_model = args.lidar_model.unwrap_or(world.lidar.model);
    let settings = tb3_emulator::EmulatorSettings {
        lidar: lidar_model,
        seed: args.seed,
        calibration_ms: args.calibration_ms,
        ..Default::default()
    };
    let emulator = tb3_emulator::Tb3Emulator::start(world, index, settings)?;
    let (opencr, lidar) = (
        emulator.opencr_path().to_owned(),
        emulator.lidar_path().to_owned(),
    );
    let mut links = Vec::new();
    if let Some(dir) = &args.link_dir {
        std::fs::create_dir_all(dir).with_context(|| format!("--link-dir {}", dir.display()))?;
        for (name, target) in [("opencr", &opencr), ("lidar", &lidar)] {
            let link = dir.join(name);
            // A link left by an earlier run points at a terminal that is gone.
            let _ = std::fs::remove_file(&link);
            std::os::unix::fs::symlink(target, &link)
                .with_context(|| format!("linking {} to {}", link.display(), target.display()))?;
            links.push(link);
        }
    }
    let (opencr_shown, lidar_shown) = match links.as_slice() {
        [o, l] => (o.clone(), l.clone()),
        _ => (opencr.clone(), lidar.clone()),
    };
    println!(
        "{} (emulated TurtleBot3, {}): OpenCR on {}, LiDAR on {}",
        args.robot,
        lidar_model,
        opencr.display(),
        lidar.display()
    );
    println!(
        "drive it with: robot-agent run --driver tb3 --robot {} --opencr {} --lidar {} --lidar-model {} --world {} --initial-pose={},{},{}",
        args.robot,
        opencr_shown.display(),
        lidar_shown.display(),
        lidar_model,
        args.world.display(),
        start.x_m,
        start.y_m,
        start.theta_rad
    );
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(fleet_glue::shutdown_signal());
    let s = emulator.stop();
    for link in links {
        let _ = std::fs::remove_file(link);
    }
    println!(
        "{} (emulated TurtleBot3): {}; closest approach {:.3} m over {:.2} m driven in {:.1} s; {} instructions answered ({} refused, {} bad bytes from the host), {} cmd_vel writes, {} heartbeat changes, {} watchdog stops, {} LiDAR revolutions sent",
        args.robot,
        if s.collided { "CONTACT" } else { "no contact" },
        s.min_clearance_m,
        s.path_length_m,
        s.time_s,
        s.instructions_answered,
        s.instructions_refused,
        s.bad_bytes_from_host,
        s.cmd_vel_writes,
        s.heartbeat_changes,
        s.watchdog_stops,
        s.lidar_revolutions_sent
    );
    Ok(())
}

fn run(args: RunArgs) -> Result<()> {
    let settings = agent_settings(args.settings.as_deref(), &args)?;
    let robot = proto::RobotId::new(args.robot.clone())
        .with_context(|| format!("--robot `{}`", args.robot))?;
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
        let ros_stats = Arc::new(Mutex::new(Ros2Stats::default()));
        let tb3_stats = Arc::new(Mutex::new(Tb3Stats::default()));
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
            DriverKind::Tb3 => {
                let (tb3, base, stats) =
                    (settings.tb3.clone(), settings.base.clone(), tb3_stats.clone());
                // Opening blocks: the board's check and the gyro calibration (5 s by default).
                let driver = tokio::task::spawn_blocking(move || Tb3Driver::open(&tb3, &base, stats))
                    .await
                    .context("opening the TurtleBot3")??;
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
            &settings.agent,
            &clock,
            goal,
            stats,
            fleet_glue::shutdown_signal(),
        )
        .await?;
        let summary = report.summary(&robot);
        let ros = ros_session.is_some().then(|| fleet_glue::lock_unpoisoned(&ros_stats).clone());
        // The tb3 driver's threads say goodbye to the hardware (zero, torque off, LiDAR
        // stop) when it is dropped: before the summary, so that it counts them.
        drop(driver);
        let tb3 = (args.driver == DriverKind::Tb3).then(|| fleet_glue::lock_unpoisoned(&tb3_stats).clone());
        if args.json {
            let mut v = serde_json::to_value(&summary)?;
            if let (Some(r), Some(o)) = (&ros, v.as_object_mut()) {
                o.insert("ros2".into(), serde_json::to_value(r)?);
            }
            if let (Some(t), Some(o)) = (&tb3, v.as_object_mut()) {
                o.insert("tb3".into(), serde_json::to_value(t)?);
            }
            println!("{v}");
        } else {
            let g = &summary.gate;
            println!(
                "{robot}: {} scans published, {} commands applied, {} rejected (late {}, stale {}, duplicate {}, undecodable {}), {} watchdog stops",
                summary.scans_published, g.applied, summary.rejected, g.late, g.stale,
                g.duplicate, g.undecodable, g.watchdog_stops
            );
            println!(
                "{robot}: scan published to command received, {} commands: p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
                summary.latency_samples, summary.latency_p50_ms, summary.latency_p99_ms,
                summary.latency_max_ms
            );
            if let Some(r) = &ros {
                println!(
                    "{robot}: ROS 2: {} scans in ({} undecodable, {} refused, {} held back without fresh odometry), {} odometry in ({} undecodable, {} refused), {} cmd_vel out ({} failed){}",
                    r.scans_received, r.scans_undecodable, r.scans_refused, r.scans_without_odometry,
                    r.odom_received, r.odom_undecodable, r.odom_refused,
                    r.cmd_vel_published, r.cmd_vel_failed,
                    r.last_problem.as_ref().map(|p| format!("; last problem: {p}")).unwrap_or_default()
                );
            }
            if let Some(t) = &tb3 {
                let o = &t.opencr;
                let l = &t.lidar;
                println!(
                    "{robot}: TurtleBot3: battery {:.2} V, {} sensor reads, {} heartbeats, {} cmd_vel writes; OpenCR link {} answered, {} retries, {} timeouts, {} device errors, {} bytes skipped; LiDAR {} revolutions ({} partial), {} packets, {} bad, {} bytes skipped; {} scans held back without fresh odometry{}",
                    t.battery_v, t.sensor_reads, t.heartbeats, t.cmd_vel_writes,
                    o.answered, o.retries, o.timeouts, o.device_errors, o.bytes_skipped,
                    l.revolutions, l.partial_revolutions, l.packets, l.bad_packets, l.bytes_skipped,
                    t.scans_without_odometry,
                    t.last_problem.as_ref().map(|p| format!("; last problem: {p}")).unwrap_or_default()
                );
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

fn main() -> Result<()> {
    let cli = Cli::parse();
    fleet_glue::init_tracing(cli.verbose);
    match cli.command {
        Command::Scan {
            world,
            robot,
            pose,
            seed,
            out,
        } => {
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
        Command::Run(args) => run(*args),
        Command::Tb3Sim(args) => tb3_sim(args),
        Command::Tb3Emulate(args) => tb3_emulate(args),
    }
}
