//! `planner-server study table2`: when is the paper's ellipse path shorter than its circle's?
//!
//! The paper's Table 2 says the ellipse (eq. 7) gives a path 1.8% shorter than the circle
//! baseline; `demo` on the paper's scene gets the opposite. This study runs the paper's
//! scene under the paper's controller with every one of [`PAPER_MODELS`] while it moves,
//! one at a time, each setting the paper leaves open or states loosely ([`Knob`]), then a
//! 2-D grid over the two that move the ratio most, and the scene with one obstacle at a time
//! (what each obstacle's model costs in path). For every run it keeps the path length,
//! contact, and per obstacle the closest approach and the steering its barrier row took
//! from the heading reference (which model forced the detour).
//!
//! Deterministic for a seed: every run is in process with a clock that reads 0, and the runs
//! are spread over the cores only for speed (each is independent; results are put back in
//! job order).

use crate::eval::EvalConfig;
use crate::figures;
use crate::report::{self, AreaRow};
use crate::runs::{RunError, Written, PAPER_MODELS};
use crate::sim::{self, RobotRun, SimConfig};
use fleet_sim::world::World;
use planner_core::perception::ModelKind;
use planner_core::safety::{barrier_for, Controller, SafetySettings};
use proto::clock::NoClock;
use proto::Pose2;
use std::fmt::Write as _;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The paper's Table 2: the ellipse's path over the circle's (1.923764028 m / 1.95962927 m).
pub const PAPER_RATIO: f64 = 1.923_764_028 / 1.959_629_27;

/// A setting of the paper's scene that the paper leaves open or states loosely, and that the
/// study moves. Every one is a field of the world or of the planner's settings; none needs a
/// change to the core.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Knob {
    /// `c1` of eq. (11), the CLF rate.
    ClfRate,
    /// `c2` of eq. (11), the CBF gain.
    CbfGain,
    /// Gain of the heading reference `omega_ref = k * heading_error` (the paper's `u_ref`,
    /// which it does not give), 1/s.
    HeadingGain,
    /// The margin added to the robot's radius: `d_safe = 0.105 + margin`, m.
    MarginM,
    /// DBSCAN's neighbourhood radius, m.
    EpsM,
    /// DBSCAN's `min_points`.
    MinPoints,
    /// The fixed forward speed, m/s.
    SpeedMps,
    /// The robot's heading at the start, degrees from +x.
    StartHeadingDeg,
    /// LiDAR beams per revolution.
    Beams,
    /// Standard deviation of the LiDAR's range noise, m.
    NoiseStdM,
    /// Time between plans (one LiDAR revolution), s.
    ControlPeriodS,
    /// Distance to the goal at which the robot stops, m.
    GoalToleranceM,
}

impl Knob {
    /// Every knob, in the order the tables and the figure show them.
    pub const ALL: [Knob; 12] = [
        Knob::ClfRate,
        Knob::CbfGain,
        Knob::HeadingGain,
        Knob::MarginM,
        Knob::EpsM,
        Knob::MinPoints,
        Knob::SpeedMps,
        Knob::StartHeadingDeg,
        Knob::Beams,
        Knob::NoiseStdM,
        Knob::ControlPeriodS,
        Knob::GoalToleranceM,
    ];

