//! `planner-server eval`: every model under every controller over the same worlds, as a
//! table, JSON and figures, with a progress bar on a terminal and a summary at the end.

use super::shared::{load_settings, positive_s, write, RecordArgs};
use anyhow::{Context, Result};
use clap::Args;
use fleet_glue::choice::choice;
use fleet_sim::profile::{Profile, ProfileName};
use indicatif::{ProgressBar, ProgressStyle};
use planner_core::perception::ModelKind;
use planner_core::safety::Controller;
use planner_server::eval::{self, EvalConfig};
use planner_server::figures;
use planner_server::runs;
use planner_server::sim::{NominalSource, SimConfig};
use proto::clock::MonotonicClock;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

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
pub struct EvalArgs {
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
    /// The real robot's timing and sensors the runs have: `ideal` (instant scans at the true
    /// pose, answers applied at once, perfect odometry) or a Burger with its LiDAR (`lds01`,
    /// `lds02`, `lds03`: scan skew, a delay up to the deadline with some answers lost and the
    /// agent's hold, acceleration limits, 2%/3% odometry drift; the judge sees the truth).
    #[arg(long, value_parser = choice::<ProfileName>(), default_value = "ideal")]
    profile: ProfileName,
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
    /// Controllers to compare, comma-separated: `clearance` (the default) and `paper`
    /// [default: clearance,paper; with --nominal teleop, clearance: the filter keeps the
    /// clearance controller's rows whatever the controller, and `paper` would only take the
    /// pieces out of the perception].
    #[arg(long, value_parser = choice::<Controller>(), value_delimiter = ',')]
    controllers: Vec<Controller>,
    /// What each robot's planner is handed. `none`: its goal (goal mode, the planner finds the
    /// way). `teleop`: filter mode, as `serve` runs for a robot whose agent sends nominal
    /// commands: every plan step filters a teleop-like nominal, a joystick pointing the robot
    /// at its goal and blind to obstacles (full cruise speed while the goal is within 20
    /// degrees of the heading, less up to 90 degrees and none beyond, turning at twice the
    /// heading error beyond a 0.05 rad deadband, at most 1.5 rad/s, slowing inside the
    /// planner's slow radius, let go at its goal tolerance, which counts as reached), through
    /// the safety filter with the settings' [safety.filter]. eval.md and eval.json then also
    /// say per configuration how many plan steps the filter changed (by more than 1e-6 m/s or
    /// rad/s) and by how much.
    #[arg(long, value_parser = choice::<NominalSource>(), default_value = "none")]
    nominal: NominalSource,
    /// Output directory (created if missing): eval.md, eval.json, the figure eval.svg (success
    /// rate and mean path length per model and controller) and failures/, a thumbnail per
    /// failed run (its world, its path, where it failed).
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
    #[command(flatten)]
    record: RecordArgs,
}

fn worlds_shown(dir: Option<&Path>) -> String {
    dir.map_or("the built-in structured worlds".into(), |d| {
        d.display().to_string()
    })
}

pub fn run(args: EvalArgs) -> Result<()> {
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
        profile: Profile::named(args.profile),
        nominal: args.nominal,
        ..planner
    };
    let controllers = match (args.controllers.is_empty(), args.nominal) {
        (false, _) => args.controllers.clone(),
        (true, NominalSource::None) => vec![Controller::Clearance, Controller::Paper],
        (true, NominalSource::Teleop) => vec![Controller::Clearance],
    };
    let configs: Vec<EvalConfig> = controllers
        .iter()
        .flat_map(|&c| {
            args.models
                .iter()
                .map(move |&m| EvalConfig::on(planner.perception, planner.safety, m, c))
        })
        .collect();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    // A file per run: <out>/record/<model / controller>/<world>.mcap.
    let record = args
        .record
        .options()?
        .map(|options| (args.out.join("record"), options));
    let total = worlds.len();
    let started = Instant::now();
    // A bar on a terminal only: tests and CI logs read stderr from a pipe or a file.
    let bar = if std::io::stderr().is_terminal() {
        ProgressBar::new(total as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {pos}/{len} worlds, eta {eta} {msg}",
        )?
        .progress_chars("=> "),
    );
    let (mut ok, mut contacts, mut robot_runs) = (0usize, 0usize, 0usize);
    let mut progress = |done: usize, outcome: &eval::WorldOutcome| {
        ok += outcome.successes.iter().sum::<usize>();
        contacts += outcome.contacts.iter().sum::<usize>();
        robot_runs += outcome.robots * outcome.successes.len();
        bar.set_position(done as u64);
        bar.set_message(format!(
            "{}: {ok}/{robot_runs} runs reached, {contacts} contacts",
            outcome.world
        ));
        if done % 10 == 0 || done == total {
            bar.suspend(|| {
                tracing::info!(
                    done,
                    of = total,
                    elapsed_s = started.elapsed().as_secs(),
                    "worlds run"
                )
            });
        }
    };
    let report = eval::evaluate(
        suite,
        &worlds,
        &configs,
        &base,
        &MonotonicClock::starting_now(),
        record
            .as_ref()
            .map(|(dir, options)| (dir.as_path(), *options)),
        &mut progress,
    )?;
    bar.finish_and_clear();
    let table = eval::eval_table(&report);
    write(&args.out.join("eval.md"), &table)?;
    write(
        &args.out.join("eval.json"),
        &serde_json::to_string_pretty(&report)?,
    )?;
    for (name, svg) in figures::eval_figures(&report, &worlds)? {
        let path = args.out.join(name);
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        write(&path, &svg)?;
    }
    println!("{table}");
    // The summary, on stdout whatever the log level.
    let sum = |f: fn(&eval::ModelEval) -> usize| report.models.iter().map(f).sum::<usize>();
    let thumbnails = match report.failures.len() {
        0 => String::new(),
        _ => format!(" (thumbnails in {})", args.out.join("failures").display()),
    };
    println!(
        "{} robot runs over {} worlds and {} configurations: {} reached without contact, {} contacts, {} failed{thumbnails}; {:.0} s; wrote {}",
        sum(|m| m.worlds),
        report.scenes,
        report.models.len(),
        sum(|m| m.successes),
        sum(|m| m.contacts),
        report.failures.len(),
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(())
}
