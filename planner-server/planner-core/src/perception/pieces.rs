//! Clusters split into thin, short pieces, each with its own model.
//!
//! DBSCAN makes one cluster of walls that meet, of an L or U shaped desk, of a whole room seen
//! from inside, and one convex model of such a cluster holds free space (in a closed room, the
//! robot itself). A long straight cluster is no better off: the enclosing ellipse of a thin
//! wall of length L has a semi-major axis of about L / sqrt(2) and overhangs each end by a fifth
//! of L, which closes a doorway beside a 1.5 m wall. So each cluster is cut into pieces that lie
//! close to a short segment, and each piece gets a model of the cluster's kind.
//!
//! # The split
//!
//! The cluster's points are taken in their input order, which is assumed to run along the
//! obstacle's outline: for a scan it is beam order (a cluster that straddles the scan's first
//! beam is read from its second run on, see [`super::Perceiver`]); for
//! [`super::perceive_points`] it is the file's order. Then:
//!
//! 1. the points are cut into runs wherever two consecutive points are more than `max_gap_m`
//!    apart;
//! 2. split (Ramer-Douglas-Peucker): a run of three points or more whose points are not all
//!    within `tolerance_m` of its chord (the segment from its first point to its last) is split
//!    after the point farthest from that segment, and both halves are examined again;
//! 3. a run that passed step 2 but whose chord is longer than `max_length_m` is cut into
//!    `ceil(length / max_length_m)` parts of equal extent along the chord, by the points'
//!    projections on it. A part's chord is the stretch of the run's chord that its points
//!    project onto;
//! 4. merge: a piece joins the one before it when the two together still make a piece (no
//!    gap between them, chord no longer than `max_length_m`, every point within `tolerance_m`
//!    of it). Where step 2 cuts hangs on the noise of the chords' end points, and on a noisy
//!    wall it leaves runs of short pieces that one chord fits.
//!
//! For a scan, the tolerance and the longest chord of a run grow with its distance from the
//! sensor beyond `detail_range_m` (both times distance / `detail_range_m`): detail where the
//! robot is, few model fits for walls far off.
//!
//! Every piece therefore holds consecutive points, every point lies within `tolerance_m` of its
//! piece's chord, and, for input in outline order, no chord is longer than `max_length_m`
//! (both scaled so for far pieces of a scan; pieces of one or two points are fine: a pole seen by one beam). Input out of order gives
//! more and longer pieces, never an unsafe one: every point belongs to exactly one piece, and
//! each piece's model is fitted to its own points.
//!
//! The cost is that of Ramer-Douglas-Peucker: one pass over a run per level of splitting, so
//! O(n log n) for outlines whose splits are balanced (corners, arcs), O(n^2) only for
//! adversarial inputs; the length cut is one more pass, and a merge looks at no more points
//! than fit in one piece. The split allocates nothing once the [`super::Perceiver`]'s buffers
//! have grown to the largest cluster; each piece then allocates its members and hull, and its
//! model costs what the cluster's does (for `ellipse-mvee` that fit, not the split, is most of
//! the cost of pieces).

use super::models::{fit_model, ObstacleModel};
use super::{
    convex_hull, hull_of_scan_cluster, HullWorkspace, PerceptionError, PerceptionSettings,
};
use nalgebra::Point2;
use std::ops::Range;

/// Settings of the split of clusters into pieces.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct PieceSettings {
    /// Whether clusters are split at all. Default true; off, each cluster has its one model, as
    /// in the paper.
    pub enabled: bool,
    /// Largest distance in metres from a point of a piece to the piece's chord. Default 0.03 m:
    /// three times the LDS-01's range noise, so that a flat wall stays one run while a corner,
    /// or the arc of a pole, is cut.
    pub tolerance_m: f64,
    /// Longest chord of a piece, in metres: longer runs are cut into equal parts no longer than
    /// this. Default 0.4 m: the enclosing ellipse of a thin piece overhangs each of its ends by
    /// about a fifth of its length, here 8 cm.
    pub max_length_m: f64,
    /// Consecutive points farther apart than this, in metres, never share a piece. Default
    /// 0.15 m: a gap that narrow is no passage for a TurtleBot3 Burger (0.178 m across its
    /// wheels), so a model may bridge it; a wider one stays open.
    pub max_gap_m: f64,
    /// Within this distance of the sensor, in metres, pieces keep `tolerance_m` and
    /// `max_length_m`; farther away both grow in proportion to the distance. Default 1.0 m:
    /// a barrier row binds only for a model a few tenths of a metre from the robot, and the
    /// robot, at 4 cm per scan, is seen again from nearer long before a far piece matters,
    /// while fine pieces cost a model fit each.
    pub detail_range_m: f64,
    /// A scan's cluster whose model lies farther than this from the sensor, in metres, is not
    /// split: its one model stands for it until the robot comes nearer. Default 1.0 m: the
    /// clearance controller's rows bind only within about 0.3 m of the body, 17 scans of
    /// travel at full speed nearer than this.
    pub split_range_m: f64,
}

