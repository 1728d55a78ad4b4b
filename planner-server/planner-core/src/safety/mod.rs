//! The safety filters, pure: state, goal, obstacles and settings in, a command and its
//! diagnostics out. Two controllers ([`Controller`]):
//!
//! - **`clearance`, the default** ([`clearance`]): the footprint's exact clearance from every
//!   model, `v` and `omega` decided together, rows for the fleet's other robots, and a
//!   reference that follows the way to the goal ([`guidance`]). Its decisions are written in
//!   [`clearance`].
//! - **`paper`**, the seed paper's eqs. (8)-(12), kept for its tables ([`paper_command`]).
//!   What it keeps of the paper, what it adds and why it is not the default are written in
//!   [`paper`].
//!
//! This module holds what both share: the settings ([`SafetySettings`]), a step's command and
//! status ([`SafetyCommand`], [`StepStatus`]), the speed for a distance to the goal
//! ([`speed_for_distance`]), and the dispatch to the selected controller ([`plan_command`],
//! [`barrier_value`]). The barrier functions of eqs. (9), (10) and (12) are in `barrier`, the
//! paper's one-variable QP in `qp`, the clearance controller's QP over `v` and `omega` in
//! [`qp_vw`], its reference heading in [`guidance`] and its progress watch in [`progress`].

mod barrier;
pub mod clearance;
pub mod filter;
pub mod guidance;
pub mod paper;
pub mod progress;
mod qp;
pub mod qp_vw;
pub mod timing;

pub use barrier::{cbf_circle, cbf_ellipse, clf, Barrier, Lyapunov};
pub use clearance::{clearance_command, ClearanceWorkspace, Neighbour, Scene};
pub use filter::{arrival_command, filter_command, FilterSettings, Nominal};
pub use guidance::GuidanceSettings;
pub use paper::{barrier_for, paper_command};
pub use progress::{Mode, ProgressSettings, ProgressWatch};
pub use qp::{solve_exact, solve_qp, QpProblem, QpSolution, QpWorkspace};
pub use qp_vw::{solve_vw_exact, VwProblem, VwSolution, VwWorkspace};
pub use timing::{Odometry, TimingSettings};

use crate::perception::ObstacleModel;
use proto::Pose2;

/// Errors of the safety layer: only settings can be wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SafetyError {
    #[error("invalid safety setting `{field}`: {reason}")]
    InvalidSetting { field: &'static str, reason: String },
}

