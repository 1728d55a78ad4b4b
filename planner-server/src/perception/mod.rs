//! Perception: scan -> world points -> DBSCAN clusters -> one obstacle model per cluster.
//!
//! Everything here is pure: settings and inputs in, data out; no clock, no I/O.

pub mod dbscan;
pub mod ellipse;
pub mod hull;
pub mod models;
pub mod mvee;
pub mod scan;

pub use dbscan::{dbscan, Clustering, DbscanSettings, NOISE};
pub use ellipse::Ellipse;
pub use hull::convex_hull;
pub use models::{fit_model, ModelKind, ModelSettings, ObstacleModel};
pub use scan::{scan_to_points, ScanPoints, SensorMount};

use nalgebra::Point2;
use proto::{LaserScan, Pose2};

/// Errors of the perception stage. Only settings can be wrong: any point set, however odd, has
/// an answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PerceptionError {
    #[error("invalid perception setting `{field}`: {reason}")]
    InvalidSetting { field: &'static str, reason: String },
    #[error("unknown obstacle model {0:?} (expected one of circle-centroid, circle-min, ellipse-paper, ellipse-cover, ellipse-mvee)")]
    UnknownModel(String),
}

/// All settings of the perception stage.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PerceptionSettings {
    pub dbscan: DbscanSettings,
    pub model: ModelKind,
    pub fit: ModelSettings,
}

impl PerceptionSettings {
    pub fn validate(&self) -> Result<(), PerceptionError> {
        self.dbscan.validate()?;
        self.fit.validate()
    }
}

/// One cluster and its model.
#[derive(Clone, Debug, PartialEq)]
pub struct Cluster {
    /// The DBSCAN label, numbered in scan order from 0.
    pub id: u32,
    /// Indices into [`Percept::points`] of the members, core and border, in scan order.
    pub members: Vec<u32>,
    /// Counter-clockwise convex hull of the members.
    pub hull: Vec<Point2<f64>>,
    pub model: ObstacleModel,
}

/// What perception makes of one scan.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Percept {
    /// Valid returns in the world frame.
    pub points: Vec<Point2<f64>>,
    /// Beam index of each point (empty when the input was points, not a scan).
    pub beams: Vec<u32>,
    /// DBSCAN label of each point, [`NOISE`] for noise.
    pub labels: Vec<i32>,
    pub clusters: Vec<Cluster>,
}

/// Clusters and models a scan taken at `world_from_robot`.
pub fn perceive_scan(
    scan: &LaserScan,
    world_from_robot: &Pose2,
    mount: &SensorMount,
    settings: &PerceptionSettings,
) -> Result<Percept, PerceptionError> {
    settings.validate()?;
    let mut sp = ScanPoints::default();
    scan_to_points(scan, world_from_robot, mount, &mut sp);
    let mut percept = perceive_points(sp.points_in_world, settings)?;
    percept.beams = sp.beams;
    Ok(percept)
}

/// Clusters and models a set of world-frame points. Non-finite points come out as noise.
pub fn perceive_points(
    points: Vec<Point2<f64>>,
    settings: &PerceptionSettings,
) -> Result<Percept, PerceptionError> {
    settings.validate()?;
    let clustering = dbscan(&points, &settings.dbscan)?;
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); clustering.cluster_count];
    for (i, &label) in clustering.labels.iter().enumerate() {
        if label >= 0 {
            members[label as usize].push(i as u32);
        }
    }
    let mut scratch: Vec<Point2<f64>> = Vec::new();
    let clusters = members
        .into_iter()
        .enumerate()
        .map(|(id, members)| {
            scratch.clear();
            scratch.extend(members.iter().map(|&i| points[i as usize]));
            let hull = convex_hull(&scratch);
            let model = fit_model(settings.model, &scratch, &hull, &settings.fit);
            Cluster {
                id: id as u32,
                members,
                hull,
                model,
            }
        })
        .collect();
    Ok(Percept {
        points,
        beams: Vec::new(),
        labels: clustering.labels,
        clusters,
    })
}
