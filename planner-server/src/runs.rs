//! Simulated runs as the command line asks for them: one world with one configuration into a
//! directory of files (`sim`), and the paper's experiment (`demo`): its models under the
//! paper's controller and the default configuration on the paper's world, with Tables 2-4 and
//! the figures. The binary parses its flags, calls these and prints what they return.

use crate::eval::EvalConfig;
use crate::netsim::{self, NetSimError, NetSimOptions};
use crate::report;
use crate::sim::{self, RobotRun, SimConfig};
use fleet_sim::world::World;
use planner_core::perception::{ModelKind, ModelSettings, PerceptionError};
use planner_core::planner::PlanError;
use planner_core::safety::{Controller, SafetyError, SafetySettings};
use proto::clock::MonotonicClock;
use std::path::{Path, PathBuf};

/// How a simulated run reaches its planner.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RunTransport {
    /// Plan in this process without Zenoh: the pure loop, the same files as lockstep.
    InProcess,
    /// The planner and every robot on Zenoh sessions of their own, on loopback or through
    /// `router`; in lockstep, or on the wall clock with live deadlines when `realtime`.
    OverZenoh {
        realtime: bool,
        router: Option<String>,
    },
}

impl Default for RunTransport {
    /// Over Zenoh on loopback, in lockstep.
    fn default() -> Self {
        RunTransport::OverZenoh {
            realtime: false,
            router: None,
        }
    }
}

/// Why a run could not be made or its files written.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Perception(#[from] PerceptionError),
    #[error(transparent)]
    Safety(#[from] SafetyError),
    #[error(transparent)]
    Plan(#[from] PlanError),
    #[error(transparent)]
    NetSim(#[from] NetSimError),
    #[error("{path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot start the async runtime: {0}")]
    Runtime(#[source] std::io::Error),
}

/// What a run wrote, in the order it wrote it.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Written(pub Vec<PathBuf>);

impl Written {
    fn file(&mut self, path: PathBuf, text: &str) -> Result<(), RunError> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|source| RunError::Write {
                path: dir.to_path_buf(),
                source,
            })?;
        }
        std::fs::write(&path, text).map_err(|source| RunError::Write {
            path: path.clone(),
            source,
        })?;
        self.0.push(path);
        Ok(())
    }
}

/// A multi-threaded runtime over every core (at least two: the planner and the robots).
pub fn runtime() -> Result<tokio::runtime::Runtime, RunError> {
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(threads.max(2))
        .enable_all()
        .build()
        .map_err(RunError::Runtime)
}

/// Runs `world` with `model` under `controller` for at most `max_time_s` and writes a trace
/// per robot (`<robot>.csv`) and `summary.json` into `dir`.
pub fn simulate_into(
    world: &World,
    (model, controller): (ModelKind, Controller),
    seed: u64,
    max_time_s: f64,
    dir: &Path,
    transport: &RunTransport,
    written: &mut Written,
) -> Result<Vec<RobotRun>, RunError> {
    let eval = EvalConfig::new(model, controller);
    let config = SimConfig {
        perception: eval.perception,
        safety: eval.safety,
        seed,
        max_time_s,
        ..SimConfig::default()
    };
    config.perception.validate()?;
    sim::safety_for(world, &config.safety).validate()?;
    let runs = match transport {
        RunTransport::InProcess => sim::run(world, &config, &MonotonicClock::starting_now())?,
        RunTransport::OverZenoh { realtime, router } => over_zenoh(
            world,
            &config,
            NetSimOptions {
                realtime: *realtime,
                router: router.clone(),
                ..NetSimOptions::default()
            },
        )?,
    };
    for run in &runs {
        written.file(
            dir.join(format!("{}.csv", run.summary.id)),
            &report::trace_csv(&run.trace),
        )?;
    }
    written.file(
        dir.join("summary.json"),
        &report::summary_json(world, model, controller, seed, &runs),
    )?;
    for run in &runs {
        let (median, p99) = report::median_p99_us(&run.plan_ns);
        tracing::info!(
            robot = %run.summary.id, model = %model, reached = run.summary.reached,
            collided = run.summary.collided, time_s = run.summary.time_s,
            path_m = run.summary.path_length_m, plan_median_us = median, plan_p99_us = p99,
            "run finished"
        );
    }
    Ok(runs)
}

