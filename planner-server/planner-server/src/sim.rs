//! The closed loop in one process: simulated scan -> perception -> safety QP -> command ->
//! physics, for every robot of a world, in lockstep (as fast as the planner answers).
//!
//! Pure but for the clock it is handed, which only measures the plan step: every file it
//! produces is a function of the world, the settings and the seed.

use crate::record::{PlanRecorder, StepRecord};
use crate::teleop;
use fleet_sim::geometry::Footprint;
use fleet_sim::profile::{Profile, ProfileName};
use fleet_sim::sim::Simulator;
use fleet_sim::world::World;
use nalgebra::Point2;
use planner_core::footprint::FootprintSpec;
use planner_core::perception::{ObstacleModel, PerceptionSettings};
use planner_core::planner::{status_name, PlanError, PlanStep, RobotPlanner};
use planner_core::safety::{
    Neighbour, Nominal, Odometry, Reference, SafetySettings, StepStatus, TimingSettings,
};
use proto::choice::Choice;
use proto::{LaserScan, Pose2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// What a run needs besides the world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimConfig {
    pub perception: PerceptionSettings,
    /// Its `robot_radius_m` is replaced by the world's, and its footprint by the world's
    /// robot's unless `footprint` says otherwise ([`safety_for`]).
    pub safety: SafetySettings,
    /// Where the footprint the planner keeps clear comes from. Default: the world's robot.
    pub footprint: FootprintSource,
    pub seed: u64,
    /// Physics step, s. Default 0.01.
    pub physics_dt_s: f64,
    /// A robot that has not reached its goal by then has failed. Default 60 s.
    pub max_time_s: f64,
    /// The real robot's timing and sensors the run has ([`Profile`]). Default: ideal.
    pub profile: Profile,
    /// What each robot's planner is handed: its goal, or a nominal command to filter.
    /// Default: the goal ([`NominalSource::None`]).
    pub nominal: NominalSource,
}

/// Where a simulated robot's reference comes from (`eval --nominal`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum NominalSource {
    /// None: goal mode, the planner drives each robot to its goal and says when it is there.
    #[default]
    None,
    /// Filter mode: each step's reference is [`teleop::teleop_nominal`], a joystick pointing
    /// the robot at its goal blind to obstacles, from the robot's true pose (a person sees the
    /// robot, not its odometry), and the planner filters it (`plan_toward` with
    /// [`Reference::Nominal`], `[safety.filter]`), as the live server filters a robot's
    /// nominal. The robot has reached its goal when the teleop lets go ([`teleop::arrived`]).
    Teleop,
}

impl Choice for NominalSource {
    const CHOICES: &'static [(Self, &'static str, &'static str)] = &[
        (
            Self::None,
            "none",
            "goal mode: the planner drives each robot to its goal",
        ),
        (
            Self::Teleop,
            "teleop",
            "filter mode: a joystick-like nominal aimed at the goal, blind to obstacles, through the safety filter",
        ),
    ];
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            perception: PerceptionSettings::default(),
            safety: SafetySettings::default(),
            footprint: FootprintSource::World,
            seed: 0,
            physics_dt_s: 0.01,
            max_time_s: 60.0,
            profile: Profile::ideal(),
            nominal: NominalSource::None,
        }
    }
}

/// Where a simulated run's footprint (the disc the clearance controller keeps clear,
/// `footprint_offset_m` and `footprint_radius_m`) comes from ([`safety_for`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FootprintSource {
    /// The world's robot ([`world_footprint`]): the planner plans for the body the simulator
    /// checks for contact. The default.
    #[default]
    World,
    /// `SimConfig::safety`'s own footprint: a settings file named one (`footprint`, or the
    /// `[safety]` footprint keys), and it wins over the world's robot, so that a planner set
    /// up for one robot can be simulated driving another on purpose.
    Settings,
}

impl FootprintSource {
    /// [`FootprintSource::Settings`] when `named` (the settings named a footprint), else
    /// [`FootprintSource::World`].
    pub fn named(named: bool) -> Self {
        if named {
            FootprintSource::Settings
        } else {
            FootprintSource::World
        }
    }
}