    /// The name in the CSV and the tables, with its unit.
    pub fn name(self) -> &'static str {
        match self {
            Knob::ClfRate => "c1",
            Knob::CbfGain => "c2",
            Knob::HeadingGain => "heading_gain_per_s",
            Knob::MarginM => "margin_m",
            Knob::EpsM => "eps_m",
            Knob::MinPoints => "min_points",
            Knob::SpeedMps => "speed_mps",
            Knob::StartHeadingDeg => "start_heading_deg",
            Knob::Beams => "beams",
            Knob::NoiseStdM => "noise_std_m",
            Knob::ControlPeriodS => "control_period_s",
            Knob::GoalToleranceM => "goal_tolerance_m",
        }
    }

    /// What the paper says of it, and so where the study's centre value comes from.
    pub fn source(self) -> &'static str {
        match self {
            Knob::ClfRate | Knob::CbfGain => "paper: eq. (11), no value given",
            Knob::HeadingGain => "paper: u_ref not given",
            Knob::MarginM => "paper: 1.5 cm (experiment, sec. 5.2)",
            Knob::EpsM => "paper: not given",
            Knob::MinPoints => "paper: 4 in Fig. 1's illustration only",
            Knob::SpeedMps => "paper: constant, no value given",
            Knob::StartHeadingDeg => "paper: theta_0 = 0 (sec. 5.1.1)",
            Knob::Beams => "LDS-01: 360 (paper: not given)",
            Knob::NoiseStdM => "paper: not given",
            Knob::ControlPeriodS => "LDS-01: 5 Hz (paper: not given)",
            Knob::GoalToleranceM => "paper: not given",
        }
    }

    /// The values the one-at-a-time sweep runs; `quick`: the first and the last only.
    pub fn values(self, quick: bool) -> Vec<f64> {
        let all: &[f64] = match self {
            Knob::ClfRate => &[0.1, 0.3, 1.0, 3.0, 10.0],
            Knob::CbfGain => &[0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 4.0, 8.0, 16.0],
            Knob::HeadingGain => &[0.5, 1.0, 2.0, 4.0, 8.0],
            Knob::MarginM => &[0.0, 0.0075, 0.015, 0.03, 0.05, 0.08, 0.1],
            Knob::EpsM => &[0.04, 0.06, 0.08, 0.1, 0.15, 0.2, 0.3],
            Knob::MinPoints => &[2.0, 3.0, 4.0, 5.0, 6.0, 8.0],
            Knob::SpeedMps => &[0.05, 0.075, 0.1, 0.125, 0.15, 0.175, 0.2, 0.21, 0.22],
            Knob::StartHeadingDeg => &[-90.0, -45.0, 0.0, 45.0, 90.0, 135.0, 180.0],
            Knob::Beams => &[90.0, 180.0, 360.0, 720.0, 1440.0],
            Knob::NoiseStdM => &[0.0, 0.005, 0.01, 0.02, 0.03],
            Knob::ControlPeriodS => &[0.05, 0.1, 0.2, 0.4],
            Knob::GoalToleranceM => &[0.02, 0.05, 0.1, 0.15],
        };
        if quick {
            vec![all[0], all[all.len() - 1]]
        } else {
            all.to_vec()
        }
    }

    /// Its value in `world` planned with `config`.
    pub fn get(self, world: &World, config: &SimConfig) -> f64 {
        let (p, s) = (&config.perception, &config.safety);
        match self {
            Knob::ClfRate => s.c1,
            Knob::CbfGain => s.c2,
            Knob::HeadingGain => s.heading_gain,
            Knob::MarginM => s.margin_m,
            Knob::EpsM => p.dbscan.eps_m,
            Knob::MinPoints => p.dbscan.min_points as f64,
            Knob::SpeedMps => s.cruise_speed_mps,
            Knob::StartHeadingDeg => world
                .robots
                .first()
                .map_or(0.0, |r| r.start.theta_rad.to_degrees()),
            Knob::Beams => world.lidar.beams as f64,
            Knob::NoiseStdM => world.lidar.noise_std,
            Knob::ControlPeriodS => 1.0 / world.lidar.rate_hz,
            Knob::GoalToleranceM => s.goal_tolerance_m,
        }
    }

    /// Sets it to `value` in `world` and `config`.
    fn set(self, value: f64, world: &mut World, config: &mut SimConfig) {
        let (p, s) = (&mut config.perception, &mut config.safety);
        match self {
            Knob::ClfRate => s.c1 = value,
            Knob::CbfGain => s.c2 = value,
            Knob::HeadingGain => s.heading_gain = value,
            Knob::MarginM => s.margin_m = value,
            Knob::EpsM => p.dbscan.eps_m = value,
            Knob::MinPoints => p.dbscan.min_points = value.round() as usize,
            Knob::SpeedMps => {
                s.cruise_speed_mps = value;
                // The clearance controller's recovery speed may not exceed cruise (the
                // paper's controller does not use it; validation asks for it all the same).
                s.progress.reverse_speed_mps = s.progress.reverse_speed_mps.min(value);
            }
            Knob::StartHeadingDeg => {
                for r in &mut world.robots {
                    r.start.theta_rad = value.to_radians();
                }
            }
            Knob::Beams => world.lidar.beams = value.round() as usize,
            Knob::NoiseStdM => world.lidar.noise_std = value,
            Knob::ControlPeriodS => world.lidar.rate_hz = 1.0 / value,
            Knob::GoalToleranceM => s.goal_tolerance_m = value,
        }
    }
}

/// Which part of the study a setting belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sweep {
    /// One knob moved, the others at the centre.
    OneAtATime,
    /// Two knobs moved together.
    Grid,
    /// The centre setting on the scene with only some of its obstacles.
    Obstacles,
}

impl Sweep {
    pub fn name(self) -> &'static str {
        match self {
            Sweep::OneAtATime => "one-at-a-time",
            Sweep::Grid => "grid",
            Sweep::Obstacles => "obstacles",
        }
    }
}

/// One setting of the scene: the knobs moved from the centre, and which obstacles it keeps
/// (`None`: all of them).
#[derive(Clone, Debug, PartialEq)]
pub struct Setting {
    pub sweep: Sweep,
    pub knobs: Vec<(Knob, f64)>,
    pub obstacles: Option<Vec<usize>>,
}

impl Setting {
    /// `world` and `config` with this setting applied.
    fn apply(&self, world: &World, config: &SimConfig) -> (World, SimConfig) {
        let (mut world, mut config) = (world.clone(), *config);
        for &(knob, value) in &self.knobs {
            knob.set(value, &mut world, &mut config);
        }
        if let Some(keep) = &self.obstacles {
            // The obstacles, their shapes and their materials go index for index.
            fn kept<T: Clone>(items: &[T], keep: &[usize]) -> Vec<T> {
                keep.iter().filter_map(|&k| items.get(k).cloned()).collect()
            }
            world.obstacles = kept(&world.obstacles, keep);
            world.shapes = kept(&world.shapes, keep);
            world.materials = kept(&world.materials, keep);
        }
        (world, config)
    }

    /// The scene's obstacles, as the tables name them (`all`, `none`, `1`, `1+3`).
    pub fn obstacles_label(&self) -> String {
        match &self.obstacles {
            None => "all".into(),
            Some(keep) if keep.is_empty() => "none".into(),
            Some(keep) => keep
                .iter()
                .map(|k| (k + 1).to_string())
                .collect::<Vec<_>>()
                .join("+"),
        }
    }
}

/// What the study is asked to do.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StudyOptions {
    /// Two values per knob, a 2x2 grid, one seed: a check that it all runs, for tests.
    pub quick: bool,
    /// LiDAR noise seeds per setting (0, 1, ...).
    pub seeds: u64,
    /// Threads the runs are spread over.
    pub threads: usize,
}