/// Settings of the safety filter. Defaults are for a TurtleBot3 Burger.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct SafetySettings {
    /// Cruise forward speed, m/s. Default 0.2 (the Burger's limit is about 0.22).
    pub cruise_speed_mps: f64,
    /// Bound on |omega|, rad/s. Default 2.84, the Burger's rated limit.
    pub omega_max_radps: f64,
    /// Robot body radius, m. Default 0.105.
    pub robot_radius_m: f64,
    /// Extra clearance added to the robot radius, m. Default 0.015, the paper's 1.5 cm.
    pub margin_m: f64,
    /// `H` of eq. (11): weight of `(omega - omega_ref)^2`. Default 1.
    pub h_weight: f64,
    /// `p` of eq. (11): weight of the CLF slack `delta^2`. Default 10.
    pub p_weight: f64,
    /// `c1` of eq. (11), the CLF rate. Default 1.
    pub c1: f64,
    /// `c2` of eq. (11), the CBF class-K gain (linear). Default 1.
    pub c2: f64,
    /// Gain of the heading controller `omega_ref = k * heading_error`, 1/s. Default 2.
    pub heading_gain: f64,
    /// Distance to the goal below which the robot slows down, m. Default 0.3.
    pub slow_radius_m: f64,
    /// Slowest speed before the goal, as a share of cruise. Default 0.25.
    pub min_speed_fraction: f64,
    /// Distance to the goal at which the robot stops, m. Default 0.05.
    pub goal_tolerance_m: f64,
    /// For a goal with a heading: how far from it the robot may end, rad. Default 0.1
    /// (about 6 degrees; RViz's goal arrow is set by hand to a few degrees).
    pub goal_heading_tolerance_rad: f64,
    /// Tolerance when checking a solved command against the barrier rows. Default 1e-6.
    pub row_tolerance: f64,
    /// How the QP is solved. Default `exact`.
    pub qp_solver: QpSolver,
    /// Which controller runs. Default `clearance`; `paper` is eqs. (9)-(12) at fixed speed.
    pub controller: Controller,
    /// Where the footprint disc's centre sits ahead of the wheel axis, m (negative: behind).
    /// Default -0.0233, with `footprint_radius_m` the smallest disc over the Burger's outline.
    pub footprint_offset_m: f64,
    /// Radius of the footprint disc, m. Default 0.1054 (the Burger, wheels and rear corners
    /// included).
    pub footprint_radius_m: f64,
    /// Clearance the clearance controller keeps between the footprint and any obstacle
    /// model, m. Default 0.03: LiDAR noise (1 cm) and the motion over a command's life (its scan's age,
    /// up to 0.2 s, and the agent's hold, up to 0.3 s).
    pub clearance_margin_m: f64,
    /// `alpha` of the clearance barrier `h_dot >= -alpha h`, 1/s. Default 2: at full speed the
    /// robot starts braking 0.1 m before the margin.
    pub clearance_gain: f64,
    /// Weight of `(v - v_ref)^2` in the clearance controller's QP, (s/m)^2. Default 25
    /// (1 / 0.2^2: a full-speed error costs as much as a full-rate turn error).
    pub v_weight: f64,
    /// Weight of `(omega - omega_ref)^2` there, (s/rad)^2. Default 0.125 (about 1 / 2.84^2).
    pub omega_weight: f64,
    /// Other robots closer than this (footprint to footprint) get barrier rows, m.
    /// Default 2.0. A pose older than the plan is moved on by the robot's last velocity, and
    /// the pair's barrier is lowered by what cruise speed could have changed since.
    pub fleet_range_m: f64,
    /// Share of a robot-robot barrier's decay each robot takes, in (0, 1]. Default 0.5: both
    /// robots of a pair run this planner.
    pub fleet_share: f64,
    /// Returns within this of where another robot's report puts its LiDAR head, forming one
    /// small object, are taken for that head, and the report is moved onto it
    /// ([`crate::fleet_view`]), m; 0 turns it off. Default 0.3: a few per cent of drift over
    /// several metres driven.
    pub fleet_seen_within_m: f64,
    /// Radius of the other robots' LiDAR head as the scan plane cuts it, m. Default 0.035
    /// (the LDS-01's and LDS-02's, half the module's narrower side).
    pub fleet_head_radius_m: f64,
    /// Extra clearance per metre another robot's report has moved since this robot's LiDAR
    /// last saw it ([`crate::fleet_view`]): the drift its odometry may gather meanwhile.
    /// Default 0.03 (wheel odometry's few per cent: 2% on distance, 3% on turns in the
    /// simulator's profiles).
    pub fleet_drift_per_m: f64,
    /// Noise points (DBSCAN's label -1) closer than this to the robot are obstacles, m.
    /// Default 1.0.
    pub noise_horizon_m: f64,
    /// A scan with fewer valid returns than this is a sensor fault and stops the robot; at
    /// least 1. Default 3: an LDS-01 indoors returns most of its 360 beams (walls within its
    /// 3.5 m), a dead, unplugged or covered one none; open ground with a few small objects in
    /// range gives as few as 3 to 10, which must not stop the robot.
    pub min_valid_returns: usize,
    /// A scan whose beams cover less than this is a sensor fault, rad. Default pi: the LDS-01
    /// and LDS-02 sweep a whole turn, and a scan of a few beams over a sliver would otherwise
    /// call everything outside it free.
    pub min_field_of_view_rad: f64,
    /// The reference heading of the clearance controller.
    pub guidance: GuidanceSettings,
    /// The clearance controller's progress watch: recovery, then `stuck`.
    pub progress: ProgressSettings,
    /// How commands reach the base and scans are taken: what the clearance controller plans
    /// through ([`timing`]).
    pub timing: TimingSettings,
    /// The safety filter, for robots that send a nominal command of their own ([`filter`]).
    pub filter: FilterSettings,
}

