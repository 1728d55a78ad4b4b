//! `planner-server replay`: re-plans every step of a recording ([`crate::record`]) from what
//! it recorded (the scan, the odometry, the goal, the other robots as given), with the
//! recorded planner settings or others, and says where the commands part from the recorded
//! ones. Deterministic: the same settings give the recorded commands exactly, whatever
//! machine replays them.

use crate::record::{NeighbourRow, OdometryRow, PlanRecorder, PlannerRecord, StepRecord};
use fleet_record::read::ReadError;
use fleet_record::RecordError;
use planner_core::perception::{ModelKind, PerceptionSettings};
use planner_core::planner::{PlanError, RobotPlanner};
use planner_core::safety::{Controller, Neighbour, Nominal, Reference, SafetySettings};
use proto::clock::NoClock;
use proto::{LaserScan, Pose2};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Why a recording could not be replayed, naming the file and what in it.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error(transparent)]
    Read(#[from] ReadError),
    #[error("{path}: robot {robot} has no /{robot}/planner settings in this file (a file rotated out of a longer recording?): give --settings")]
    NoSettings { path: PathBuf, robot: String },
    #[error(
        "{path}: no plan steps (/<robot>/decision) in this file: was it recorded with --record?"
    )]
    Empty { path: PathBuf },
    #[error(transparent)]
    Plan(#[from] PlanError),
    #[error(transparent)]
    Record(#[from] RecordError),
}

/// What to replay with instead of what was recorded.
#[derive(Clone, Copy, Debug, Default)]
pub struct ReplayOverrides {
    /// Every robot's settings (a `planner.toml`'s), instead of each one's recorded ones.
    pub settings: Option<(PerceptionSettings, SafetySettings)>,
    pub model: Option<ModelKind>,
    pub controller: Option<Controller>,
}

/// How one robot's replayed commands compare with its recorded ones.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RobotReplay {
    pub robot: String,
    pub steps: usize,
    /// Steps whose command differs at all (bit for bit).
    pub differing: usize,
    pub max_dv_mps: f64,
    pub max_domega_radps: f64,
    /// The first step whose command differs: its stamp, s after the robot's first step.
    pub first_parting_s: Option<f64>,
}

/// A recorded plan step, as `replay` reads it back.
#[derive(Debug, Deserialize)]
struct RecordedStep {
    stamp_ns: u64,
    v_mps: f64,
    omega_radps: f64,
    sent: bool,
    /// `null` in filter mode.
    goal: Option<[f64; 2]>,
    /// Filter mode's nominal command (recordings before it have none).
    #[serde(default)]
    nominal: Option<[f64; 2]>,
    scan_angle_min_rad: f64,
    scan_angle_increment_rad: f64,
    odometry: OdometryRow,
    neighbours: Vec<NeighbourRow>,
}

/// One robot's part of the file.
#[derive(Default)]
struct RobotSteps {
    settings: Option<PlannerRecord>,
    /// Scans by stamp.
    scans: BTreeMap<u64, LaserScan>,
    steps: Vec<RecordedStep>,
}

