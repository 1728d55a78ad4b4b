//! What the planner saw and decided, step by step, as an MCAP recording ([`fleet_record`]).
//!
//! Per robot `<robot>`, per plan step:
//! - `/<robot>/scan` (`sensor_msgs/msg/LaserScan`): the scan as planned on, in
//!   `<robot>/base_scan`;
//! - `/<robot>/odom` (`nav_msgs/msg/Odometry`): the odometry it was planned with, world frame;
//! - `/tf` (`tf2_msgs/msg/TFMessage`): `world -> <robot>/base_footprint` at the scan's stamp and
//!   the LiDAR's mount;
//! - `/<robot>/cmd_vel` (`geometry_msgs/msg/Twist`): the command sent (the agent's own hold or
//!   stop is not in it);
//! - `/<robot>/obstacles` (`visualization_msgs/msg/MarkerArray`): every obstacle model and
//!   piece as a flat cylinder of its axes (namespace `models`, its barrier value as the text of `model_h`), the
//!   points with rows of their own (`points`), what the memory holds near the robot that the
//!   scan did not return (`memory`), the other robots where the planner placed them
//!   (`robots`), all in `world`, each step's array replacing the last (`DELETEALL` first);
//! - `/<robot>/plan` (`nav_msgs/msg/Path`): the guidance's way to the goal;
//! - `/<robot>/planner` (JSON, schema [`PLANNER_SCHEMA`]), once, before the robot's first
//!   step: the settings its planner plans with and its LiDAR's mount;
//! - `/<robot>/decision` (JSON, schema [`DECISION_SCHEMA`]): the QP's status and command, the
//!   reference, fallbacks and sensor faults, timings, and the plan step's inputs (goal,
//!   odometry, the other robots as given), from which `replay` re-plans.

use crate::server::{PlanInputs, PlanObserver};
use fleet_glue::lock_unpoisoned;
use fleet_record::ros::{self as to_ros, WORLD_FRAME};
use fleet_record::{
    JsonChannel, RecordError, RecordOptions, Recording, Sink, Sinks, WriteMessages,
};
use planner_core::planner::{status_name, PlanStep, RobotPlanner};
use planner_core::safety::clearance::body_center;
use planner_core::safety::{Neighbour, Nominal, Odometry, Reference, StepStatus};
use proto::msg::Scan;
use proto::RobotId;
use proto::{LaserScan, Pose2};
use ros_msgs::msgs::{Point, Pose, Vector3};
use ros_msgs::viz::{
    marker_action, marker_type, ColorRgba, Marker, MarkerArray, Path, PoseStamped,
};
use serde::Serialize;
use std::path::{Path as FsPath, PathBuf};
use std::sync::Mutex;

/// The JSON schema of `/<robot>/decision`.
pub const DECISION_SCHEMA: &str = r#"{
  "title": "fleet-safety plan step",
  "type": "object",
  "properties": {
    "robot": {"type": "string"},
    "stamp_ns": {"type": "integer", "description": "the scan's stamp, robot clock"},
    "status": {"type": "string", "description": "solved, infeasible, solver_error, at_goal, sensor_fault or stuck"},
    "reason": {"type": ["string", "null"], "description": "why, for a sensor fault or a solver error"},
    "fallback": {"type": "boolean"},
    "slowed": {"type": "boolean", "description": "scaled down so that every barrier holds over the command's life"},
    "v_mps": {"type": "number"},
    "omega_radps": {"type": "number"},
    "omega_ref_radps": {"type": "number"},
    "min_h": {"type": ["number", "null"], "description": "the lowest barrier value; null when there was none"},
    "clf_v": {"type": "number"},
    "plan_ns": {"type": "integer"},
    "qp_ns": {"type": "integer"},
    "sent": {"type": "boolean", "description": "the command went out (false: past its deadline, or not sent)"},
    "goal": {"type": ["array", "null"], "items": {"type": "number"}, "description": "the goal planned towards; null in filter mode"},
    "nominal": {"type": ["array", "null"], "items": {"type": "number"}, "description": "filter mode: the robot's nominal [v_mps, omega_radps] the command was kept closest to"},
    "scan_angle_min_rad": {"type": "number"},
    "scan_angle_increment_rad": {"type": "number"},
    "odometry": {"type": "object"},
    "models": {"type": "array", "description": "each model: centre, semi-axes, angle, barrier value h"},
    "neighbours": {"type": "array", "description": "the other robots as the plan step was given them"}
  }
}"#;