impl StudyOptions {
    /// The full study (`quick` false) or the quick one, over every core.
    pub fn new(quick: bool) -> Self {
        Self {
            quick,
            seeds: if quick { 1 } else { 10 },
            threads: std::thread::available_parallelism().map_or(2, |n| n.get()),
        }
    }
}

/// One robot run of the study: which setting, model and seed, and what came of it.
#[derive(Clone, Debug, PartialEq)]
pub struct StudyRun {
    /// Index into [`Study::settings`].
    pub setting: usize,
    pub model: ModelKind,
    pub seed: u64,
    pub reached: bool,
    pub contact: bool,
    pub path_length_m: f64,
    pub time_s: f64,
    /// The simulator's exact clearance of the robot's body, m.
    pub min_clearance_m: f64,
    /// Per obstacle of the paper's scene: the closest the wheel axis came to it, m (NaN when
    /// the setting leaves the obstacle out).
    pub closest_m: Vec<f64>,
    /// Per obstacle: how much turn its barrier row took from the heading reference,
    /// `sum |omega - omega_ref| * period` over the steps where that row was the active one,
    /// rad.
    pub steer_rad: Vec<f64>,
}

/// The ellipse's path over the circle's for one setting and ellipse model, over the seeds
/// where both reached the goal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ratio {
    pub median: f64,
    pub min: f64,
    pub max: f64,
    /// Seeds the ratio is over, and seeds run.
    pub seeds: usize,
    pub runs: usize,
}

/// Everything the study ran.
#[derive(Clone, Debug)]
pub struct Study {
    pub world_name: String,
    /// The centre: every knob's value there.
    pub centre: Vec<(Knob, f64)>,
    pub settings: Vec<Setting>,
    pub runs: Vec<StudyRun>,
    pub seeds: u64,
    /// The knobs of the grid, when there is one.
    pub grid: Option<(Knob, Knob)>,
    /// Number of obstacles of the full scene.
    pub obstacles: usize,
    /// d_safe at the centre, m.
    pub d_safe_m: f64,
    /// Every model fitted to the largest cluster of each obstacle at the centre
    /// ([`report::area_rows`]).
    pub areas: Vec<AreaRow>,
}

impl Study {
    /// The runs of setting `s` with `model`, seed after seed.
    pub fn runs_of(&self, s: usize, model: ModelKind) -> impl Iterator<Item = &StudyRun> {
        self.runs
            .iter()
            .filter(move |r| r.setting == s && r.model == model)
    }

    /// The circle's run of the same setting and seed as `run`.
    fn circle_of(&self, run: &StudyRun) -> Option<&StudyRun> {
        self.runs_of(run.setting, ModelKind::CircleCentroid)
            .find(|c| c.seed == run.seed)
    }

    /// `model`'s path over the circle's, seed by seed, for setting `s`.
    pub fn ratio(&self, s: usize, model: ModelKind) -> Ratio {
        let mut ratios: Vec<f64> = Vec::new();
        let mut runs = 0;
        for run in self.runs_of(s, model) {
            runs += 1;
            if let Some(c) = self.circle_of(run).filter(|c| c.reached && run.reached) {
                ratios.push(run.path_length_m / c.path_length_m);
            }
        }
        ratios.sort_by(f64::total_cmp);
        let median = match ratios.len() {
            0 => f64::NAN,
            n if n % 2 == 1 => ratios[n / 2],
            n => 0.5 * (ratios[n / 2 - 1] + ratios[n / 2]),
        };
        Ratio {
            median,
            min: ratios.first().copied().unwrap_or(f64::NAN),
            max: ratios.last().copied().unwrap_or(f64::NAN),
            seeds: ratios.len(),
            runs,
        }
    }

    /// Median path of setting `s` with `model` over its seeds, m.
    pub fn median_path_m(&self, s: usize, model: ModelKind) -> f64 {
        let mut v: Vec<f64> = self.runs_of(s, model).map(|r| r.path_length_m).collect();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    }

    /// Runs of setting `s` with `model` that reached the goal.
    pub fn reached(&self, s: usize, model: ModelKind) -> usize {
        self.runs_of(s, model).filter(|r| r.reached).count()
    }

    /// Runs of setting `s` with `model` that touched an obstacle.
    pub fn contacts(&self, s: usize, model: ModelKind) -> usize {
        self.runs_of(s, model).filter(|r| r.contact).count()
    }

    /// The settings of `knob`'s one-at-a-time sweep, as (index, value).
    pub fn sweep_of(&self, knob: Knob) -> Vec<(usize, f64)> {
        self.settings
            .iter()
            .enumerate()
            .filter(|(_, s)| s.sweep == Sweep::OneAtATime && s.knobs[0].0 == knob)
            .map(|(i, s)| (i, s.knobs[0].1))
            .collect()
    }

    /// Whether the paper's ordering holds at setting `s` for `model`: its median path shorter
    /// than the circle's, over more than half of the seeds (both reached the goal), and no
    /// run of either touched an obstacle (a shorter path into the obstacle is no result).
    pub fn holds(&self, s: usize, model: ModelKind) -> bool {
        let r = self.ratio(s, model);
        r.median < 1.0
            && 2 * r.seeds > r.runs
            && self.contacts(s, model) == 0
            && self.contacts(s, ModelKind::CircleCentroid) == 0
    }

    /// Setting `s`'s knobs as the tables name them: `centre` when all are at the centre's
    /// values, else `c2 = 4`.
    pub fn setting_label(&self, s: usize) -> String {
        let moved: Vec<String> = self.settings[s]
            .knobs
            .iter()
            .filter(|&&(k, v)| (v - self.centre_of(k)).abs() >= 1e-12)
            .map(|(k, v)| format!("{} = {v}", k.name()))
            .collect();
        if moved.is_empty() {
            "centre".into()
        } else {
            moved.join(", ")
        }
    }