/// Reads `path` and re-plans it; with `out`, writes the re-planned steps there as a new
/// recording. Robots are reported in name order.
pub fn replay(
    path: &Path,
    overrides: &ReplayOverrides,
    out: Option<&Path>,
) -> Result<Vec<RobotReplay>, ReplayError> {
    let robots = read(path)?;
    let mut recorder = match out {
        Some(out) => Some(PlanRecorder::create_in(
            out.parent().unwrap_or(Path::new(".")),
            &out.file_name().map_or_else(
                || "replay.mcap".to_owned(),
                |n| n.to_string_lossy().into_owned(),
            ),
            fleet_record::RecordOptions::default(),
        )?),
        None => None,
    };
    let mut report = Vec::new();
    for (robot, part) in &robots {
        let (mut perception, mut safety, mount) = match (&overrides.settings, &part.settings) {
            (Some((p, s)), recorded) => (*p, *s, recorded.as_ref().map(|r| r.robot_from_sensor)),
            (None, Some(r)) => (r.perception, r.safety, Some(r.robot_from_sensor)),
            (None, None) => {
                return Err(ReplayError::NoSettings {
                    path: path.to_path_buf(),
                    robot: robot.clone(),
                })
            }
        };
        if let Some(model) = overrides.model {
            perception.model = model;
        }
        if let Some(controller) = overrides.controller {
            let c = crate::eval::EvalConfig::on(perception, safety, perception.model, controller);
            (perception, safety) = (c.perception, c.safety);
        }
        let mut planner = RobotPlanner::new(perception, safety)?;
        if let Some([x, y, theta]) = mount {
            planner.mount.robot_from_sensor = Pose2::new(x, y, theta);
        }
        let mut result = RobotReplay {
            robot: robot.clone(),
            steps: 0,
            differing: 0,
            max_dv_mps: 0.0,
            max_domega_radps: 0.0,
            first_parting_s: None,
        };
        let first_ns = part.steps.first().map_or(0, |s| s.stamp_ns);
        let mut goal = None;
        for step in &part.steps {
            let Some(ros_scan) = part.scans.get(&step.stamp_ns) else {
                return Err(ReadError::Message {
                    path: path.to_path_buf(),
                    topic: format!("/{robot}/scan"),
                    stamp_ns: step.stamp_ns,
                    reason: "no scan of this step's stamp".into(),
                }
                .into());
            };
            let scan = LaserScan {
                angle_min_rad: step.scan_angle_min_rad,
                angle_increment_rad: step.scan_angle_increment_rad,
                ..ros_scan.clone()
            };
            let odometry = step.odometry.odometry();
            let neighbours: Vec<Neighbour> = step
                .neighbours
                .iter()
                .map(|n| Neighbour {
                    pose: Pose2::new(n.x_m, n.y_m, n.theta_rad),
                    v_mps: n.v_mps,
                    omega_radps: n.omega_radps,
                    age_s: n.age_s,
                    id: n.id,
                    uncertainty_m: n.uncertainty_m,
                })
                .collect();
            let reference = match (step.nominal, step.goal) {
                (Some([v_mps, omega_radps]), _) => {
                    Reference::Nominal(Nominal { v_mps, omega_radps })
                }
                (None, Some(g)) => {
                    // The server starts a robot's progress watch afresh on a new goal.
                    if goal.is_some_and(|old| old != g) {
                        planner.new_goal();
                    }
                    goal = Some(g);
                    Reference::Goal(g)
                }
                (None, None) => {
                    return Err(ReadError::Message {
                        path: path.to_path_buf(),
                        topic: format!("/{robot}/decision"),
                        stamp_ns: step.stamp_ns,
                        reason: "neither a goal nor a nominal command".into(),
                    }
                    .into())
                }
            };
            let planned = planner.plan_toward(
                &scan,
                &odometry,
                reference,
                &neighbours,
                step.stamp_ns,
                &NoClock,
            );
            let (dv, domega) = (
                planned.command.v_mps - step.v_mps,
                planned.command.omega_radps - step.omega_radps,
            );
            result.steps += 1;
            if dv != 0.0 || domega != 0.0 || dv.is_nan() || domega.is_nan() {
                result.differing += 1;
                result.max_dv_mps = result.max_dv_mps.max(dv.abs());
                result.max_domega_radps = result.max_domega_radps.max(domega.abs());
                if result.first_parting_s.is_none() {
                    result.first_parting_s =
                        Some((step.stamp_ns.saturating_sub(first_ns)) as f64 * 1e-9);
                }
            }
            if let Some(recorder) = recorder.as_mut() {
                recorder.record(
                    &StepRecord {
                        robot,
                        stamp_ns: step.stamp_ns,
                        scan: &scan,
                        odometry: &odometry,
                        reference,
                        neighbours: &neighbours,
                        step: &planned,
                        sent: step.sent,
                    },
                    &planner,
                )?;
            }
        }
        report.push(result);
    }
    if let Some(recorder) = recorder {
        recorder.finish()?;
    }
    Ok(report)
}

/// Every robot's settings, scans and steps, in file order ([`fleet_record::read`]).
fn read(path: &Path) -> Result<BTreeMap<String, RobotSteps>, ReplayError> {
    let file = fleet_record::read::read(path)?;
    let mut robots: BTreeMap<String, RobotSteps> = BTreeMap::new();
    for (robot, channels) in &file.robots {
        let steps: Vec<(u64, RecordedStep)> = file.json(robot, "decision")?;
        if steps.is_empty() {
            continue;
        }
        let settings: Vec<(u64, PlannerRecord)> = file.json(robot, "planner")?;
        robots.insert(
            robot.clone(),
            RobotSteps {
                settings: settings.into_iter().last().map(|(_, s)| s),
                scans: channels.scans.clone(),
                steps: steps.into_iter().map(|(_, s)| s).collect(),
            },
        );
    }
    if robots.is_empty() {
        return Err(ReplayError::Empty {
            path: path.to_path_buf(),
        });
    }
    Ok(robots)
}
