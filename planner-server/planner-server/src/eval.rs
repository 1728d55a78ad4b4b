//! `planner-server eval`: every model over the same seeded random worlds, in lockstep, and
//! the figures a user picks a safety layer on. Pure but for the stopwatch handed to the runs.

use crate::figures::RobotPath;
use crate::record::PlanRecorder;
use crate::report::median_p99_us;
use crate::sim::RecordedRunError;
use crate::sim::{self, NominalSource, RobotRun, SimConfig};
use fleet_record::RecordOptions;
use fleet_sim::geometry::Footprint;
use fleet_sim::world::{LidarSettings, ObstacleSpec, RobotSpec, World, WorldError, WorldParts};
use planner_core::perception::{ModelKind, PerceptionSettings};
use planner_core::safety::{Controller, SafetySettings};
use proto::choice::Choice;
use proto::clock::Clock;
use proto::msg::FilterReport;
use proto::stats::quantile_sorted;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::fmt::Write;
use std::path::Path;

/// The robot's start is (0, 0) facing the goal at (`length`, 0); obstacles are scattered
/// around that line. Start and goal are kept clear.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldParams {
    pub min_length_m: f64,
    pub max_length_m: f64,
    pub min_obstacles: usize,
    pub max_obstacles: usize,
    /// Half-width of the band around the line the obstacle centres fall in, m.
    pub band_m: f64,
    /// Obstacles' largest dimension, m.
    pub min_size_m: f64,
    pub max_size_m: f64,
    /// Free radius around start and goal, beyond the robot's body, m.
    pub clear_m: f64,
}

impl Default for WorldParams {
    fn default() -> Self {
        Self {
            min_length_m: 2.0,
            max_length_m: 3.0,
            min_obstacles: 2,
            max_obstacles: 7,
            band_m: 0.5,
            min_size_m: 0.06,
            max_size_m: 0.35,
            clear_m: 0.25,
        }
    }
}

const ROBOT_RADIUS_M: f64 = proto::burger::RADIUS_M;