/// The footprint of `world`'s robots as a planner settings file would name it: each
/// TurtleBot3 model by its outline, the `disc` footprint as a disc of the world's
/// `robot_radius` about the wheel axis (offset 0).
pub fn world_footprint(world: &World) -> FootprintSpec {
    match world.footprint {
        Footprint::Burger => FootprintSpec::Burger,
        Footprint::Waffle => FootprintSpec::Waffle,
        Footprint::WafflePi => FootprintSpec::WafflePi,
        Footprint::Disc { radius_m } => FootprintSpec::Disc {
            offset_m: 0.0,
            radius_m,
        },
    }
}

/// The safety settings a run of `world` with `config` uses: `config.safety` with
///
/// - the world's robot radius as `robot_radius_m` (the paper's `d_safe`), so that it always
///   matches the world file;
/// - under the `ideal` profile, [`TimingSettings::INSTANT`] as the timing;
/// - the world's robot as the footprint ([`world_footprint`]'s disc): a world with
///   `footprint = "disc"` and `robot_radius = 0.25` plans with offset 0 and radius 0.25, a
///   Burger world with the Burger's disc, a Waffle world with the Waffle's; unless
///   `config.footprint` is [`FootprintSource::Settings`] (the settings file named a
///   footprint), whose disc, already in `config.safety`, then wins.
pub fn safety_for(world: &World, config: &SimConfig) -> SafetySettings {
    // An ideal robot's planner is told so: its scans are instants and its commands apply at
    // once. Every other profile is planned with the settings' own timing, as a real robot is.
    let timing = if config.profile.name == ProfileName::Ideal {
        TimingSettings::INSTANT
    } else {
        config.safety.timing
    };
    let safety = SafetySettings {
        robot_radius_m: world.robot_radius_m,
        timing,
        ..config.safety
    };
    match config.footprint {
        FootprintSource::World => world_footprint(world).applied_to(safety),
        FootprintSource::Settings => safety,
    }
}

/// The perception settings a run of `world` with `config` uses: `config.perception` with the
/// world's LiDAR model as `lidar` (its rated range narrows what each scan states: a world's
/// LDS-02 publishes `range_min = 0`, as its vendor driver does, and sees nothing under
/// 0.16 m), unless the settings already name a LiDAR, which then wins.
pub fn perception_for(world: &World, config: &SimConfig) -> PerceptionSettings {
    PerceptionSettings {
        lidar: config.perception.lidar.or(Some(world.lidar.model)),
        ..config.perception
    }
}

use proto::clock::Clock;

/// One planning step of one robot: a row of `<robot>.csv`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TraceRow {
    pub t: f64,
    /// The true pose.
    pub x: f64,
    pub y: f64,
    pub theta: f64,
    pub v: f64,
    pub omega: f64,
    pub omega_ref: f64,
    pub min_h: f64,
    pub clf_v: f64,
    pub status: &'static str,
    pub fallback: bool,
    pub clusters: usize,
    pub clearance_m: f64,
    /// The pose the robot believed (its odometry), which the planner was given.
    pub odom_x: f64,
    pub odom_y: f64,
    pub odom_theta: f64,
    /// The nominal command the step filtered (filter mode); NaN in goal mode.
    pub nominal_v: f64,
    pub nominal_omega: f64,
}

/// One robot's line of `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RobotSummary {
    pub id: String,
    pub reached: bool,
    pub collided: bool,
    pub time_s: f64,
    pub path_length_m: f64,
    pub min_clearance_m: f64,
    pub min_h: f64,
    pub steps: usize,
    pub qp_infeasible: usize,
    pub solver_errors: usize,
    pub fallbacks: usize,
    /// Always 0 in process: there is no network to be late on.
    pub deadline_misses: usize,
    /// Steps answered with a stop because the scan could not be trusted.
    pub sensor_faults: usize,
    /// The robot gave up on its goal (status `stuck`: no progress, recoveries included).
    pub stuck: bool,
    /// Recoveries (backing off and turning after no progress) the planner started.
    pub recoveries: usize,
    /// How far the true final pose is from the goal, m: under a profile with odometry drift
    /// a robot that believes it has arrived may not be there.
    pub goal_error_m: f64,
}

/// One cluster of one scan, kept for figures and the area tables.
#[derive(Clone, Debug, PartialEq)]
pub struct ClusterSnapshot {
    pub points: Vec<Point2<f64>>,
    pub hull: Vec<Point2<f64>>,
    pub model: ObstacleModel,
}