/// Which safety filter plans the command.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Controller {
    /// The default: the footprint's exact clearance from every model, `v` and `omega` decided
    /// together, rows for the fleet's other robots ([`clearance`]).
    #[default]
    Clearance,
    /// The paper's: fixed speed, `omega` alone, eq. (12)'s inflation by `d_safe`, obstacles
    /// only from the LiDAR. Kept for the paper's tables.
    Paper,
}

impl Controller {
    pub fn name(self) -> &'static str {
        proto::choice::Choice::choice_name(self)
    }
}

impl proto::choice::Choice for Controller {
    const CHOICES: &'static [(Self, &'static str, &'static str)] = &[
        (Controller::Clearance, "clearance", "The default: the footprint's exact clearance from every model, `v` and `omega` decided together, rows for the fleet's other robots"),
        (Controller::Paper, "paper", "The paper's: fixed speed, `omega` alone, eq. (12)'s inflation by `d_safe`, obstacles only from the LiDAR. Kept for the paper's tables"),
    ];
}

impl std::fmt::Display for Controller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl proto::choice::Choice for QpSolver {
    const CHOICES: &'static [(Self, &'static str, &'static str)] = &[
        (
            QpSolver::Exact,
            "exact",
            "Exact: the paper's one-variable QP in closed form, the default controller's as the closest point of a polygon; tens of microseconds faster",
        ),
        (
            QpSolver::Clarabel,
            "clarabel",
            "Clarabel's interior-point method, with its solver kept between steps",
        ),
    ];
}

impl std::fmt::Display for QpSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(proto::choice::Choice::choice_name(*self))
    }
}

/// The solver of eq. (11).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum QpSolver {
    /// The closed form of this one-variable QP ([`solve_exact`]): exact, and tens of
    /// microseconds faster.
    #[default]
    Exact,
    /// Clarabel's interior-point method, with its solver kept between steps.
    Clarabel,
}

impl Default for SafetySettings {
    fn default() -> Self {
        Self {
            cruise_speed_mps: 0.2,
            omega_max_radps: proto::burger::MAX_ANGULAR_RADPS,
            robot_radius_m: proto::burger::RADIUS_M,
            margin_m: 0.015,
            h_weight: 1.0,
            p_weight: 10.0,
            c1: 1.0,
            c2: 1.0,
            heading_gain: 2.0,
            slow_radius_m: 0.3,
            min_speed_fraction: 0.25,
            goal_tolerance_m: 0.05,
            goal_heading_tolerance_rad: 0.1,
            row_tolerance: 1e-6,
            qp_solver: QpSolver::Exact,
            controller: Controller::Clearance,
            footprint_offset_m: -0.0233,
            footprint_radius_m: 0.1054,
            clearance_margin_m: 0.03,
            clearance_gain: 2.0,
            v_weight: 25.0,
            omega_weight: 0.125,
            fleet_range_m: 2.0,
            fleet_share: 0.5,
            fleet_seen_within_m: 0.3,
            fleet_head_radius_m: 0.035,
            fleet_drift_per_m: 0.03,
            noise_horizon_m: 1.0,
            min_valid_returns: 3,
            min_field_of_view_rad: std::f64::consts::PI,
            guidance: GuidanceSettings::default(),
            progress: ProgressSettings::default(),
            timing: TimingSettings::default(),
            filter: FilterSettings::default(),
        }
    }
}

impl SafetySettings {
    /// `d_safe` of eqs. (9) and (12).
    pub fn d_safe_m(&self) -> f64 {
        self.robot_radius_m + self.margin_m
    }

    /// How far the clearance controller keeps the footprint centre from any model, m.
    pub fn keep_out_m(&self) -> f64 {
        self.footprint_radius_m + self.clearance_margin_m
    }

    /// The settings of the paper's method: its controller and its 1.5 cm margin.
    pub fn paper() -> Self {
        Self {
            controller: Controller::Paper,
            ..Self::default()
        }
    }