    /// The knob's value at the centre.
    pub fn centre_of(&self, knob: Knob) -> f64 {
        self.centre
            .iter()
            .find(|(k, _)| *k == knob)
            .map_or(f64::NAN, |(_, v)| *v)
    }

    /// How far the paper ellipse's median ratio moves over `knob`'s sweep (max - min).
    pub fn spread(&self, knob: Knob) -> f64 {
        let r: Vec<f64> = self
            .sweep_of(knob)
            .iter()
            .map(|&(s, _)| self.ratio(s, ModelKind::EllipsePaper).median)
            .filter(|r| r.is_finite())
            .collect();
        let (lo, hi) = r
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                (lo.min(x), hi.max(x))
            });
        if r.is_empty() {
            0.0
        } else {
            hi - lo
        }
    }

    /// The index of the centre setting's run on the full scene: the first one-at-a-time
    /// setting whose value is the centre's.
    pub fn centre_setting(&self) -> Option<usize> {
        self.settings.iter().position(|s| {
            s.sweep == Sweep::OneAtATime
                && s.knobs
                    .iter()
                    .all(|&(k, v)| (v - self.centre_of(k)).abs() < 1e-12)
        })
    }
}

/// Longest simulated time of a study run, s: at 0.05 m/s the paper's 2.1 m path and the slow
/// approach to the goal take about a minute, which the demo's 60 s cut short.
pub const STUDY_MAX_TIME_S: f64 = 180.0;

/// The setting the obstacle-by-obstacle runs are repeated at besides the centre: a stiffer
/// CBF gain, under which the whole scene shows the paper's ordering.
pub const CONTRAST: [(Knob, f64); 1] = [(Knob::CbfGain, 4.0)];

/// One job: a setting with a model and a seed, ready to run.
struct Job {
    setting: usize,
    model: ModelKind,
    seed: u64,
    world: World,
    config: SimConfig,
}

/// The jobs of `settings` on `world` from `base`: every setting with every paper model, under
/// the paper's controller as `demo` runs it ([`EvalConfig::on`]), and every seed.
fn jobs(
    world: &World,
    base: &SimConfig,
    settings: &[Setting],
    first: usize,
    seeds: u64,
) -> Vec<Job> {
    let mut out = Vec::new();
    for (i, setting) in settings.iter().enumerate() {
        for model in PAPER_MODELS {
            let paper = EvalConfig::on(base.perception, base.safety, model, Controller::Paper);
            let config = SimConfig {
                perception: paper.perception,
                safety: paper.safety,
                ..*base
            };
            let (world, config) = setting.apply(world, &config);
            for seed in 0..seeds {
                out.push(Job {
                    setting: first + i,
                    model,
                    seed,
                    world: world.clone(),
                    config: SimConfig { seed, ..config },
                });
            }
        }
    }
    out
}

/// The obstacle of `world` (an index into `full`'s obstacles: `world` may keep only some)
/// nearest to `p`.
fn nearest_obstacle(full: &World, world: &World, p: [f64; 2]) -> Option<usize> {
    let index = (0..world.shapes.len()).min_by(|&a, &b| {
        world.shapes[a]
            .distance_m(p)
            .total_cmp(&world.shapes[b].distance_m(p))
    })?;
    full.obstacles
        .iter()
        .position(|o| *o == world.obstacles[index])
}

/// What one run says per obstacle of `full`: the closest approach of the wheel axis, and
/// the steering each obstacle's barrier row took from the reference.
fn per_obstacle(
    full: &World,
    world: &World,
    safety: &SafetySettings,
    run: &RobotRun,
) -> (Vec<f64>, Vec<f64>) {
    let n = full.obstacles.len();
    let mut closest_m = vec![f64::NAN; n];
    for (k, o) in world.obstacles.iter().enumerate() {
        if let Some(full_k) = full.obstacles.iter().position(|f| f == o) {
            closest_m[full_k] = run
                .trace
                .iter()
                .map(|t| world.shapes[k].distance_m([t.x, t.y]))
                .fold(f64::INFINITY, f64::min);
        }
    }
    let period_s = 1.0 / world.lidar.rate_hz;
    let mut steer_rad = vec![0.0; n];
    for (t, clusters) in run.trace.iter().zip(&run.clusters) {
        // Where the QP's answer left the reference (clamped to the bound, which is not a
        // barrier's doing), one row held it there: the one it sits on.
        let reference = t
            .omega_ref
            .clamp(-safety.omega_max_radps, safety.omega_max_radps);
        let taken = (t.omega - reference).abs();
        if t.status != "solved" || taken < 1e-6 {
            continue;
        }
        let pose = Pose2 {
            x_m: t.x,
            y_m: t.y,
            theta_rad: t.theta,
        };
        let active = clusters
            .iter()
            .map(|c| {
                let b = barrier_for(&c.model, &pose, t.v, safety);
                let slack = b.lg_h * t.omega + b.lf_h + safety.c2 * b.h;
                (c, slack.abs() / b.lg_h.abs().max(1e-12))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((c, _)) = active {
            let centre = [c.model.ellipse.center.x, c.model.ellipse.center.y];
            if let Some(k) = nearest_obstacle(full, world, centre) {
                steer_rad[k] += taken * period_s;
            }
        }
    }
    (closest_m, steer_rad)
}

/// Runs `jobs` over `threads` threads, `progress` told of every run done (done, total).
fn run_jobs(
    full: &World,
    jobs: &[Job],
    threads: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<StudyRun>, RunError> {
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let work = || -> Result<Vec<(usize, StudyRun)>, RunError> {
        let mut out = Vec::new();
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(job) = jobs.get(i) else {
                return Ok(out);
            };
            let runs = sim::run(&job.world, &job.config, &NoClock)?;
            let safety = sim::safety_for(&job.world, &job.config);
            for run in &runs {
                let (closest_m, steer_rad) = per_obstacle(full, &job.world, &safety, run);
                let s = &run.summary;
                out.push((
                    i,
                    StudyRun {
                        setting: job.setting,
                        model: job.model,
                        seed: job.seed,
                        reached: s.reached,
                        contact: s.collided,
                        path_length_m: s.path_length_m,
                        time_s: s.time_s,
                        min_clearance_m: s.min_clearance_m,
                        closest_m,
                        steer_rad,
                    },
                ));
            }
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, jobs.len());
        }
    };
    let mut all: Vec<(usize, StudyRun)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads.max(1)).map(|_| scope.spawn(work)).collect();
        let mut all = Vec::new();
        for h in handles {
            match h.join() {
                Ok(runs) => all.extend(runs?),
                Err(panic) => std::panic::resume_unwind(panic),
            }
        }
        Ok::<_, RunError>(all)
    })?;
    all.sort_by_key(|(i, _)| *i);
    Ok(all.into_iter().map(|(_, r)| r).collect())
}

