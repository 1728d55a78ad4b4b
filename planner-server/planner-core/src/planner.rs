//! One robot's plan step, the same in process and behind Zenoh: scan and pose in, perception,
//! the safety filter, a command and what was seen out. Pure but for the clock it is handed,
//! which only measures.

use crate::fleet_view::{FleetView, ViewSettings};
use crate::memory::{Exclusion, LocalMemory, View};
use crate::perception::{
    ObstacleModel, Perceiver, Percept, PerceptionError, PerceptionSettings, SensorMount, Sweep,
    NOISE,
};
use crate::safety::clearance::body_center;
use crate::safety::timing::{self, Motion};
use crate::safety::{
    barrier_value, plan_command, sensor_fault_stop, Controller, Neighbour, Odometry, Reference,
    SafetyCommand, SafetyError, SafetySettings, SafetyWorkspace, Scene, StepStatus,
};
use nalgebra::Point2;
use proto::clock::Clock;
use proto::msg::{ModelTelemetry, PlanStatus};
use proto::{burger, LaserScan, Pose2};

/// Why a planner could not be made: its settings, named by field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error(transparent)]
    Perception(#[from] PerceptionError),
    #[error(transparent)]
    Safety(#[from] SafetyError),
}

/// What one plan step produced.
#[derive(Clone, Debug)]
pub struct PlanStep {
    pub command: SafetyCommand,
    /// `None` on a sensor fault (the scan was not perceived).
    pub percept: Option<Percept>,
    /// Perception plus safety filter.
    pub plan_ns: u64,
    /// The safety filter alone.
    pub qp_ns: u64,
}

impl PlanStep {
    /// The models as the wire carries them (pieces where clusters were split), each with its
    /// barrier value at `pose`.
    pub fn model_telemetry(&self, pose: &Pose2, safety: &SafetySettings) -> Vec<ModelTelemetry> {
        let Some(percept) = &self.percept else {
            return Vec::new();
        };
        percept
            .obstacle_models()
            .map(|m| {
                let e = &m.ellipse;
                ModelTelemetry {
                    center: [e.center.x, e.center.y],
                    a_m: e.a_m,
                    b_m: e.b_m,
                    phi_rad: e.phi_rad,
                    h: barrier_value(m, pose, self.command.v_mps, safety),
                }
            })
            .collect()
    }
}

/// A QP outcome as the wire carries it (without its reason text).
pub fn wire_status(s: &StepStatus) -> PlanStatus {
    match s {
        StepStatus::Solved => PlanStatus::Solved,
        StepStatus::Infeasible => PlanStatus::Infeasible,
        StepStatus::SolverError(_) => PlanStatus::SolverError,
        StepStatus::AtGoal => PlanStatus::AtGoal,
        StepStatus::SensorFault(_) => PlanStatus::SensorFault,
        StepStatus::Stuck => PlanStatus::Stuck,
    }
}

/// The name of a QP outcome: [`PlanStatus::name`] of its [`wire_status`].
pub fn status_name(s: &StepStatus) -> &'static str {
    wire_status(s).name()
}

/// A robot's planner: its settings, validated once, and what it keeps from scan to scan: the
/// perception buffers, the local world model ([`crate::memory`]) and the QP workspace.
#[derive(Debug)]
pub struct RobotPlanner {
    perception: PerceptionSettings,
    safety: SafetySettings,
    pub mount: SensorMount,
    perceiver: Perceiver,
    workspace: SafetyWorkspace,
    memory: LocalMemory,
    /// The step's obstacle models, the points that get rows of their own (near noise and what
    /// the memory adds near the robot) and the guidance's points (the scan's and the
    /// memory's), kept to reuse their allocations.
    models: Vec<ObstacleModel>,
    near_points: Vec<Point2<f64>>,
    guide_points: Vec<Point2<f64>>,
    exclusions: Vec<Exclusion>,
    /// The neighbours of the step, where the scan sees them ([`FleetView`]).
    seen: Vec<Neighbour>,
    /// What the LiDAR last showed of each of them.
    fleet_view: FleetView,
}