/// `/<robot>/decision`, as [`DECISION_SCHEMA`] describes it. Values JSON cannot hold (NaN,
/// the infinities) are `null`.
#[derive(Debug, Serialize)]
struct Decision<'a> {
    robot: &'a str,
    stamp_ns: u64,
    status: &'static str,
    reason: Option<&'a str>,
    fallback: bool,
    slowed: bool,
    v_mps: f64,
    omega_radps: f64,
    omega_ref_radps: f64,
    min_h: Option<f64>,
    clf_v: Option<f64>,
    plan_ns: u64,
    qp_ns: u64,
    sent: bool,
    goal: Option<[f64; 2]>,
    nominal: Option<[f64; 2]>,
    /// The scan's first beam and spacing as planned on, rad (the ROS message has them as
    /// `f32`).
    scan_angle_min_rad: f64,
    scan_angle_increment_rad: f64,
    odometry: OdometryRow,
    models: Vec<ModelRow>,
    neighbours: Vec<NeighbourRow>,
}

/// The odometry of a decision, as written and as `replay` reads it back.
#[derive(Debug, Serialize, serde::Deserialize)]
pub(crate) struct OdometryRow {
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
    pub v_mps: f64,
    pub omega_radps: f64,
    pub stamp_ns: u64,
}

impl OdometryRow {
    /// The odometry the row was written from.
    pub fn odometry(&self) -> Odometry {
        Odometry {
            pose: Pose2::new(self.x_m, self.y_m, self.theta_rad),
            v_mps: self.v_mps,
            omega_radps: self.omega_radps,
            stamp_ns: self.stamp_ns,
        }
    }
}

#[derive(Debug, Serialize)]
struct ModelRow {
    center: [f64; 2],
    a_m: f64,
    b_m: f64,
    phi_rad: f64,
    h: Option<f64>,
}

/// Another robot as a decision's plan step was given it, as written and as read back.
#[derive(Debug, Serialize, serde::Deserialize)]
pub(crate) struct NeighbourRow {
    pub id: u64,
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
    pub v_mps: f64,
    pub omega_radps: f64,
    pub age_s: f64,
    pub uncertainty_m: f64,
}

/// The JSON schema of `/<robot>/planner`.
pub const PLANNER_SCHEMA: &str = r#"{
  "title": "fleet-safety planner settings",
  "type": "object",
  "properties": {
    "perception": {"type": "object", "description": "[perception] as planner.toml writes it"},
    "safety": {"type": "object", "description": "[safety] as planner.toml writes it, resolved"},
    "robot_from_sensor": {"type": "array", "description": "the LiDAR's mount: x_m, y_m, theta_rad"}
  }
}"#;

/// `/<robot>/planner`: the settings a robot's planner plans with, written before its first
/// step, so that `replay` plans as it did.
#[derive(Debug, Serialize, serde::Deserialize)]
pub struct PlannerRecord {
    pub perception: planner_core::perception::PerceptionSettings,
    pub safety: planner_core::safety::SafetySettings,
    pub robot_from_sensor: [f64; 3],
}

/// One plan step as the recorder needs it.
#[derive(Clone, Copy, Debug)]
pub struct StepRecord<'a> {
    pub robot: &'a str,
    /// The scan's stamp, robot clock, ns.
    pub stamp_ns: u64,
    pub scan: &'a LaserScan,
    pub odometry: &'a Odometry,
    /// The goal planned towards, or the nominal command filtered.
    pub reference: Reference,
    /// The other robots as the plan step was given them.
    pub neighbours: &'a [Neighbour],
    pub step: &'a PlanStep,
    /// Whether the command went out.
    pub sent: bool,
}

/// `/<robot>/planner`: latched, so that each rotated file and each live viewer that comes
/// late has it.
const PLANNER_CHANNEL: JsonChannel = JsonChannel {
    schema_name: "fleet_safety/PlannerSettings",
    json_schema: PLANNER_SCHEMA,
    latched: true,
};

/// `/<robot>/decision`.
const DECISION_CHANNEL: JsonChannel = JsonChannel {
    schema_name: "fleet_safety/PlanStep",
    json_schema: DECISION_SCHEMA,
    latched: false,
};

