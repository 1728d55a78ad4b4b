//! `planner-server`: a thin command line over the `planner_server` library.

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use fleet_glue::choice::choice;
use fleet_glue::flags::{parse_pose, parse_xy};
use fleet_glue::{shutdown_signal, Link, ZenohArgs};
use fleet_sim::world::World;
use planner_core::perception::{
    DbscanSettings, ModelKind, ModelSettings, PerceptionSettings, PieceSettings,
};
use planner_core::safety::{Controller, QpSolver, SafetySettings};
use planner_server::inspect::{inspect, InspectInput, InspectReport};
use planner_server::report;
use planner_server::runs::{self, RunTransport};
use planner_server::server::{self, ServerSettings};
use planner_server::sim::SimConfig;
use proto::clock::MonotonicClock;
use proto::keys::Keys;
use proto::msg::Goal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// How a simulated run reaches its planner.
#[derive(Args, Debug, Clone)]
struct TransportArgs {
    /// Plan in this process without Zenoh (the pure loop; same files as lockstep).
    #[arg(long, conflicts_with_all = ["realtime", "router"])]
    in_process: bool,
    /// Wall clock with live deadlines, holds and watchdogs, instead of lockstep.
    #[arg(long)]
    realtime: bool,
    /// Connect the planner and every robot as clients of this Zenoh router, e.g.
    /// tcp/127.0.0.1:7447. Without it the planner listens on a free loopback port and the
    /// robots connect to it as peers.
    #[arg(long, value_name = "ENDPOINT")]
    router: Option<String>,
}

impl TransportArgs {
    fn transport(&self) -> RunTransport {
        if self.in_process {
            RunTransport::InProcess
        } else {
            RunTransport::OverZenoh {
                realtime: self.realtime,
                router: self.router.clone(),
            }
        }
    }
}

/// One line per file a run wrote.
fn print_written(written: &runs::Written) {
    for path in &written.0 {
        println!("wrote {}", path.display());
    }
}

/// What `--settings` says about a simulated run, and which flags win over it: the text after
/// `sim --help`, `eval --help` and `demo --help`.
const SIM_SETTINGS_HELP: &str = "\
Settings: --settings FILE.toml reads the planner settings file `serve --settings` reads \
(deploy/planner.toml documents every key): its [perception] and [safety] tables and its \
`footprint`, so that the run plans as the deployed planner would. Its other keys (prefix, \
deadlines, threads) are serve's: they are checked, not used. Without the file, the defaults. \
Flags win over the file: --model and --controller, when given, replace its model and \
controller, and `--controller paper` also plans on the paper's perception (one model per \
cluster); eval compares its --models under its --controllers, demo the paper's models under \
the paper's controller and then the file's own model and controller.

Footprint: the planner keeps clear the disc of the world's robot (the world file's \
footprint: \"burger\", \"waffle\" and \"waffle-pi\" their outlines' smallest disc, \
\"disc\" a disc of robot_radius about the wheel axis), unless the settings file names a \
footprint (`footprint = ...`, or [safety] footprint_offset_m / footprint_radius_m), which \
then wins: a planner set up for one robot, simulated driving another. summary.json's \
`footprint` gives the disc that planned and where it came from.";

/// The planner settings file at `path` (the one `serve` reads), checked as `serve` checks
/// it; the defaults without one.
fn load_settings(path: Option<&Path>) -> Result<ServerSettings> {
    let settings: ServerSettings = fleet_glue::settings_file(path)?;
    settings.validate().with_context(|| {
        format!(
            "settings file {}",
            path.map_or("(none)".into(), |p| p.display().to_string())
        )
    })?;
    Ok(settings)
}

fn run_sim(args: SimArgs) -> Result<()> {
    positive_s("--max-time", args.max_time)?;
    let world = World::open(&args.world)?;
    let settings = load_settings(args.settings.as_deref())?;
    let config = SimConfig {
        seed: args.seed,
        max_time_s: args.max_time,
        ..runs::run_config(&settings, args.model, args.controller)
    };
    let mut written = runs::Written::default();
    let results = runs::simulate_into(
        &world,
        &config,
        &args.out,
        &args.transport.transport(),
        &mut written,
    )?;
    println!("{}", report::summary_json(&world, &config, &results));
    print_written(&written);
    Ok(())
}