/// Random world number `index` of the series `seed` (the same pair, the same world).
pub fn random_world(seed: u64, index: usize, p: &WorldParams) -> World {
    let mut rng =
        ChaCha8Rng::seed_from_u64(seed ^ (index as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
    let length = rng.random_range(p.min_length_m..=p.max_length_m);
    let goal = [length, 0.0];
    let count = rng.random_range(p.min_obstacles..=p.max_obstacles);
    let mut obstacles = Vec::new();
    let mut placed: Vec<([f64; 2], f64)> = Vec::new();
    let keep_out = ROBOT_RADIUS_M + p.clear_m;
    let mut attempts = 0;
    while placed.len() < count && attempts < 200 {
        attempts += 1;
        let center = [
            rng.random_range(0.3..(length - 0.3).max(0.31)),
            rng.random_range(-p.band_m..=p.band_m),
        ];
        let size = rng.random_range(p.min_size_m..=p.max_size_m);
        let reach = 0.5 * size * std::f64::consts::SQRT_2;
        let clear_of = |q: [f64; 2], r: f64| (center[0] - q[0]).hypot(center[1] - q[1]) > reach + r;
        if !(clear_of([0.0, 0.0], keep_out) && clear_of(goal, keep_out)) {
            continue;
        }
        // Obstacles may touch and close a gap: a world the planner should refuse to cross
        // is part of the test.
        if placed.iter().any(|&(c, r)| !clear_of(c, r)) {
            continue;
        }
        let at = [round4(center[0]), round4(center[1])];
        if rng.random_bool(0.5) {
            let (w, h) = (size, rng.random_range(0.3..=1.0) * size);
            let yaw = rng.random_range(-3.2..3.2);
            obstacles.push(ObstacleSpec::Rect {
                center: at,
                size: [round4(w), round4(h)],
                yaw: round4(yaw),
            });
        } else {
            obstacles.push(ObstacleSpec::Circle {
                center: at,
                radius: round4(0.5 * size),
            });
        }
        placed.push((center, reach));
    }
    World::new(WorldParts {
        name: format!("random-{seed}-{index}"),
        robot_radius_m: ROBOT_RADIUS_M,
        footprint: Footprint::Burger,
        lidar: LidarSettings {
            noise_std: 0.01,
            ..LidarSettings::default()
        },
        obstacles,
        robots: vec![RobotSpec {
            id: "tb3_0".into(),
            start: [0.0, 0.0, 0.0],
            goal: [round4(length), 0.0],
        }],
    })
    .expect("generated worlds keep start and goal clear and every value valid")
}

/// `x` to the 0.1 mm that world files are written with, so that a generated world is the one
/// its file would give (and the random suite's figures stay comparable from run to run of
/// this code): the nearest double to `x` printed with four decimals.
fn round4(x: f64) -> f64 {
    format!("{x:.4}").parse().unwrap_or(x)
}

/// One configuration the evaluation runs: a model and a controller with their settings.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalConfig {
    pub name: String,
    pub perception: PerceptionSettings,
    pub safety: SafetySettings,
}

impl EvalConfig {
    /// `model` under `controller`: the paper's controller gets the paper's perception (one
    /// model per cluster, no pieces), the clearance controller the default one.
    pub fn new(model: ModelKind, controller: Controller) -> Self {
        Self::on(
            PerceptionSettings::default(),
            SafetySettings::default(),
            model,
            controller,
        )
    }

    /// `model` under `controller` on top of `perception` and `safety` (a settings file's,
    /// `--settings`): every other setting is theirs, but the paper's controller plans on the
    /// paper's perception (one model per cluster, no pieces), as in [`EvalConfig::new`].
    pub fn on(
        perception: PerceptionSettings,
        safety: SafetySettings,
        model: ModelKind,
        controller: Controller,
    ) -> Self {
        let mut perception = PerceptionSettings {
            model,
            ..perception
        };
        if controller == Controller::Paper {
            perception.pieces.enabled = false;
        }
        Self {
            name: format!("{} / {}", model.name(), controller.name()),
            perception,
            safety: SafetySettings {
                controller,
                ..safety
            },
        }
    }

    /// Every model under every controller, the default configuration first.
    pub fn all() -> Vec<EvalConfig> {
        let mut out = Vec::new();
        for controller in [Controller::Clearance, Controller::Paper] {
            let mut models = ModelKind::ALL.to_vec();
            models.sort_by_key(|m| *m != ModelKind::default());
            out.extend(models.into_iter().map(|m| EvalConfig::new(m, controller)));
        }
        out
    }
}

/// One configuration's figures over the runs (a run is one robot in one world).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModelEval {
    /// The configuration: `model / controller`.
    pub model: String,
    /// Robot runs.
    pub worlds: usize,
    /// Reached without contact.
    pub successes: usize,
    pub success_rate: f64,
    /// Runs that touched an obstacle or another robot.
    pub contacts: usize,
    /// Over this configuration's successful runs.
    pub mean_path_length_m: f64,
    pub mean_time_s: f64,
    pub min_clearance_m: f64,
    /// Steps whose QP was infeasible, over all steps.
    pub qp_infeasible_rate: f64,
    pub fallback_rate: f64,
    /// Steps answered with a stop because the scan could not be trusted, over all steps.
    pub sensor_fault_rate: f64,
    pub plan_median_us: f64,
    /// Runs whose robot gave up on its goal (status `stuck`), and recoveries started over all
    /// runs.
    pub stuck: usize,
    pub recoveries: usize,
    /// What the safety filter did to the nominals, in filter mode (`--nominal`); absent in
    /// goal mode.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub filter: Option<FilterEval>,
}

/// What the safety filter did to the nominal commands of some runs (filter mode).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FilterEval {
    pub runs: usize,
    /// Runs that reached their goal, contact or not.
    pub reached: usize,
    /// Runs that touched an obstacle or another robot (the simulator's exact geometry).
    pub contacts: usize,
    /// Plan steps that filtered a nominal.
    pub steps: usize,
    /// Steps whose command is not the nominal: by more than 1e-6 m/s in `v` or 1e-6 rad/s in
    /// `omega` ([`FilterReport::changed`], what the live server counts as `filter_changed`).
    pub changed: usize,
    /// `changed` over `steps` (0 without steps).
    pub changed_share: f64,
    /// `|v - v_nominal|` over the changed steps, m/s.
    pub dv_mps: Spread,
    /// `|omega - omega_nominal|` over the changed steps, rad/s.
    pub domega_radps: Spread,
}