/// A robot's run: its trace, its summary, the step times (ns, not deterministic) and the
/// clusters of every scan.
#[derive(Clone, Debug)]
pub struct RobotRun {
    pub trace: Vec<TraceRow>,
    pub summary: RobotSummary,
    /// Perception plus safety filter, per step.
    pub plan_ns: Vec<u64>,
    /// The safety filter alone (barriers and QP), per step.
    pub qp_ns: Vec<u64>,
    pub clusters: Vec<Vec<ClusterSnapshot>>,
}

impl RobotRun {
    /// An empty run of robot `id`.
    pub fn new(id: String) -> Self {
        RobotRun {
            trace: Vec::new(),
            summary: RobotSummary {
                id,
                reached: false,
                collided: false,
                time_s: 0.0,
                path_length_m: 0.0,
                min_clearance_m: f64::INFINITY,
                min_h: f64::INFINITY,
                steps: 0,
                qp_infeasible: 0,
                solver_errors: 0,
                fallbacks: 0,
                deadline_misses: 0,
                sensor_faults: 0,
                stuck: false,
                recoveries: 0,
                goal_error_m: f64::NAN,
            },
            plan_ns: Vec::new(),
            qp_ns: Vec::new(),
            clusters: Vec::new(),
        }
    }

    /// Records one planning instant: at time `t` (s) the robot was at `pose` and drove
    /// `velocity` from then on; `step` is the plan behind it, `None` if none arrived, and
    /// `nominal` the command it filtered, in filter mode. `pose` is the true pose, `odom` the
    /// one the planner was given.
    #[allow(clippy::too_many_arguments)]
    pub fn push_step(
        &mut self,
        t: f64,
        pose: &Pose2,
        odom: &Pose2,
        step: Option<&PlanStep>,
        nominal: Option<Nominal>,
        velocity: (f64, f64),
        clearance_m: f64,
    ) {
        let run = self;
        run.summary.steps += 1;
        // The row of a step without a command; a command fills in its own fields below.
        let mut row = TraceRow {
            t,
            x: pose.x_m,
            y: pose.y_m,
            theta: pose.theta_rad,
            v: velocity.0,
            omega: velocity.1,
            omega_ref: f64::NAN,
            min_h: f64::NAN,
            clf_v: f64::NAN,
            status: "no-command",
            fallback: false,
            clusters: 0,
            clearance_m,
            odom_x: odom.x_m,
            odom_y: odom.y_m,
            odom_theta: odom.theta_rad,
            nominal_v: nominal.map_or(f64::NAN, |n| n.v_mps),
            nominal_omega: nominal.map_or(f64::NAN, |n| n.omega_radps),
        };
        let Some(step) = step else {
            run.summary.deadline_misses += 1;
            run.trace.push(row);
            run.clusters.push(Vec::new());
            return;
        };
        let cmd = &step.command;
        run.plan_ns.push(step.plan_ns);
        run.qp_ns.push(step.qp_ns);
        match cmd.status {
            StepStatus::Infeasible => run.summary.qp_infeasible += 1,
            StepStatus::SolverError(_) => run.summary.solver_errors += 1,
            StepStatus::AtGoal => {
                run.summary.reached = true;
                run.summary.time_s = t;
            }
            StepStatus::SensorFault(_) => run.summary.sensor_faults += 1,
            StepStatus::Stuck => run.summary.stuck = true,
            StepStatus::Solved => {}
        }
        run.summary.fallbacks += usize::from(cmd.fallback);
        if cmd.min_h.is_finite() {
            run.summary.min_h = run.summary.min_h.min(cmd.min_h);
        }
        let clusters: Vec<ClusterSnapshot> = step
            .percept
            .as_ref()
            .map(|p| {
                p.clusters
                    .iter()
                    .map(|c| ClusterSnapshot {
                        points: c.members.iter().map(|&k| p.points[k as usize]).collect(),
                        hull: c.hull.clone(),
                        model: c.model,
                    })
                    .collect()
            })
            .unwrap_or_default();
        row.omega_ref = cmd.omega_ref_radps;
        row.min_h = cmd.min_h;
        row.clf_v = cmd.clf_v;
        row.status = status_name(&cmd.status);
        row.fallback = cmd.fallback;
        row.clusters = clusters.len();
        run.trace.push(row);
        run.clusters.push(clusters);
    }
}