fn run_demo(args: DemoArgs) -> Result<()> {
    let world = World::open(&args.world)?;
    let settings = load_settings(args.settings.as_deref())?;
    let base = runs::run_config(&settings, None, None);
    let demo = runs::demo(
        &world,
        &base,
        args.seed,
        &args.out,
        &args.transport.transport(),
    )?;
    print!("{}", demo.markdown);
    print_written(&demo.written);
    Ok(())
}

#[derive(Parser, Debug)]
#[command(
    name = "planner-server",
    version,
    about = "Off-board safety planner for TurtleBot fleets: DBSCAN clustering, enclosing ellipses, CBF-CLF QP. Quiet by default: -v for more."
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
    /// Cluster one scan or point set and print the clusters and obstacle models as JSON.
    ///
    /// The tool for tuning --eps and --min-points: run it on a recorded scan, look at the
    /// labels and models, adjust.
    Inspect(InspectArgs),
    /// Run a world in closed loop (scan -> perception -> QP -> command -> physics) and write
    /// DIR/<robot>.csv and DIR/summary.json. The planner and every robot have their own
    /// Zenoh session on loopback; lockstep (deterministic per seed) unless --realtime.
    #[command(after_help = SIM_SETTINGS_HELP)]
    Sim(SimArgs),
    /// The paper's experiment: the paper world with the circle baseline, the paper's ellipse
    /// and ours, over Zenoh in lockstep; prints Tables 2-4 and writes the figures.
    #[command(after_help = SIM_SETTINGS_HELP)]
    Demo(DemoArgs),
    /// Serve a fleet: plan for every robot whose liveliness token is up, until Ctrl-C or
    /// SIGTERM.
    Serve(ServeArgs),
    /// Send robot ROBOT to X,Y (world frame, m) through a running planner.
    Goal(GoalArgs),
    /// Print the per-robot figures of every running planner.
    Status(StatusArgs),
    /// Time the plan step (perception and safety filter) on a scan, a points file or a
    /// built-in scene, repeated; prints median and p99.
    Bench(BenchArgs),
    /// Run every model over the same seeded random worlds (in process, lockstep) and print
    /// success, contacts, path length, time, clearance, infeasible and fallback rates.
    #[command(after_help = SIM_SETTINGS_HELP)]
    Eval(EvalArgs),
    /// Generate a fleet's credentials: a router config with access control (deny by
    /// default), a user and password per robot, planner and operator, and with --tls
    /// certificates for mutual TLS (on quic/ links unless told tls/). Every file is written
    /// mode 0600.
    FleetCredentials(CredentialsArgs),
}

#[derive(Args, Debug)]
struct CredentialsArgs {
    /// The robots' ids, comma-separated: each gets a user, a password and, with --tls, a
    /// certificate, and may use only its own keys.
    #[arg(long, value_delimiter = ',', required_unless_present = "rotate")]
    robots: Vec<String>,
    /// Output folder (made, mode 0700, if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// The router's listen endpoint [default: port 7447 on every interface, on the link of the
    /// first --connect, or else tcp/ (quic/ with --tls)]. With --tls, quic/ (TLS 1.3 over UDP)
    /// or tls/ (over TCP; zenoh 1.10's tls/ link can drop or crash under traffic both ways,
    /// eclipse-zenoh/zenoh#2557).
    #[arg(long, value_name = "ENDPOINT")]
    listen: Option<String>,
    /// The endpoint clients dial, e.g. quic/192.168.1.10:7447 (repeatable) [default: --listen,
    /// unless the router listens on every interface].
    #[arg(long, value_name = "ENDPOINT")]
    connect: Vec<String>,
    /// Encrypt every link with TLS (over QUIC unless the endpoints say tls/), and have the
    /// router and every client prove who they are with a certificate of the fleet's own CA
    /// (mutual TLS).
    #[arg(long)]
    tls: bool,
    /// Key prefix of the fleet.
    #[arg(long, default_value = "fleet")]
    prefix: String,
    /// Where router-users.txt will be on the router's host [default: DIR, made absolute].
    #[arg(long, value_name = "DIR")]
    router_dir: Option<PathBuf>,
    /// Days the certificates are valid.
    #[arg(long, default_value_t = 825)]
    valid_days: u32,
    /// Overwrite the files of an earlier run (every machine then needs its new file).
    #[arg(long)]
    force: bool,
    /// Give ROBOT of the fleet in DIR a new password (and certificate): rewrites only
    /// router-users.txt and robot-ROBOT.json5, keeping that file's endpoints and TLS;
    /// restart the router to load the new dictionary.
    #[arg(long, value_name = "ROBOT")]
    rotate: Option<String>,
}