/// Median, 95th percentile (nearest rank, [`quantile_sorted`]) and largest of some values;
/// zeros when there are none.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Spread {
    pub median: f64,
    pub p95: f64,
    pub max: f64,
}

impl Spread {
    fn of(mut values: Vec<f64>) -> Self {
        values.sort_by(f64::total_cmp);
        Self {
            median: quantile_sorted(&values, 0.5),
            p95: quantile_sorted(&values, 0.95),
            max: values.last().copied().unwrap_or(0.0),
        }
    }
}

/// The filter's figures over `runs`: every step of their traces that filtered a nominal
/// (filter mode's; goal mode's steps have none and count for nothing).
pub fn filter_eval<'a>(runs: impl IntoIterator<Item = &'a RobotRun>) -> FilterEval {
    let (mut count, mut reached, mut contacts, mut steps) = (0, 0, 0, 0);
    let (mut dv, mut domega) = (Vec::new(), Vec::new());
    for run in runs {
        count += 1;
        reached += usize::from(run.summary.reached);
        contacts += usize::from(run.summary.collided);
        for row in &run.trace {
            // A step planned on a nominal: the row's velocity is the command it answered.
            if row.nominal_v.is_nan() || row.status == "no-command" {
                continue;
            }
            steps += 1;
            let report = FilterReport {
                nominal: [row.nominal_v, row.nominal_omega],
                command: [row.v, row.omega],
            };
            if report.changed() {
                dv.push((row.v - row.nominal_v).abs());
                domega.push((row.omega - row.nominal_omega).abs());
            }
        }
    }
    let changed = dv.len();
    FilterEval {
        runs: count,
        reached,
        contacts,
        steps,
        changed,
        changed_share: if steps == 0 {
            0.0
        } else {
            changed as f64 / steps as f64
        },
        dv_mps: Spread::of(dv),
        domega_radps: Spread::of(domega),
    }
}

/// One world's outcome under each configuration.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WorldOutcome {
    pub world: String,
    pub robots: usize,
    /// Per configuration, in the report's order: robots that reached without contact, and
    /// robots in contact.
    pub successes: Vec<usize>,
    pub contacts: Vec<usize>,
}

/// What `eval` produced: per configuration figures and the per-world outcomes.
#[derive(Clone, Debug, Serialize)]
pub struct EvalReport {
    pub suite: String,
    /// The real effects every run had (`ideal`, `lds01`, ...).
    pub profile: String,
    /// What the planners were handed: `none` (goal mode) or `teleop` (filter mode).
    pub nominal: String,
    pub scenes: usize,
    pub seed: u64,
    /// Runs every configuration succeeded in.
    pub common_successes: usize,
    pub models: Vec<ModelEval>,
    pub per_world: Vec<WorldOutcome>,
    /// In filter mode, the filter's figures over every configuration's runs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub filter: Option<FilterEval>,
    /// Every run that did not reach its goal without contact, for the thumbnails `eval`
    /// draws ([`crate::figures::failure_svg`]); not in eval.json.
    #[serde(skip)]
    pub failures: Vec<FailedRun>,
}

/// A run that failed: which world, configuration and robot, and the path it drove.
#[derive(Clone, Debug, PartialEq)]
pub struct FailedRun {
    /// Index of the world in the suite the report was made of.
    pub world_index: usize,
    /// The configuration's name (`model / controller`).
    pub config: String,
    pub path: RobotPath,
}

/// The random suite: worlds `0..scenes` of series `seed`.
pub fn random_suite(scenes: usize, seed: u64, params: &WorldParams) -> Vec<World> {
    (0..scenes).map(|w| random_world(seed, w, params)).collect()
}

