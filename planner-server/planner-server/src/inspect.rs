//! `planner-server inspect`: the input files it reads and the JSON it prints.
//!
//! Input files are users' hand-made or exported data, so every error names the file and the
//! line or field, and nothing in them can make perception panic.

use nalgebra::Point2;
use planner_core::perception::{
    perceive_points, perceive_scan, ModelKind, ObstacleModel, Percept, PerceptionSettings,
    SensorMount,
};
use planner_core::safety::Odometry;
use proto::scan_file::ScanFile;
use proto::{LaserScan, Pose2};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Why an input file was refused.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: line {line}: {reason}")]
    Line {
        path: PathBuf,
        line: usize,
        reason: String,
    },
    #[error("{path}: field `{field}`: {reason}")]
    Field {
        path: PathBuf,
        field: String,
        reason: String,
    },
    #[error("{path}: {reason}")]
    Json { path: PathBuf, reason: String },
}

/// A file's text; a scan may also be a built-in scan's name ([`fleet_sim::builtin::read_scan`]).
fn read(path: &Path) -> Result<String, InputError> {
    fleet_sim::builtin::read_scan(path).map_err(|source| InputError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Parses a points CSV: a header line `x,y`, then one `x,y` pair in metres per line. Blank
/// lines and lines starting with `#` are skipped.
pub fn parse_points_csv(path: &Path, text: &str) -> Result<Vec<Point2<f64>>, InputError> {
    let line_err = |line: usize, reason: String| InputError::Line {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let mut rows = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    match rows.next() {
        None => return Err(line_err(1, "missing header `x,y`".into())),
        Some((n, header)) => {
            let cols: Vec<&str> = header.split(',').map(str::trim).collect();
            if cols != ["x", "y"] {
                return Err(line_err(
                    n,
                    format!("expected header `x,y`, found `{header}`"),
                ));
            }
        }
    }
    let mut points = Vec::new();
    for (n, row) in rows {
        let fields: Vec<&str> = row.split(',').map(str::trim).collect();
        if fields.len() != 2 {
            return Err(line_err(
                n,
                format!("expected 2 fields `x,y`, found {}", fields.len()),
            ));
        }
        let mut xy = [0.0f64; 2];
        for (slot, (name, field)) in xy.iter_mut().zip(["x", "y"].iter().zip(&fields)) {
            let v: f64 = field
                .parse()
                .map_err(|_| line_err(n, format!("{name} = `{field}` is not a number")))?;
            if !v.is_finite() {
                return Err(line_err(n, format!("{name} = `{field}` is not finite")));
            }
            *slot = v;
        }
        points.push(Point2::new(xy[0], xy[1]));
    }
    Ok(points)
}

/// Parses a scan file (see [`proto::scan_file`]); the sensor mount defaults to the
/// TurtleBot3's when the file has no `sensor_offset`.
pub fn parse_scan_json(
    path: &Path,
    text: &str,
) -> Result<(LaserScan, Pose2, SensorMount), InputError> {
    let file: ScanFile = serde_json::from_str(text).map_err(|e| InputError::Json {
        path: path.to_path_buf(),
        // serde_json's message names the field and gives line and column.
        reason: e.to_string(),
    })?;
    let record = file.check().map_err(|e| InputError::Field {
        path: path.to_path_buf(),
        field: e.field.to_string(),
        reason: e.reason,
    })?;
    let mount = record
        .robot_from_sensor
        .map(|robot_from_sensor| SensorMount { robot_from_sensor })
        .unwrap_or_default();
    Ok((record.scan, record.world_from_robot, mount))
}

/// The input of one `inspect` run.
#[derive(Debug, Clone)]
pub enum InspectInput {
    Points(PathBuf),
    Scan(PathBuf),
}

/// A scan of a recording, where it was taken and when: what `inspect --mcap` perceives.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordedScan {
    #[serde(skip)]
    pub scan: LaserScan,
    /// Where the robot was at the scan's stamp, world frame: the pose the planner perceived
    /// it at (its decision's odometry, extrapolated to the stamp), or the robot's own
    /// odometry at or before the stamp (a recording of the agent's).
    #[serde(skip)]
    pub world_from_robot: Pose2,
    #[serde(skip)]
    pub mount: SensorMount,
    /// The scan's stamp, robot clock, ns.
    pub stamp_ns: u64,
    /// The scan's time after the recording's first message, s.
    pub at_s: f64,
    /// Where the pose came from: `decision` or `odom`.
    pub pose_from: &'static str,
    /// Where the LiDAR mount came from: `planner`, `agent` or `default`.
    pub mount_from: &'static str,
}

/// Why a recorded scan could not be taken.
#[derive(Debug, thiserror::Error)]
pub enum RecordedScanError {
    #[error(transparent)]
    Read(#[from] fleet_record::read::ReadError),
    #[error("{path}: no scans of robot `{robot}` (robots with scans: {robots}): check --robot")]
    NoRobot {
        path: PathBuf,
        robot: String,
        robots: String,
    },
    #[error("{path}: robot `{robot}`'s first scan is {first_s:.3} s after the recording's first message, after --at {at_s}: give a later --at")]
    TooEarly {
        path: PathBuf,
        robot: String,
        at_s: f64,
        first_s: f64,
    },
    #[error("{path}: robot `{robot}`'s scan at {stamp_ns} ns has no pose: neither a /{robot}/decision of its stamp nor a /{robot}/odom at or before it")]
    NoPose {
        path: PathBuf,
        robot: String,
        stamp_ns: u64,
    },
}

/// What `inspect` reads of a recorded decision: the scan's exact angles and the odometry.
#[derive(Debug, serde::Deserialize)]
struct DecisionPose {
    stamp_ns: u64,
    scan_angle_min_rad: f64,
    scan_angle_increment_rad: f64,
    odometry: crate::record::OdometryRow,
}

/// The LiDAR mount of a `/<robot>/planner` or `/<robot>/agent` message.
#[derive(Debug, serde::Deserialize)]
struct MountRecord {
    robot_from_sensor: [f64; 3],
}

/// The scan of `robot` in the recording `path` at or just before `at_s` s after its first
/// message, with its pose and the LiDAR's mount, as the planner's or the agent's recording has
/// them.
pub fn recorded_scan(
    path: &Path,
    robot: &str,
    at_s: f64,
) -> Result<RecordedScan, RecordedScanError> {
    let file = fleet_record::read::read(path)?;
    let Some(channels) = file.robots.get(robot).filter(|r| !r.scans.is_empty()) else {
        let robots: Vec<&str> = file
            .robots
            .iter()
            .filter(|(_, r)| !r.scans.is_empty())
            .map(|(id, _)| id.as_str())
            .collect();
        return Err(RecordedScanError::NoRobot {
            path: path.to_path_buf(),
            robot: robot.to_owned(),
            robots: if robots.is_empty() {
                "none".into()
            } else {
                robots.join(", ")
            },
        });
    };
    let first_ns = file.first_ns.unwrap_or(0);
    let since_s = |t: u64| t.saturating_sub(first_ns) as f64 * 1e-9;
    let at_ns = first_ns.saturating_add((at_s.max(0.0) * 1e9) as u64);
    let Some((&stamp_ns, scan)) = channels.scans.range(..=at_ns).next_back() else {
        let first = channels.scans.keys().next().copied().unwrap_or(0);
        return Err(RecordedScanError::TooEarly {
            path: path.to_path_buf(),
            robot: robot.to_owned(),
            at_s,
            first_s: since_s(first),
        });
    };
    let mut scan = scan.clone();
    let decisions: Vec<(u64, DecisionPose)> = file.json(robot, "decision")?;
    let decision = decisions.iter().find(|(_, d)| d.stamp_ns == stamp_ns);
    let (odometry, pose_from) = match decision {
        Some((_, d)) => {
            // The angles as planned on: the message holds them as f32.
            scan.angle_min_rad = d.scan_angle_min_rad;
            scan.angle_increment_rad = d.scan_angle_increment_rad;
            (d.odometry.odometry(), "decision")
        }
        None => {
            let Some((&t, o)) = channels.odometry.range(..=stamp_ns).next_back() else {
                return Err(RecordedScanError::NoPose {
                    path: path.to_path_buf(),
                    robot: robot.to_owned(),
                    stamp_ns,
                });
            };
            let odometry = Odometry {
                pose: o.pose,
                v_mps: o.v_mps,
                omega_radps: o.omega_radps,
                stamp_ns: t,
            };
            (odometry, "odom")
        }
    };
    let mut mount_from = "default";
    let mut mount = SensorMount::default();
    for channel in ["agent", "planner"] {
        if let Some((_, m)) = file.json::<MountRecord>(robot, channel)?.last() {
            let [x, y, theta] = m.robot_from_sensor;
            mount = SensorMount {
                robot_from_sensor: Pose2::new(x, y, theta),
            };
            mount_from = channel;
        }
    }
    Ok(RecordedScan {
        scan,
        world_from_robot: odometry.pose_at(stamp_ns),
        mount,
        stamp_ns,
        at_s: since_s(stamp_ns),
        pose_from,
        mount_from,
    })
}

/// Reads the input and runs perception on it.
pub fn inspect(
    input: &InspectInput,
    settings: &PerceptionSettings,
) -> Result<Percept, InspectError> {
    match input {
        InspectInput::Points(path) => {
            let points = parse_points_csv(path, &read(path)?)?;
            Ok(perceive_points(points, settings)?)
        }
        InspectInput::Scan(path) => {
            let (scan, pose, mount) = parse_scan_json(path, &read(path)?)?;
            Ok(perceive_scan(&scan, &pose, &mount, settings)?)
        }
    }
}

/// `inspect --mcap`: perception on the scan of `robot` at or just before `at_s` s after the
/// recording's first message ([`recorded_scan`]), and which scan that was.
pub fn inspect_recorded(
    path: &Path,
    robot: &str,
    at_s: f64,
    settings: &PerceptionSettings,
) -> Result<(Percept, RecordedScan), InspectError> {
    let r = recorded_scan(path, robot, at_s)?;
    let percept = perceive_scan(&r.scan, &r.world_from_robot, &r.mount, settings)?;
    Ok((percept, r))
}

/// Either error `inspect` can end in.
#[derive(Debug, thiserror::Error)]
pub enum InspectError {
    #[error(transparent)]
    Input(#[from] InputError),
    #[error(transparent)]
    Perception(#[from] planner_core::perception::PerceptionError),
    #[error(transparent)]
    Recording(#[from] RecordedScanError),
}

/// The JSON `inspect` prints (DESIGN section 7), plus each model's coverage, the points and
/// each cluster's pieces.
#[derive(Debug, Serialize)]
pub struct InspectReport {
    pub model: String,
    pub eps_m: f64,
    pub min_points: usize,
    pub points: Vec<[f64; 2]>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub beams: Vec<u32>,
    pub labels: Vec<i32>,
    pub clusters: Vec<ClusterReport>,
}

#[derive(Debug, Serialize)]
pub struct ClusterReport {
    pub id: u32,
    pub size: usize,
    pub model: ModelReport,
    pub hull: Vec<[f64; 2]>,
    /// Empty when the cluster is one piece (its model stands for it) or splitting is off.
    pub pieces: Vec<PieceReport>,
}

#[derive(Debug, Serialize)]
pub struct PieceReport {
    pub size: usize,
    pub model: ModelReport,
    pub hull: Vec<[f64; 2]>,
}

#[derive(Debug, Serialize)]
pub struct ModelReport {
    pub kind: String,
    pub center: [f64; 2],
    pub a: f64,
    pub b: f64,
    pub phi: f64,
    pub area: f64,
    pub coverage: f64,
}

fn xy(p: &Point2<f64>) -> [f64; 2] {
    [p.x, p.y]
}

impl ModelReport {
    fn new(model: &ObstacleModel) -> Self {
        let e = &model.ellipse;
        let is_circle = matches!(model.kind, ModelKind::CircleCentroid | ModelKind::CircleMin);
        Self {
            kind: model.kind.name().to_string(),
            center: xy(&e.center),
            a: e.a_m,
            b: e.b_m,
            phi: if is_circle { 0.0 } else { e.phi_rad },
            area: e.area_m2(),
            coverage: model.coverage,
        }
    }
}

impl InspectReport {
    pub fn new(percept: &Percept, settings: &PerceptionSettings) -> Self {
        Self {
            model: settings.model.name().to_string(),
            eps_m: settings.dbscan.eps_m,
            min_points: settings.dbscan.min_points,
            points: percept.points.iter().map(xy).collect(),
            beams: percept.beams.clone(),
            labels: percept.labels.clone(),
            clusters: percept
                .clusters
                .iter()
                .map(|c| ClusterReport {
                    id: c.id,
                    size: c.members.len(),
                    model: ModelReport::new(&c.model),
                    hull: c.hull.iter().map(xy).collect(),
                    pieces: c
                        .pieces
                        .iter()
                        .map(|p| PieceReport {
                            size: p.members.len(),
                            model: ModelReport::new(&p.model),
                            hull: p.hull.iter().map(xy).collect(),
                        })
                        .collect(),
                })
                .collect(),
        }
    }
}