/// The suites `eval` runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Suite {
    /// Seeded random worlds: boxes and circles around a start-goal line.
    Random,
    /// The hand-made structured worlds (built in; fleet-sim's `worlds/structured/`): rooms, corridors, doorways, wall
    /// ends, L and U furniture, poles, chairs, robot swaps and corridor passes.
    Structured,
}

#[derive(Args, Debug)]
struct EvalArgs {
    /// Which worlds: `random` (seeded, `--scenes` of them) or `structured` (every world file
    /// of `--worlds`).
    #[arg(long, value_enum, default_value_t = Suite::Random)]
    suite: Suite,
    /// Number of random worlds.
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u32).range(1..))]
    scenes: u32,
    /// The structured suite's folder of world files [default: the built-in structured worlds].
    #[arg(long, value_name = "DIR")]
    worlds: Option<PathBuf>,
    /// Seed of the world series and of the LiDAR noise (the same seed, the same runs).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Models to compare, comma-separated.
    #[arg(
        long,
        value_parser = choice::<ModelKind>(),
        value_delimiter = ',',
        default_value = "ellipse-mvee,circle-centroid,circle-min,ellipse-paper,ellipse-cover"
    )]
    models: Vec<ModelKind>,
    /// Controllers to compare, comma-separated: `clearance` (the default) and `paper`.
    #[arg(
        long,
        value_parser = choice::<Controller>(),
        value_delimiter = ',',
        default_value = "clearance,paper"
    )]
    controllers: Vec<Controller>,
    /// Output directory for eval.md and eval.json (created if missing).
    #[arg(long, value_name = "DIR", default_value = "eval-out")]
    out: PathBuf,
    /// Give up on a robot after this many simulated seconds [default: 40 for random worlds,
    /// 90 for structured ones].
    #[arg(long)]
    max_time: Option<f64>,
    /// Planner settings (TOML, the file `serve` reads): every configuration compared plans
    /// with its [perception], [safety] and footprint, under each of --models and
    /// --controllers; see below.
    #[arg(long, value_name = "FILE.toml")]
    settings: Option<PathBuf>,
}

fn worlds_shown(dir: Option<&Path>) -> String {
    dir.map_or("the built-in structured worlds".into(), |d| {
        d.display().to_string()
    })
}