/// Runs the study on `world` (the paper's scene) around `base` (the demo's settings: its
/// values are the centre every knob moves from). `progress` gets a line per stage and
/// every tenth of its runs.
pub fn table2(
    world: &World,
    base: &SimConfig,
    options: &StudyOptions,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<Study, RunError> {
    let base = &SimConfig {
        max_time_s: STUDY_MAX_TIME_S,
        ..*base
    };
    let centre: Vec<(Knob, f64)> = Knob::ALL.iter().map(|&k| (k, k.get(world, base))).collect();
    let tell = |stage: &'static str| {
        move |done: usize, total: usize| {
            if done == total || done % (total / 10).max(1) == 0 {
                progress(&format!("study: {stage}: {done}/{total} runs"));
            }
        }
    };
    let mut settings: Vec<Setting> = Vec::new();
    for knob in Knob::ALL {
        let mut values = knob.values(options.quick);
        let c = knob.get(world, base);
        if !values.iter().any(|v| (v - c).abs() < 1e-12) {
            values.push(c);
            values.sort_by(f64::total_cmp);
        }
        settings.extend(values.into_iter().map(|v| Setting {
            sweep: Sweep::OneAtATime,
            knobs: vec![(knob, v)],
            obstacles: None,
        }));
    }
    // Each obstacle alone: what each model of each obstacle costs in path, at the centre and
    // at a CBF gain where the whole scene shows the paper's ordering ([`CONTRAST`]). (A scene
    // with none is no reference: a scan without a return is a sensor fault, and the robot
    // stops.)
    let n = world.obstacles.len();
    for knobs in [Vec::new(), CONTRAST.to_vec()] {
        settings.extend((0..n).map(|k| Setting {
            sweep: Sweep::Obstacles,
            knobs: knobs.clone(),
            obstacles: Some(vec![k]),
        }));
    }
    let first = jobs(world, base, &settings, 0, options.seeds);
    let runs = run_jobs(world, &first, options.threads, &tell("one at a time"))?;
    let d_safe_m = sim::safety_for(world, base).d_safe_m();
    let mut study = Study {
        world_name: world.name.clone(),
        centre,
        settings,
        runs,
        seeds: options.seeds,
        grid: None,
        obstacles: n,
        d_safe_m,
        areas: Vec::new(),
    };
    // The areas (Tables 3 and 4) of the centre: every model fitted to the largest cluster of
    // each obstacle the circle's seed-0 run saw.
    let centre_paper = EvalConfig::on(
        base.perception,
        base.safety,
        ModelKind::CircleCentroid,
        Controller::Paper,
    );
    let centre_config = SimConfig {
        perception: centre_paper.perception,
        safety: centre_paper.safety,
        ..*base
    };
    let centre_runs = sim::run(world, &centre_config, &NoClock)?;
    if let Some(run) = centre_runs.first() {
        study.areas = report::area_rows(world, run, &PAPER_MODELS, &base.perception.fit);
    }
    // The grid: the two knobs that move the paper ellipse's ratio most.
    let mut ranked: Vec<(Knob, f64)> = Knob::ALL.iter().map(|&k| (k, study.spread(k))).collect();
    ranked.sort_by(|a, b| b.1.total_cmp(&a.1));
    if let [(kx, _), (ky, _), ..] = ranked[..] {
        let (xs, ys) = (kx.values(options.quick), ky.values(options.quick));
        let grid: Vec<Setting> = ys
            .iter()
            .flat_map(|&y| {
                xs.iter().map(move |&x| Setting {
                    sweep: Sweep::Grid,
                    knobs: vec![(kx, x), (ky, y)],
                    obstacles: None,
                })
            })
            .collect();
        let first = study.settings.len();
        let jobs = jobs(world, base, &grid, first, options.seeds);
        progress(&format!("study: grid over {} and {}", kx.name(), ky.name()));
        study
            .runs
            .extend(run_jobs(world, &jobs, options.threads, &tell("grid"))?);
        study.settings.extend(grid);
        study.grid = Some((kx, ky));
    }
    Ok(study)
}