/// Why a scan cannot be trusted, if it cannot: its geometry, then its valid returns.
pub fn scan_fault(scan: &LaserScan, pose: &Pose2, min_field_of_view_rad: f64) -> Option<String> {
    if !(pose.x_m.is_finite() && pose.y_m.is_finite() && pose.theta_rad.is_finite()) {
        return Some("the pose is not finite".into());
    }
    if scan.ranges_m.is_empty() {
        return Some("the scan has no beams".into());
    }
    if !scan.angle_min_rad.is_finite() {
        return Some(format!("angle_min is {}", scan.angle_min_rad));
    }
    let increment = scan.angle_increment_rad;
    let span = increment.abs() * (scan.ranges_m.len() - 1) as f64;
    if !(increment.is_finite() && increment != 0.0 && span <= std::f64::consts::TAU * 1.001) {
        return Some(format!(
            "angle_increment {increment} rad over {} beams is not one revolution or less",
            scan.ranges_m.len()
        ));
    }
    // The beams' coverage: one increment per beam.
    let field_of_view_rad = increment.abs() * scan.ranges_m.len() as f64;
    if field_of_view_rad < min_field_of_view_rad * (1.0 - 1e-9) {
        return Some(format!(
            "the scan covers {field_of_view_rad:.3} rad, less than min_field_of_view_rad = {min_field_of_view_rad:.3}"
        ));
    }
    let (lo, hi) = (scan.range_min_m, scan.range_max_m);
    if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi > lo) {
        return Some(format!("range window [{lo}, {hi}] m is not a valid window"));
    }
    None
}

impl RobotPlanner {
    /// A planner for a TurtleBot3 Burger (its LiDAR mount). The settings are checked here,
    /// once, so that no plan step can fail on them.
    pub fn new(perception: PerceptionSettings, safety: SafetySettings) -> Result<Self, PlanError> {
        perception.validate()?;
        safety.validate()?;
        Ok(Self {
            perception,
            safety,
            mount: SensorMount {
                robot_from_sensor: burger::ROBOT_FROM_SENSOR,
            },
            perceiver: Perceiver::default(),
            workspace: SafetyWorkspace::default(),
            memory: LocalMemory::default(),
            models: Vec::new(),
            near_points: Vec::new(),
            guide_points: Vec::new(),
            exclusions: Vec::new(),
            seen: Vec::new(),
            fleet_view: FleetView::default(),
        })
    }

    pub fn perception(&self) -> &PerceptionSettings {
        &self.perception
    }

    pub fn safety(&self) -> &SafetySettings {
        &self.safety
    }

    /// The robot's local world model.
    pub fn memory(&self) -> &LocalMemory {
        &self.memory
    }

    /// The robot was given a goal anew (even the same point again): the progress watch starts
    /// afresh, and a robot that had given up (`stuck`) tries again.
    pub fn new_goal(&mut self) {
        self.workspace.clearance.progress.restart();
    }

    /// Recoveries the progress watch has started for this robot.
    pub fn recoveries(&self) -> u64 {
        self.workspace.clearance.progress.recoveries
    }

    /// `scan`'s own range window narrowed to the LiDAR model's rated one, when the settings
    /// name the model: `None` when that changes nothing.
    fn rated(&self, scan: &LaserScan) -> Option<LaserScan> {
        let (min_m, max_m) = self.perception.lidar?.rated_range_m();
        let (min_m, max_m) = (min_m as f32, max_m as f32);
        let narrowed = (scan.range_min_m.max(min_m), scan.range_max_m.min(max_m));
        (narrowed != (scan.range_min_m, scan.range_max_m)).then(|| LaserScan {
            range_min_m: narrowed.0,
            range_max_m: narrowed.1,
            ..scan.clone()
        })
    }