fn run_eval(args: EvalArgs) -> Result<()> {
    use planner_server::eval::{self, EvalConfig};
    let (suite, worlds, default_max_time) = match args.suite {
        Suite::Random => (
            "random",
            eval::random_suite(
                args.scenes as usize,
                args.seed,
                &eval::WorldParams::default(),
            ),
            40.0,
        ),
        Suite::Structured => (
            "structured",
            eval::suite_worlds(args.worlds.as_deref()).with_context(|| {
                format!(
                    "reading the structured suite from {}",
                    worlds_shown(args.worlds.as_deref())
                )
            })?,
            90.0,
        ),
    };
    anyhow::ensure!(
        !worlds.is_empty(),
        "no world files (*.toml) in {}",
        worlds_shown(args.worlds.as_deref())
    );
    let max_time = args.max_time.unwrap_or(default_max_time);
    positive_s("--max-time", max_time)?;
    let settings = load_settings(args.settings.as_deref())?;
    let planner = runs::run_config(&settings, None, None);
    let base = SimConfig {
        max_time_s: max_time,
        seed: args.seed,
        ..planner
    };
    let configs: Vec<EvalConfig> = args
        .controllers
        .iter()
        .flat_map(|&c| {
            args.models
                .iter()
                .map(move |&m| EvalConfig::on(planner.perception, planner.safety, m, c))
        })
        .collect();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let total = worlds.len();
    let started = Instant::now();
    let mut progress = |done: usize| {
        if done % 10 == 0 || done == total {
            tracing::info!(
                done,
                of = total,
                elapsed_s = started.elapsed().as_secs(),
                "worlds run"
            );
        }
    };
    let report = eval::evaluate(
        suite,
        &worlds,
        &configs,
        &base,
        &MonotonicClock::starting_now(),
        &mut progress,
    )?;
    let table = eval::eval_table(&report);
    write(&args.out.join("eval.md"), &table)?;
    write(
        &args.out.join("eval.json"),
        &serde_json::to_string_pretty(&report)?,
    )?;
    println!("{table}");
    println!(
        "{} runs in {:.0} s; wrote {}",
        report.models.iter().map(|m| m.worlds).sum::<usize>(),
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(())
}

#[derive(Args, Debug)]
struct BenchArgs {
    /// A scan file (JSON, as `inspect --scan` takes).
    #[arg(long, value_name = "FILE.json", conflicts_with_all = ["points", "scene"])]
    scan: Option<PathBuf>,
    /// A points file (CSV with an `x,y` header, world frame, m).
    #[arg(long, value_name = "FILE.csv", conflicts_with = "scene")]
    points: Option<PathBuf>,
    /// A built-in scene: `paper` (360 beams, three rectangles) or `room` (2048 beams, ten
    /// obstacles and four walls). The default when no file is given.
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(planner_server::bench::SCENES))]
    scene: Option<String>,
    /// Robot pose `X,Y,THETA` (m, m, rad) [default: the file's, the scene's, or the origin].
    #[arg(long, value_name = "X,Y,THETA", value_parser = parse_pose, allow_hyphen_values = true)]
    pose: Option<proto::Pose2>,
    /// Goal `X,Y` (m) [default: the scene's, or (2, 0)].
    #[arg(long, value_name = "X,Y", value_parser = parse_xy, allow_hyphen_values = true)]
    goal: Option<[f64; 2]>,
    /// Obstacle model [default: the settings file's, else ellipse-mvee].
    #[arg(long, value_parser = choice::<ModelKind>())]
    model: Option<ModelKind>,
    /// How the QP is solved [default: the settings file's, else exact].
    #[arg(long, value_parser = choice::<QpSolver>())]
    qp_solver: Option<QpSolver>,
    /// Which controller: `clearance` or `paper` (with the paper's perception: one model per
    /// cluster) [default: the settings file's, else clearance].
    #[arg(long, value_parser = choice::<Controller>())]
    controller: Option<Controller>,
    /// Planner settings (TOML, the file `serve` reads; see deploy/planner.toml): the plan step
    /// runs with its [perception] and [safety] tables and its footprint (the Burger when it
    /// names none); --model, --controller and --qp-solver, when given, win over it.
    #[arg(long, value_name = "FILE.toml")]
    settings: Option<PathBuf>,
    /// Timed plan steps (after a tenth as many untimed ones).
    #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u32).range(1..))]
    iters: u32,
    /// Print `{"median_ns", "p99_ns", "iters", "points", "clusters", "model", ...}`.
    #[arg(long)]
    json: bool,
}

/// The worlds of the built-in bench scenes ([`planner_server::bench::SCENES`]), carried in
/// the binary so that `bench --scene` works from any directory.
fn scene_world(name: &str) -> Option<&'static str> {
    planner_server::bench::SCENES
        .contains(&name)
        .then(|| fleet_sim::builtin::world(name))
        .flatten()
}

