//! Simulated runs as the command line asks for them: one world with one configuration into a
//! directory of files (`sim`), and the paper's experiment (`demo`): its models under the
//! paper's controller and the default configuration on the paper's world, with Tables 2-4 and
//! the figures. The binary parses its flags, calls these and prints what they return.

use crate::eval::EvalConfig;
use crate::figures::{self, LabelledRun, RobotPath};
use crate::live::LiveSink;
use crate::netsim::{self, NetSimError, NetSimOptions};
use crate::record::{PlanRecorder, RecordingObserver};
use crate::report;
use crate::server::PlanObserver;
use crate::server::ServerSettings;
use crate::sim::{self, FootprintSource, RobotRun, SimConfig};
use fleet_record::{RecordOptions, Sinks};
use fleet_sim::profile::{Profile, ProfileName};
use fleet_sim::world::World;
use planner_core::perception::{ModelKind, PerceptionError, PerceptionSettings};
use planner_core::planner::PlanError;
use planner_core::safety::{Controller, SafetyError, SafetySettings};
use proto::clock::MonotonicClock;
use std::path::{Path, PathBuf};
use std::sync::Arc;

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
    #[error(transparent)]
    Record(#[from] fleet_record::RecordError),
    #[error(transparent)]
    Figure(#[from] crate::figures::FigureError),
}

impl From<sim::RecordedRunError> for RunError {
    fn from(e: sim::RecordedRunError) -> Self {
        match e {
            sim::RecordedRunError::Plan(e) => Self::Plan(e),
            sim::RecordedRunError::Record(e) => Self::Record(e),
        }
    }
}

/// What a run wrote, in the order it wrote it.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Written(pub Vec<PathBuf>);

impl Written {
    /// Writes `text` to `path`, its folder created if missing, and lists the file.
    pub fn file(&mut self, path: PathBuf, text: &str) -> Result<(), RunError> {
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

/// What a simulated run plans with: the perception and safety of a planner settings file
/// (`--settings`, the file `serve` reads; [`ServerSettings::default`] without one), its
/// footprint resolved ([`ServerSettings::resolved_safety`]), and the command line's `model`
/// and `controller` where given, which win over the file's as `serve`'s flags do. A
/// `controller` given there plans as [`EvalConfig::on`] does (the paper's controller on the
/// paper's perception); one from the file plans with the file's perception as written.
///
/// The footprint comes from the world's robot unless the file named one, which then wins
/// ([`sim::safety_for`]). Seed, time limit and physics step are [`SimConfig::default`]'s.
pub fn run_config(
    settings: &ServerSettings,
    model: Option<ModelKind>,
    controller: Option<Controller>,
) -> SimConfig {
    let mut perception = settings.perception;
    if let Some(model) = model {
        perception.model = model;
    }
    let mut safety = settings.resolved_safety();
    if let Some(controller) = controller {
        let config = EvalConfig::on(perception, safety, perception.model, controller);
        (perception, safety) = (config.perception, config.safety);
    }
    SimConfig {
        perception,
        safety,
        footprint: FootprintSource::named(settings.footprint.is_some()),
        ..SimConfig::default()
    }
}

/// Where a run's plan steps go besides its files: a recording, a live view, both or neither.
#[derive(Clone, Debug, Default)]
pub struct Observe {
    /// Record every plan step to `<dir>/run.mcap` ([`crate::record`]).
    pub record: Option<RecordOptions>,
    /// Serve every plan step to Foxglove ([`crate::live`]).
    pub live: Option<LiveSink>,
}

impl Observe {
    /// Only a recording, with `options`, or nothing.
    pub fn recording(options: Option<RecordOptions>) -> Self {
        Self {
            record: options,
            live: None,
        }
    }

    /// The recorder of what is asked for: `None` when nothing is.
    fn recorder(&self, dir: &Path) -> Result<Option<PlanRecorder>, RunError> {
        let mut recorder = match self.record {
            Some(options) => PlanRecorder::create_in(dir, "run.mcap", options)?,
            None if self.live.is_some() => PlanRecorder::new(Sinks::default()),
            None => return Ok(None),
        };
        if let Some(live) = &self.live {
            recorder.add_sink(Box::new(live.clone()));
        }
        Ok(Some(recorder))
    }
}

/// Runs `world` with `config` (its planner, seed and time limit) and writes a trace per robot
/// (`<robot>.csv`) and `summary.json` into `dir`; every plan step also goes where `observe`
/// says.
///
/// [`plot_paths_into`] draws the runs it returns.
pub fn simulate_into(
    world: &World,
    config: &SimConfig,
    dir: &Path,
    transport: &RunTransport,
    observe: &Observe,
    written: &mut Written,
) -> Result<Vec<RobotRun>, RunError> {
    config.perception.validate()?;
    sim::safety_for(world, config).validate()?;
    let runs = match transport {
        RunTransport::InProcess => {
            let clock = MonotonicClock::starting_now();
            match observe.recorder(dir)? {
                None => sim::run(world, config, &clock)?,
                Some(mut recorder) => {
                    let runs = sim::run_recorded(world, config, &clock, Some(&mut recorder))?;
                    for path in recorder.finish()? {
                        written.0.push(path);
                    }
                    runs
                }
            }
        }
        RunTransport::OverZenoh { realtime, router } => {
            let observer = observe
                .recorder(dir)?
                .map(|r| Arc::new(RecordingObserver::new(r)));
            let runs = over_zenoh(
                world,
                config,
                NetSimOptions {
                    realtime: *realtime,
                    router: router.clone(),
                    observer: observer.clone().map(|o| o as Arc<dyn PlanObserver>),
                    ..NetSimOptions::default()
                },
            )?;
            if let Some(observer) = observer {
                written.0.extend(observer.finish()?);
            }
            runs
        }
    };
    for run in &runs {
        written.file(
            dir.join(format!("{}.csv", run.summary.id)),
            &report::trace_csv(&run.trace),
        )?;
    }
    written.file(
        dir.join("summary.json"),
        &report::summary_json(world, config, &runs),
    )?;
    for run in &runs {
        let (median, p99) = report::median_p99_us(&run.plan_ns);
        tracing::info!(
            robot = %run.summary.id, model = %config.perception.model, reached = run.summary.reached,
            collided = run.summary.collided, time_s = run.summary.time_s,
            path_m = run.summary.path_length_m, plan_median_us = median, plan_p99_us = p99,
            "run finished"
        );
    }
    Ok(runs)
}

/// `sim --plot`: `<dir>/paths.svg`, the world with every robot's path of `runs`, its start
/// and goal, and its contact if it had one ([`figures::paths_svg`]).
pub fn plot_paths_into(
    world: &World,
    config: &SimConfig,
    runs: &[RobotRun],
    dir: &Path,
    written: &mut Written,
) -> Result<(), RunError> {
    let paths: Vec<RobotPath> = runs
        .iter()
        .enumerate()
        .map(|(i, run)| RobotPath::of_run(world, i, run, run.summary.id.clone()))
        .collect();
    let title = format!(
        "{}: {} / {}, profile {}, seed {}",
        world.name,
        config.perception.model,
        config.safety.controller,
        proto::choice::Choice::choice_name(config.profile.name),
        config.seed
    );
    written.file(
        dir.join("paths.svg"),
        &figures::paths_svg(world, &paths, &title)?,
    )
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
const DEMO_RUNS_INTRO: &str = "The paper's controller (fixed speed, eq. 12 inflation) with each model, then the default configuration (`ellipse-mvee / clearance`: exact clearance, v and omega decided together, concave clusters split), or the settings file's when one is given, in the same lockstep (instant scans, answers applied at once, the true pose), and last the same configuration under the `lds01` profile (a Burger with its LDS-01: scan skew, delays up to the deadline with some answers lost, the agent's hold, acceleration limits, odometry drift; clearance judged on the true pose). QP: barriers and the QP solve; plan: perception and QP. min h: eq. 9/12's value for the paper's rows, the clearance beyond the margin (m) for the clearance controller. Times vary run to run; the files do not.";

/// Longest simulated time of a demo run, s.
const DEMO_MAX_TIME_S: f64 = 60.0;

/// What `demo` made: the report (Markdown) and the files it wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoReport {
    pub markdown: String,
    pub written: Written,
}

/// The paper's experiment on `world`: each of [`PAPER_MODELS`] under the paper's controller,
/// then `base`'s own configuration (the default one, or a settings file's: [`run_config`]),
/// and that configuration again under the `lds01` profile, each run's files under
/// `out/<model>/` (`out/default/`, `out/default-lds01/`), Tables 2-4 in the report, and the
/// figures `trajectories.svg` and `h_and_v.svg` (the paper's runs, and the default
/// configuration's two beside them: [`figures::trajectories_svg`], [`figures::h_and_v_svg`]).
/// Every run takes the rest of its settings, footprint included, from `base`; its seed is
/// `seed`, its time limit the demo's.
pub fn demo(
    world: &World,
    base: &SimConfig,
    seed: u64,
    out: &Path,
    transport: &RunTransport,
    record: Option<RecordOptions>,
) -> Result<DemoReport, RunError> {
    let base = SimConfig {
        seed,
        max_time_s: DEMO_MAX_TIME_S,
        ..*base
    };
    let observe = Observe::recording(record);
    let mut written = Written::default();
    let mut results: Vec<(ModelKind, Vec<RobotRun>)> = Vec::new();
    for kind in PAPER_MODELS {
        let paper = EvalConfig::on(base.perception, base.safety, kind, Controller::Paper);
        let config = SimConfig {
            perception: paper.perception,
            safety: paper.safety,
            ..base
        };
        let runs = simulate_into(
            world,
            &config,
            &out.join(kind.name()),
            transport,
            &observe,
            &mut written,
        )?;
        results.push((kind, runs));
    }
    let default_runs = simulate_into(
        world,
        &base,
        &out.join("default"),
        transport,
        &observe,
        &mut written,
    )?;
    // The same configuration on a Burger with its LDS-01's timing and sensors (skew, delay and
    // hold, acceleration, drift): what the ideal lockstep above leaves out.
    let real = SimConfig {
        profile: Profile::named(ProfileName::Lds01),
        ..base
    };
    let real_runs = simulate_into(
        world,
        &real,
        &out.join("default-lds01"),
        transport,
        &observe,
        &mut written,
    )?;

    let is_default = base.perception == PerceptionSettings::default()
        && base.safety == SafetySettings::default();
    let default_label = format!(
        "{} / {} ({})",
        base.perception.model,
        base.safety.controller,
        if is_default { "default" } else { "settings" }
    );
    let labelled: Vec<(String, &[RobotRun])> = results
        .iter()
        .map(|(kind, runs)| (kind.to_string(), runs.as_slice()))
        .chain([
            (default_label.clone(), default_runs.as_slice()),
            (format!("{default_label}, lds01"), real_runs.as_slice()),
        ])
        .collect();
    // The paper's d_safe: the world's robot radius and the settings' margin.
    let d_safe_m = sim::safety_for(world, &base).d_safe_m();
    // Areas: every model fitted to the same (largest) cluster of each obstacle, taken from
    // our ellipse's run.
    let (_, ours) = &results[results.len() - 1];
    let rows = ours
        .first()
        .map(|run| report::area_rows(world, run, &PAPER_MODELS, &base.perception.fit))
        .unwrap_or_default();
    let markdown = format!(
        "# {}: the paper's experiment (seed {seed})\n\n## Runs (Table 2 and more)\n\n{DEMO_RUNS_INTRO}\n\n{}\n## Enclosing areas without d_safe (Table 3)\n\n{}\n## Enclosing areas with d_safe = {d_safe_m:.3} m (Table 4)\n\n{}\n## Share of each cluster's points inside the model\n\n{}\n",
        world.name,
        report::runs_table(&labelled),
        report::area_table(&rows, 0.0),
        report::area_table(&rows, d_safe_m),
        report::coverage_table(&rows),
    );
    // The figures: each paper model's first robot on the left (the paper's Figs. 4-8), the
    // default configuration's, ideal and under lds01, beside them.
    let paper_labels: Vec<String> = results.iter().map(|(k, _)| k.to_string()).collect();
    let paper_runs: Vec<LabelledRun<'_>> = results
        .iter()
        .zip(&paper_labels)
        .filter_map(|((_, runs), label)| runs.first().map(|run| LabelledRun { label, run }))
        .collect();
    let lds01_label = format!("{default_label}, lds01");
    let default_runs: Vec<LabelledRun<'_>> = [
        (default_label.as_str(), default_runs.first()),
        (lds01_label.as_str(), real_runs.first()),
    ]
    .into_iter()
    .filter_map(|(label, run)| run.map(|run| LabelledRun { label, run }))
    .collect();
    written.file(
        out.join("trajectories.svg"),
        &figures::trajectories_svg(world, &paper_runs, &default_runs, &rows, d_safe_m)?,
    )?;
    written.file(
        out.join("h_and_v.svg"),
        &figures::h_and_v_svg(&paper_runs, &default_runs)?,
    )?;
    Ok(DemoReport { markdown, written })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_win_over_the_settings_file_and_a_named_footprint_wins_over_the_world() {
        let settings: ServerSettings = toml::from_str(
            "footprint = \"waffle\"\n[perception]\nmodel = \"circle-min\"\n[safety]\ncontroller = \"paper\"\ncruise_speed_mps = 0.15\n",
        )
        .expect("valid");
        let c = run_config(&settings, None, None);
        assert_eq!(c.perception.model, ModelKind::CircleMin);
        assert_eq!(c.safety.controller, Controller::Paper);
        assert!(
            c.perception.pieces.enabled,
            "the file's controller plans on the file's perception"
        );
        assert_eq!(c.safety.cruise_speed_mps, 0.15);
        assert_eq!(
            (c.safety.footprint_offset_m, c.safety.footprint_radius_m),
            (-0.064, 0.1881)
        );
        assert_eq!(c.footprint, FootprintSource::Settings);

        let c = run_config(
            &settings,
            Some(ModelKind::EllipseMvee),
            Some(Controller::Paper),
        );
        assert_eq!(c.perception.model, ModelKind::EllipseMvee);
        assert!(
            !c.perception.pieces.enabled,
            "--controller paper: one model per cluster"
        );
        assert_eq!(c.safety.cruise_speed_mps, 0.15);
        let c = run_config(&settings, None, Some(Controller::Clearance));
        assert_eq!(c.safety.controller, Controller::Clearance);
        assert_eq!(c.safety.footprint_radius_m, 0.1881);

        // No file: the defaults, and the world's robot sets the footprint.
        assert_eq!(
            run_config(&ServerSettings::default(), None, None),
            SimConfig::default()
        );
    }

    #[test]
    fn the_summary_says_which_disc_planned_and_where_it_came_from() {
        let world = World::from_toml(
            Path::new("w.toml"),
            "name = \"w\"\nfootprint = \"disc\"\nrobot_radius = 0.25\n",
        )
        .expect("valid");
        let summary = |config: &SimConfig| -> serde_json::Value {
            serde_json::from_str(&report::summary_json(&world, config, &[])).expect("JSON")
        };
        let s = summary(&SimConfig::default());
        assert_eq!(s["footprint"]["offset_m"], 0.0);
        assert_eq!(s["footprint"]["radius_m"], 0.25);
        assert_eq!(s["footprint"]["from"], "world");
        assert_eq!(s["model"], "ellipse-mvee");
        let named: ServerSettings = toml::from_str("footprint = \"burger\"\n").expect("valid");
        let s = summary(&run_config(&named, None, None));
        assert_eq!(s["footprint"]["radius_m"], 0.1054);
        assert_eq!(s["footprint"]["from"], "settings");
    }
}