    pub fn validate(&self) -> Result<(), SafetyError> {
        let g = &self.guidance;
        let positive: [(&'static str, f64); 20] = [
            ("cruise_speed_mps", self.cruise_speed_mps),
            ("omega_max_radps", self.omega_max_radps),
            ("robot_radius_m", self.robot_radius_m),
            ("h_weight", self.h_weight),
            ("p_weight", self.p_weight),
            ("c1", self.c1),
            ("c2", self.c2),
            ("heading_gain", self.heading_gain),
            (
                "goal_heading_tolerance_rad",
                self.goal_heading_tolerance_rad,
            ),
            ("footprint_radius_m", self.footprint_radius_m),
            ("clearance_gain", self.clearance_gain),
            ("v_weight", self.v_weight),
            ("omega_weight", self.omega_weight),
            ("fleet_share", self.fleet_share),
            ("fleet_head_radius_m", self.fleet_head_radius_m),
            ("guidance.look_m", g.look_m),
            ("guidance.pass_range_m", g.pass_range_m),
            ("guidance.headings", g.headings as f64),
            ("guidance.grid_cell_m", g.grid_cell_m),
            ("guidance.carrot_m", g.carrot_m),
        ];
        let t = &self.timing;
        for (field, v) in positive
            .into_iter()
            .chain(self.progress.positive_fields())
            .chain(self.filter.positive_fields())
            .chain(t.positive_fields())
        {
            proto::positive(field, v).map_err(|e| SafetyError::InvalidSetting {
                field,
                reason: format!("must be a positive number, got {}", e.value),
            })?;
        }
        let non_negative: [(&'static str, f64); 13] = [
            ("margin_m", self.margin_m),
            ("slow_radius_m", self.slow_radius_m),
            ("goal_tolerance_m", self.goal_tolerance_m),
            ("row_tolerance", self.row_tolerance),
            ("clearance_margin_m", self.clearance_margin_m),
            ("fleet_range_m", self.fleet_range_m),
            ("fleet_seen_within_m", self.fleet_seen_within_m),
            ("fleet_drift_per_m", self.fleet_drift_per_m),
            ("noise_horizon_m", self.noise_horizon_m),
            ("guidance.extra_m", g.extra_m),
            ("guidance.pass_bias_rad", g.pass_bias_rad),
            ("guidance.grid_margin_m", g.grid_margin_m),
            ("guidance.grid_caution_m", g.grid_caution_m),
        ];
        for (field, v) in non_negative.into_iter().chain(t.non_negative_fields()) {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SafetyError::InvalidSetting {
                    field,
                    reason: format!("must be non-negative and finite, got {v}"),
                });
            }
        }
        if !(self.footprint_offset_m.is_finite()
            && self.footprint_offset_m.abs() < self.footprint_radius_m)
        {
            return Err(SafetyError::InvalidSetting {
                field: "footprint_offset_m",
                reason: format!(
                    "must be finite and within the footprint radius, got {}",
                    self.footprint_offset_m
                ),
            });
        }
        if self.min_valid_returns == 0 {
            return Err(SafetyError::InvalidSetting {
                field: "min_valid_returns",
                reason: "must be at least 1: 0 would make an empty scan free space".into(),
            });
        }
        if !(self.min_field_of_view_rad.is_finite()
            && (0.0..=std::f64::consts::TAU).contains(&self.min_field_of_view_rad))
        {
            return Err(SafetyError::InvalidSetting {
                field: "min_field_of_view_rad",
                reason: format!("must be in [0, 2 pi], got {}", self.min_field_of_view_rad),
            });
        }
        if self.fleet_share > 1.0 {
            return Err(SafetyError::InvalidSetting {
                field: "fleet_share",
                reason: format!("must be in (0, 1], got {}", self.fleet_share),
            });
        }
        if !(g.hysteresis.is_finite() && g.hysteresis >= 0.0) {
            return Err(SafetyError::InvalidSetting {
                field: "guidance.hysteresis",
                reason: format!("must be non-negative and finite, got {}", g.hysteresis),
            });
        }
        if self.progress.reverse_speed_mps > self.cruise_speed_mps {
            return Err(SafetyError::InvalidSetting {
                field: "progress.reverse_speed_mps",
                reason: format!(
                    "must be at most cruise_speed_mps ({}), got {}: barrier rows are kept by what cruise speed can do",
                    self.cruise_speed_mps, self.progress.reverse_speed_mps
                ),
            });
        }
        if let Some(reason) = t.window_error() {
            return Err(SafetyError::InvalidSetting {
                field: "timing.command_delay_s",
                reason,
            });
        }
        if !(0.0..=1.0).contains(&self.min_speed_fraction) {
            return Err(SafetyError::InvalidSetting {
                field: "min_speed_fraction",
                reason: format!("must be in [0, 1], got {}", self.min_speed_fraction),
            });
        }
        Ok(())
    }
}