/// Runs every configuration on every world of `worlds` (named `suite` in the report).
/// `base` gives the physics step, time limit and seed (world `w` runs with `seed + w`).
/// `progress` is called after each world with the number done and that world's outcome.
///
/// With `record`, every run is also recorded ([`crate::record`]) to
/// `<folder>/<configuration>/<world>.mcap` (names with `/` and spaces as `_`).
pub fn evaluate(
    suite: &str,
    worlds: &[World],
    configs: &[EvalConfig],
    base: &SimConfig,
    clock: &dyn Clock,
    record: Option<(&Path, RecordOptions)>,
    progress: &mut dyn FnMut(usize, &WorldOutcome),
) -> Result<EvalReport, RecordedRunError> {
    // runs[c]: the runs of configuration c, world after world, robot after robot.
    let mut runs: Vec<Vec<RobotRun>> = configs.iter().map(|_| Vec::new()).collect();
    let mut per_world = Vec::with_capacity(worlds.len());
    let mut failures = Vec::new();
    let ok = |r: &RobotRun| r.summary.reached && !r.summary.collided;
    for (w, world) in worlds.iter().enumerate() {
        let mut outcome = WorldOutcome {
            world: world.name.clone(),
            robots: world.robots.len(),
            successes: Vec::new(),
            contacts: Vec::new(),
        };
        for (c, config) in configs.iter().enumerate() {
            let sim_config = SimConfig {
                perception: config.perception,
                safety: config.safety,
                seed: base.seed.wrapping_add(w as u64),
                ..*base
            };
            let robot_runs = match record {
                None => sim::run(world, &sim_config, clock)?,
                Some((folder, options)) => {
                    let file_name = |name: &str| name.replace(['/', ' '], "_");
                    let mut recorder = PlanRecorder::create_in(
                        &folder.join(file_name(&config.name)),
                        &format!("{}.mcap", file_name(&world.name)),
                        options,
                    )?;
                    let runs = sim::run_recorded(world, &sim_config, clock, Some(&mut recorder))?;
                    recorder.finish()?;
                    runs
                }
            };
            outcome
                .successes
                .push(robot_runs.iter().filter(|r| ok(r)).count());
            outcome
                .contacts
                .push(robot_runs.iter().filter(|r| r.summary.collided).count());
            for (i, run) in robot_runs.iter().enumerate().filter(|(_, r)| !ok(r)) {
                failures.push(FailedRun {
                    world_index: w,
                    config: config.name.clone(),
                    path: RobotPath::of_run(world, i, run, run.summary.id.clone()),
                });
            }
            runs[c].extend(robot_runs);
        }
        progress(w + 1, &outcome);
        per_world.push(outcome);
    }
    let filtering = base.nominal != NominalSource::None;
    let total = runs.first().map_or(0, Vec::len);
    let common: Vec<usize> = (0..total)
        .filter(|&k| runs.iter().all(|rs| ok(&rs[k])))
        .collect();
    let models = configs
        .iter()
        .zip(&runs)
        .map(|(config, rs)| {
            let successes = rs.iter().filter(|r| ok(r)).count();
            let steps: usize = rs.iter().map(|r| r.summary.steps).sum();
            let infeasible: usize = rs.iter().map(|r| r.summary.qp_infeasible).sum();
            let fallbacks: usize = rs.iter().map(|r| r.summary.fallbacks).sum();
            let faults: usize = rs.iter().map(|r| r.summary.sensor_faults).sum();
            let plan_ns: Vec<u64> = rs.iter().flat_map(|r| r.plan_ns.iter().copied()).collect();
            // Over this configuration's own successes: on hard worlds few runs are solved by
            // every configuration, and a mean over those few says little.
            let over: Vec<usize> = (0..rs.len()).filter(|&k| ok(&rs[k])).collect();
            let mean = |f: &dyn Fn(&RobotRun) -> f64| {
                if over.is_empty() {
                    f64::NAN
                } else {
                    over.iter().map(|&k| f(&rs[k])).sum::<f64>() / over.len() as f64
                }
            };
            let rate = |n: usize| {
                if steps == 0 {
                    0.0
                } else {
                    n as f64 / steps as f64
                }
            };
            ModelEval {
                model: config.name.clone(),
                worlds: rs.len(),
                successes,
                success_rate: if rs.is_empty() {
                    0.0
                } else {
                    successes as f64 / rs.len() as f64
                },
                contacts: rs.iter().filter(|r| r.summary.collided).count(),
                mean_path_length_m: mean(&|r| r.summary.path_length_m),
                mean_time_s: mean(&|r| r.summary.time_s),
                min_clearance_m: rs
                    .iter()
                    .map(|r| r.summary.min_clearance_m)
                    .fold(f64::INFINITY, f64::min),
                qp_infeasible_rate: rate(infeasible),
                fallback_rate: rate(fallbacks),
                sensor_fault_rate: rate(faults),
                plan_median_us: median_p99_us(&plan_ns).0,
                stuck: rs.iter().filter(|r| r.summary.stuck).count(),
                recoveries: rs.iter().map(|r| r.summary.recoveries).sum(),
                filter: filtering.then(|| filter_eval(rs)),
            }
        })
        .collect();
    Ok(EvalReport {
        suite: suite.to_string(),
        profile: base.profile.name.to_string(),
        nominal: base.nominal.choice_name().to_string(),
        scenes: worlds.len(),
        seed: base.seed,
        common_successes: common.len(),
        models,
        per_world,
        filter: filtering.then(|| filter_eval(runs.iter().flatten())),
        failures,
    })
}

