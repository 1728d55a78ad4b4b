//! `planner-server inspect`: the input files it reads and the JSON it prints.
//!
//! Input files are users' hand-made or exported data, so every error names the file and the
//! line or field, and nothing in them can make perception panic.

use nalgebra::Point2;
use planner_core::perception::{
    perceive_points, perceive_scan, ModelKind, ObstacleModel, Percept, PerceptionSettings,
    SensorMount,
};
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

/// Either error `inspect` can end in.
#[derive(Debug, thiserror::Error)]
pub enum InspectError {
    #[error(transparent)]
    Input(#[from] InputError),
    #[error(transparent)]
    Perception(#[from] planner_core::perception::PerceptionError),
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