/// How the QP of one step ended.
#[derive(Clone, Debug, PartialEq)]
pub enum StepStatus {
    /// Solved; every barrier row holds within `row_tolerance`.
    Solved,
    /// No command within the bounds (`omega` for the paper's controller, `v` and `omega` for
    /// the default one) satisfies every barrier row.
    Infeasible,
    /// The solver failed or returned a command that breaks a row.
    SolverError(String),
    /// Inside the goal tolerance: no QP was needed.
    AtGoal,
    /// The input could not be trusted (a scan with too few valid returns or inconsistent
    /// geometry, a non-finite pose or goal, a perception error): the robot stops.
    SensorFault(String),
    /// No progress towards the goal for the progress watch's `give_up_s`, recoveries
    /// included: the robot stops until it is sent a goal again.
    Stuck,
}

/// A stop for a reason other than the QP: the scan could not be trusted.
pub fn sensor_fault_stop(reason: String) -> SafetyCommand {
    SafetyCommand::stopped(
        StepStatus::SensorFault(reason),
        0.0,
        0.0,
        f64::NAN,
        f64::NAN,
    )
}

impl SafetyCommand {
    /// `v = 0`, turning at `omega_radps` (0 to stand still): at the goal, or the fallback for
    /// any other `status`.
    pub(crate) fn stopped(
        status: StepStatus,
        omega_radps: f64,
        omega_ref_radps: f64,
        min_h: f64,
        clf_v: f64,
    ) -> Self {
        Self {
            v_mps: 0.0,
            omega_radps,
            fallback: status != StepStatus::AtGoal,
            status,
            omega_ref_radps,
            min_h,
            clf_v,
            delta: 0.0,
            slowed: false,
        }
    }
}

/// The command of one step and what led to it.
#[derive(Clone, Debug, PartialEq)]
pub struct SafetyCommand {
    pub v_mps: f64,
    pub omega_radps: f64,
    pub status: StepStatus,
    /// True when the command is the brake-and-turn fallback.
    pub fallback: bool,
    /// The reference command the QP filtered.
    pub omega_ref_radps: f64,
    /// Smallest barrier value over the obstacles: a clearance in m under the default
    /// controller; under the paper's, each in its own form (m^2 for circles, dimensionless
    /// for ellipses). +inf with no obstacles.
    pub min_h: f64,
    /// `V` of eq. (10), m^2.
    pub clf_v: f64,
    /// The CLF slack chosen by the QP (0 when no QP ran).
    pub delta: f64,
    /// The QP's command was scaled down (towards a stop) because some barrier would not hold
    /// over the command's whole life ([`timing`]).
    pub slowed: bool,
}

/// The speed for a robot `distance_m` from its goal: cruise far away, slower inside the slow
/// radius, zero inside the tolerance.
pub fn speed_for_distance(distance_m: f64, s: &SafetySettings) -> f64 {
    if distance_m <= s.goal_tolerance_m {
        0.0
    } else if distance_m >= s.slow_radius_m || s.slow_radius_m <= 0.0 {
        s.cruise_speed_mps
    } else {
        s.cruise_speed_mps * (distance_m / s.slow_radius_m).max(s.min_speed_fraction)
    }
}