impl Default for PieceSettings {
    fn default() -> Self {
        Self {
            enabled: true,
            tolerance_m: 0.03,
            max_length_m: 0.4,
            max_gap_m: 0.15,
            detail_range_m: 1.0,
            split_range_m: 1.0,
        }
    }
}

/// The tolerance and longest chord of a run whose chord is `chord`, seen from `viewpoint`.
fn limits(
    settings: &PieceSettings,
    viewpoint: Option<&Point2<f64>>,
    chord: [Point2<f64>; 2],
) -> (f64, f64) {
    let scale = viewpoint.map_or(1.0, |o| {
        let (a, b) = (chord[0], chord[1]);
        let ab = b - a;
        let t = if ab.norm_squared() > 0.0 {
            ((o - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        ((a + ab * t - o).norm() / settings.detail_range_m).max(1.0)
    });
    (settings.tolerance_m * scale, settings.max_length_m * scale)
}

impl PieceSettings {
    pub fn validate(&self) -> Result<(), PerceptionError> {
        for (field, value) in [
            ("tolerance_m", self.tolerance_m),
            ("max_length_m", self.max_length_m),
            ("max_gap_m", self.max_gap_m),
            ("detail_range_m", self.detail_range_m),
            ("split_range_m", self.split_range_m),
        ] {
            super::positive_setting(field, value)?;
        }
        Ok(())
    }
}

/// One piece of a cluster and its model.
#[derive(Clone, Debug, PartialEq)]
pub struct Piece {
    /// Indices into [`super::Percept::points`] of the piece's points, in split order (see the
    /// module's documentation).
    pub members: Vec<u32>,
    /// Counter-clockwise convex hull of the members.
    pub hull: Vec<Point2<f64>>,
    /// Fitted to the members alone, of the kind the settings select.
    pub model: ObstacleModel,
}

/// A piece as the split finds it: where it lies in the split order, and its chord.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Span {
    start: usize,
    end: usize,
    chord: [Point2<f64>; 2],
}

/// The ranges of consecutive `points` that make the pieces, in order; they cover `points`
/// exactly. The pure form of what [`super::Perceiver`] does per cluster.
pub fn piece_ranges(points: &[Point2<f64>], settings: &PieceSettings) -> Vec<Range<usize>> {
    let (mut pending, mut found) = (Vec::new(), Vec::new());
    split(points, settings, None, &mut pending, &mut found);
    found.iter().map(|s| s.start..s.end).collect()
}

/// The split's buffers, kept from one cluster (and one scan) to the next.
#[derive(Debug, Default)]
pub(super) struct PieceWorkspace {
    /// The cluster's points, and their indices into the percept's points, in split order.
    points: Vec<Point2<f64>>,
    ids: Vec<u32>,
    /// Runs still to examine, the next one last.
    pending: Vec<(usize, usize)>,
    found: Vec<Span>,
    fan: Vec<Point2<f64>>,
    hulls: HullWorkspace,
}

impl PieceWorkspace {
    /// The pieces of one cluster, `points` and `ids` in input order, split from position
    /// `start` on (the positions before it come last), each with a model of `settings.model`.
    /// `viewpoint`: where the sensor stood, when the points are a scan's (the hulls then skip
    /// their sort). Empty when the cluster is one piece: its own model then stands for it.
    pub(super) fn pieces(
        &mut self,
        points: &[Point2<f64>],
        ids: &[u32],
        start: usize,
        settings: &PerceptionSettings,
        viewpoint: Option<Point2<f64>>,
    ) -> Vec<Piece> {
        self.points.clear();
        self.points.extend_from_slice(&points[start..]);
        self.points.extend_from_slice(&points[..start]);
        self.ids.clear();
        self.ids.extend_from_slice(&ids[start..]);
        self.ids.extend_from_slice(&ids[..start]);
        split(
            &self.points,
            &settings.pieces,
            viewpoint.as_ref(),
            &mut self.pending,
            &mut self.found,
        );
        if self.found.len() <= 1 {
            return Vec::new();
        }
        self.found
            .iter()
            .map(|span| {
                let points = &self.points[span.start..span.end];
                let hull = viewpoint
                    .and_then(|o| hull_of_scan_cluster(points, &o, &mut self.fan, &mut self.hulls))
                    .unwrap_or_else(|| convex_hull(points));
                Piece {
                    members: self.ids[span.start..span.end].to_vec(),
                    model: fit_model(settings.model, points, &hull, &settings.fit),
                    hull,
                }
            })
            .collect()
    }
}

/// The split of the module's documentation: the pieces of `points`, in order, into `found`.
fn split(
    points: &[Point2<f64>],
    settings: &PieceSettings,
    viewpoint: Option<&Point2<f64>>,
    pending: &mut Vec<(usize, usize)>,
    found: &mut Vec<Span>,
) {
    pending.clear();
    found.clear();
    if points.is_empty() {
        return;
    }
    // Runs between gaps, pushed last first so that they come off the stack in order.
    let max_gap2 = settings.max_gap_m * settings.max_gap_m;
    let mut end = points.len();
    for i in (1..points.len()).rev() {
        if (points[i] - points[i - 1]).norm_squared() > max_gap2 {
            pending.push((i, end));
            end = i;
        }
    }
    pending.push((0, end));
    while let Some((start, end)) = pending.pop() {
        let run = &points[start..end];
        let chord = [run[0], run[run.len() - 1]];
        let (tolerance_m, max_length_m) = limits(settings, viewpoint, chord);
        if let Some(k) = farthest_beyond(run, tolerance_m) {
            // The farthest point ends the first half; the second half starts after it.
            pending.push((start + k + 1, end));
            pending.push((start, start + k + 1));
            continue;
        }
        if (chord[1] - chord[0]).norm() > max_length_m {
            cut_evenly(run, start, max_length_m, found);
        } else {
            found.push(Span { start, end, chord });
        }
    }
    merge_neighbours(points, settings, viewpoint, found);
}

/// Step 4 of the module's documentation, over the pieces `found` of `points`.
fn merge_neighbours(
    points: &[Point2<f64>],
    settings: &PieceSettings,
    viewpoint: Option<&Point2<f64>>,
    found: &mut Vec<Span>,
) {
    let max_gap2 = settings.max_gap_m * settings.max_gap_m;
    let mut kept = 0;
    for next in 1..found.len() {
        let (last, span) = (found[kept], found[next]);
        let chord = [points[last.start], points[span.end - 1]];
        let (tolerance_m, max_length_m) = limits(settings, viewpoint, chord);
        let joins = (points[span.start] - points[last.end - 1]).norm_squared() <= max_gap2
            && (chord[1] - chord[0]).norm() <= max_length_m
            && farthest_beyond(&points[last.start..span.end], tolerance_m).is_none();
        if joins {
            found[kept] = Span {
                start: last.start,
                end: span.end,
                chord,
            };
        } else {
            kept += 1;
            found[kept] = span;
        }
    }
    found.truncate(kept + 1);
}

/// The position in `run` of the interior point farthest from the segment between the run's
/// ends, when it is farther than `tolerance_m`.
fn farthest_beyond(run: &[Point2<f64>], tolerance_m: f64) -> Option<usize> {
    let (a, b) = (*run.first()?, *run.last()?);
    let interior = run.get(1..run.len().saturating_sub(1))?;
    let ab = b - a;
    let ab2 = ab.norm_squared();
    let tolerance2 = tolerance_m * tolerance_m;
    let (i, q) = if ab2 > 0.0 {
        // With c the cross and t the dot product of ab and ap, the squared distance from p to
        // the segment is (c^2 + e^2) / |ab|^2, e being how far t falls outside [0, |ab|^2]:
        // compared against tolerance^2 |ab|^2, no division per point.
        let (i, q) = argmax(interior, |p| {
            let ap = p - a;
            let c = ab.x * ap.y - ab.y * ap.x;
            let t = ab.dot(&ap);
            let e = (-t).max(t - ab2).max(0.0);
            c * c + e * e
        });
        (i, q / ab2)
    } else {
        // The run ends where it started: the segment is a point.
        argmax(interior, |p| (p - a).norm_squared())
    };
    (q > tolerance2).then_some(i + 1)
}

/// The position and value of the largest `f` over `items`, the first of equals; `(0, -inf)`
/// for none. Four lanes, so that each comparison waits on the one four points back rather
/// than on the last.
fn argmax<T>(items: &[T], f: impl Fn(&T) -> f64) -> (usize, f64) {
    let mut best = [(0, f64::NEG_INFINITY); 4];
    let mut chunks = items.chunks_exact(4);
    for (c, chunk) in chunks.by_ref().enumerate() {
        for (lane, item) in chunk.iter().enumerate() {
            let q = f(item);
            if q > best[lane].1 {
                best[lane] = (4 * c + lane, q);
            }
        }
    }
    let tail_start = items.len() - chunks.remainder().len();
    for (lane, item) in chunks.remainder().iter().enumerate() {
        let q = f(item);
        if q > best[lane].1 {
            best[lane] = (tail_start + lane, q);
        }
    }
    best.into_iter().fold((0, f64::NEG_INFINITY), |m, l| {
        if l.1 > m.1 || (l.1 == m.1 && l.0 < m.0) {
            l
        } else {
            m
        }
    })
}

/// Cuts a run whose points all lie within the tolerance of its chord, which is longer than
/// `max_length_m`, into parts of equal extent along the chord, and appends them to `found`.
/// A part starts at the first point projecting past its start, so that parts hold consecutive
/// points; the first and last points project on the chord's ends, so no part is empty.
fn cut_evenly(run: &[Point2<f64>], start: usize, max_length_m: f64, found: &mut Vec<Span>) {
    let a = run[0];
    let ab = run[run.len() - 1] - a;
    let ab2 = ab.norm_squared();
    let parts = (ab2.sqrt() / max_length_m).ceil();
    let last_part = parts as usize - 1;
    let per_dot = parts / ab2;
    // Positions along the chord in parts, 0 at its start and `parts` at its end; a part's
    // chord is the stretch [lowest, highest] of its points' positions, within the run's chord.
    let chord = |lowest: f64, highest: f64| {
        let at = |u: f64| a + ab * (u / parts).clamp(0.0, 1.0);
        [at(lowest), at(highest)]
    };
    let mut part_start = 0;
    // Where the next part begins, in parts; the last part has no end.
    let mut next_at = if last_part == 0 { f64::INFINITY } else { 1.0 };
    let (mut lowest, mut highest) = (0.0, 0.0);
    for (i, p) in run.iter().enumerate() {
        let u = ab.dot(&(p - a)) * per_dot;
        if u >= next_at {
            found.push(Span {
                start: start + part_start,
                end: start + i,
                chord: chord(lowest, highest),
            });
            // The cast truncates (and saturates), which for u >= 1 is the floor.
            let part = (u as usize).min(last_part);
            part_start = i;
            next_at = if part == last_part {
                f64::INFINITY
            } else {
                (part + 1) as f64
            };
            (lowest, highest) = (u, u);
        } else {
            lowest = f64::min(lowest, u);
            highest = f64::max(highest, u);
        }
    }
    found.push(Span {
        start: start + part_start,
        end: start + run.len(),
        chord: chord(lowest, highest),
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn spans(points: &[Point2<f64>], settings: &PieceSettings) -> Vec<Span> {
        let (mut pending, mut found) = (Vec::new(), Vec::new());
        split(points, settings, None, &mut pending, &mut found);
        found
    }

    fn segment_distance(p: &Point2<f64>, [a, b]: &[Point2<f64>; 2]) -> f64 {
        let ab = b - a;
        let t = if ab.norm_squared() > 0.0 {
            ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (p - (a + ab * t)).norm()
    }

    /// The invariants of the module's documentation, on any input.
    fn check_invariants(points: &[Point2<f64>], s: &PieceSettings, in_order: bool) {
        let found = spans(points, s);
        let mut next = 0;
        for span in &found {
            assert_eq!(
                span.start, next,
                "pieces are consecutive and cover the input"
            );
            assert!(span.end > span.start, "no empty piece");
            next = span.end;
            for p in &points[span.start..span.end] {
                let d = segment_distance(p, &span.chord);
                assert!(
                    d <= s.tolerance_m * (1.0 + 1e-9) + 1e-12,
                    "{d} from {span:?}"
                );
            }
            for w in points[span.start..span.end].windows(2) {
                assert!((w[1] - w[0]).norm() <= s.max_gap_m, "a gap inside {span:?}");
            }
            if in_order {
                let length = (span.chord[1] - span.chord[0]).norm();
                assert!(length <= s.max_length_m + 1e-9, "{length} long: {span:?}");
            }
        }
        assert_eq!(next, points.len());
    }

    fn line(from: (f64, f64), to: (f64, f64), step_m: f64) -> Vec<Point2<f64>> {
        let (a, b) = (Point2::new(from.0, from.1), Point2::new(to.0, to.1));
        let n = ((b - a).norm() / step_m).round().max(1.0) as usize;
        (0..=n)
            .map(|i| a + (b - a) * (i as f64 / n as f64))
            .collect()
    }

    #[test]
    fn a_straight_run_is_cut_into_equal_parts() {
        let s = PieceSettings::default();
        let wall = line((0.0, 0.0), (1.5, 0.0), 0.01);
        let found = spans(&wall, &s);
        assert_eq!(found.len(), 4, "{found:?}");
        for span in &found {
            let length = (span.chord[1] - span.chord[0]).norm();
            assert!((0.35..=0.375 + 1e-9).contains(&length), "{span:?}");
        }
        check_invariants(&wall, &s, true);
        // Short enough: one piece.
        assert_eq!(spans(&line((0.0, 0.0), (0.39, 0.0), 0.01), &s).len(), 1);
    }

    #[test]
    fn a_corner_splits_at_the_corner_point() {
        let s = PieceSettings {
            max_length_m: 10.0,
            ..PieceSettings::default()
        };
        let mut l = line((1.0, 0.0), (0.0, 0.0), 0.01);
        l.extend(line((0.0, 0.0), (0.0, 1.0), 0.01).into_iter().skip(1));
        let found = spans(&l, &s);
        assert_eq!(found.len(), 2, "{found:?}");
        assert_eq!(found[0].end, 101, "the corner ends the first piece");
        check_invariants(&l, &s, true);
    }

    #[test]
    fn gaps_cut_and_small_pieces_are_kept() {
        let s = PieceSettings::default();
        let mut pts = line((0.0, 0.0), (0.2, 0.0), 0.05);
        pts.push(Point2::new(0.5, 0.0));
        pts.extend(line((0.8, 0.0), (0.9, 0.0), 0.1));
        let ranges = piece_ranges(&pts, &s);
        assert_eq!(ranges, vec![0..5, 5..6, 6..8]);
        check_invariants(&pts, &s, true);
        assert!(piece_ranges(&[], &s).is_empty());
        assert_eq!(piece_ranges(&pts[..1], &s), vec![0..1]);
        // Two points farther apart than the length, with a wider gap allowed: one each.
        let wide = PieceSettings {
            max_gap_m: 1.0,
            max_length_m: 0.2,
            ..s
        };
        assert_eq!(piece_ranges(&pts[4..6], &wide), vec![0..1, 1..2]);
    }

    #[test]
    fn a_run_that_folds_back_is_split() {
        // Collinear, but out and back: every point is on the chord's line, not on the chord.
        let s = PieceSettings::default();
        let mut pts = line((0.0, 0.0), (0.3, 0.0), 0.01);
        pts.extend(line((0.3, 0.0), (0.1, 0.0), 0.01).into_iter().skip(1));
        assert!(spans(&pts, &s).len() >= 2);
        check_invariants(&pts, &s, false);
        // A closed loop, whose chord is a point.
        let loop_: Vec<_> = (0..=100)
            .map(|i| {
                let t = i as f64 / 100.0 * std::f64::consts::TAU;
                Point2::new(0.5 * t.cos(), 0.5 * t.sin())
            })
            .collect();
        check_invariants(&loop_, &s, true);
    }

    #[test]
    fn settings_are_validated_by_name() {
        assert_eq!(PieceSettings::default().validate(), Ok(()));
        for (field, bad) in [
            (
                "tolerance_m",
                PieceSettings {
                    tolerance_m: 0.0,
                    ..PieceSettings::default()
                },
            ),
            (
                "max_length_m",
                PieceSettings {
                    max_length_m: f64::NAN,
                    ..PieceSettings::default()
                },
            ),
            (
                "max_gap_m",
                PieceSettings {
                    max_gap_m: -0.1,
                    ..PieceSettings::default()
                },
            ),
        ] {
            match bad.validate() {
                Err(PerceptionError::InvalidSetting { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: {other:?}"),
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(crate::testing::proptest_cases(300)))]

        /// Any input, in any order: pieces cover it, are consecutive, and hold their chords.
        #[test]
        fn pieces_partition_any_input(
            raw in prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 0..80),
            tolerance_m in 0.001f64..0.2,
            max_length_m in 0.01f64..2.0,
            max_gap_m in 0.01f64..2.0,
        ) {
            let pts: Vec<_> = raw.into_iter().map(|(x, y)| Point2::new(x, y)).collect();
            let s = PieceSettings { enabled: true, tolerance_m, max_length_m, max_gap_m, ..PieceSettings::default() };
            check_invariants(&pts, &s, false);
        }

        /// A noisy polyline in order: every chord is short, too.
        #[test]
        fn ordered_outlines_give_short_pieces(
            turns in prop::collection::vec((-2.5f64..2.5, 0.05f64..2.0), 1..6),
            noise_m in 0.0f64..0.02,
            step_m in 0.005f64..0.05,
        ) {
            let (mut at, mut heading) = (Point2::new(0.0, 0.0), 0.0f64);
            let mut pts = vec![at];
            let mut k = 0usize;
            for (turn, length) in turns {
                heading += turn;
                let n = (length / step_m).ceil() as usize;
                let d = nalgebra::Vector2::new(heading.cos(), heading.sin()) * (length / n as f64);
                let normal = nalgebra::Vector2::new(-d.y, d.x).normalize();
                for _ in 0..n {
                    at += d;
                    k += 1;
                    let jitter = noise_m * (((k * 7919) % 17) as f64 / 8.0 - 1.0);
                    pts.push(at + normal * jitter);
                }
            }
            check_invariants(&pts, &PieceSettings::default(), true);
        }
    }
}

/// Hand-made scenes through the whole of perception: the free space that whole-cluster models
/// took, and that pieces leave free.
#[cfg(test)]
mod scenes {
    use super::super::{perceive_points, perceive_scan, ModelKind, Percept, SensorMount};
    use super::*;
    use proto::{LaserScan, Pose2};

    /// A deterministic jitter in [-1, 1] per index and axis.
    fn jitter(i: usize, axis: usize) -> f64 {
        let mut z = (i as u64 * 2 + axis as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476C_E484_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    /// Points 1 cm apart along the polyline `corners`, each moved by up to `noise_m` on each
    /// axis, in order.
    fn outline(corners: &[(f64, f64)], noise_m: f64) -> Vec<Point2<f64>> {
        let mut points = vec![Point2::new(corners[0].0, corners[0].1)];
        for w in corners.windows(2) {
            let (a, b) = (Point2::new(w[0].0, w[0].1), Point2::new(w[1].0, w[1].1));
            let n = ((b - a).norm() / 0.01).round() as usize;
            points.extend((1..=n).map(|i| a + (b - a) * (i as f64 / n as f64)));
        }
        points
            .iter()
            .enumerate()
            .map(|(i, p)| Point2::new(p.x + noise_m * jitter(i, 0), p.y + noise_m * jitter(i, 1)))
            .collect()
    }

    /// The settings each kind is held to. A circle of a straight piece reaches half the
    /// piece's length from it, so the circle kinds meet a 0.1 m bound on free space only with
    /// pieces shorter than 0.2 m; the ellipses meet it with the default pieces.
    ///
    /// The scenes judge the split at full detail wherever they look, so the distances beyond
    /// which it coarsens are set out of their way (`far_walls_get_coarser_pieces` tests those).
    fn settings(kind: ModelKind) -> PerceptionSettings {
        let mut s = PerceptionSettings {
            model: kind,
            ..PerceptionSettings::default()
        };
        s.pieces.detail_range_m = 100.0;
        s.pieces.split_range_m = 100.0;
        if matches!(kind, ModelKind::CircleCentroid | ModelKind::CircleMin) {
            s.pieces.max_length_m = 0.18;
        }
        s
    }

    /// Whether any model perception would keep clear of contains `p`.
    fn blocked(percept: &Percept, p: &Point2<f64>) -> bool {
        percept.obstacle_models().any(|m| m.ellipse.contains(p))
    }

    /// The pieces partition each cluster, and each piece's model holds its points (all of
    /// them, for the enclosing kinds).
    fn check_pieces_hold_their_points(percept: &Percept) {
        for c in &percept.clusters {
            let mut members: Vec<u32> = c.pieces.iter().flat_map(|p| p.members.clone()).collect();
            if c.pieces.is_empty() {
                continue;
            }
            assert!(c.pieces.len() >= 2, "one piece is the cluster itself");
            members.sort_unstable();
            assert_eq!(members, c.members, "pieces partition cluster {}", c.id);
            for piece in &c.pieces {
                let pts: Vec<_> = piece
                    .members
                    .iter()
                    .map(|&i| percept.points[i as usize])
                    .collect();
                assert_eq!(piece.model.coverage, piece.model.ellipse.coverage(&pts));
                if piece.model.kind.encloses_all_points() {
                    assert_eq!(piece.model.coverage, 1.0, "{piece:?}");
                    assert!(pts.iter().all(|p| piece.model.ellipse.contains(p)));
                }
                assert_eq!(piece.hull, super::super::convex_hull(&pts));
            }
        }
    }

    /// Points of the grid of step `step_m` over the box `[x0, x1] x [y0, y1]`.
    fn grid(x: (f64, f64), y: (f64, f64), step_m: f64) -> impl Iterator<Item = Point2<f64>> {
        let nx = ((x.1 - x.0) / step_m).round() as usize;
        let ny = ((y.1 - y.0) / step_m).round() as usize;
        (0..=nx).flat_map(move |i| {
            (0..=ny).map(move |j| Point2::new(x.0 + i as f64 * step_m, y.0 + j as f64 * step_m))
        })
    }

    /// The scan of a sensor at the origin facing +x, `beams` beams over a full turn from
    /// `angle_min_rad`, of the segments `walls`, with up to `noise_m` of range noise.
    fn scan_of(
        walls: &[[(f64, f64); 2]],
        beams: usize,
        angle_min_rad: f64,
        noise_m: f64,
    ) -> LaserScan {
        let increment = std::f64::consts::TAU / beams as f64;
        let ranges = (0..beams)
            .map(|i| {
                let (s, c) = (angle_min_rad + i as f64 * increment).sin_cos();
                let hit = walls
                    .iter()
                    .filter_map(|&[(ax, ay), (bx, by)]| {
                        // Ray t (c, s) meets a + u (b - a), u in [0, 1].
                        let (ex, ey) = (bx - ax, by - ay);
                        let den = c * ey - s * ex;
                        if den.abs() < 1e-12 {
                            return None;
                        }
                        let t = (ax * ey - ay * ex) / den;
                        let u = (ax * s - ay * c) / den;
                        (t > 0.0 && (0.0..=1.0).contains(&u)).then_some(t)
                    })
                    .fold(f64::INFINITY, f64::min);
                if hit.is_finite() {
                    (hit + noise_m * jitter(i, 0)) as f32
                } else {
                    0.0
                }
            })
            .collect();
        LaserScan {
            angle_min_rad,
            angle_increment_rad: increment,
            range_min_m: 0.12,
            range_max_m: 8.0,
            ranges_m: ranges,
        }
    }

    fn at_origin() -> (Pose2, SensorMount) {
        let origin = Pose2::new(0.0, 0.0, 0.0);
        (
            origin,
            SensorMount {
                robot_from_sensor: origin,
            },
        )
    }

    /// The x-extent of an ellipse.
    fn x_extent(e: &super::super::Ellipse) -> (f64, f64) {
        let (s, c) = e.phi_rad.sin_cos();
        let half = (e.a_m * e.a_m * c * c + e.b_m * e.b_m * s * s).sqrt();
        (e.center.x - half, e.center.x + half)
    }

    #[test]
    fn an_l_keeps_its_inner_corner_free() {
        let l = outline(&[(1.0, 0.0), (0.0, 0.0), (0.0, 1.0)], 0.003);
        let inner = Point2::new(
            0.2 * std::f64::consts::FRAC_1_SQRT_2,
            0.2 * std::f64::consts::FRAC_1_SQRT_2,
        );
        for kind in ModelKind::ALL {
            let percept = perceive_points(l.clone(), &settings(kind)).expect("valid");
            assert_eq!(percept.clusters.len(), 1, "{kind}");
            // The whole L's model holds the corner; its pieces' do not.
            assert!(percept.clusters[0].model.ellipse.contains(&inner), "{kind}");
            assert!(percept.clusters[0].pieces.len() >= 4, "{kind}");
            assert!(!blocked(&percept, &inner), "{kind}");
            check_pieces_hold_their_points(&percept);
        }
    }

    #[test]
    fn a_u_keeps_its_inside_free() {
        let u = outline(&[(0.0, 1.0), (0.0, 0.0), (1.0, 0.0), (1.0, 1.0)], 0.003);
        for kind in ModelKind::ALL {
            let percept = perceive_points(u.clone(), &settings(kind)).expect("valid");
            assert_eq!(percept.clusters.len(), 1, "{kind}");
            assert!(percept.clusters[0]
                .model
                .ellipse
                .contains(&Point2::new(0.5, 0.5)));
            for p in grid((0.1, 0.9), (0.1, 1.0), 0.02) {
                assert!(!blocked(&percept, &p), "{kind} holds {p}");
            }
            check_pieces_hold_their_points(&percept);
        }
    }

    /// A closed 3 m square room seen from its centre: one cluster, its outline continuous
    /// across beam 0. With a doorway the scan's cluster comes as two runs.
    #[test]
    fn a_room_seen_from_inside_keeps_the_room_free() {
        let (pose, mount) = at_origin();
        let h = 1.5;
        let corners = [(h, -h), (h, h), (-h, h), (-h, -h)];
        let closed: Vec<[(f64, f64); 2]> =
            (0..4).map(|i| [corners[i], corners[(i + 1) % 4]]).collect();
        // The same room with a 0.8 m doorway in the wall at x = -h, behind which is nothing.
        let mut with_door = closed.clone();
        with_door[2] = [(-h, h), (-h, 0.4)];
        with_door.push([(-h, -0.4), (-h, -h)]);
        for (walls, angle_min_rad) in [(&closed, -0.3), (&with_door, 0.1)] {
            let scan = scan_of(walls, 1024, angle_min_rad, 0.005);
            for kind in ModelKind::ALL {
                let percept = perceive_scan(&scan, &pose, &mount, &settings(kind)).expect("valid");
                assert_eq!(percept.clusters.len(), 1, "{kind}");
                let robot = Point2::new(pose.x_m, pose.y_m);
                if kind.encloses_all_points() {
                    assert!(percept.clusters[0].model.ellipse.contains(&robot));
                }
                assert!(!blocked(&percept, &robot), "{kind} holds the robot");
                if kind != ModelKind::EllipsePaper {
                    for p in grid((-h + 0.1, h - 0.1), (-h + 0.1, h - 0.1), 0.05) {
                        assert!(!blocked(&percept, &p), "{kind} holds {p}");
                    }
                }
                check_pieces_hold_their_points(&percept);
            }
        }
    }

    /// The doorway's room, read from beam 0: the cut across the first beam is no piece
    /// boundary, so a piece spans it.
    #[test]
    fn a_cluster_across_the_first_beam_is_read_in_one_outline() {
        let (pose, mount) = at_origin();
        let h = 1.5;
        let walls = [
            [(h, -h), (h, h)],
            [(h, h), (-h, h)],
            [(-h, h), (-h, 0.4)],
            [(-h, -0.4), (-h, -h)],
            [(-h, -h), (h, -h)],
        ];
        let scan = scan_of(&walls, 1024, 0.0, 0.0);
        let percept =
            perceive_scan(&scan, &pose, &mount, &PerceptionSettings::default()).expect("valid");
        let cluster = &percept.clusters[0];
        let beam = |i: u32| percept.beams[i as usize] as usize;
        assert!(
            beam(cluster.members[0]) == 0
                && beam(*cluster.members.last().expect("members")) == 1023
        );
        // The outline starts after the doorway and runs on across beam 0 within one piece.
        let first = beam(cluster.pieces[0].members[0]);
        assert!(first > 512, "starts after the doorway, at beam {first}");
        assert!(
            cluster.pieces.iter().any(|p| p
                .members
                .windows(2)
                .any(|w| beam(w[0]) == 1023 && beam(w[1]) == 0)),
            "a piece spans the first beam"
        );
        check_pieces_hold_their_points(&percept);
    }

    #[test]
    fn a_short_straight_cluster_is_one_piece() {
        let wall = outline(&[(0.0, 0.0), (0.3, 0.0)], 0.003);
        for kind in ModelKind::ALL {
            let percept = perceive_points(
                wall.clone(),
                &PerceptionSettings {
                    model: kind,
                    ..PerceptionSettings::default()
                },
            )
            .expect("valid");
            assert_eq!(percept.clusters.len(), 1);
            assert!(percept.clusters[0].pieces.is_empty(), "{kind}");
            let models: Vec<_> = percept.obstacle_models().collect();
            assert_eq!(models, vec![&percept.clusters[0].model]);
        }
    }

    #[test]
    fn a_long_wall_gives_pieces_that_end_with_it() {
        // The LDS-01's range noise: a 2 cm wide band.
        let wall = outline(&[(0.0, 0.0), (1.5, 0.0)], 0.01);
        for kind in ModelKind::ALL {
            let s = PerceptionSettings {
                model: kind,
                ..PerceptionSettings::default()
            };
            let percept = perceive_points(wall.clone(), &s).expect("valid");
            assert_eq!(percept.clusters[0].pieces.len(), 4, "{kind}");
            let (lo, hi) = percept
                .obstacle_models()
                .map(|m| x_extent(&m.ellipse))
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (a, b)| {
                    (lo.min(a), hi.max(b))
                });
            assert!(lo > -0.1 && hi < 1.6, "{kind}: {lo}..{hi}");
            if kind == ModelKind::EllipseMvee {
                // The whole wall's MVEE overhangs each end by a fifth of the wall.
                let (lo, hi) = x_extent(&percept.clusters[0].model.ellipse);
                assert!(lo < -0.2 && hi > 1.7, "{kind}: {lo}..{hi}");
            }
            check_pieces_hold_their_points(&percept);
        }
    }

    /// Two collinear 1.5 m walls with a 0.6 m doorway between them, seen from 0.7 m in
    /// front (within `split_range_m`, as a robot about to pass it sees it).
    #[test]
    fn a_doorway_stays_open() {
        let (pose, mount) = at_origin();
        let walls = [[(-1.8, 0.7), (-0.3, 0.7)], [(0.3, 0.7), (1.8, 0.7)]];
        let scan = scan_of(&walls, 720, -std::f64::consts::PI, 0.01);
        for kind in ModelKind::ALL {
            let s = PerceptionSettings {
                model: kind,
                ..PerceptionSettings::default()
            };
            let percept = perceive_scan(&scan, &pose, &mount, &s).expect("valid");
            assert_eq!(percept.clusters.len(), 2, "{kind}");
            // The whole left wall's MVEE reaches well into the doorway.
            if kind == ModelKind::EllipseMvee {
                let left = percept
                    .clusters
                    .iter()
                    .find(|c| c.model.ellipse.center.x < 0.0);
                let (_, hi) = x_extent(&left.expect("left wall").model.ellipse);
                assert!(hi > -0.2, "{kind}: the whole wall reaches {hi}");
            }
            for m in percept.obstacle_models() {
                let (lo, hi) = x_extent(&m.ellipse);
                let intrusion = if m.ellipse.center.x < 0.0 {
                    hi + 0.3
                } else {
                    0.3 - lo
                };
                assert!(
                    intrusion < 0.1,
                    "{kind}: {m:?} reaches {intrusion} m into the doorway"
                );
            }
            check_pieces_hold_their_points(&percept);
        }
    }

    /// With the default distances, a wall far off is one model or a few coarse pieces, a wall
    /// near the sensor fine pieces; every point is held either way.
    #[test]
    fn far_walls_get_coarser_pieces() {
        let (pose, mount) = at_origin();
        let pieces_of_wall_at = |y: f64| {
            let scan = scan_of(&[[(-1.5, y), (1.5, y)]], 1440, -std::f64::consts::PI, 0.0);
            let percept =
                perceive_scan(&scan, &pose, &mount, &PerceptionSettings::default()).expect("valid");
            check_pieces_hold_their_points(&percept);
            percept.obstacle_models().count()
        };
        let (near, far) = (pieces_of_wall_at(0.5), pieces_of_wall_at(2.5));
        assert!(near >= 7, "near wall: {near} models");
        assert_eq!(far, 1, "a wall 2.5 m off keeps its one model");
    }
}
