//! The closed loop in one process: simulated scan -> perception -> safety QP -> command ->
//! physics, for every robot of a world, in lockstep (as fast as the planner answers).
//!
//! Pure but for the clock it is handed, which only measures the plan step: every file it
//! produces is a function of the world, the settings and the seed.

use fleet_sim::sim::Simulator;
use fleet_sim::world::World;
use nalgebra::Point2;
use planner_core::perception::{ObstacleModel, PerceptionSettings};
use planner_core::planner::{status_name, PlanError, PlanStep, RobotPlanner};
use planner_core::safety::{Neighbour, QpStatus, SafetySettings};
use proto::{LaserScan, Pose2};
use serde::Serialize;

/// What a run needs besides the world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimConfig {
    pub perception: PerceptionSettings,
    /// Its `robot_radius_m` is replaced by the world's ([`safety_for`]).
    pub safety: SafetySettings,
    pub seed: u64,
    /// Physics step, s. Default 0.01.
    pub physics_dt_s: f64,
    /// A robot that has not reached its goal by then has failed. Default 60 s.
    pub max_time_s: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            perception: PerceptionSettings::default(),
            safety: SafetySettings::default(),
            seed: 0,
            physics_dt_s: 0.01,
            max_time_s: 60.0,
        }
    }
}

/// The safety settings a run of `world` uses: `safety` with the world's robot radius, so
/// that `d_safe` always matches the bodies the simulator checks for contact.
pub fn safety_for(world: &World, safety: &SafetySettings) -> SafetySettings {
    SafetySettings {
        robot_radius_m: world.robot_radius_m,
        ..*safety
    }
}

use proto::clock::Clock;

/// One planning step of one robot: a row of `<robot>.csv`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TraceRow {
    pub t: f64,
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
            },
            plan_ns: Vec::new(),
            qp_ns: Vec::new(),
            clusters: Vec::new(),
        }
    }

    /// Records one planning instant: at time `t` (s) the robot was at `pose` and drove
    /// `velocity` from then on; `step` is the plan behind it, `None` if none arrived.
    pub fn push_step(
        &mut self,
        t: f64,
        pose: &Pose2,
        step: Option<&PlanStep>,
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
            QpStatus::Infeasible => run.summary.qp_infeasible += 1,
            QpStatus::SolverError(_) => run.summary.solver_errors += 1,
            QpStatus::AtGoal => {
                run.summary.reached = true;
                run.summary.time_s = t;
            }
            QpStatus::SensorFault(_) => run.summary.sensor_faults += 1,
            QpStatus::Solved => {}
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
}

/// A scan due for planning: robot index, its true pose, the scan.
#[derive(Clone, Debug)]
pub struct DueScan {
    pub robot: usize,
    pub pose: Pose2,
    pub scan: LaserScan,
}

impl Lockstep {
    pub fn new(world: &World, config: &SimConfig) -> Self {
        let sim = Simulator::new(world.clone(), config.seed, config.physics_dt_s);
        let runs = world
            .robots
            .iter()
            .map(|r| RobotRun::new(r.id.to_string()))
            .collect();
        let steps_per_scan = ((1.0 / world.lidar.rate_hz) / config.physics_dt_s)
            .round()
            .max(1.0) as usize;
        let ticks_left = (config.max_time_s * world.lidar.rate_hz).ceil() as usize;
        Self {
            sim,
            runs,
            steps_per_scan,
            ticks_left,
        }
    }

    /// The scans of this tick, one per robot still under way (robots that are done are
    /// stopped). Empty when the run is over.
    pub fn due(&mut self) -> Vec<DueScan> {
        if self.ticks_left == 0 {
            return Vec::new();
        }
        let mut due = Vec::new();
        for i in 0..self.runs.len() {
            if self.runs[i].summary.reached || self.sim.robots[i].collided {
                self.sim.set_command(i, 0.0, 0.0);
                continue;
            }
            let pose = self.sim.robots[i].pose;
            let scan = self.sim.scan(i);
            due.push(DueScan {
                robot: i,
                pose,
                scan,
            });
        }
        due
    }

    /// Robot `i` moves with `(v_mps, omega_radps)` until its next scan; `step` is the plan
    /// that produced it, or `None` when no plan arrived (the command then is the agent's
    /// own: a held one or a stop).
    pub fn record(&mut self, due: &DueScan, step: Option<&PlanStep>, v_mps: f64, omega_radps: f64) {
        let i = due.robot;
        self.sim.set_command(i, v_mps, omega_radps);
        let clearance_m = self.sim.clearance_m(i);
        let t = self.sim.time_s;
        self.runs[i].push_step(t, &due.pose, step, (v_mps, omega_radps), clearance_m);
    }

    /// The other robots of the world as robot `i`'s planner knows them: their poses now and
    /// the commands they hold.
    pub fn neighbours(&self, i: usize) -> Vec<Neighbour> {
        self.sim
            .robots
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, r)| Neighbour {
                pose: r.pose,
                v_mps: r.command.0,
                omega_radps: r.command.1,
                age_s: 0.0,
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
        for _ in 0..self.steps_per_scan {
            self.sim.step();
        }
        self.ticks_left > 0
    }

    /// The runs, with the physics' figures filled in.
    pub fn finish(mut self) -> Vec<RobotRun> {
        for (i, run) in self.runs.iter_mut().enumerate() {
            let r = &self.sim.robots[i];
            run.summary.collided = r.collided;
            run.summary.path_length_m = r.path_length_m;
            run.summary.min_clearance_m = r.min_clearance_m;
            if !run.summary.reached {
                run.summary.time_s = self.sim.time_s;
            }
        }
        self.runs
    }
}

/// Runs every robot of `world` until each has reached its goal, collided, or run out of
/// time. Planning happens once per LiDAR period, on the scan of that instant, at the
/// robot's true pose (the simulator's odometry is perfect).
pub fn run(
    world: &World,
    config: &SimConfig,
    clock: &dyn Clock,
) -> Result<Vec<RobotRun>, PlanError> {
    let safety = safety_for(world, &config.safety);
    let mut planners = world
        .robots
        .iter()
        .map(|_| RobotPlanner::new(config.perception, safety))
        .collect::<Result<Vec<_>, _>>()?;
    let mut lockstep = Lockstep::new(world, config);
    loop {
        let due = lockstep.due();
        // Every robot of a tick plans on the same instant: the others' poses before any moves.
        let neighbours: Vec<Vec<Neighbour>> =
            due.iter().map(|d| lockstep.neighbours(d.robot)).collect();
        for (d, neighbours) in due.iter().zip(&neighbours) {
            let goal = world.robots[d.robot].goal;
            let step = planners[d.robot].plan(&d.scan, &d.pose, goal, neighbours, clock);
            let (v, omega) = (step.command.v_mps, step.command.omega_radps);
            lockstep.record(d, Some(&step), v, omega);
        }
        if !lockstep.advance(!due.is_empty()) {
            break;
        }
    }
    Ok(lockstep.finish())
}