/// The lockstep loop with the planner left out, so that the same bookkeeping serves the
/// in-process run ([`run`]) and the run over Zenoh: each tick, [`Lockstep::due`] gives the
/// scans to plan on, [`Lockstep::record`] takes each answer, [`Lockstep::advance`] moves the
/// physics one LiDAR period.
#[derive(Debug)]
pub struct Lockstep {
    pub sim: Simulator,
    runs: Vec<RobotRun>,
    steps_per_scan: usize,
    ticks_left: usize,
    /// Per robot: the answer on its way to the base, `(applies at s, v, omega)`.
    pending: Vec<Option<(f64, f64, f64)>>,
    /// Per robot: when the command the base holds took effect, s.
    applied_at_s: Vec<f64>,
    /// Draws the answers' delays and losses (the profile's), apart from the LiDAR's noise.
    delay_rng: ChaCha8Rng,
    /// In filter mode, the settings the teleop drives by ([`NominalSource::Teleop`]).
    teleop: Option<SafetySettings>,
}

/// A scan due for planning: robot index, the pose and velocity the planner is given (the
/// robot's odometry), the true pose, the scan.
#[derive(Clone, Debug)]
pub struct DueScan {
    pub robot: usize,
    pub pose: Pose2,
    /// `(v, omega)` as the wheels measure it.
    pub velocity: (f64, f64),
    pub true_pose: Pose2,
    pub scan: LaserScan,
    /// The robot's nominal command, in filter mode ([`NominalSource::Teleop`]).
    pub nominal: Option<Nominal>,
}

impl DueScan {
    /// The odometry the planner is given, stamped `stamp_ns` (the scan's instant).
    pub fn odometry(&self, stamp_ns: u64) -> Odometry {
        Odometry {
            pose: self.pose,
            v_mps: self.velocity.0,
            omega_radps: self.velocity.1,
            stamp_ns,
        }
    }

    /// What the planner plans towards: the nominal in filter mode, else `goal`.
    pub fn reference(&self, goal: [f64; 2]) -> Reference {
        self.nominal
            .map_or(Reference::Goal(goal), Reference::Nominal)
    }
}

impl Lockstep {
    pub fn new(world: &World, config: &SimConfig) -> Self {
        let sim = Simulator::with_profile(
            world.clone(),
            config.seed,
            config.physics_dt_s,
            config.profile,
        );
        let world = &sim.world;
        let runs: Vec<RobotRun> = world
            .robots
            .iter()
            .map(|r| RobotRun::new(r.id.to_string()))
            .collect();
        let steps_per_scan = ((1.0 / world.lidar.rate_hz) / config.physics_dt_s)
            .round()
            .max(1.0) as usize;
        let ticks_left = (config.max_time_s * world.lidar.rate_hz).ceil() as usize;
        let robots = runs.len();
        let teleop = (config.nominal == NominalSource::Teleop).then(|| safety_for(world, config));
        Self {
            sim,
            runs,
            steps_per_scan,
            ticks_left,
            pending: vec![None; robots],
            applied_at_s: vec![0.0; robots],
            delay_rng: ChaCha8Rng::seed_from_u64(config.seed ^ 0xde1a_7ed0_c0de_0001),
            teleop,
        }
    }

    /// The scans of this tick, one per robot still under way (robots that are done are
    /// stopped), each with its nominal in filter mode. Empty when the run is over.
    ///
    /// In filter mode a robot the teleop has brought to its goal ([`teleop::arrived`], at its
    /// true pose) has reached it now, and is stopped.
    pub fn due(&mut self) -> Vec<DueScan> {
        if self.ticks_left == 0 {
            return Vec::new();
        }
        let mut due = Vec::new();
        for i in 0..self.runs.len() {
            // A robot that gave up (`stuck`) stays stopped: its planner has stopped it.
            let done = &self.runs[i].summary;
            if done.reached || done.stuck || self.sim.robots[i].collided {
                self.sim.set_command(i, 0.0, 0.0);
                continue;
            }
            let r = &self.sim.robots[i];
            let (pose, true_pose) = (r.odom, r.pose);
            let goal = self.sim.world.robots[i].goal;
            let nominal = match &self.teleop {
                Some(s) if teleop::arrived(&true_pose, goal, s) => {
                    let t = self.sim.time_s;
                    let done = &mut self.runs[i].summary;
                    (done.reached, done.time_s) = (true, t);
                    self.sim.set_command(i, 0.0, 0.0);
                    continue;
                }
                Some(s) => Some(teleop::teleop_nominal(&true_pose, goal, s)),
                None => None,
            };
            let velocity = self.sim.odometry_velocity(i);
            let scan = self.sim.scan(i);
            due.push(DueScan {
                robot: i,
                pose,
                velocity,
                true_pose,
                scan,
                nominal,
            });
        }
        due
    }