/// `table2.csv`: one row per run (setting, model, seed).
pub fn csv(study: &Study) -> String {
    let n = study.obstacles;
    let mut out = String::from(
        "sweep,parameter,value,parameter2,value2,obstacles,model,seed,reached,contact,path_length_m,ratio_to_circle,time_s,min_clearance_m",
    );
    for k in 1..=n {
        let _ = write!(out, ",closest_obstacle{k}_m");
    }
    for k in 1..=n {
        let _ = write!(out, ",steer_obstacle{k}_rad");
    }
    out.push('\n');
    for run in &study.runs {
        let s = &study.settings[run.setting];
        let knob = |i: usize| {
            s.knobs
                .get(i)
                .map_or((String::new(), String::new()), |(k, v)| {
                    (k.name().to_string(), format!("{v}"))
                })
        };
        let ((p1, v1), (p2, v2)) = (knob(0), knob(1));
        let ratio = study
            .circle_of(run)
            .map_or(f64::NAN, |c| run.path_length_m / c.path_length_m);
        let _ = write!(
            out,
            "{},{p1},{v1},{p2},{v2},{},{},{},{},{},{:.6},{:.6},{:.3},{:.6}",
            s.sweep.name(),
            s.obstacles_label(),
            run.model.name(),
            run.seed,
            run.reached,
            run.contact,
            run.path_length_m,
            ratio,
            run.time_s,
            run.min_clearance_m
        );
        for c in run.closest_m.iter().chain(&run.steer_rad) {
            let _ = write!(out, ",{c:.6}");
        }
        out.push('\n');
    }
    out
}

/// A ratio as the tables show it: the median's difference from 1 in per cent, and the
/// seeds' range when they differ.
fn percent(r: &Ratio) -> String {
    if !r.median.is_finite() {
        return "-".into();
    }
    let pc = |x: f64| 100.0 * (x - 1.0);
    if (r.max - r.min).abs() < 5e-5 {
        format!("{:+.2}%", pc(r.median))
    } else {
        format!(
            "{:+.2}% [{:+.2}, {:+.2}]",
            pc(r.median),
            pc(r.min),
            pc(r.max)
        )
    }
}