fn run_bench(args: BenchArgs) -> Result<()> {
    let (input, scene_goal) = match (&args.scan, &args.points, &args.scene) {
        (Some(path), _, _) | (None, Some(path), _) => {
            let text = fleet_sim::builtin::read_scan(path)
                .with_context(|| format!("reading {}", path.display()))?;
            let input = planner_server::bench::read_input(path, &text, args.points.is_some())?;
            (input, [2.0, 0.0])
        }
        (None, None, scene) => {
            let name = scene.as_deref().unwrap_or("paper");
            scene_world(name)
                .and_then(|text| planner_server::bench::scene(name, text))
                .with_context(|| format!("unknown scene `{name}`"))?
        }
    };
    let input = match args.pose {
        Some(pose) => input.at(pose),
        None => input,
    };
    let settings = load_settings(args.settings.as_deref())?;
    let config = runs::run_config(&settings, args.model, args.controller);
    let perception = config.perception;
    let safety = SafetySettings {
        qp_solver: args.qp_solver.unwrap_or(config.safety.qp_solver),
        ..config.safety
    };
    let report = planner_server::bench::bench_plan(
        &input,
        args.goal.unwrap_or(scene_goal),
        perception,
        safety,
        args.iters as usize,
        &MonotonicClock::starting_now(),
    )?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "plan step ({} / {}, {} QP): median {:.1} us, p99 {:.1} us over {} iterations; safety filter median {:.1} us; {} points, {} clusters, {} models (pieces counted), last status {}; memory {} cells, {:.1} KiB",
            report.model,
            report.controller,
            match safety.qp_solver {
                QpSolver::Exact => "exact",
                QpSolver::Clarabel => "Clarabel",
            },
            report.median_ns as f64 * 1e-3,
            report.p99_ns as f64 * 1e-3,
            report.iters,
            report.qp_median_ns as f64 * 1e-3,
            report.points,
            report.clusters,
            report.models,
            report.status,
            report.memory_cells,
            report.memory_bytes as f64 / 1024.0
        );
    }
    Ok(())
}