    /// Robot `i` moves with `(v_mps, omega_radps)` until its next scan; `step` is the plan
    /// that produced it, or `None` when no plan arrived (the command then is the agent's
    /// own: a held one or a stop).
    ///
    /// Under a profile with a delay, the command reaches the base after a delay drawn from
    /// it, or never (lost); until then the base keeps what it has, for at most the hold.
    pub fn record(&mut self, due: &DueScan, step: Option<&PlanStep>, v_mps: f64, omega_radps: f64) {
        let i = due.robot;
        let t = self.sim.time_s;
        match self.sim.profile().delay {
            None => self.sim.set_command(i, v_mps, omega_radps),
            Some(delay) => {
                if self.delay_rng.random::<f64>() >= delay.lost_fraction {
                    let delay_ms = self.delay_rng.random_range(delay.min_ms..=delay.max_ms);
                    self.pending[i] = Some((t + delay_ms * 1e-3, v_mps, omega_radps));
                }
            }
        }
        let clearance_m = self.sim.clearance_m(i);
        self.runs[i].push_step(
            t,
            &due.true_pose,
            &due.pose,
            step,
            due.nominal,
            (v_mps, omega_radps),
            clearance_m,
        );
    }

    /// The other robots of the world as robot `i`'s planner knows them: the poses and speeds
    /// their odometry reports now.
    pub fn neighbours(&self, i: usize) -> Vec<Neighbour> {
        (0..self.sim.robots.len())
            .filter(|j| *j != i)
            .map(|j| {
                let (v_mps, omega_radps) = self.sim.odometry_velocity(j);
                Neighbour {
                    pose: self.sim.robots[j].odom,
                    v_mps,
                    omega_radps,
                    age_s: 0.0,
                    id: j as u64,
                    uncertainty_m: 0.0,
                }
            })
            .collect()
    }

    /// Moves the physics on by one LiDAR period; false when nothing is left to run.
    pub fn advance(&mut self, had_due: bool) -> bool {
        if !had_due || self.ticks_left == 0 {
            self.ticks_left = 0;
            return false;
        }
        self.ticks_left -= 1;
        let hold_s = self.sim.profile().hold_ms * 1e-3;
        let delayed = self.sim.profile().delay.is_some();
        for _ in 0..self.steps_per_scan {
            if delayed {
                let now_s = self.sim.time_s;
                for i in 0..self.pending.len() {
                    if let Some((at_s, v, omega)) = self.pending[i] {
                        if at_s <= now_s {
                            self.sim.set_command(i, v, omega);
                            self.applied_at_s[i] = now_s;
                            self.pending[i] = None;
                        }
                    }
                    // The agent's hold: no newer command in time, and the base is stopped.
                    if now_s - self.applied_at_s[i] > hold_s {
                        self.sim.set_command(i, 0.0, 0.0);
                    }
                }
            }
            self.sim.step();
        }
        self.ticks_left > 0
    }

    /// The runs, with the physics' figures filled in.
    pub fn finish(mut self) -> Vec<RobotRun> {
        let goals: Vec<[f64; 2]> = self.sim.world.robots.iter().map(|r| r.goal).collect();
        for (i, run) in self.runs.iter_mut().enumerate() {
            let r = &self.sim.robots[i];
            run.summary.collided = r.collided;
            run.summary.path_length_m = r.path_length_m;
            run.summary.min_clearance_m = r.min_clearance_m;
            run.summary.goal_error_m = (r.pose.x_m - goals[i][0]).hypot(r.pose.y_m - goals[i][1]);
            if !run.summary.reached {
                run.summary.time_s = self.sim.time_s;
            }
        }
        self.runs
    }
}

/// Runs every robot of `world` until each has reached its goal, collided, or run out of
/// time. Planning happens once per LiDAR period, on the scan of that instant, at the pose
/// the robot's odometry reports (the true pose under the ideal profile); the profile's
/// delays, hold, acceleration and skew apply ([`Lockstep`]).
pub fn run(
    world: &World,
    config: &SimConfig,
    clock: &dyn Clock,
) -> Result<Vec<RobotRun>, PlanError> {
    run_recorded(world, config, clock, None).map_err(|e| match e {
        RecordedRunError::Plan(e) => e,
        RecordedRunError::Record(_) => unreachable!("nothing is recorded"),
    })
}

