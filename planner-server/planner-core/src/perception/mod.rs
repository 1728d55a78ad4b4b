//! Perception: scan -> world points -> DBSCAN clusters -> one obstacle model per cluster, and
//! one per piece of a cluster (see [`pieces`]).
//!
//! Everything here is pure: settings and inputs in, data out; no clock, no I/O.

pub mod dbscan;
pub mod distance;
pub mod ellipse;
pub mod hull;
pub mod models;
pub mod mvee;
pub mod pieces;
pub mod scan;

pub use dbscan::{dbscan, Clustering, DbscanSettings, DbscanWorkspace, NOISE};
pub use ellipse::Ellipse;
pub use hull::{convex_hull, HullWorkspace};
pub use models::{fit_model, ModelKind, ModelSettings, ObstacleModel};
use pieces::PieceWorkspace;
pub use pieces::{piece_ranges, Piece, PieceSettings};
pub use scan::{deskew, scan_to_points, ScanPoints, SensorMount};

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
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct PerceptionSettings {
    pub dbscan: DbscanSettings,
    pub model: ModelKind,
    pub fit: ModelSettings,
    pub pieces: PieceSettings,
    /// The local world model: what earlier scans returned ([`crate::memory`]).
    pub memory: crate::memory::MemorySettings,
    /// The robot's LiDAR, when known: its rated range window is applied on top of the one
    /// each scan states, so that a driver that publishes `range_min = 0` (the LDS-02's
    /// `ld08_driver`) does not hide the 0.16 m under which the sensor is blind. Default none:
    /// the scans' own window.
    pub lidar: Option<proto::lidar::LidarModel>,
}

impl PerceptionSettings {
    pub fn validate(&self) -> Result<(), PerceptionError> {
        self.dbscan.validate()?;
        self.fit.validate()?;
        self.pieces.validate()?;
        self.memory.validate()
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
    /// The model of the whole cluster (the paper's tables use it).
    pub model: ObstacleModel,
    /// The cluster's pieces, each with its own model; empty when splitting is off or the
    /// cluster is one piece, and then `model` stands for it. The pieces' members together are
    /// the cluster's.
    pub pieces: Vec<Piece>,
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

impl Percept {
    /// The models the safety filter keeps clear of: per cluster, its pieces' models when it
    /// has pieces, else its own.
    pub fn obstacle_models(&self) -> impl Iterator<Item = &ObstacleModel> {
        self.clusters.iter().flat_map(|c| {
            let whole = c.pieces.is_empty().then_some(&c.model);
            c.pieces.iter().map(|p| &p.model).chain(whole)
        })
    }
}

/// Clusters and models a scan taken at `world_from_robot`. A caller with a stream of scans
/// keeps a [`Perceiver`] instead.
pub fn perceive_scan(
    scan: &LaserScan,
    world_from_robot: &Pose2,
    mount: &SensorMount,
    settings: &PerceptionSettings,
) -> Result<Percept, PerceptionError> {
    Perceiver::default().perceive_scan(scan, world_from_robot, mount, settings)
}

/// Clusters and models a set of world-frame points. Non-finite points come out as noise.
pub fn perceive_points(
    points: Vec<Point2<f64>>,
    settings: &PerceptionSettings,
) -> Result<Percept, PerceptionError> {
    Perceiver::default().perceive_points(points, settings)
}

/// How a scan's beams were taken: over `revolution_s` (0: in an instant), the robot driving
/// `velocity` (`(v, omega)`, its own frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sweep {
    pub velocity: (f64, f64),
    pub revolution_s: f64,
}

impl Sweep {
    /// A scan taken in an instant.
    pub const INSTANT: Sweep = Sweep {
        velocity: (0.0, 0.0),
        revolution_s: 0.0,
    };
}

/// Perception's buffers, kept from one scan to the next (one per robot, as the QP keeps its
/// workspace): once it has seen the largest scan of a stream, a step allocates only the
/// percept it returns.
#[derive(Debug, Default)]
pub struct Perceiver {
    dbscan: DbscanWorkspace,
    hulls: HullWorkspace,
    /// Where each cluster's points start in `grouped_points` and `grouped_ids`, and, last,
    /// where the last one ends.
    starts: Vec<usize>,
    cursor: Vec<usize>,
    /// The clusters' points, one cluster after another, each in input (beam) order.
    grouped_points: Vec<Point2<f64>>,
    grouped_ids: Vec<u32>,
    fan: Vec<Point2<f64>>,
    pieces: PieceWorkspace,
}

impl Perceiver {
    /// [`perceive_scan`] with this perceiver's buffers.
    pub fn perceive_scan(
        &mut self,
        scan: &LaserScan,
        world_from_robot: &Pose2,
        mount: &SensorMount,
        settings: &PerceptionSettings,
    ) -> Result<Percept, PerceptionError> {
        self.perceive_sweep(scan, world_from_robot, mount, Sweep::INSTANT, settings)
    }