#[derive(Args, Debug)]
struct ServeArgs {
    /// Planner settings (TOML, see deploy/planner.toml); flags override them.
    #[arg(long, value_name = "FILE.toml")]
    settings: Option<PathBuf>,
    /// Key prefix of the fleet [default: fleet].
    #[arg(long)]
    prefix: Option<String>,
    /// This planner's id, the segment of its status key [default: main].
    #[arg(long)]
    id: Option<String>,
    /// Obstacle model [default: ellipse-mvee].
    #[arg(long, value_parser = choice::<ModelKind>())]
    model: Option<ModelKind>,
    /// Command deadline after the scan's stamp, ms [default: 150].
    #[arg(long)]
    deadline_ms: Option<u64>,
    /// Serve with a model that does not hold every point of its cluster (`ellipse-paper`):
    /// the ends of a wall stick out of it, so its barrier does not keep robots off them.
    #[arg(long)]
    allow_uncovering_model: bool,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

#[derive(Args, Debug)]
struct GoalArgs {
    /// The robot's id.
    robot: String,
    /// Goal x, world frame, m.
    #[arg(allow_hyphen_values = true)]
    x: f64,
    /// Goal y, world frame, m.
    #[arg(allow_hyphen_values = true)]
    y: f64,
    /// Key prefix of the fleet.
    #[arg(long, default_value = "fleet")]
    prefix: String,
    /// How long to wait for a planner to confirm the goal, s.
    #[arg(long, default_value_t = 10.0)]
    timeout: f64,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

#[derive(Args, Debug)]
struct StatusArgs {
    /// Key prefix of the fleet.
    #[arg(long, default_value = "fleet")]
    prefix: String,
    /// How long to wait for planners to answer, s.
    #[arg(long, default_value_t = 2.0)]
    timeout: f64,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

#[derive(Args, Debug)]
struct SimArgs {
    /// World file (TOML), or a built-in world's name (`paper`, `room`, `structured/<name>`).
    #[arg(long, value_name = "FILE.toml")]
    world: PathBuf,
    /// Obstacle model fitted to each cluster [default: the settings file's, else
    /// ellipse-mvee].
    #[arg(long, value_parser = choice::<ModelKind>())]
    model: Option<ModelKind>,
    /// Controller: `clearance` or `paper` (fixed speed, eq. 12, one model per cluster)
    /// [default: the settings file's, else clearance].
    #[arg(long, value_parser = choice::<Controller>())]
    controller: Option<Controller>,
    /// Planner settings (TOML, the file `serve` reads; see deploy/planner.toml): its
    /// [perception], [safety] and footprint; the flags above win over it; see below.
    #[arg(long, value_name = "FILE.toml")]
    settings: Option<PathBuf>,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Seed of the LiDAR noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Give up on a robot after this many simulated seconds.
    #[arg(long, default_value_t = 60.0)]
    max_time: f64,
    #[command(flatten)]
    transport: TransportArgs,
}

#[derive(Args, Debug)]
struct DemoArgs {
    /// World file (TOML), or the name of a built-in world (`paper`, `room`,
    /// `structured/<name>`).
    #[arg(long, value_name = "FILE.toml", default_value = "paper")]
    world: PathBuf,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR", default_value = "demo-out")]
    out: PathBuf,
    /// Seed of the LiDAR noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Planner settings (TOML, the file `serve` reads): every run plans with its
    /// [perception], [safety] and footprint, the paper's runs under the paper's controller and
    /// models, the last run (out/default/) with the file's own model and controller; see below.
    #[arg(long, value_name = "FILE.toml")]
    settings: Option<PathBuf>,
    #[command(flatten)]
    transport: TransportArgs,
}

#[derive(Args, Debug)]
struct InspectArgs {
    /// A points file: CSV with the header `x,y`, then one point per line, in metres, world frame.
    #[arg(
        long,
        value_name = "FILE.csv",
        conflicts_with = "scan",
        required_unless_present = "scan"
    )]
    points: Option<PathBuf>,
    /// A scan file: JSON with angle_min, angle_increment (rad), range_min, range_max (m),
    /// ranges (m; 0.0 or null for no return), optional pose [x, y, theta] of the robot in the
    /// world and sensor_offset [x, y, yaw] of the LiDAR on the robot.
    #[arg(long, value_name = "FILE.json")]
    scan: Option<PathBuf>,
    /// DBSCAN neighbourhood radius in metres (> 0). Points closer than this are neighbours.
    /// Raise it if one obstacle splits into several clusters; lower it if two obstacles merge.
    #[arg(long, default_value_t = DbscanSettings::default().eps_m, value_parser = positive_m, allow_hyphen_values = true)]
    eps: f64,
    /// DBSCAN core-point count (>= 1): a point is core when at least this many points,
    /// itself included, lie within --eps. Raise it to turn sparse returns into noise.
    #[arg(long, default_value_t = DbscanSettings::default().min_points as u32, value_parser = clap::value_parser!(u32).range(1..))]
    min_points: u32,
    /// Obstacle model fitted to each cluster.
    #[arg(long, value_parser = choice::<ModelKind>(), default_value_t = ModelKind::default())]
    model: ModelKind,
    /// Smallest semi-axis in metres any model reports (single points, walls seen edge-on).
    #[arg(long, default_value_t = ModelSettings::default().min_semi_axis_m, value_parser = positive_m)]
    min_semi_axis: f64,
    /// Fit one model per cluster, as the paper does, instead of splitting concave or long
    /// clusters into pieces.
    #[arg(long)]
    no_pieces: bool,
    /// Every point of a piece lies within this of the piece's chord, m.
    #[arg(long, default_value_t = PieceSettings::default().tolerance_m, value_parser = positive_m)]
    piece_tolerance: f64,
    /// Pieces longer than this are cut into equal parts, m.
    #[arg(long, default_value_t = PieceSettings::default().max_length_m, value_parser = positive_m)]
    piece_max_length: f64,
    /// Clusters whose model lies farther than this from the sensor keep one model, m (raise it
    /// to see every cluster's pieces).
    #[arg(long, default_value_t = PieceSettings::default().split_range_m, value_parser = positive_m)]
    piece_split_range: f64,
    /// Print the JSON on one line instead of indented.
    #[arg(long)]
    compact: bool,
}

fn positive_m(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    proto::positive("distance", v)
        .map_err(|_| format!("must be a positive distance in metres, got {s}"))
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    fleet_glue::init_tracing(cli.verbose);
    match cli.command {
        Command::Inspect(args) => run_inspect(args),
        Command::Sim(args) => run_sim(args),
        Command::Demo(args) => run_demo(args),
        Command::Serve(args) => run_serve(args),
        Command::Goal(args) => run_goal(args),
        Command::Status(args) => run_status(args),
        Command::Bench(args) => run_bench(args),
        Command::Eval(args) => run_eval(args),
        Command::FleetCredentials(args) => run_fleet_credentials(args),
    }
}

fn run_fleet_credentials(args: CredentialsArgs) -> Result<()> {
    use planner_server::credentials::{self as creds, FleetSpec};
    if let Some(robot) = &args.rotate {
        let robot = &creds::parse_robots(std::slice::from_ref(robot))?[0];
        let written = creds::rotate_into(&args.out, robot, args.valid_days)?;
        print_fleet_files(&args.out, &written);
        println!("copy robot-{robot}.json5 to {robot}, router-users.txt to the router's host, and restart the router");
        return Ok(());
    }
    let keys = Keys::new(&args.prefix)?;
    let robots = creds::parse_robots(&args.robots)?;
    let listen = args
        .listen
        .unwrap_or_else(|| creds::default_listen(args.tls, &args.connect));
    let connect = if args.connect.is_empty() {
        vec![creds::default_connect(&listen)?]
    } else {
        args.connect
    };
    let router_dir = match args.router_dir {
        Some(dir) => dir,
        None => std::path::absolute(&args.out)
            .with_context(|| format!("--out {}", args.out.display()))?,
    };
    let spec = FleetSpec {
        robots,
        keys,
        listen,
        connect,
        tls: args.tls,
        users_file_on_router: router_dir.join(creds::USERS_FILE).display().to_string(),
        valid_days: args.valid_days,
    };
    let written = creds::generate_into(&args.out, &spec, args.force)?;
    if Link::of(&spec.listen) == Some(Link::Tls) {
        tracing::warn!(listen = %spec.listen, "{}", creds::TLS_LINK_WARNING);
    }
    print_fleet_files(&args.out, &written);
    println!(
        "router: `zenohd -c {}` (it reads {}); planner: `serve --config planner.json5`; operator: `goal|status --config operator.json5`; robot X: `robot-agent run --robot X --config robot-X.json5`",
        creds::ROUTER_FILE,
        spec.users_file_on_router
    );
    Ok(())
}

fn print_fleet_files(dir: &Path, written: &[PathBuf]) {
    println!(
        "wrote {} files to {} (mode 0600):",
        written.len(),
        dir.display()
    );
    for path in written {
        println!("  {}", path.display());
    }
}

fn run_serve(args: ServeArgs) -> Result<()> {
    let mut settings: ServerSettings = fleet_glue::settings_file(args.settings.as_deref())?;
    if let Some(prefix) = args.prefix {
        settings.prefix = prefix;
    }
    if let Some(id) = args.id {
        settings.planner_id = id;
    }
    if let Some(model) = args.model {
        settings.perception.model = model;
    }
    if let Some(deadline_ms) = args.deadline_ms {
        settings.deadline_ms = deadline_ms;
    }
    settings.validate()?;
    let model = settings.perception.model;
    anyhow::ensure!(
        model.encloses_all_points() || args.allow_uncovering_model,
        "model `{model}` does not hold every point of its cluster (eq. 7's ellipse leaves a \
         wall's ends outside), so its barriers do not keep robots off real obstacles; it is \
         for the paper's tables. Choose another model (the default is `{}`), or pass \
         --allow-uncovering-model to serve it anyway",
        ModelKind::default()
    );
    runs::runtime()?.block_on(async {
        // Without --config, the planner starts from the settings for links that carry a
        // fleet (`deploy/zenoh/router.json5` sets the same).
        let session = args
            .zenoh
            .open_with(fleet_glue::flags::BUSY_LINK_DEFAULTS)
            .await?;
        server::serve(session.clone(), settings, None, shutdown_signal()).await?;
        let _ = session.close().await;
        Ok(())
    })
}

fn positive_s(what: &str, s: f64) -> Result<Duration> {
    match proto::positive("seconds", s) {
        Ok(s) => Ok(Duration::from_secs_f64(s)),
        Err(_) => anyhow::bail!("{what} must be a positive number of seconds, got {s}"),
    }
}

fn run_goal(args: GoalArgs) -> Result<()> {
    let robot = proto::RobotId::new(args.robot.clone())
        .with_context(|| format!("robot id `{}`", args.robot))?;
    anyhow::ensure!(
        args.x.is_finite() && args.y.is_finite(),
        "X and Y must be finite, got {} {}",
        args.x,
        args.y
    );
    let timeout = positive_s("--timeout", args.timeout)?;
    let keys = Keys::new(&args.prefix)?;
    // A goal from an operator outranks every goal before it: its seq is the wall clock.
    let seq = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(1, |d| d.as_nanos() as u64);
    let goal = Goal {
        robot: robot.clone(),
        seq,
        x_m: args.x,
        y_m: args.y,
    };
    runs::runtime()?.block_on(async {
        let session = args.zenoh.open().await?;
        let confirmed = server::send_goal(&session, &keys, &goal, timeout).await;
        let _ = session.close().await;
        if confirmed? {
            println!("{robot}: goal ({}, {}) set", args.x, args.y);
            Ok(())
        } else {
            anyhow::bail!(
                "no planner confirmed the goal for `{robot}` within {:?} (is the robot's agent up and a planner serving prefix `{}`?)",
                timeout,
                args.prefix
            )
        }
    })
}

fn run_status(args: StatusArgs) -> Result<()> {
    let timeout = positive_s("--timeout", args.timeout)?;
    let keys = Keys::new(&args.prefix)?;
    let statuses = runs::runtime()?.block_on(async {
        let session = args.zenoh.open().await?;
        let out = server::query_status_until_answered(&session, &keys, timeout).await;
        let _ = session.close().await;
        out
    })?;
    if args.json {
        println!("{}", report::status_json(&statuses));
    } else {
        print!("{}", report::status_table(&statuses));
    }
    if statuses.is_empty() {
        anyhow::bail!("no planner answered on {}/planner/*/status", args.prefix);
    }
    Ok(())
}

fn run_inspect(args: InspectArgs) -> Result<()> {
    let settings = PerceptionSettings {
        dbscan: DbscanSettings {
            eps_m: args.eps,
            min_points: args.min_points as usize,
        },
        model: args.model,
        fit: ModelSettings {
            min_semi_axis_m: args.min_semi_axis,
            ..ModelSettings::default()
        },
        pieces: PieceSettings {
            enabled: !args.no_pieces,
            tolerance_m: args.piece_tolerance,
            max_length_m: args.piece_max_length,
            split_range_m: args.piece_split_range,
            ..PieceSettings::default()
        },
        ..PerceptionSettings::default()
    };
    settings.validate()?;
    let input = match (args.points, args.scan) {
        (Some(p), _) => InspectInput::Points(p),
        (None, Some(s)) => InspectInput::Scan(s),
        (None, None) => anyhow::bail!("give --points FILE.csv or --scan FILE.json"),
    };
    let percept = inspect(&input, &settings)?;
    tracing::info!(
        points = percept.points.len(),
        clusters = percept.clusters.len(),
        noise = percept.labels.iter().filter(|&&l| l < 0).count(),
        "inspected"
    );
    let report = InspectReport::new(&percept, &settings);
    let json = if args.compact {
        serde_json::to_string(&report)
    } else {
        serde_json::to_string_pretty(&report)
    }
    .context("serialising the report")?;
    println!("{json}");
    Ok(())
}