/// `table2.md`: the centre against the paper's Table 2, the one-at-a-time sweeps, the grid
/// and what each obstacle costs.
pub fn markdown(study: &Study) -> String {
    let mut out = format!(
        "# Table 2 study: the paper's scene (`{}`) under the paper's controller\n\n\
         Path of each ellipse model over the circle baseline's (circle-centroid), in per cent: \
         the median over {} LiDAR noise seed(s), with the seeds' range in brackets where they \
         differ; negative is the paper's ordering (ellipse shorter). The paper's Table 2: \
         {:+.2}%. Every knob moves alone from the centre (the demo's values, marked *); the \
         others stay there.\n\n",
        study.world_name,
        study.seeds,
        100.0 * (PAPER_RATIO - 1.0)
    );
    if let Some(c) = study.centre_setting() {
        let _ = write!(
            out,
            "At the centre: circle {:.4} m, ellipse-paper {:.4} m ({}), ellipse-mvee {:.4} m ({}). \
             The paper: circle 1.9596 m, ellipse 1.9238 m.\n\n",
            study.median_path_m(c, ModelKind::CircleCentroid),
            study.median_path_m(c, ModelKind::EllipsePaper),
            percent(&study.ratio(c, ModelKind::EllipsePaper)),
            study.median_path_m(c, ModelKind::EllipseMvee),
            percent(&study.ratio(c, ModelKind::EllipseMvee)),
        );
    }
    out.push_str("## One knob at a time\n\n");
    for knob in Knob::ALL {
        let _ = write!(
            out,
            "### {} ({})\n\n| {} | circle path (m) | ellipse-paper path (m) | ellipse-paper vs circle | holds | ellipse-mvee vs circle | reached (circle/paper/mvee) | contacts (circle/paper/mvee) |\n|---|---|---|---|---|---|---|---|\n",
            knob.name(),
            knob.source(),
            knob.name()
        );
        for (s, value) in study.sweep_of(knob) {
            let star = if (value - study.centre_of(knob)).abs() < 1e-12 {
                "*"
            } else {
                ""
            };
            let paper = study.ratio(s, ModelKind::EllipsePaper);
            let _ = writeln!(
                out,
                "| {value}{star} | {:.4} | {:.4} | {} | {} | {} | {}/{}/{} | {}/{}/{} |",
                study.median_path_m(s, ModelKind::CircleCentroid),
                study.median_path_m(s, ModelKind::EllipsePaper),
                percent(&paper),
                if study.holds(s, ModelKind::EllipsePaper) {
                    "yes"
                } else {
                    "no"
                },
                percent(&study.ratio(s, ModelKind::EllipseMvee)),
                study.reached(s, ModelKind::CircleCentroid),
                study.reached(s, ModelKind::EllipsePaper),
                study.reached(s, ModelKind::EllipseMvee),
                study.contacts(s, ModelKind::CircleCentroid),
                study.contacts(s, ModelKind::EllipsePaper),
                study.contacts(s, ModelKind::EllipseMvee),
            );
        }
        out.push('\n');
    }
    if let Some((kx, ky)) = study.grid {
        let _ = write!(
            out,
            "## Grid: {} across, {} down (ellipse-paper vs circle)\n\nThe two knobs that move the ratio most. Cells where the paper's ordering holds (shorter, no contact) are in bold; contacts: runs of the paper's ellipse that touched an obstacle, of the seeds.\n\n| {} \\\\ {} |",
            kx.name(),
            ky.name(),
            ky.name(),
            kx.name()
        );
        let cells: Vec<(usize, f64, f64)> = study
            .settings
            .iter()
            .enumerate()
            .filter(|(_, s)| s.sweep == Sweep::Grid)
            .map(|(i, s)| (i, s.knobs[0].1, s.knobs[1].1))
            .collect();
        let mut xs: Vec<f64> = cells.iter().map(|c| c.1).collect();
        xs.dedup();
        xs.sort_by(f64::total_cmp);
        xs.dedup();
        for x in &xs {
            let _ = write!(out, " {x} |");
        }
        let _ = write!(out, "\n|---|{}\n", "---|".repeat(xs.len()));
        let mut last_y = f64::NAN;
        for &(i, _, y) in &cells {
            if y != last_y {
                if last_y.is_finite() {
                    out.push('\n');
                }
                let _ = write!(out, "| {y} |");
                last_y = y;
            }
            let r = study.ratio(i, ModelKind::EllipsePaper);
            let text = percent(&Ratio {
                min: r.median,
                max: r.median,
                ..r
            });
            let hits = study.contacts(i, ModelKind::EllipsePaper);
            let text = if hits > 0 {
                format!("{text} ({hits} contacts)")
            } else {
                text
            };
            if study.holds(i, ModelKind::EllipsePaper) {
                let _ = write!(out, " **{text}** |");
            } else {
                let _ = write!(out, " {text} |");
            }
        }
        out.push_str("\n\n");
    }
    let _ = write!(
        out,
        "## What each obstacle costs\n\n\
         The whole scene and each obstacle alone, at the centre and at c2 = {} (where the whole \
         scene shows the paper's ordering). Closest approach: of the wheel axis to the \
         obstacle's true outline, m (median over seeds). Steering: the turn the obstacle's \
         barrier row took from the heading reference (sum of |omega - omega_ref| * period over \
         the steps where that row held the answer), rad (median). The straight line from start \
         to goal is 1.697 m.\n\n\
         | setting | obstacles | model | path (m) | vs circle |",
        CONTRAST[0].1
    );
    for k in 1..=study.obstacles {
        let _ = write!(out, " closest {k} (m) | steer {k} (rad) |");
    }
    let _ = write!(
        out,
        "\n|---|---|---|---|---|{}\n",
        "---|---|".repeat(study.obstacles)
    );
    // The whole scene at each of the two settings, then its obstacles one by one.
    let mut scenes: Vec<usize> = Vec::new();
    for knobs in [Vec::new(), CONTRAST.to_vec()] {
        let whole = if knobs.is_empty() {
            study.centre_setting()
        } else {
            study
                .settings
                .iter()
                .position(|s| s.sweep == Sweep::OneAtATime && s.knobs == knobs)
        };
        scenes.extend(whole);
        scenes.extend(
            study
                .settings
                .iter()
                .enumerate()
                .filter(|(_, s)| s.sweep == Sweep::Obstacles && s.knobs == knobs)
                .map(|(i, _)| i),
        );
    }
    for s in scenes {
        for model in PAPER_MODELS {
            let median = |pick: &dyn Fn(&StudyRun) -> f64| {
                let mut v: Vec<f64> = study.runs_of(s, model).map(pick).collect();
                v.sort_by(f64::total_cmp);
                v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
            };
            let _ = write!(
                out,
                "| {} | {} | {} | {:.4} | {} |",
                study.setting_label(s),
                study.settings[s].obstacles_label(),
                model.name(),
                study.median_path_m(s, model),
                if model == ModelKind::CircleCentroid {
                    "-".into()
                } else {
                    percent(&study.ratio(s, model))
                }
            );
            for k in 0..study.obstacles {
                let _ = write!(
                    out,
                    " {:.3} | {:.3} |",
                    median(&|r| r.closest_m[k]),
                    median(&|r| r.steer_rad[k])
                );
            }
            out.push('\n');
        }
    }
    let d = study.d_safe_m;
    let _ = write!(
        out,
        "\n## The models' areas at the centre\n\nEvery model fitted to the largest cluster of each obstacle that the circle's seed-0 run saw ([`report::area_rows`]).\n\nWithout d_safe (the paper's Table 3):\n\n{}\nWith d_safe = {d:.3} m (Table 4):\n\n{}\n{}",
        report::area_table(&study.areas, 0.0),
        report::area_table(&study.areas, d),
        reach_table(study)
    );
    out
}