/// The report as Markdown: the per-configuration table, in filter mode the filter's table,
/// then (for a suite of named worlds) each world's successes per configuration.
pub fn eval_table(r: &EvalReport) -> String {
    let runs = r.models.first().map_or(0, |m| m.worlds);
    let mode = match r.filter {
        Some(_) => format!(", nominal `{}` (filter mode)", r.nominal),
        None => String::new(),
    };
    let mut out = format!(
        "Suite `{}`, profile `{}`{mode}: {} worlds, {} robot runs, seed {}; {} runs solved by every configuration; mean path and time over each configuration's own successes.\n\n\
         | model / controller | success | contacts | mean path (m) | mean time (s) | min clearance (m) | QP infeasible (% of steps) | fallbacks (% of steps) | sensor faults (% of steps) | plan median (us) | stuck | recoveries |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
        r.suite, r.profile, r.scenes, runs, r.seed, r.common_successes
    );
    for m in &r.models {
        let _ = writeln!(
            out,
            "| {} | {}/{} ({:.1}%) | {} | {:.3} | {:.2} | {:.4} | {:.2} | {:.2} | {:.2} | {:.1} | {} | {} |",
            m.model,
            m.successes,
            m.worlds,
            100.0 * m.success_rate,
            m.contacts,
            m.mean_path_length_m,
            m.mean_time_s,
            m.min_clearance_m,
            100.0 * m.qp_infeasible_rate,
            100.0 * m.fallback_rate,
            100.0 * m.sensor_fault_rate,
            m.plan_median_us,
            m.stuck,
            m.recoveries
        );
    }
    if let Some(all) = &r.filter {
        out.push_str(&filter_table(r, all));
    }
    if r.suite != "random" {
        let _ = write!(
            out,
            "\nReached without contact (contacts in brackets), per world:\n\n| world | robots |"
        );
        for m in &r.models {
            let _ = write!(out, " {} |", m.model);
        }
        let _ = write!(out, "\n|---|---|{}\n", "---|".repeat(r.models.len()));
        for w in &r.per_world {
            let _ = write!(out, "| {} | {} |", w.world, w.robots);
            for (s, c) in w.successes.iter().zip(&w.contacts) {
                if *c > 0 {
                    let _ = write!(out, " {s} ({c}) |");
                } else {
                    let _ = write!(out, " {s} |");
                }
            }
            out.push('\n');
        }
    }
    out
}