    /// [`Self::perceive_scan`] for a scan whose beams were taken over `sweep` while the
    /// robot drove, `world_from_robot` its pose at the scan's stamp (the sweep's end): each
    /// point is placed from the robot's pose at its beam's instant
    /// ([`deskew`]).
    pub fn perceive_sweep(
        &mut self,
        scan: &LaserScan,
        world_from_robot: &Pose2,
        mount: &SensorMount,
        sweep: Sweep,
        settings: &PerceptionSettings,
    ) -> Result<Percept, PerceptionError> {
        settings.validate()?;
        let mut sp = ScanPoints::default();
        scan_to_points(scan, world_from_robot, mount, &mut sp);
        deskew(
            &mut sp.points_in_world,
            &sp.beams,
            scan.ranges_m.len(),
            world_from_robot,
            sweep.velocity,
            sweep.revolution_s,
        );
        let sensor = world_from_robot.compose(&mount.robot_from_sensor);
        let seen_from = SeenFrom {
            viewpoint: Point2::new(sensor.x_m, sensor.y_m),
            beams: &sp.beams,
            beam_count: scan.ranges_m.len(),
        };
        let mut percept = self.perceive(sp.points_in_world, Some(seen_from), settings)?;
        percept.beams = sp.beams;
        Ok(percept)
    }

    /// [`perceive_points`] with this perceiver's buffers.
    pub fn perceive_points(
        &mut self,
        points: Vec<Point2<f64>>,
        settings: &PerceptionSettings,
    ) -> Result<Percept, PerceptionError> {
        settings.validate()?;
        self.perceive(points, None, settings)
    }