fn over_zenoh(
    world: &World,
    config: &SimConfig,
    opts: NetSimOptions,
) -> Result<Vec<RobotRun>, RunError> {
    Ok(runtime()?.block_on(netsim::run_over_zenoh(world, config, &opts))?)
}

/// The models of the paper's comparison, each run under the paper's controller.
pub const PAPER_MODELS: [ModelKind; 3] = [
    ModelKind::CircleCentroid,
    ModelKind::EllipsePaper,
    ModelKind::EllipseMvee,
];

/// What the demo's table of runs shows.
const DEMO_RUNS_INTRO: &str = "The paper's controller (fixed speed, eq. 12 inflation) with each model, then the default configuration (`ellipse-mvee / clearance`: exact clearance, v and omega decided together, concave clusters split). QP: barriers and the QP solve; plan: perception and QP. min h: eq. 9/12's value for the paper's rows, the clearance beyond the margin (m) for the default. Times vary run to run; the files do not.";

/// Longest simulated time of a demo run, s.
const DEMO_MAX_TIME_S: f64 = 60.0;

/// What `demo` made: the report (Markdown) and the files it wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoReport {
    pub markdown: String,
    pub written: Written,
}

/// The paper's experiment on `world`: each of [`PAPER_MODELS`] under the paper's controller,
/// then the default configuration, each run's files under `out/<model>/` (`out/default/`),
/// Tables 2-4 in the report, and the figures `trajectories.svg` and `h_and_v.svg`.
pub fn demo(
    world: &World,
    seed: u64,
    out: &Path,
    transport: &RunTransport,
) -> Result<DemoReport, RunError> {
    let mut written = Written::default();
    let mut results: Vec<(ModelKind, Vec<RobotRun>)> = Vec::new();
    for kind in PAPER_MODELS {
        let runs = simulate_into(
            world,
            (kind, Controller::Paper),
            seed,
            DEMO_MAX_TIME_S,
            &out.join(kind.name()),
            transport,
            &mut written,
        )?;
        results.push((kind, runs));
    }
    let default_runs = simulate_into(
        world,
        (ModelKind::default(), Controller::default()),
        seed,
        DEMO_MAX_TIME_S,
        &out.join("default"),
        transport,
        &mut written,
    )?;

    let default_label = format!("{} / clearance (default)", ModelKind::default());
    let labelled: Vec<(String, &[RobotRun])> = results
        .iter()
        .map(|(kind, runs)| (kind.to_string(), runs.as_slice()))
        .chain(std::iter::once((default_label, default_runs.as_slice())))
        .collect();
    // Areas: every model fitted to the same (largest) cluster of each obstacle, taken from
    // our ellipse's run.
    let d_safe_m = sim::safety_for(world, &SafetySettings::paper()).d_safe_m();
    let (_, ours) = &results[results.len() - 1];
    let rows = ours
        .first()
        .map(|run| report::area_rows(world, run, &PAPER_MODELS, &ModelSettings::default()))
        .unwrap_or_default();
    let markdown = format!(
        "# {}: the paper's experiment (seed {seed})\n\n## Runs (Table 2 and more)\n\n{DEMO_RUNS_INTRO}\n\n{}\n## Enclosing areas without d_safe (Table 3)\n\n{}\n## Enclosing areas with d_safe = {d_safe_m:.3} m (Table 4)\n\n{}\n## Share of each cluster's points inside the model\n\n{}\n",
        world.name,
        report::runs_table(&labelled),
        report::area_table(&rows, 0.0),
        report::area_table(&rows, d_safe_m),
        report::coverage_table(&rows),
    );
    let first_runs: Vec<(ModelKind, &RobotRun)> = results
        .iter()
        .filter_map(|(k, runs)| runs.first().map(|r| (*k, r)))
        .collect();
    written.file(
        out.join("trajectories.svg"),
        &report::trajectories_svg(world, &first_runs, &rows, d_safe_m),
    )?;
    written.file(out.join("h_and_v.svg"), &report::h_and_v_svg(&first_runs))?;
    Ok(DemoReport { markdown, written })
}