/// The barrier value of `model` for a robot at `state` under the selected controller: eq.
/// (9)/(12)'s `h` with `v_mps` held fixed for the paper's, the footprint's clearance beyond
/// the margin (m) for the clearance controller.
pub fn barrier_value(model: &ObstacleModel, state: &Pose2, v_mps: f64, s: &SafetySettings) -> f64 {
    match s.controller {
        Controller::Paper => barrier_for(model, state, v_mps, s).h,
        Controller::Clearance => clearance::clearance_h(model, state, s),
    }
}

/// What the safety filter keeps from step to step, for either controller.
#[derive(Debug, Default)]
pub struct SafetyWorkspace {
    pub paper: QpWorkspace,
    pub clearance: ClearanceWorkspace,
}

/// What a plan step steers by.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reference {
    /// A goal, world frame, m: the selected controller finds the way.
    Goal([f64; 2]),
    /// A goal with the heading to turn to on arrival (world frame, m and rad): the selected
    /// controller finds the way to the point; within `goal_tolerance_m` of it, the robot
    /// turns in place to the heading through the safety filter ([`arrival_command`]).
    Pose { xy_m: [f64; 2], theta_rad: f64 },
    /// The robot's own nominal command: the safety filter keeps it as close as the barrier
    /// rows allow ([`filter`]).
    Nominal(Nominal),
}

impl Reference {
    /// The reference for a goal at `xy_m`, with a heading or without one.
    pub fn to_goal(xy_m: [f64; 2], theta_rad: Option<f64>) -> Self {
        match theta_rad {
            Some(theta_rad) => Reference::Pose { xy_m, theta_rad },
            None => Reference::Goal(xy_m),
        }
    }

    /// Whether the selected controller steers by it (a goal), rather than the filter.
    pub fn is_goal(&self) -> bool {
        !matches!(self, Reference::Nominal(_))
    }
}

/// One step towards `reference`: to a goal the selected controller (the paper's sees only
/// `scene.models`); a nominal command through the safety filter, whatever the controller.
pub fn plan_command(
    state: &Pose2,
    reference: Reference,
    scene: &Scene<'_>,
    settings: &SafetySettings,
    workspace: &mut SafetyWorkspace,
) -> SafetyCommand {
    match (reference, settings.controller) {
        (Reference::Nominal(nominal), _) => {
            filter_command(state, nominal, scene, settings, &mut workspace.clearance)
        }
        (Reference::Pose { xy_m, theta_rad }, _)
            if (xy_m[0] - state.x_m).hypot(xy_m[1] - state.y_m) <= settings.goal_tolerance_m =>
        {
            arrival_command(state, theta_rad, scene, settings, &mut workspace.clearance)
        }
        (Reference::Pose { xy_m, .. }, _) => {
            plan_command(state, Reference::Goal(xy_m), scene, settings, workspace)
        }
        (Reference::Goal(goal), Controller::Paper) => {
            paper_command(state, goal, scene.models, settings, &mut workspace.paper)
        }
        (Reference::Goal(goal), Controller::Clearance) => {
            clearance_command(state, goal, scene, settings, &mut workspace.clearance)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_are_validated_by_field() {
        assert!(SafetySettings::default().validate().is_ok());
        let bad = SafetySettings {
            omega_max_radps: 0.0,
            ..SafetySettings::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(SafetyError::InvalidSetting {
                field: "omega_max_radps",
                ..
            })
        ));
        let bad = SafetySettings {
            min_speed_fraction: 1.5,
            ..SafetySettings::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(SafetyError::InvalidSetting {
                field: "min_speed_fraction",
                ..
            })
        ));
        let bad = SafetySettings {
            margin_m: f64::NAN,
            ..SafetySettings::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(SafetyError::InvalidSetting {
                field: "margin_m",
                ..
            })
        ));
    }

    #[test]
    fn non_finite_qp_data_is_a_solver_error_not_a_panic() {
        let p = QpProblem {
            omega_ref: f64::NAN,
            omega_max: 2.84,
            h_weight: 1.0,
            p_weight: 10.0,
            clf_rhs: 0.0,
            rows: vec![],
        };
        assert!(matches!(solve_qp(&p), Err(StepStatus::SolverError(_))));
    }
}