/// Why a recorded run stopped.
#[derive(Debug, thiserror::Error)]
pub enum RecordedRunError {
    #[error(transparent)]
    Plan(#[from] PlanError),
    #[error(transparent)]
    Record(#[from] fleet_record::RecordError),
}

/// [`run`], writing every plan step to `recorder` ([`crate::record`]) when one is given.
pub fn run_recorded(
    world: &World,
    config: &SimConfig,
    clock: &dyn Clock,
    mut recorder: Option<&mut PlanRecorder>,
) -> Result<Vec<RobotRun>, RecordedRunError> {
    let world = &config.profile.world(world.clone());
    let safety = safety_for(world, config);
    let perception = perception_for(world, config);
    let mut planners = world
        .robots
        .iter()
        .map(|_| RobotPlanner::new(perception, safety))
        .collect::<Result<Vec<_>, _>>()?;
    let mut lockstep = Lockstep::new(world, config);
    loop {
        let due = lockstep.due();
        // Every robot of a tick plans on the same instant: the others' poses before any moves.
        let neighbours: Vec<Vec<Neighbour>> =
            due.iter().map(|d| lockstep.neighbours(d.robot)).collect();
        for (d, neighbours) in due.iter().zip(&neighbours) {
            let goal = world.robots[d.robot].goal;
            let stamp_ns = (lockstep.sim.time_s * 1e9).round() as u64;
            let odom = d.odometry(stamp_ns);
            // The reference the live server would plan towards: the goal, or the nominal.
            let reference = d.reference(goal);
            let step = planners[d.robot]
                .plan_toward(&d.scan, &odom, reference, neighbours, stamp_ns, clock);
            if let Some(recorder) = recorder.as_deref_mut() {
                let record = StepRecord {
                    robot: world.robots[d.robot].id.as_str(),
                    stamp_ns,
                    scan: &d.scan,
                    odometry: &odom,
                    reference,
                    neighbours,
                    step: &step,
                    sent: true,
                };
                recorder.record(&record, &planners[d.robot])?;
            }
            let (v, omega) = (step.command.v_mps, step.command.omega_radps);
            lockstep.record(d, Some(&step), v, omega);
        }
        if !lockstep.advance(!due.is_empty()) {
            break;
        }
    }
    let mut runs = lockstep.finish();
    for (run, planner) in runs.iter_mut().zip(&planners) {
        run.summary.recoveries = usize::try_from(planner.recoveries()).unwrap_or(usize::MAX);
    }
    Ok(runs)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::clock::NoClock;
    use std::path::Path;

    /// A robot from (0, 0) to (2, 0) past the end of a wall across its way (x = 1, from
    /// y = -1 up to y = 0.15), with `footprint` and `robot_radius` set in the file.
    fn wall_world(footprint_lines: &str) -> World {
        let text = format!(
            r#"
name = "wall"
{footprint_lines}
[[obstacles]]
kind = "rect"
center = [1.0, -0.425]
size = [0.1, 1.15]
[[robots]]
id = "r"
start = [0.0, 0.0, 0.0]
goal = [2.0, 0.0]
"#
        );
        World::from_toml(Path::new("wall.toml"), &text).expect("valid world")
    }

    /// A profile with only a fixed delay of `delay_ms` and answers lost with `lost_fraction`.
    fn delay_only(delay_ms: f64, lost_fraction: f64) -> Profile {
        Profile {
            delay: Some(fleet_sim::profile::CommandDelay {
                min_ms: delay_ms,
                max_ms: delay_ms,
                lost_fraction,
            }),
            ..Profile::ideal()
        }
    }

    #[test]
    fn an_answer_reaches_the_base_after_its_delay_and_a_lost_one_is_ridden_on_the_hold() {
        let world = wall_world("");
        let config = SimConfig {
            profile: delay_only(100.0, 0.0),
            ..SimConfig::default()
        };
        let mut lockstep = Lockstep::new(&world, &config);
        let due = lockstep.due();
        lockstep.record(&due[0], None, 0.2, 0.0);
        assert!(lockstep.advance(true));
        // 0.1 s at rest, then 0.1 s at 0.2 m/s.
        let x_m = lockstep.sim.robots[0].pose.x_m;
        assert!((x_m - 0.02).abs() < 0.003, "{x_m}");
        // No answer to the next scans: the base keeps the last command for the agent's hold
        // (0.3 s after it took effect at 0.1 s), then stops.
        for _ in 0..3 {
            assert_eq!(lockstep.due().len(), 1);
            lockstep.advance(true);
        }
        let r = &lockstep.sim.robots[0];
        assert!((r.pose.x_m - 0.06).abs() < 0.003, "{:?}", r.pose);
        assert_eq!(r.command, (0.0, 0.0));
    }

    fn disc_of(s: &SafetySettings) -> (f64, f64) {
        (s.footprint_offset_m, s.footprint_radius_m)
    }

    #[test]
    fn the_worlds_robot_sets_the_footprint_unless_the_settings_named_one() {
        let config = SimConfig::default();
        let disc = wall_world("footprint = \"disc\"\nrobot_radius = 0.25");
        assert_eq!(disc_of(&safety_for(&disc, &config)), (0.0, 0.25));
        assert_eq!(safety_for(&disc, &config).robot_radius_m, 0.25);
        let burger = wall_world("");
        assert_eq!(disc_of(&safety_for(&burger, &config)), (-0.0233, 0.1054));
        // The ideal profile's robot is instant: all else is the defaults.
        assert_eq!(
            safety_for(&burger, &config),
            SafetySettings {
                timing: TimingSettings::INSTANT,
                ..SafetySettings::default()
            }
        );
        let real = SimConfig {
            profile: Profile::named(ProfileName::Lds01),
            ..SimConfig::default()
        };
        assert_eq!(safety_for(&burger, &real), SafetySettings::default());
        let waffle = wall_world("footprint = \"waffle\"");
        assert_eq!(disc_of(&safety_for(&waffle, &config)), (-0.064, 0.1881));
        let pi = wall_world("footprint = \"waffle-pi\"");
        assert_eq!(disc_of(&safety_for(&pi, &config)), (-0.064, 0.1881));
        // Named in the settings: theirs, whatever the world's robot.
        let named = SimConfig {
            safety: FootprintSpec::Waffle.applied_to(SafetySettings::default()),
            footprint: FootprintSource::Settings,
            ..SimConfig::default()
        };
        assert_eq!(disc_of(&safety_for(&disc, &named)), (-0.064, 0.1881));
        assert_eq!(safety_for(&disc, &named).robot_radius_m, 0.25);
    }

    #[test]
    fn a_disc_worlds_planner_keeps_its_radius_and_margin_off_the_wall() {
        let world = wall_world("footprint = \"disc\"\nrobot_radius = 0.25");
        let config = SimConfig {
            max_time_s: 40.0,
            ..SimConfig::default()
        };
        let runs = run(&world, &config, &NoClock).expect("valid settings");
        let s = &runs[0].summary;
        assert!(s.reached && !s.collided, "{s:?}");
        // The simulator judges the 0.25 m disc itself, which the planner kept clear: its
        // barrier held the disc's centre 0.25 + 0.03 m off the models (min h >= 0).
        assert!(s.min_clearance_m > 0.01 && s.min_h >= 0.0, "{s:?}");
    }

    /// A closed room (x from -1 to 3, y within 1.5) cut in two at x = 1 by a wall with a
    /// 0.4 m gap on the straight line to the goal, the only way through: wide enough for a
    /// Burger's disc and its margins (2 x 0.135 m), not for a 0.25 m one (2 x 0.28 m).
    const GATE: &str = r#"
[[obstacles]]
kind = "rect"
center = [1.0, 0.85]
size = [0.1, 1.3]
[[obstacles]]
kind = "rect"
center = [1.0, -0.85]
size = [0.1, 1.3]
[[obstacles]]
kind = "rect"
center = [1.0, 1.55]
size = [4.2, 0.1]
[[obstacles]]
kind = "rect"
center = [1.0, -1.55]
size = [4.2, 0.1]
[[obstacles]]
kind = "rect"
center = [-1.05, 0.0]
size = [0.1, 3.2]
[[obstacles]]
kind = "rect"
center = [3.05, 0.0]
size = [0.1, 3.2]
[[robots]]
id = "r"
start = [0.0, 0.0, 0.0]
goal = [2.0, 0.0]
"#;

    #[test]
    fn a_disc_robot_planned_as_its_own_size_keeps_out_of_a_gate_too_narrow_for_it() {
        let world = World::from_toml(
            Path::new("gate.toml"),
            &format!("name = \"gate\"\nfootprint = \"disc\"\nrobot_radius = 0.25\n{GATE}"),
        )
        .expect("valid world");
        let config = SimConfig {
            max_time_s: 30.0,
            ..SimConfig::default()
        };
        let runs = run(&world, &config, &NoClock).expect("valid settings");
        let s = &runs[0].summary;
        // It cannot reach the goal; it never touches a wall trying.
        assert!(
            !s.reached && !s.collided && s.min_clearance_m > 0.01,
            "{s:?}"
        );
        // Planned as a Burger (a settings file naming the Burger on purpose), the same robot
        // takes the gap and its 0.25 m body meets the walls.
        let as_burger = SimConfig {
            footprint: FootprintSource::Settings,
            ..config
        };
        let runs = run(&world, &as_burger, &NoClock).expect("valid settings");
        let s = &runs[0].summary;
        assert!(s.collided, "{s:?}");
    }

    /// In filter mode, a robot from (0, 0) turned 0.3 rad away from its goal at (2.5, 0), in
    /// a world of one wall (a rectangle of `size` at `center`).
    fn teleop_run(center: [f64; 2], size: [f64; 2]) -> RobotRun {
        let text = format!(
            r#"
name = "teleop"
[[obstacles]]
kind = "rect"
center = {center:?}
size = {size:?}
[[robots]]
id = "r"
start = [0.0, 0.0, 0.3]
goal = [2.5, 0.0]
"#
        );
        let world = World::from_toml(Path::new("teleop.toml"), &text).expect("valid world");
        let config = SimConfig {
            nominal: NominalSource::Teleop,
            max_time_s: 30.0,
            ..SimConfig::default()
        };
        let mut runs = run(&world, &config, &NoClock).expect("valid settings");
        runs.remove(0)
    }

    /// `(|dv|, |domega|)` of each step: the command against the nominal it filtered.
    fn changes(run: &RobotRun) -> Vec<(f64, f64)> {
        run.trace
            .iter()
            .map(|t| {
                assert!(t.nominal_v.is_finite(), "a step without a nominal: {t:?}");
                ((t.v - t.nominal_v).abs(), (t.omega - t.nominal_omega).abs())
            })
            .collect()
    }

    /// A wall 2 m long square across the way, its face 0.95 m ahead: the teleop drives
    /// straight at it, and the filter stops the robot short of it (it never gets round: the
    /// teleop keeps pointing it through the wall).
    #[test]
    fn a_teleop_nominal_at_a_wall_across_the_way_is_changed_and_never_touches_it() {
        let run = teleop_run([1.0, 0.0], [0.1, 2.0]);
        let s = &run.summary;
        assert!(!s.collided && !s.reached, "{s:?}");
        assert!(s.min_clearance_m > 0.01, "{s:?}");
        let changes = changes(&run);
        let changed = changes
            .iter()
            .filter(|(dv, dw)| *dv > 1e-6 || *dw > 1e-6)
            .count();
        // Full speed ahead, unchanged while the wall is far; held back once it is near.
        assert!(changes[0] == (0.0, 0.0), "{:?}", run.trace[0]);
        assert!(changed > 10, "{changed} of {} steps changed", changes.len());
        assert!(
            run.trace.iter().all(|t| t.x < 0.95),
            "went through the wall"
        );
    }

    /// Nothing in the way (a wall behind the start, so that the LiDAR has seen something): the
    /// filter passes every nominal as it is, and the teleop brings the robot to its goal.
    #[test]
    fn in_open_space_a_teleop_nominal_passes_unchanged_to_the_goal() {
        let run = teleop_run([-1.3, 0.0], [0.05, 1.5]);
        let s = &run.summary;
        assert!(s.reached && !s.collided, "{s:?}");
        assert!(
            s.goal_error_m <= SafetySettings::default().goal_tolerance_m + 0.01,
            "{s:?}"
        );
        for (k, (dv, dw)) in changes(&run).into_iter().enumerate() {
            assert!(dv <= 1e-6 && dw <= 1e-6, "step {k}: {:?}", run.trace[k]);
        }
        // It turned towards the goal (it started 0.3 rad off), and drove.
        assert!(
            run.trace.iter().any(|t| t.nominal_omega < -0.1),
            "never turned"
        );
        assert!(s.steps > 50, "{s:?}");
    }
}