/// How far each model's barrier reaches at the centre's speed and CBF gain. Eqs. (9) and
/// (12) are `h = q(p + v u) - v^2 u'Mu` for the inflated model's quadratic form
/// `q(x) = x'Mx - 1` and the heading `u` (exact: `q` is quadratic), so every level set of `h`
/// is the model scaled by one factor on both axes. Two such factors, heading at the model's
/// short side (semi-axis `B = b + d_safe`):
///
/// - `h = 0`: the point one second ahead kept outside the model scaled by
///   `sqrt(1 + v^2 / B^2)`;
/// - where turning starts: head-on, `h_dot = -c2 h` first binds (the look-ahead left out) at
///   `y = L + sqrt(L^2 + B^2)` from the centre, `L = v / c2`: the model scaled by `y / B`.
///
/// Both grow as `B` shrinks, and they stretch the long axis as much: a thin model's barrier
/// reaches farther along its long axis than its area suggests.
fn reach_table(study: &Study) -> String {
    let d = study.d_safe_m;
    let v = study.centre_of(Knob::SpeedMps);
    let c2 = study.centre_of(Knob::CbfGain);
    let l = v / c2;
    let mut out = format!(
        "### How far each barrier reaches at v = {v} m/s, c2 = {c2}\n\n\
         Eqs. (9) and (12) are h = q(p + v u) - v^2 u'Mu, with q(x) = x'Mx - 1 the model inflated by d_safe and u the heading (exact, q being quadratic): every level set of h is the inflated model scaled by one factor on both axes. Heading at the model's short side (B = b + d_safe): h = 0 keeps the point 1 s ahead outside the model scaled by sqrt(1 + v^2/B^2) (look-ahead); and the barrier starts to turn the robot (h_dot = -c2 h binds, head-on, look-ahead left out) at L + sqrt(L^2 + B^2) from the centre, L = v/c2 = {l:.3} m, the model scaled by that over B (turn start). Reach: a + d_safe times the factor, how far along its long axis the barrier acts, m.\n\n\
         | obstacle | model | a + d_safe (m) | b + d_safe (m) | look-ahead scale | reach at h = 0 (m) | turn-start scale | reach where turning starts (m) |\n|---|---|---|---|---|---|---|---|\n"
    );
    for row in &study.areas {
        for (kind, e, _) in &row.models {
            let (a, b) = (e.a_m + d, e.b_m + d);
            let ahead = (1.0 + (v / b).powi(2)).sqrt();
            let turn = (l + (l * l + b * b).sqrt()) / b;
            let _ = writeln!(
                out,
                "| {} | {kind} | {a:.3} | {b:.3} | {ahead:.2} | {:.3} | {turn:.2} | {:.3} |",
                row.obstacle + 1,
                a * ahead,
                a * turn
            );
        }
    }
    out
}

/// The study's short summary for stdout: the centre, and where the ordering holds.
pub fn summary(study: &Study) -> String {
    let mut out = String::new();
    if let Some(c) = study.centre_setting() {
        let r = study.ratio(c, ModelKind::EllipsePaper);
        let _ = writeln!(
            out,
            "centre (the demo's values): ellipse-paper vs circle {} (paper {:+.2}%): the paper's ordering {}",
            percent(&r),
            100.0 * (PAPER_RATIO - 1.0),
            if study.holds(c, ModelKind::EllipsePaper) {
                "holds"
            } else {
                "does not hold"
            }
        );
    }
    for knob in Knob::ALL {
        let holding: Vec<String> = study
            .sweep_of(knob)
            .iter()
            .filter(|&&(s, _)| study.holds(s, ModelKind::EllipsePaper))
            .map(|&(s, v)| {
                format!(
                    "{v} ({})",
                    percent(&study.ratio(s, ModelKind::EllipsePaper))
                )
            })
            .collect();
        let _ = writeln!(
            out,
            "{}: holds at {}",
            knob.name(),
            if holding.is_empty() {
                "none".into()
            } else {
                holding.join(", ")
            }
        );
    }
    if let Some((kx, ky)) = study.grid {
        let (mut n, mut held) = (0, 0);
        for (i, s) in study.settings.iter().enumerate() {
            if s.sweep == Sweep::Grid {
                n += 1;
                held += usize::from(study.holds(i, ModelKind::EllipsePaper));
            }
        }
        let _ = writeln!(
            out,
            "grid {} x {}: holds in {held} of {n} cells",
            kx.name(),
            ky.name()
        );
    }
    out
}

/// Runs the study and writes `table2.csv`, `table2.md` and `table2.svg` into `out`.
pub fn table2_into(
    world: &World,
    base: &SimConfig,
    options: &StudyOptions,
    out: &Path,
    progress: &(dyn Fn(&str) + Sync),
) -> Result<(Study, Written), RunError> {
    let study = table2(world, base, options, progress)?;
    let mut written = Written::default();
    written.file(out.join("table2.csv"), &csv(&study))?;
    written.file(out.join("table2.md"), &markdown(&study))?;
    written.file(out.join("table2.svg"), &figures::study_svg(&study)?)?;
    Ok((study, written))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> World {
        World::open(Path::new("paper")).expect("the built-in paper world")
    }

    #[test]
    fn every_knob_reads_back_what_it_sets_and_leaves_the_others_alone() {
        let (world, base) = (paper(), SimConfig::default());
        for knob in Knob::ALL {
            for value in knob.values(false) {
                let setting = Setting {
                    sweep: Sweep::OneAtATime,
                    knobs: vec![(knob, value)],
                    obstacles: None,
                };
                let (w, c) = setting.apply(&world, &base);
                assert!((knob.get(&w, &c) - value).abs() < 1e-9, "{knob:?} {value}");
                for other in Knob::ALL.into_iter().filter(|k| *k != knob) {
                    let (before, after) = (other.get(&world, &base), other.get(&w, &c));
                    assert!((before - after).abs() < 1e-12, "{knob:?} moved {other:?}");
                }
                c.perception.validate().expect("valid perception");
                sim::safety_for(&w, &c).validate().expect("valid safety");
            }
        }
    }

    #[test]
    fn an_obstacle_scene_keeps_its_obstacles_shapes_and_materials_index_for_index() {
        let world = paper();
        let setting = Setting {
            sweep: Sweep::Obstacles,
            knobs: Vec::new(),
            obstacles: Some(vec![1]),
        };
        let (w, _) = setting.apply(&world, &SimConfig::default());
        assert_eq!(w.obstacles, vec![world.obstacles[1].clone()]);
        assert_eq!(w.shapes, vec![world.shapes[1].clone()]);
        assert_eq!(w.materials.len(), 1);
        assert_eq!(setting.obstacles_label(), "2");
        // Named by its index in the full scene: obstacle 2's centre (paper.toml) finds 1.
        assert_eq!(nearest_obstacle(&world, &w, [-0.52, 0.70]), Some(1));
    }
}