    /// `seen_from`: the scan that `points` come from, if they do. The callers have validated
    /// `settings`.
    fn perceive(
        &mut self,
        points: Vec<Point2<f64>>,
        seen_from: Option<SeenFrom<'_>>,
        settings: &PerceptionSettings,
    ) -> Result<Percept, PerceptionError> {
        let viewpoint = seen_from.as_ref().map(|s| s.viewpoint);
        let clustering = self.dbscan.run(&points, &settings.dbscan)?;
        // Clusters' points grouped by a counting sort over the labels, a run of equal labels
        // at a time: in a scan a cluster is a few runs of consecutive beams.
        let runs = || {
            let mut first = 0;
            clustering.labels.chunk_by(|a, b| a == b).map(move |run| {
                first += run.len();
                (run[0], first - run.len()..first)
            })
        };
        let starts = &mut self.starts;
        starts.clear();
        starts.resize(clustering.cluster_count + 1, 0);
        for (label, run) in runs().filter(|(label, _)| *label >= 0) {
            starts[label as usize + 1] += run.len();
        }
        for c in 1..starts.len() {
            starts[c] += starts[c - 1];
        }
        let grouped = starts[clustering.cluster_count];
        // Every slot is written before it is read, so the buffers only ever grow.
        if self.grouped_ids.len() < grouped {
            self.grouped_ids.resize(grouped, 0);
            self.grouped_points.resize(grouped, Point2::origin());
        }
        let cursor = &mut self.cursor;
        cursor.clear();
        cursor.extend_from_slice(&starts[..clustering.cluster_count]);
        for (label, run) in runs().filter(|(label, _)| *label >= 0) {
            let at = cursor[label as usize];
            cursor[label as usize] += run.len();
            self.grouped_points[at..at + run.len()].copy_from_slice(&points[run.clone()]);
            for (id, i) in self.grouped_ids[at..at + run.len()].iter_mut().zip(run) {
                *id = i as u32;
            }
        }
        let clusters = (0..clustering.cluster_count)
            .map(|id| {
                let range = self.starts[id]..self.starts[id + 1];
                let gathered = &self.grouped_points[range.clone()];
                let hull = viewpoint
                    .and_then(|o| {
                        hull_of_scan_cluster(gathered, &o, &mut self.fan, &mut self.hulls)
                    })
                    .unwrap_or_else(|| convex_hull(gathered));
                let model = fit_model(settings.model, gathered, &hull, &settings.fit);
                let ids = &self.grouped_ids[range];
                // A cluster whose model stays far from the sensor keeps its one model: no
                // barrier row can bind that far off, and it is split once the robot nears.
                // Both the model and the points count (`ellipse-paper` does not hold them all).
                let near = || {
                    viewpoint.is_none_or(|o| {
                        let range = settings.pieces.split_range_m;
                        distance::ellipse_clearance(&model.ellipse, &o).distance_m < range
                            || hull.iter().any(|p| (p - o).norm() < range)
                    })
                };
                let pieces = if settings.pieces.enabled && near() {
                    let start = seen_from.as_ref().map_or(0, |s| s.split_start(ids));
                    self.pieces
                        .pieces(gathered, ids, start, settings, viewpoint)
                } else {
                    Vec::new()
                };
                Cluster {
                    id: id as u32,
                    members: ids.to_vec(),
                    hull,
                    model,
                    pieces,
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
}

/// Where the points given to [`Perceiver::perceive`] come from, when they are a scan's.
struct SeenFrom<'a> {
    /// Where the sensor stood: the hulls of clusters, which are fans around it, skip their sort.
    viewpoint: Point2<f64>,
    /// The beam of each point, and the scan's number of beams.
    beams: &'a [u32],
    beam_count: usize,
}

impl SeenFrom<'_> {
    /// Where, among a cluster's members (`ids`, in beam order), its outline starts: after the
    /// widest hole between the beams of consecutive members, counting the hole across the
    /// scan's first beam. For most clusters that hole is the widest and the outline starts at
    /// the first member. A cluster that straddles the first beam comes as two runs, the end of
    /// its outline (from beam 0 on) before its start (the scan's last beams): it starts at its
    /// second run, so that the split reads its outline in one go.
    fn split_start(&self, ids: &[u32]) -> usize {
        let beam = |i: usize| self.beams[ids[i] as usize] as usize;
        let Some(last) = ids.len().checked_sub(1) else {
            return 0;
        };
        let mut widest = (0, (beam(0) + self.beam_count).saturating_sub(beam(last)));
        for i in 1..ids.len() {
            let hole = beam(i) - beam(i - 1);
            if hole > widest.1 {
                widest = (i, hole);
            }
        }
        widest.0
    }
}

/// The hull of a cluster of one scan, its points in beam order, without sorting when they
/// form a fan around the sensor. A cluster that straddles the scan's first beam comes as two
/// runs (its last beams first): it is tried again from where the bearing steps back. A
/// clockwise scan is read backwards.
fn hull_of_scan_cluster(
    in_beam_order: &[Point2<f64>],
    sensor: &Point2<f64>,
    fan: &mut Vec<Point2<f64>>,
    hulls: &mut HullWorkspace,
) -> Option<Vec<Point2<f64>>> {
    let points = in_beam_order;
    if points.len() < 3 {
        return None;
    }
    fan.clear();
    if hull::cross(sensor, &points[0], &points[1]) < 0.0 {
        fan.extend(points.iter().rev());
    } else {
        fan.extend_from_slice(points);
    }
    if let Some(hull) = hulls.of_fan(fan, sensor) {
        return Some(hull);
    }
    let step_back = (1..fan.len()).find(|&i| hull::cross(sensor, &fan[i - 1], &fan[i]) <= 0.0)?;
    fan.rotate_left(step_back);
    hulls.of_fan(fan, sensor)
}

/// A perception setting that must be a positive, finite number ([`proto::positive`]).
fn positive_setting(field: &'static str, value: f64) -> Result<(), PerceptionError> {
    proto::positive(field, value)
        .map(|_| ())
        .map_err(|e| PerceptionError::InvalidSetting {
            field,
            reason: format!("must be a positive number, got {}", e.value),
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped(name: &str) -> (LaserScan, Pose2, SensorMount) {
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../proto/fleet-sim/scans")
            .join(name);
        let text = std::fs::read_to_string(&path).expect("shipped scan");
        let file: proto::scan_file::ScanFile = serde_json::from_str(&text).expect("scan JSON");
        let r = file.check().expect("valid scan");
        (
            r.scan,
            r.world_from_robot,
            SensorMount::or_burger(r.robot_from_sensor),
        )
    }

    /// One perceiver over a stream of different inputs gives what a fresh one gives each time:
    /// nothing a scan leaves in the buffers reaches the next, pieces included.
    #[test]
    fn a_kept_perceiver_matches_fresh_ones() {
        let scans = [shipped("room_2048.json"), shipped("paper_360.json")];
        // An L in file order, which splits into pieces on the points path.
        let corner: Vec<_> = (0..=100)
            .map(|i| Point2::new(1.0 - i as f64 * 0.01, 0.0))
            .chain((1..=100).map(|i| Point2::new(0.0, i as f64 * 0.01)))
            .collect();
        let mut perceiver = Perceiver::default();
        for kind in ModelKind::ALL {
            let split = PerceptionSettings {
                model: kind,
                ..PerceptionSettings::default()
            };
            let whole = PerceptionSettings {
                pieces: PieceSettings {
                    enabled: false,
                    ..PieceSettings::default()
                },
                ..split
            };
            let finer = PerceptionSettings {
                pieces: PieceSettings {
                    tolerance_m: 0.01,
                    max_length_m: 0.2,
                    ..PieceSettings::default()
                },
                ..split
            };
            for settings in [split, whole, finer] {
                for (scan, pose, mount) in scans.iter().chain(scans.iter().rev()) {
                    let kept = perceiver.perceive_scan(scan, pose, mount, &settings);
                    assert_eq!(kept, perceive_scan(scan, pose, mount, &settings), "{kind}");
                    let pieces: usize = kept
                        .expect("valid")
                        .clusters
                        .iter()
                        .map(|c| c.pieces.len())
                        .sum();
                    if scan.ranges_m.len() == 2048 {
                        assert_eq!(
                            pieces > 0,
                            settings.pieces.enabled,
                            "{kind}: the room splits"
                        );
                    }
                }
                // A cluster-free input, and the points path.
                let few = vec![Point2::new(0.0, 0.0), Point2::new(5.0, 5.0)];
                let kept = perceiver.perceive_points(few.clone(), &settings);
                assert_eq!(kept, perceive_points(few, &settings));
                let kept = perceiver.perceive_points(corner.clone(), &settings);
                assert_eq!(kept, perceive_points(corner.clone(), &settings));
                assert_eq!(
                    kept.expect("valid").clusters[0].pieces.is_empty(),
                    !settings.pieces.enabled
                );
            }
        }
    }

    #[test]
    fn piece_settings_are_read_and_checked_with_the_others() {
        let settings: PerceptionSettings =
            toml::from_str("[pieces]\nenabled = false\ntolerance_m = 0.05\n").expect("valid TOML");
        assert!(!settings.pieces.enabled);
        assert_eq!(settings.pieces.tolerance_m, 0.05);
        assert_eq!(
            settings.pieces.max_length_m,
            PieceSettings::default().max_length_m
        );
        assert!(toml::from_str::<PerceptionSettings>("[pieces]\nmax_length = 1.0\n").is_err());
        let bad = PerceptionSettings {
            pieces: PieceSettings {
                max_gap_m: 0.0,
                ..PieceSettings::default()
            },
            ..PerceptionSettings::default()
        };
        assert_eq!(
            bad.validate(),
            Err(PerceptionError::InvalidSetting {
                field: "max_gap_m",
                reason: "must be a positive number, got 0".into()
            })
        );
        assert!(perceive_points(Vec::new(), &bad).is_err());
    }

    /// Every cluster of the shipped scans, the one across the first beam included, takes the
    /// fan path, and its hull is the sorted chain's.
    #[test]
    fn scan_clusters_are_fans_with_the_sorted_hull() {
        for name in ["paper_360.json", "room_2048.json"] {
            let (scan, pose, mount) = shipped(name);
            let percept = perceive_scan(&scan, &pose, &mount, &PerceptionSettings::default())
                .expect("valid settings");
            assert!(!percept.clusters.is_empty(), "{name}");
            let sensor = pose.compose(&mount.robot_from_sensor);
            let sensor = Point2::new(sensor.x_m, sensor.y_m);
            let mut fan = Vec::new();
            for cluster in &percept.clusters {
                let pts: Vec<_> = cluster
                    .members
                    .iter()
                    .map(|&i| percept.points[i as usize])
                    .collect();
                let via_fan =
                    hull_of_scan_cluster(&pts, &sensor, &mut fan, &mut HullWorkspace::default());
                assert_eq!(
                    via_fan.as_ref(),
                    Some(&convex_hull(&pts)),
                    "{name} cluster {}",
                    cluster.id
                );
                assert_eq!(via_fan.as_ref(), Some(&cluster.hull));
            }
        }
    }
}