/// Writes plan steps to a recording, a live viewer ([`crate::live`]), or both.
#[derive(Debug)]
pub struct PlanRecorder {
    sinks: Sinks,
    /// Robots whose planner settings are written.
    described: std::collections::HashSet<String>,
}

/// A [`PlanRecorder`] that the server shows every plan ([`PlanObserver`]): for `serve
/// --record` and runs over Zenoh. The first error stops the recording and is kept for
/// [`RecordingObserver::finish`].
pub struct RecordingObserver {
    state: Mutex<(Option<PlanRecorder>, Option<RecordError>)>,
}

impl std::fmt::Debug for RecordingObserver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingObserver").finish_non_exhaustive()
    }
}

impl RecordingObserver {
    pub fn new(recorder: PlanRecorder) -> Self {
        Self {
            state: Mutex::new((Some(recorder), None)),
        }
    }

    /// Ends the recording: its files, or the first error met.
    pub fn finish(&self) -> Result<Vec<PathBuf>, RecordError> {
        let (recorder, error) = &mut *lock_unpoisoned(&self.state);
        if let Some(e) = error.take() {
            return Err(e);
        }
        match recorder.take() {
            Some(r) => r.finish(),
            None => Ok(Vec::new()),
        }
    }
}

impl PlanObserver for RecordingObserver {
    fn on_plan(
        &self,
        robot: &RobotId,
        scan: &Scan,
        inputs: &PlanInputs<'_>,
        step: &PlanStep,
        planner: &RobotPlanner,
    ) {
        let (recorder, error) = &mut *lock_unpoisoned(&self.state);
        let Some(r) = recorder else {
            return;
        };
        let record = StepRecord {
            robot: robot.as_str(),
            stamp_ns: scan.stamp_ns,
            scan: &scan.scan,
            odometry: inputs.odometry,
            reference: match (inputs.nominal, inputs.goal) {
                (Some(n), _) => Reference::Nominal(Nominal {
                    v_mps: n.v_mps,
                    omega_radps: n.omega_radps,
                }),
                (None, Some(g)) => Reference::Goal(g),
                // Not planned: the server plans no robot without either.
                (None, None) => return,
            },
            neighbours: inputs.neighbours,
            step,
            sent: inputs.sent,
        };
        if let Err(e) = r.record(&record, planner) {
            tracing::warn!(error = %e, "recording stopped");
            *error = Some(e);
            *recorder = None;
        }
    }
}

fn flat(x: f64, y: f64) -> Point {
    Point { x, y, z: 0.0 }
}

impl PlanRecorder {
    /// A recorder writing every step to each of `sinks`.
    pub fn new(sinks: Sinks) -> Self {
        Self {
            sinks,
            described: std::collections::HashSet::new(),
        }
    }

    /// Also writes every step to `sink` from now on.
    pub fn add_sink(&mut self, sink: Box<dyn Sink>) {
        self.sinks.push(sink);
    }

    /// A recorder writing `dir/file_name` (and its rotated files), the folder created if
    /// missing.
    pub fn create_in(
        dir: &FsPath,
        file_name: &str,
        options: RecordOptions,
    ) -> Result<Self, RecordError> {
        std::fs::create_dir_all(dir).map_err(|source| RecordError::Create {
            path: dir.to_path_buf(),
            source,
        })?;
        let recording = Recording::create(&dir.join(file_name), options)?;
        Ok(Self::new(Sinks::new(vec![Box::new(recording)])))
    }