/// Filter mode's table: per configuration and over all of them, the runs, how many reached
/// their goal and touched something, and what the filter did to the nominals.
fn filter_table(r: &EvalReport, all: &FilterEval) -> String {
    let mut out = String::from(
        "\nWhat the safety filter did to the nominal of each plan step: changed when the command differs by more than 1e-6 m/s or 1e-6 rad/s; |dv| and |domega| over the changed steps.\n\n\
         | model / controller | runs | reached | contacts | plan steps | changed (% of steps) | abs dv median / p95 / max (m/s) | abs domega median / p95 / max (rad/s) |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    let rows = r
        .models
        .iter()
        .filter_map(|m| Some((m.model.as_str(), m.filter.as_ref()?)))
        .chain([("all", all)]);
    for (name, f) in rows {
        let _ = writeln!(
            out,
            "| {name} | {} | {} | {} | {} | {} ({:.1}%) | {:.4} / {:.4} / {:.4} | {:.3} / {:.3} / {:.3} |",
            f.runs,
            f.reached,
            f.contacts,
            f.steps,
            f.changed,
            100.0 * f.changed_share,
            f.dv_mps.median,
            f.dv_mps.p95,
            f.dv_mps.max,
            f.domega_radps.median,
            f.domega_radps.p95,
            f.domega_radps.max,
        );
    }
    out
}

/// The worlds of a suite: every `*.toml` of `dir`, sorted by file name, or without a folder
/// the built-in structured worlds (fleet-sim's `worlds/structured/`), sorted by name.
pub fn suite_worlds(dir: Option<&Path>) -> Result<Vec<World>, WorldError> {
    let Some(dir) = dir else {
        return fleet_sim::builtin::worlds_in("structured")
            .into_iter()
            .map(|(name, text)| World::from_toml(Path::new(&format!("{name}.toml")), text))
            .collect();
    };
    let io = |source| WorldError::Io {
        path: dir.to_path_buf(),
        source,
    };
    let mut paths: Vec<_> = std::fs::read_dir(dir)
        .map_err(io)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    paths.sort();
    paths.iter().map(|p| World::from_file(p)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`evaluate`] without a stopwatch or progress.
    fn quiet(
        suite: &str,
        worlds: &[World],
        configs: &[EvalConfig],
        base: &SimConfig,
    ) -> EvalReport {
        evaluate(suite, worlds, configs, base, &NoClock, None, &mut |_, _| {})
            .expect("valid settings")
    }

    use proto::clock::NoClock;

    #[test]
    fn random_worlds_are_seeded_and_keep_start_and_goal_clear() {
        let p = WorldParams::default();
        for w in 0..50 {
            let a = random_world(7, w, &p);
            let b = random_world(7, w, &p);
            assert_eq!(a.obstacles, b.obstacles);
            let start = [0.0, 0.0];
            let goal = a.robots[0].goal;
            for shape in &a.shapes {
                assert!(shape.distance_m(start) > ROBOT_RADIUS_M + 0.1, "world {w}");
                assert!(shape.distance_m(goal) > ROBOT_RADIUS_M + 0.1, "world {w}");
            }
        }
        assert_ne!(
            random_world(7, 0, &p).obstacles,
            random_world(8, 0, &p).obstacles
        );
    }

    #[test]
    fn evaluation_counts_every_world_for_every_configuration() {
        let configs = [
            EvalConfig::new(ModelKind::CircleMin, Controller::Paper),
            EvalConfig::new(ModelKind::EllipseMvee, Controller::Clearance),
        ];
        let mut seen = 0;
        let worlds = random_suite(3, 1, &WorldParams::default());
        let r = evaluate(
            "random",
            &worlds,
            &configs,
            &SimConfig {
                max_time_s: 30.0,
                ..SimConfig::default()
            },
            &NoClock,
            None,
            &mut |n, _| seen = n,
        )
        .expect("valid settings");
        assert_eq!(seen, 3);
        assert_eq!(r.models.len(), 2);
        for m in &r.models {
            assert_eq!(m.worlds, 3);
            assert!(m.successes <= 3 && m.contacts <= 3);
        }
        assert!(eval_table(&r).contains("| ellipse-mvee / clearance |"));
        // A failure kept for its thumbnail per run that did not succeed, none for the others.
        let failed: usize = r.models.iter().map(|m| m.worlds - m.successes).sum();
        assert_eq!(r.failures.len(), failed);
        for f in &r.failures {
            let world = &worlds[f.world_index];
            let robot = world
                .robot_index(&f.path.label)
                .expect("a robot of its world");
            assert_eq!(
                f.path.start_m,
                [world.robots[robot].start.x_m, world.robots[robot].start.y_m]
            );
            assert!(configs.iter().any(|c| c.name == f.config));
        }
    }

    #[test]
    fn filter_mode_reports_what_the_filter_did_per_configuration_and_over_all() {
        let configs = [
            EvalConfig::new(ModelKind::EllipseMvee, Controller::Clearance),
            EvalConfig::new(ModelKind::CircleMin, Controller::Clearance),
        ];
        let worlds = random_suite(2, 3, &WorldParams::default());
        let base = SimConfig {
            max_time_s: 20.0,
            nominal: NominalSource::Teleop,
            ..SimConfig::default()
        };
        let r = quiet("random", &worlds, &configs, &base);
        assert_eq!(r.nominal, "teleop");
        let all = r.filter.as_ref().expect("filter mode");
        let mut steps = 0;
        for m in &r.models {
            let f = m.filter.as_ref().expect("filter mode");
            assert_eq!((f.runs, f.contacts), (m.worlds, m.contacts));
            assert!(f.reached >= m.successes && f.changed <= f.steps && f.steps > 0);
            assert!(f.dv_mps.median <= f.dv_mps.p95 && f.dv_mps.p95 <= f.dv_mps.max);
            steps += f.steps;
        }
        assert_eq!((all.runs, all.steps), (4, steps));
        let table = eval_table(&r);
        assert!(table.contains("nominal `teleop` (filter mode)"), "{table}");
        assert!(table.contains("| all | 4 |"), "{table}");
        // Goal mode says nothing of a filter, in the table or the JSON.
        let goal = evaluate(
            "random",
            &worlds[..1],
            &configs[..1],
            &SimConfig {
                nominal: NominalSource::None,
                ..base
            },
            &NoClock,
            None,
            &mut |_, _| {},
        )
        .expect("valid settings");
        assert!(goal.filter.is_none() && goal.models[0].filter.is_none());
        let json = serde_json::to_string(&goal).expect("serialises");
        assert!(!json.contains("\"filter\"") && !eval_table(&goal).contains("plan steps"));
    }

    /// Issue 30: under the LDS-01's timing (scan skew, delay, hold) a teleop held at an
    /// obstacle had a forward-only filter inside the margin, an infeasible QP and a fallback
    /// turning at full rate one way and the other; skewed scans of that turning then lost the
    /// obstacle for a step, the full nominal went through, and these four worlds had a
    /// contact each. The filter now backs off out of the margin.
    #[test]
    fn a_teleop_held_at_an_obstacle_on_the_lds01s_clock_never_touches_it() {
        let worlds: Vec<World> = suite_worlds(None)
            .expect("built-in suite")
            .into_iter()
            .filter(|w| ["chair", "clutter_room", "pole", "pole_lds02"].contains(&w.name.as_str()))
            .collect();
        assert_eq!(worlds.len(), 4);
        let base = SimConfig {
            max_time_s: 40.0,
            nominal: NominalSource::Teleop,
            profile: fleet_sim::profile::Profile::named(fleet_sim::profile::ProfileName::Lds01),
            ..SimConfig::default()
        };
        let configs = [EvalConfig::new(
            ModelKind::EllipseMvee,
            Controller::Clearance,
        )];
        let r = quiet("structured", &worlds, &configs, &base);
        let m = &r.models[0];
        assert_eq!(m.contacts, 0, "{}", eval_table(&r));
        let f = m.filter.as_ref().expect("filter mode");
        assert!(f.changed > 0 && f.steps > 100, "{f:?}");
    }

    #[test]
    fn every_model_under_every_controller_default_first() {
        let all = EvalConfig::all();
        assert_eq!(all.len(), 2 * ModelKind::ALL.len());
        assert_eq!(all[0].name, "ellipse-mvee / clearance");
        assert_eq!(all[0].safety, SafetySettings::default());
        assert!(all.iter().any(|c| c.name == "circle-centroid / paper"));
    }
}