    /// Plans on `scan`, stamped `stamp_ns` (the robot's clock), the robot's odometry `odom`
    /// (moved on along its velocity to the stamp, if older), towards `goal` (world frame, m),
    /// with the fleet's other robots as `neighbours` (aged to the stamp). The scan's skew is
    /// taken out and the clearance controller plans through the delay and the hold
    /// ([`crate::safety::timing`]).
    ///
    /// A scan that cannot be trusted gives a stop with status [`StepStatus::SensorFault`],
    /// never "no obstacles": inconsistent geometry, or too few valid returns with evidence
    /// that the LiDAR is blank (it never returned anything, or remembered obstacles near it
    /// return nothing any more). Too few returns without such evidence is open space: beams
    /// without an echo are free up to the sensor's range, and the robot drives on.
    pub fn plan(
        &mut self,
        scan: &LaserScan,
        odom: &Odometry,
        goal: [f64; 2],
        neighbours: &[Neighbour],
        stamp_ns: u64,
        clock: &dyn Clock,
    ) -> PlanStep {
        self.plan_toward(
            scan,
            odom,
            Reference::Goal(goal),
            neighbours,
            stamp_ns,
            clock,
        )
    }

    /// [`Self::plan`] towards a goal or through the safety filter on the robot's nominal
    /// command ([`Reference`]): perception, the memory and the barrier rows are the same.
    pub fn plan_toward(
        &mut self,
        scan: &LaserScan,
        odom: &Odometry,
        reference: Reference,
        neighbours: &[Neighbour],
        stamp_ns: u64,
        clock: &dyn Clock,
    ) -> PlanStep {
        let start_ns = clock.now_ns();
        let world_from_robot = &odom.pose_at(stamp_ns);
        let velocity = (odom.v_mps, odom.omega_radps);
        if let Some(reason) = scan_fault(scan, world_from_robot, self.safety.min_field_of_view_rad)
        {
            return self.fault(reason, start_ns, clock);
        }
        if !(velocity.0.is_finite() && velocity.1.is_finite()) {
            return self.fault(
                format!("the odometry's velocity {velocity:?} is not finite"),
                start_ns,
                clock,
            );
        }
        let rated = self.rated(scan);
        let scan = rated.as_ref().unwrap_or(scan);
        let sweep = Sweep {
            velocity,
            revolution_s: timing::revolution_s(scan, self.perception.lidar, &self.safety.timing),
        };
        let percept = match self.perceiver.perceive_sweep(
            scan,
            world_from_robot,
            &self.mount,
            sweep,
            &self.perception,
        ) {
            Ok(p) => p,
            Err(e) => return self.fault(format!("perception: {e}"), start_ns, clock),
        };
        let memory = self.perception.memory;
        let view = View {
            scan,
            world_from_sensor: world_from_robot.compose(&self.mount.robot_from_sensor),
            blind_m: f64::from(scan.range_min_m).max(0.0),
            range_max_m: f64::from(scan.range_max_m),
        };
        let returns = percept.points.len();
        if returns < self.safety.min_valid_returns {
            let few = || {
                format!(
                    "{returns} valid returns, fewer than min_valid_returns = {}",
                    self.safety.min_valid_returns
                )
            };
            if !memory.enabled {
                return self.fault(few(), start_ns, clock);
            }
            if !self.memory.has_seen_returns() {
                let reason = format!(
                    "{}, and none since the planner started: a LiDAR that has never returned anything is not taken for one looking at open space",
                    few()
                );
                return self.fault(reason, start_ns, clock);
            }
            let blank = self.memory.blank_cells(&view, &memory);
            if blank >= memory.blank_cells {
                let reason = format!(
                    "{}, while {blank} remembered obstacles within memory.blank_range_m = {} m return nothing: the LiDAR is blank",
                    few(),
                    memory.blank_range_m
                );
                return self.fault(reason, start_ns, clock);
            }
        }
        // The other robots where this scan sees them, where it does.
        let mut seen = std::mem::take(&mut self.seen);
        let sensor = view.world_from_sensor;
        self.fleet_view.see(
            neighbours,
            &percept.points,
            &Point2::new(sensor.x_m, sensor.y_m),
            &self.mount.robot_from_sensor,
            &ViewSettings {
                within_m: self.safety.fleet_seen_within_m,
                head_radius_m: self.safety.fleet_head_radius_m,
                drift_per_m: self.safety.fleet_drift_per_m,
            },
            &mut seen,
        );
        let neighbours = seen.as_slice();
        // Other robots are not remembered: they have rows of their own, and their trail would
        // block the way behind them. Their returns lie on their outline, within their disc
        // (the fleet's robots are alike) and the range noise.
        self.exclusions.clear();
        self.exclusions.extend(neighbours.iter().map(|n| Exclusion {
            center: body_center(&n.predicted_pose(), &self.safety),
            radius_m: self.safety.footprint_radius_m + 0.02,
        }));
        let sees_all_round = scan.angle_increment_rad.abs() * scan.ranges_m.len() as f64
            >= std::f64::consts::TAU * (1.0 - 1e-3);
        let robot = Point2::new(world_from_robot.x_m, world_from_robot.y_m);
        let now_s = stamp_ns as f64 * 1e-9;
        self.memory.update(
            &percept.points,
            &view,
            &robot,
            &self.exclusions,
            now_s,
            &memory,
        );
        let step = self.filter(
            percept,
            (world_from_robot, velocity),
            (reference, neighbours),
            (now_s, sees_all_round),
            start_ns,
            clock,
        );
        self.seen = seen;
        step
    }