    /// Records one plan step of `planner` (the planner that made it, for what it keeps).
    pub fn record(
        &mut self,
        r: &StepRecord<'_>,
        planner: &RobotPlanner,
    ) -> Result<(), RecordError> {
        let robot = r.robot;
        let t = r.stamp_ns;
        let pose = r.odometry.pose_at(t);
        let safety = planner.safety();
        let revolution_s = planner
            .perception()
            .lidar
            .map_or(0.0, |m| 1.0 / m.rate_hz());
        let rec = &mut self.sinks;
        // A file of a rotated recording holds whole steps, so that it replays alone.
        rec.boundary()?;
        if !self.described.contains(robot) {
            let m = &planner.mount.robot_from_sensor;
            let settings = PlannerRecord {
                perception: *planner.perception(),
                safety: *safety,
                robot_from_sensor: [m.x_m, m.y_m, m.theta_rad],
            };
            rec.write_json(&format!("/{robot}/planner"), PLANNER_CHANNEL, t, &settings)?;
            self.described.insert(robot.to_owned());
        }
        // Each message is made only when a sink wants it: a live view nobody watches
        // costs a lookup per channel.
        let topic = format!("/{robot}/scan");
        if rec.wants(&topic) {
            rec.write_ros(&topic, t, &to_ros::scan(robot, t, r.scan, revolution_s))?;
        }
        let odom = r.odometry;
        let topic = format!("/{robot}/odom");
        if rec.wants(&topic) {
            let msg = to_ros::odometry(
                robot,
                odom.stamp_ns,
                &odom.pose,
                odom.v_mps,
                odom.omega_radps,
            );
            rec.write_ros(&topic, odom.stamp_ns, &msg)?;
        }
        if rec.wants("/tf") {
            let msg = to_ros::transforms(robot, t, &pose, &planner.mount.robot_from_sensor);
            rec.write_ros("/tf", t, &msg)?;
        }
        let c = &r.step.command;
        let topic = format!("/{robot}/cmd_vel");
        if rec.wants(&topic) {
            rec.write_ros(
                &topic,
                t,
                &ros_msgs::msgs::Twist::planar(c.v_mps, c.omega_radps),
            )?;
        }
        let obstacles = format!("/{robot}/obstacles");
        let decision = format!("/{robot}/decision");
        if !(rec.wants(&obstacles) || rec.wants(&decision)) {
            return self.plan_path(r, planner);
        }
        let telemetry = r.step.model_telemetry(&pose, safety);
        if rec.wants(&obstacles) {
            rec.write_ros(&obstacles, t, &self::markers(r, planner, &pose, &telemetry))?;
        }
        self.plan_path(r, planner)?;
        let rec = &mut self.sinks;
        if !rec.wants(&decision) {
            return Ok(());
        }
        let finite = |v: f64| v.is_finite().then_some(v);
        let decision_topic = decision;
        let decision = Decision {
            robot,
            stamp_ns: t,
            status: status_name(&c.status),
            reason: match &c.status {
                StepStatus::SensorFault(why) | StepStatus::SolverError(why) => Some(why),
                _ => None,
            },
            fallback: c.fallback,
            slowed: c.slowed,
            v_mps: c.v_mps,
            omega_radps: c.omega_radps,
            omega_ref_radps: c.omega_ref_radps,
            min_h: finite(c.min_h),
            clf_v: finite(c.clf_v),
            plan_ns: r.step.plan_ns,
            qp_ns: r.step.qp_ns,
            sent: r.sent,
            goal: match r.reference {
                Reference::Goal(g) | Reference::Pose { xy_m: g, .. } => Some(g),
                Reference::Nominal(_) => None,
            },
            nominal: match r.reference {
                Reference::Nominal(n) => Some([n.v_mps, n.omega_radps]),
                Reference::Goal(_) | Reference::Pose { .. } => None,
            },
            scan_angle_min_rad: r.scan.angle_min_rad,
            scan_angle_increment_rad: r.scan.angle_increment_rad,
            odometry: OdometryRow {
                x_m: odom.pose.x_m,
                y_m: odom.pose.y_m,
                theta_rad: odom.pose.theta_rad,
                v_mps: odom.v_mps,
                omega_radps: odom.omega_radps,
                stamp_ns: odom.stamp_ns,
            },
            models: telemetry
                .iter()
                .map(|m| ModelRow {
                    center: m.center,
                    a_m: m.a_m,
                    b_m: m.b_m,
                    phi_rad: m.phi_rad,
                    h: finite(m.h),
                })
                .collect(),
            neighbours: r
                .neighbours
                .iter()
                .map(|n| NeighbourRow {
                    id: n.id,
                    x_m: n.pose.x_m,
                    y_m: n.pose.y_m,
                    theta_rad: n.pose.theta_rad,
                    v_mps: n.v_mps,
                    omega_radps: n.omega_radps,
                    age_s: n.age_s,
                    uncertainty_m: n.uncertainty_m,
                })
                .collect(),
        };
        rec.write_json(&decision_topic, DECISION_CHANNEL, t, &decision)
    }

