//! The closed loop in one process: simulated scan -> perception -> safety QP -> command ->
//! physics, for every robot of a world, in lockstep (as fast as the planner answers).
//!
//! Pure but for the clock it is handed, which only measures the plan step: every file it
//! produces is a function of the world, the settings and the seed.

use crate::perception::{perceive_scan, ObstacleModel, PerceptionSettings, SensorMount};
use crate::safety::{safe_command, QpStatus, QpWorkspace, SafetySettings};
use nalgebra::Point2;
use proto::{Pose2, BURGER_ROBOT_FROM_SENSOR};
use robot_agent::sim::Simulator;
use robot_agent::world::World;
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

/// Measures the plan step; the binary passes a monotonic clock, tests a fake.
pub trait Stopwatch {
    fn now_ns(&mut self) -> u64;
}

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

fn status_name(s: &QpStatus) -> &'static str {
    match s {
        QpStatus::Solved => "solved",
        QpStatus::Infeasible => "infeasible",
        QpStatus::SolverError(_) => "solver-error",
        QpStatus::AtGoal => "at-goal",
    }
}

/// Runs every robot of `world` until each has reached its goal, collided, or run out of
/// time. Planning happens once per LiDAR period, on the scan of that instant, at the
/// robot's true pose (the simulator's odometry is perfect).
pub fn run(world: &World, config: &SimConfig, clock: &mut dyn Stopwatch) -> Vec<RobotRun> {
    let mut sim = Simulator::new(world.clone(), config.seed, config.physics_dt_s);
    let safety = safety_for(world, &config.safety);
    let mount = SensorMount {
        robot_from_sensor: BURGER_ROBOT_FROM_SENSOR,
    };
    let mut runs: Vec<RobotRun> = world
        .robots
        .iter()
        .map(|r| RobotRun {
            trace: Vec::new(),
            summary: RobotSummary {
                id: r.id.to_string(),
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
            },
            plan_ns: Vec::new(),
            qp_ns: Vec::new(),
            clusters: Vec::new(),
        })
        .collect();
    let mut workspaces: Vec<QpWorkspace> = world
        .robots
        .iter()
        .map(|_| QpWorkspace::default())
        .collect();
    let steps_per_scan = ((1.0 / world.lidar.rate_hz) / config.physics_dt_s)
        .round()
        .max(1.0) as usize;
    let max_ticks = (config.max_time_s * world.lidar.rate_hz).ceil() as usize;
    for _ in 0..max_ticks {
        let mut active = 0;
        for (i, run) in runs.iter_mut().enumerate() {
            if run.summary.reached || sim.robots[i].collided {
                sim.set_command(i, 0.0, 0.0);
                continue;
            }
            active += 1;
            let pose: Pose2 = sim.robots[i].pose;
            let scan = sim.scan(i);
            let start_ns = clock.now_ns();
            let percept = perceive_scan(&scan, &pose, &mount, &config.perception);
            let models: Vec<_> = percept
                .as_ref()
                .map(|p| p.clusters.iter().map(|c| c.model).collect())
                .unwrap_or_default();
            let qp_start_ns = clock.now_ns();
            let cmd = safe_command(
                &pose,
                world.robots[i].goal,
                &models,
                &safety,
                &mut workspaces[i],
            );
            let end_ns = clock.now_ns();
            run.plan_ns.push(end_ns.saturating_sub(start_ns));
            run.qp_ns.push(end_ns.saturating_sub(qp_start_ns));
            sim.set_command(i, cmd.v_mps, cmd.omega_radps);
            match cmd.status {
                QpStatus::Infeasible => run.summary.qp_infeasible += 1,
                QpStatus::SolverError(_) => run.summary.solver_errors += 1,
                QpStatus::AtGoal => {
                    run.summary.reached = true;
                    run.summary.time_s = sim.time_s;
                }
                QpStatus::Solved => {}
            }
            run.summary.fallbacks += usize::from(cmd.fallback);
            run.summary.steps += 1;
            if cmd.min_h.is_finite() {
                run.summary.min_h = run.summary.min_h.min(cmd.min_h);
            }
            run.trace.push(TraceRow {
                t: sim.time_s,
                x: pose.x_m,
                y: pose.y_m,
                theta: pose.theta_rad,
                v: cmd.v_mps,
                omega: cmd.omega_radps,
                omega_ref: cmd.omega_ref_radps,
                min_h: cmd.min_h,
                clf_v: cmd.clf_v,
                status: status_name(&cmd.status),
                fallback: cmd.fallback,
                clusters: models.len(),
                clearance_m: sim.clearance_m(i),
            });
            run.clusters.push(
                percept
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
                    .unwrap_or_default(),
            );
        }
        if active == 0 {
            break;
        }
        for _ in 0..steps_per_scan {
            sim.step();
        }
    }
    for (i, run) in runs.iter_mut().enumerate() {
        let r = &sim.robots[i];
        run.summary.collided = r.collided;
        run.summary.path_length_m = r.path_length_m;
        run.summary.min_clearance_m = r.min_clearance_m;
        if !run.summary.reached {
            run.summary.time_s = sim.time_s;
        }
    }
    runs
}