    /// Plans on obstacle points already in the world frame, the robot at `world_from_robot`
    /// at `stamp_ns`. No memory: points carry no beams to clear it with.
    pub fn plan_points(
        &mut self,
        points_in_world: Vec<Point2<f64>>,
        world_from_robot: &Pose2,
        goal: [f64; 2],
        neighbours: &[Neighbour],
        stamp_ns: u64,
        clock: &dyn Clock,
    ) -> PlanStep {
        let start_ns = clock.now_ns();
        if !world_from_robot.is_finite() {
            return self.fault("the pose is not finite".into(), start_ns, clock);
        }
        let percept = match self
            .perceiver
            .perceive_points(points_in_world, &self.perception)
        {
            Ok(p) => p,
            Err(e) => return self.fault(format!("perception: {e}"), start_ns, clock),
        };
        if percept.points.len() < self.safety.min_valid_returns {
            let reason = format!(
                "{} points, fewer than min_valid_returns = {}",
                percept.points.len(),
                self.safety.min_valid_returns
            );
            return self.fault(reason, start_ns, clock);
        }
        self.memory.clear();
        self.exclusions.clear();
        let now_s = stamp_ns as f64 * 1e-9;
        // Points say nothing of what lies behind the robot: no backing off. Nor of when they
        // were seen: the robot is taken at rest.
        self.filter(
            percept,
            (world_from_robot, (0.0, 0.0)),
            (Reference::Goal(goal), neighbours),
            (now_s, false),
            start_ns,
            clock,
        )
    }

    /// A stop with status [`StepStatus::SensorFault`] for `reason`, without planning: for a scan
    /// that the robot's own driver does not trust. The memory is left as it was.
    pub fn refuse(&mut self, reason: String, clock: &dyn Clock) -> PlanStep {
        let start_ns = clock.now_ns();
        self.fault(reason, start_ns, clock)
    }

    fn fault(&mut self, reason: String, start_ns: u64, clock: &dyn Clock) -> PlanStep {
        let end_ns = clock.now_ns();
        PlanStep {
            command: sensor_fault_stop(reason),
            percept: None,
            plan_ns: end_ns.saturating_sub(start_ns),
            qp_ns: 0,
        }
    }