    /// `/<robot>/plan`: the guidance's way to the goal.
    fn plan_path(&mut self, r: &StepRecord<'_>, planner: &RobotPlanner) -> Result<(), RecordError> {
        let topic = format!("/{}/plan", r.robot);
        if !self.sinks.wants(&topic) {
            return Ok(());
        }
        let header = to_ros::header(r.stamp_ns, WORLD_FRAME);
        let way = Path {
            header: header.clone(),
            poses: planner
                .last_way()
                .iter()
                .map(|p| PoseStamped {
                    header: header.clone(),
                    pose: Pose::planar(p.x, p.y, 0.0),
                })
                .collect(),
        };
        self.sinks.write_ros(&topic, r.stamp_ns, &way)
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.sinks.messages()
    }

    /// Ends the recording: its files, in order.
    pub fn finish(self) -> Result<Vec<PathBuf>, RecordError> {
        self.sinks.finish()
    }
}

/// The step's markers: a `DELETEALL`, then the models, the point obstacles, the remembered
/// points and the other robots.
fn markers(
    r: &StepRecord<'_>,
    planner: &RobotPlanner,
    pose: &Pose2,
    telemetry: &[proto::msg::ModelTelemetry],
) -> MarkerArray {
    let header = to_ros::header(r.stamp_ns, WORLD_FRAME);
    let marker = |ns: &str, id: usize, kind: i32, color: ColorRgba| Marker {
        header: header.clone(),
        ns: ns.into(),
        id: i32::try_from(id).unwrap_or(i32::MAX),
        kind,
        action: marker_action::ADD,
        color,
        ..Marker::default()
    };
    let mut markers = vec![Marker {
        header: header.clone(),
        action: marker_action::DELETEALL,
        ..Marker::default()
    }];
    let safety = planner.safety();
    if let Some(percept) = &r.step.percept {
        for (i, (m, t)) in percept.obstacle_models().zip(telemetry).enumerate() {
            // An ellipse is a flat cylinder of its axes, turned by its angle: exact, and one
            // marker of a few hundred bytes where an outline would take a kilobyte or more.
            let e = &m.ellipse;
            let mut disc = marker(
                "models",
                i,
                marker_type::CYLINDER,
                ColorRgba::new(0.1, 0.4, 0.9, 0.6),
            );
            disc.pose = Pose::planar(e.center.x, e.center.y, e.phi_rad);
            disc.scale = Vector3 {
                x: 2.0 * e.a_m,
                y: 2.0 * e.b_m,
                z: 0.02,
            };
            markers.push(disc);
            let mut text = marker(
                "model_h",
                i,
                marker_type::TEXT_VIEW_FACING,
                ColorRgba::new(1.0, 1.0, 1.0, 1.0),
            );
            text.pose = Pose::planar(m.ellipse.center.x, m.ellipse.center.y, 0.0);
            text.scale = Vector3 {
                x: 0.0,
                y: 0.0,
                z: 0.06,
            };
            text.text = format!("h {:.3} m", t.h);
            markers.push(text);
        }
    }
    let dots = |ns: &str, points: Vec<Point>, color: ColorRgba| {
        let mut m = marker(ns, 0, marker_type::POINTS, color);
        m.scale = Vector3 {
            x: 0.02,
            y: 0.02,
            z: 0.0,
        };
        m.pose = Pose::default();
        m.points = points;
        m
    };
    markers.push(dots(
        "points",
        planner
            .point_obstacles()
            .iter()
            .map(|p| flat(p.x, p.y))
            .collect(),
        ColorRgba::new(1.0, 0.5, 0.0, 1.0),
    ));
    markers.push(dots(
        "memory",
        planner
            .remembered_near(pose, safety.noise_horizon_m)
            .iter()
            .map(|p| flat(p[0], p[1]))
            .collect(),
        ColorRgba::new(0.6, 0.6, 0.6, 1.0),
    ));
    for (i, n) in planner.neighbours_seen().iter().enumerate() {
        let c = body_center(&n.predicted_pose(), safety);
        let mut disc = marker(
            "robots",
            i,
            marker_type::CYLINDER,
            ColorRgba::new(0.9, 0.2, 0.2, 0.5),
        );
        let d = 2.0 * (safety.footprint_radius_m + n.uncertainty_m.max(0.0));
        disc.scale = Vector3 {
            x: d,
            y: d,
            z: 0.05,
        };
        disc.pose = Pose::planar(c.x, c.y, 0.0);
        markers.push(disc);
    }
    MarkerArray { markers }
}
