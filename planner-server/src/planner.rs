//! One robot's plan step, the same in process and behind Zenoh: scan and pose in, perception,
//! the safety filter, a command and what was seen out. Pure but for the stopwatch it is
//! handed, which only measures.

use crate::perception::{Perceiver, Percept, PerceptionSettings, SensorMount};
use crate::safety::{
    barrier_for, safe_command, QpStatus, QpWorkspace, SafetyCommand, SafetySettings,
};
use nalgebra::Point2;
use proto::msg::ModelTelemetry;
use proto::{LaserScan, Pose2, BURGER_ROBOT_FROM_SENSOR};

/// Measures the plan step; binaries pass a monotonic clock, tests a fake.
pub trait Stopwatch {
    fn now_ns(&mut self) -> u64;
}

/// A monotonic stopwatch from the standard library, zero when made.
#[derive(Debug)]
pub struct MonotonicStopwatch(std::time::Instant);

impl Default for MonotonicStopwatch {
    fn default() -> Self {
        Self(std::time::Instant::now())
    }
}

impl Stopwatch for MonotonicStopwatch {
    fn now_ns(&mut self) -> u64 {
        u64::try_from(self.0.elapsed().as_nanos()).unwrap_or(u64::MAX)
    }
}

/// What one plan step produced.
#[derive(Clone, Debug)]
pub struct PlanStep {
    pub command: SafetyCommand,
    /// `None` when the scan could not be perceived (the settings were refused).
    pub percept: Option<Percept>,
    /// Perception plus safety filter.
    pub plan_ns: u64,
    /// The safety filter alone.
    pub qp_ns: u64,
}

impl PlanStep {
    /// The models as the wire carries them, each with its barrier value at `pose`.
    pub fn model_telemetry(&self, pose: &Pose2, safety: &SafetySettings) -> Vec<ModelTelemetry> {
        let Some(percept) = &self.percept else {
            return Vec::new();
        };
        percept
            .clusters
            .iter()
            .map(|c| {
                let e = &c.model.ellipse;
                ModelTelemetry {
                    center: [e.center.x, e.center.y],
                    a_m: e.a_m,
                    b_m: e.b_m,
                    phi_rad: e.phi_rad,
                    h: barrier_for(&c.model, pose, self.command.v_mps, safety).h,
                }
            })
            .collect()
    }
}

/// The wire name of a QP outcome.
pub fn status_name(s: &QpStatus) -> &'static str {
    match s {
        QpStatus::Solved => "solved",
        QpStatus::Infeasible => "infeasible",
        QpStatus::SolverError(_) => "solver-error",
        QpStatus::AtGoal => "at-goal",
    }
}

/// A robot's planner: its settings and the perception buffers and QP workspace it keeps from
/// scan to scan.
#[derive(Debug)]
pub struct RobotPlanner {
    pub perception: PerceptionSettings,
    pub safety: SafetySettings,
    pub mount: SensorMount,
    perceiver: Perceiver,
    workspace: QpWorkspace,
}

impl RobotPlanner {
    /// A planner for a TurtleBot3 Burger (its LiDAR mount).
    pub fn new(perception: PerceptionSettings, safety: SafetySettings) -> Self {
        Self {
            perception,
            safety,
            mount: SensorMount {
                robot_from_sensor: BURGER_ROBOT_FROM_SENSOR,
            },
            perceiver: Perceiver::default(),
            workspace: QpWorkspace::default(),
        }
    }

    /// Plans on `scan`, taken at `world_from_robot`, towards `goal` (world frame, m).
    pub fn plan(
        &mut self,
        scan: &LaserScan,
        world_from_robot: &Pose2,
        goal: [f64; 2],
        clock: &mut dyn Stopwatch,
    ) -> PlanStep {
        let start_ns = clock.now_ns();
        let percept = self
            .perceiver
            .perceive_scan(scan, world_from_robot, &self.mount, &self.perception)
            .ok();
        self.filter(percept, world_from_robot, goal, start_ns, clock)
    }

    /// Plans on obstacle points already in the world frame, the robot at `world_from_robot`.
    pub fn plan_points(
        &mut self,
        points_in_world: Vec<Point2<f64>>,
        world_from_robot: &Pose2,
        goal: [f64; 2],
        clock: &mut dyn Stopwatch,
    ) -> PlanStep {
        let start_ns = clock.now_ns();
        let percept = self
            .perceiver
            .perceive_points(points_in_world, &self.perception)
            .ok();
        self.filter(percept, world_from_robot, goal, start_ns, clock)
    }

    /// The safety filter on what perception found; `start_ns` is when perception began.
    fn filter(
        &mut self,
        percept: Option<Percept>,
        world_from_robot: &Pose2,
        goal: [f64; 2],
        start_ns: u64,
        clock: &mut dyn Stopwatch,
    ) -> PlanStep {
        let models: Vec<_> = percept
            .as_ref()
            .map(|p| p.clusters.iter().map(|c| c.model).collect())
            .unwrap_or_default();
        let qp_start_ns = clock.now_ns();
        let command = safe_command(
            world_from_robot,
            goal,
            &models,
            &self.safety,
            &mut self.workspace,
        );
        let end_ns = clock.now_ns();
        PlanStep {
            command,
            percept,
            plan_ns: end_ns.saturating_sub(start_ns),
            qp_ns: end_ns.saturating_sub(qp_start_ns),
        }
    }
}