    /// The safety filter on what perception found and the memory adds, the robot at
    /// `world_from_robot` driving `velocity` at the scan's stamp, towards `reference` among
    /// `neighbours`, at `now_s` with a scan that `sees_all_round` or not; `start_ns` is when
    /// perception began. The clearance controller and the safety filter plan at the pose the
    /// command will take effect at; the paper's controller, as the paper does, at the scan's.
    fn filter(
        &mut self,
        percept: Percept,
        (world_from_robot, velocity): (&Pose2, (f64, f64)),
        (reference, neighbours): (Reference, &[Neighbour]),
        (now_s, sees_all_round): (f64, bool),
        start_ns: u64,
        clock: &dyn Clock,
    ) -> PlanStep {
        let goal_finite = match reference {
            Reference::Goal(goal) => goal.iter().all(|v| v.is_finite()),
            Reference::Pose { xy_m, theta_rad } => {
                xy_m.iter().all(|v| v.is_finite()) && theta_rad.is_finite()
            }
            Reference::Nominal(_) => true,
        };
        if !goal_finite {
            return self.fault(
                format!("the goal {reference:?} is not finite"),
                start_ns,
                clock,
            );
        }
        let robot = Point2::new(world_from_robot.x_m, world_from_robot.y_m);
        let horizon2 = self.safety.noise_horizon_m * self.safety.noise_horizon_m;
        let near = |p: &Point2<f64>| (p - robot).norm_squared() <= horizon2;
        self.near_points.clear();
        self.near_points.extend(
            percept
                .points
                .iter()
                .zip(&percept.labels)
                .filter(|(p, &l)| l == NOISE && near(p))
                .map(|(p, _)| *p),
        );
        let remembered = self.memory.unseen();
        self.near_points
            .extend(remembered.iter().filter(|p| near(p)).copied());
        // The way is searched among what stands still: the other robots' own returns (their
        // LiDAR heads) are left out, as they are from the memory, and the robots are dear
        // cells of the grid instead, not closed ones (`guidance`), or a robot facing another in
        // a corridor would be sent round the outside.
        let exclusions = &self.exclusions;
        let standing = |p: &&Point2<f64>| {
            !exclusions
                .iter()
                .any(|x| (*p - x.center).norm_squared() <= x.radius_m * x.radius_m)
        };
        self.guide_points.clear();
        self.guide_points
            .extend(percept.points.iter().filter(standing).copied());
        self.guide_points.extend_from_slice(remembered);
        self.models.clear();
        self.models.extend(percept.obstacle_models().copied());
        let (state, motion) = match (reference, self.safety.controller) {
            (Reference::Goal(_) | Reference::Pose { .. }, Controller::Paper) => {
                (*world_from_robot, Motion::AT_REST)
            }
            _ => Motion::ahead(world_from_robot, velocity, &self.safety.timing),
        };
        let scene = Scene {
            models: &self.models,
            points: &self.near_points,
            point_radius_m: self.perception.fit.min_semi_axis_m,
            all_points: &self.guide_points,
            neighbours,
            now_s,
            sees_all_round,
            motion,
        };
        let qp_start_ns = clock.now_ns();
        let command = plan_command(&state, reference, &scene, &self.safety, &mut self.workspace);
        let end_ns = clock.now_ns();
        PlanStep {
            command,
            percept: Some(percept),
            plan_ns: end_ns.saturating_sub(start_ns),
            qp_ns: end_ns.saturating_sub(qp_start_ns),
        }
    }

    /// The last step's way to the goal, world frame ([`crate::safety::guidance`]): empty
    /// before any, or under the paper's controller.
    pub fn last_way(&self) -> &[Point2<f64>] {
        self.workspace.clearance.guidance().last_way()
    }

    /// The last step's other robots, where its scan saw them ([`FleetView`]).
    pub fn neighbours_seen(&self) -> &[Neighbour] {
        &self.seen
    }

    /// The last step's points with barrier rows of their own (near noise and what the memory
    /// adds near the robot), world frame.
    pub fn point_obstacles(&self) -> &[Point2<f64>] {
        &self.near_points
    }

    /// Remembered points within `range_m` of `world_from_robot` that the last scan did not
    /// return, for telemetry.
    pub fn remembered_near(&self, world_from_robot: &Pose2, range_m: f64) -> Vec<[f64; 2]> {
        let robot = Point2::new(world_from_robot.x_m, world_from_robot.y_m);
        self.memory
            .unseen()
            .iter()
            .filter(|p| (*p - robot).norm() <= range_m)
            .map(|p| [p.x, p.y])
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::safety::SafetySettings;
    use proto::clock::NoClock;

    fn planner() -> RobotPlanner {
        RobotPlanner::new(PerceptionSettings::default(), SafetySettings::default())
            .expect("default settings are valid")
    }

    /// A scan of `ranges_m` over one revolution, LDS-01 limits.
    fn scan_with(ranges_m: Vec<f32>) -> LaserScan {
        LaserScan {
            angle_min_rad: 0.0,
            angle_increment_rad: std::f64::consts::TAU / ranges_m.len() as f64,
            range_min_m: 0.12,
            range_max_m: 3.5,
            ranges_m,
        }
    }

    /// A wall 1 m ahead across 90 degrees of a 360-beam scan, nothing elsewhere.
    fn wall_ahead() -> Vec<f32> {
        (0..360)
            .map(|b| {
                let a = (b as f64).to_radians();
                if a.cos() > 0.7 {
                    (1.0 / a.cos()) as f32
                } else {
                    0.0
                }
            })
            .collect()
    }

    fn fault_of(scan: &LaserScan, pose: &Pose2) -> Option<String> {
        let step = planner().plan(scan, &(*pose).into(), [3.0, 0.0], &[], 0, &NoClock);
        match step.command.status {
            StepStatus::SensorFault(reason) => {
                assert_eq!((step.command.v_mps, step.command.omega_radps), (0.0, 0.0));
                assert!(step.command.fallback);
                Some(reason)
            }
            _ => None,
        }
    }

    #[test]
    fn a_scan_it_cannot_trust_stops_the_robot_and_says_why() {
        let here = Pose2::new(0.0, 0.0, 0.0);
        // A good scan plans.
        assert_eq!(fault_of(&scan_with(wall_ahead()), &here), None);
        // A dead sensor (no echo anywhere, LDS-01's 0.0 and LDS-02's NaN): not free space.
        let reason = fault_of(&scan_with(vec![0.0; 360]), &here).expect("fault");
        assert!(reason.contains("valid returns"), "{reason}");
        assert!(fault_of(&scan_with(vec![f32::NAN; 360]), &here).is_some());
        // Two returns are fewer than min_valid_returns (3).
        let mut two = vec![0.0; 360];
        two[0] = 1.0;
        two[1] = 1.0;
        assert!(fault_of(&scan_with(two), &here).is_some());
        // Inconsistent geometry.
        let mut bad = scan_with(wall_ahead());
        bad.angle_increment_rad = 0.0;
        assert!(fault_of(&bad, &here)
            .expect("fault")
            .contains("angle_increment"));
        let mut bad = scan_with(wall_ahead());
        bad.angle_increment_rad = 0.1; // 36 rad over 360 beams
        assert!(fault_of(&bad, &here).is_some());
        // Three good returns over 3 mrad: everything else would be "free".
        let mut sliver = scan_with(vec![1.0; 3]);
        sliver.angle_increment_rad = 0.001;
        assert!(fault_of(&sliver, &here).expect("fault").contains("covers"));
        let mut bad = scan_with(wall_ahead());
        bad.range_max_m = 0.1;
        assert!(fault_of(&bad, &here)
            .expect("fault")
            .contains("range window"));
        assert!(fault_of(&scan_with(Vec::new()), &here).is_some());
        let mut bad = scan_with(wall_ahead());
        bad.angle_min_rad = f64::NAN;
        assert!(fault_of(&bad, &here).is_some());
        assert!(fault_of(&scan_with(wall_ahead()), &Pose2::new(f64::NAN, 0.0, 0.0)).is_some());
    }

    #[test]
    fn settings_are_refused_when_the_planner_is_made() {
        let bad = SafetySettings {
            clearance_gain: -1.0,
            ..SafetySettings::default()
        };
        let e = RobotPlanner::new(PerceptionSettings::default(), bad).expect_err("refused");
        assert!(e.to_string().contains("clearance_gain"), "{e}");
        let mut p = PerceptionSettings::default();
        p.pieces.tolerance_m = 0.0;
        let e = RobotPlanner::new(p, SafetySettings::default()).expect_err("refused");
        assert!(e.to_string().contains("tolerance_m"), "{e}");
    }

    /// A pole seen by a single beam is DBSCAN noise, and still an obstacle.
    #[test]
    fn a_single_beam_return_near_the_robot_is_an_obstacle() {
        let mut ranges = wall_ahead();
        // Far wall at 3 m instead, and one return 0.3 m ahead of the sensor.
        for r in ranges.iter_mut() {
            if *r > 0.0 {
                *r *= 3.0;
            }
        }
        ranges[0] = 0.3;
        let step = planner().plan(
            &scan_with(ranges),
            &Odometry::from(Pose2::new(0.0, 0.0, 0.0)),
            [3.0, 0.0],
            &[],
            0,
            &NoClock,
        );
        let percept = step.percept.as_ref().expect("perceived");
        assert_eq!(percept.labels[0], NOISE);
        // The pole is 0.3 - 0.032 m ahead of the axis: its barrier is the nearest one.
        let keep_out = SafetySettings::default().keep_out_m();
        let d_m = 0.3 - 0.032 - (-0.0233) - 0.01;
        assert!(
            (step.command.min_h - (d_m - keep_out)).abs() < 1e-6,
            "{:?}",
            step.command
        );
    }

    /// A wall across 90 degrees, `d` m ahead of the sensor.
    fn wall_at(d: f64) -> Vec<f32> {
        wall_ahead()
            .into_iter()
            .map(|r| if r > 0.0 { r * d as f32 } else { 0.0 })
            .collect()
    }

    const SCAN_NS: u64 = 200_000_000;

    /// Open space after a trusted scan is open: the robot drives on. A LiDAR that goes blank
    /// beside obstacles it saw is a fault.
    #[test]
    fn no_returns_is_open_space_unless_known_obstacles_vanish() {
        let here = Pose2::new(0.0, 0.0, 0.0);
        // A wall 3 m ahead, seen once; then the robot is 10 m away (odometry moved on in
        // steps, as it drives), where nothing is in range.
        let mut p = planner();
        let step = p.plan(
            &scan_with(wall_at(3.0)),
            &here.into(),
            [20.0, 0.0],
            &[],
            0,
            &NoClock,
        );
        assert_eq!(step.command.status, StepStatus::Solved);
        let mut t = SCAN_NS;
        let mut x = 0.0;
        let mut last = None;
        while x < 10.0 {
            x += 0.4;
            t += SCAN_NS;
            let empty = scan_with(vec![0.0; 360]);
            last = Some(p.plan(
                &empty,
                &Odometry::from(Pose2::new(x, 0.0, 0.0)),
                [20.0, 0.0],
                &[],
                t,
                &NoClock,
            ));
        }
        let last = last.expect("planned");
        assert_eq!(
            last.command.status,
            StepStatus::Solved,
            "{:?}",
            last.command
        );
        assert!(last.command.v_mps > 0.1, "{:?}", last.command);
        // Beside a wall 0.6 m ahead, the LiDAR goes blank: a fault, at once.
        let mut p = planner();
        p.plan(
            &scan_with(wall_at(0.6)),
            &here.into(),
            [3.0, 0.0],
            &[],
            0,
            &NoClock,
        );
        let step = p.plan(
            &scan_with(vec![0.0; 360]),
            &here.into(),
            [3.0, 0.0],
            &[],
            SCAN_NS,
            &NoClock,
        );
        match &step.command.status {
            StepStatus::SensorFault(reason) => assert!(reason.contains("blank"), "{reason}"),
            other => panic!("expected a fault, got {other:?}"),
        }
        assert_eq!((step.command.v_mps, step.command.omega_radps), (0.0, 0.0));
        // And it stays one while the LiDAR stays blank, long past the memory's age limit.
        let later = p.plan(
            &scan_with(vec![f32::NAN; 360]),
            &here.into(),
            [3.0, 0.0],
            &[],
            60 * 1_000_000_000,
            &NoClock,
        );
        assert!(matches!(later.command.status, StepStatus::SensorFault(_)));
    }

    /// A pole that drops under the LiDAR's minimum range stays an obstacle: its row holds
    /// the robot back although the scan no longer shows it.
    #[test]
    fn a_pole_under_the_minimum_range_is_still_an_obstacle() {
        let mut ranges = wall_at(3.0);
        // The pole 0.35 m ahead of the sensor, one beam.
        ranges[0] = 0.35;
        let mut p = planner();
        let goal = [3.0, 0.0];
        p.plan(
            &scan_with(ranges),
            &Odometry::from(Pose2::new(0.0, 0.0, 0.0)),
            goal,
            &[],
            0,
            &NoClock,
        );
        // 0.24 m on, the pole is 0.11 m from the sensor: under the LDS-01's 0.12 m, so the
        // beam returns nothing; the wall is 2.76 m ahead.
        let mut blind = wall_at(2.76);
        blind[0] = 0.0;
        let step = p.plan(
            &scan_with(blind),
            &Odometry::from(Pose2::new(0.24, 0.0, 0.0)),
            goal,
            &[],
            SCAN_NS,
            &NoClock,
        );
        // The pole stood 0.35 m ahead of the sensor, which is 0.032 m behind the axis.
        let pole_x = 0.35 - 0.032;
        assert!(
            p.memory()
                .unseen()
                .iter()
                .any(|q| (q.x - pole_x).abs() < 1e-6 && q.y.abs() < 1e-6),
            "the pole is remembered: {:?}",
            p.memory().unseen()
        );
        // The pole's barrier: 0.11 m ahead of the sensor, which is 0.032 m behind the axis,
        // and the footprint's centre 0.0233 m behind that; the point's radius 0.01 m.
        let keep_out = SafetySettings::default().keep_out_m();
        let d_m = 0.11 - 0.032 + 0.0233 - 0.01;
        assert!(
            (step.command.min_h - (d_m - keep_out)).abs() < 1e-6,
            "{:?}",
            step.command
        );
        assert_eq!(
            step.command.v_mps, 0.0,
            "no driving on into it: {:?}",
            step.command
        );
        // Without a memory, the same scan would have let it drive on.
        let mut forgetful = RobotPlanner::new(
            PerceptionSettings {
                memory: crate::memory::MemorySettings {
                    enabled: false,
                    ..Default::default()
                },
                ..PerceptionSettings::default()
            },
            SafetySettings::default(),
        )
        .expect("valid");
        let mut blind = wall_at(2.76);
        blind[0] = 0.0;
        let step = forgetful.plan(
            &scan_with(blind),
            &Odometry::from(Pose2::new(0.24, 0.0, 0.0)),
            goal,
            &[],
            0,
            &NoClock,
        );
        assert!(step.command.v_mps > 0.1, "{:?}", step.command);
    }

    /// A revolution its driver does not trust is a stop, and leaves the memory as it was.
    #[test]
    fn a_revolution_the_driver_refuses_is_a_stop_and_changes_no_memory() {
        let mut p = planner();
        let here = Pose2::new(0.0, 0.0, 0.0);
        p.plan(
            &scan_with(wall_at(0.6)),
            &here.into(),
            [3.0, 0.0],
            &[],
            0,
            &NoClock,
        );
        let cells = p.memory().len();
        let step = p.refuse("20 of 60 LiDAR packets refused".into(), &NoClock);
        assert!(
            matches!(step.command.status, StepStatus::SensorFault(ref r) if r.contains("refused"))
        );
        assert_eq!((step.command.v_mps, step.command.omega_radps), (0.0, 0.0));
        assert_eq!(p.memory().len(), cells);
    }
}
