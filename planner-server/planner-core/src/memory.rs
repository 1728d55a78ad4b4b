//! The local world model of one robot: what recent scans returned, in the world (odometry)
//! frame, kept where no beam can see any more and cleared where a later beam passes through.
//!
//! # Why
//!
//! A scan alone forgets. A pole or a wall edge that the robot nears drops under the LiDAR's
//! minimum range (0.12 m for the LDS-01, 0.16 m for the LDS-02, both about where the
//! footprint's keep-out boundary lies) and returns nothing, and the next plan would let the
//! robot drive into it; the far side of a wall the robot turned away from is not in the scan,
//! and a guidance that sees only the scan turns back and forth behind it.
//!
//! # What is kept
//!
//! The returns of every trusted scan, one per cell of `cell_m` (the newest return of the
//! cell). At each scan, a remembered cell that no return of the scan fell in is judged by the
//! two beams whose directions bracket it, from where the sensor stood:
//!
//! - **blind**: closer to the sensor than its minimum range: kept, and it does not age (the
//!   robot stands by it; it goes once the robot has moved off and a beam passes through);
//! - **seen through**: both beams returned from at least `clear_margin_m` beyond it: cleared,
//!   there is nothing there any more;
//! - **occluded**: a beam returned from at least `clear_margin_m` short of it: kept, and it
//!   does not age either (the far side of an obstacle the robot goes round is hidden behind
//!   its near side for the whole way round);
//! - **otherwise** (the beams returned nothing: no evidence, a dark or glassy surface, or
//!   nothing in range; outside the field of view or beyond the maximum range): kept until it
//!   is `max_age_s` old.
//!
//! A cell farther than `radius_m` from the robot is forgotten; past `capacity` cells the
//! oldest go first. Returns inside another robot of the fleet are not remembered, and a cell
//! that a robot of the fleet stands on is cleared: other robots have rows of their own, and
//! their trail would otherwise block the way behind them. A pose that jumps farther between
//! two scans than a robot drives (an odometry reset) clears the memory: its cells would be in
//! the wrong places.
//!
//! # Cost
//!
//! A scan of `n` returns and a memory of `m` cells costs `n` hash inserts and `m` bracketing
//! checks (an `atan2` each). Memory is `capacity` cells of 40 bytes plus the table's overhead.

use crate::perception::PerceptionError;
use nalgebra::Point2;
use proto::{LaserScan, Pose2};
use std::collections::HashMap;
use std::f64::consts::TAU;
use std::hash::{BuildHasherDefault, Hasher};

/// Settings of the local world model.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct MemorySettings {
    /// Keep a memory at all. Default true; false plans on each scan alone, as before.
    pub enabled: bool,
    /// Side of the cells that returns are kept in, one per cell, m. Default 0.05.
    pub cell_m: f64,
    /// Cells farther than this from the robot are forgotten, m. Default 4.0.
    pub radius_m: f64,
    /// A cell that no beam has returned from, passed through or been stopped short of for
    /// this long is forgotten, s (what no echo shows: a dark surface, a thing gone from open
    /// space). Default 30.
    pub max_age_s: f64,
    /// Most cells kept; past it the oldest go. Default 8192 (a 4 m disc's walls at 5 cm are
    /// about 1500).
    pub capacity: usize,
    /// A beam clears a cell when it returned from this far beyond it, m. Default 0.05:
    /// five times the LDS-01's range noise.
    pub clear_margin_m: f64,
    /// The sensor moving farther than this between two scans is an odometry jump, and the
    /// memory is cleared, m. Default 0.5 (a TurtleBot3 drives 0.05 m in a 5 Hz scan period).
    pub jump_m: f64,
    /// Remembered cells closer to the sensor than this, m, that no beam returns any more are
    /// evidence that a LiDAR which returns (almost) nothing is blank, not looking at open
    /// space. Default 1.5.
    pub blank_range_m: f64,
    /// How many such cells make a scan with too few returns a sensor fault. Default 5.
    pub blank_cells: usize,
    /// Remembered cells this close to the sensor whose beams return nothing are taken as in
    /// its blind zone (kept, not aged) whatever minimum range the scan states, m. Default
    /// 0.2: the LDS-02 sees nothing under 0.16 m and its driver says `range_min = 0`.
    pub blind_guard_m: f64,
}

impl Default for MemorySettings {
    fn default() -> Self {
        Self {
            enabled: true,
            cell_m: 0.05,
            radius_m: 4.0,
            max_age_s: 30.0,
            capacity: 8192,
            clear_margin_m: 0.05,
            jump_m: 0.5,
            blank_range_m: 1.5,
            blank_cells: 5,
            blind_guard_m: 0.2,
        }
    }
}

impl MemorySettings {
    pub fn validate(&self) -> Result<(), PerceptionError> {
        let positive = [
            ("memory.cell_m", self.cell_m),
            ("memory.radius_m", self.radius_m),
            ("memory.max_age_s", self.max_age_s),
            ("memory.clear_margin_m", self.clear_margin_m),
            ("memory.jump_m", self.jump_m),
            ("memory.blank_range_m", self.blank_range_m),
            ("memory.blind_guard_m", self.blind_guard_m),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(PerceptionError::InvalidSetting {
                    field,
                    reason: format!("must be a positive number, got {v}"),
                });
            }
        }
        if self.capacity == 0 {
            return Err(PerceptionError::InvalidSetting {
                field: "memory.capacity",
                reason: "must be at least 1".into(),
            });
        }
        if self.blank_cells == 0 {
            return Err(PerceptionError::InvalidSetting {
                field: "memory.blank_cells",
                reason: "must be at least 1: 0 would make every empty scan a fault".into(),
            });
        }
        // The cell grid's integer keys: 2^31 cells either way of the origin.
        if self.radius_m / self.cell_m > 1e6 {
            return Err(PerceptionError::InvalidSetting {
                field: "memory.cell_m",
                reason: format!(
                    "{} m cells over a {} m radius are too many",
                    self.cell_m, self.radius_m
                ),
            });
        }
        Ok(())
    }
}

/// One remembered cell.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Cell {
    /// The newest return that fell in the cell, world frame.
    point: Point2<f64>,
    /// When a beam last returned from it (or when it was last blind or occluded), on the
    /// memory's own clock ([`LocalMemory::clock_s`]), s.
    seen_s: f64,
    /// The scan that last returned from it.
    scan: u64,
}

/// A multiplicative hash for the cells' integer keys: the table is rebuilt at every scan and
/// the standard SipHash would cost more than the check it serves. Keys come from this
/// robot's own scans, not from an adversary.
#[derive(Default)]
struct CellHasher(u64);

impl Hasher for CellHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }

    fn write_u64(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(26) ^ x).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }
}

type CellKey = (i32, i32);

/// What one scan did to the memory, for telemetry and the fault check.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MemoryUpdate {
    /// Cells the scan's returns fell in.
    pub seen: usize,
    /// Remembered cells no return of the scan fell in, kept.
    pub kept: usize,
    /// Of those, cells under the sensor's minimum range.
    pub blind: usize,
    /// Cells the scan's beams passed through, cleared.
    pub cleared: usize,
    /// Cells forgotten for age, distance or capacity.
    pub forgotten: usize,
}

/// A disc the memory must not hold: another robot of the fleet.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Exclusion {
    pub center: Point2<f64>,
    pub radius_m: f64,
}

/// The sensor's view of one scan, for judging remembered cells.
#[derive(Clone, Copy, Debug)]
pub struct View<'a> {
    pub scan: &'a LaserScan,
    pub world_from_sensor: Pose2,
    /// Closer than this the sensor sees nothing, m: the larger of the scan's `range_min` and
    /// the LiDAR model's rated minimum.
    pub blind_m: f64,
    /// Returns are valid up to this range, m.
    pub range_max_m: f64,
}

impl View<'_> {
    /// The sensor's position, world frame.
    fn origin(&self) -> Point2<f64> {
        Point2::new(self.world_from_sensor.x_m, self.world_from_sensor.y_m)
    }

    /// The valid range of beam `k`, if it returned one.
    fn range_of(&self, k: usize) -> Option<f64> {
        let r = *self.scan.ranges_m.get(k)?;
        let r = f64::from(r);
        (r.is_finite() && r > 0.0 && r >= self.blind_m && r <= self.range_max_m).then_some(r)
    }

    /// The two beams whose directions bracket the world-frame bearing `bearing_rad`, if the
    /// scan covers it.
    fn bracket(&self, bearing_rad: f64) -> Option<(usize, usize)> {
        let scan = self.scan;
        let n = scan.ranges_m.len();
        let inc = scan.angle_increment_rad;
        if n < 2 || !(inc.is_finite() && inc != 0.0) {
            return None;
        }
        let per_turn = TAU / inc.abs();
        let t = ((bearing_rad - self.world_from_sensor.theta_rad - scan.angle_min_rad) / inc)
            .rem_euclid(per_turn);
        let k0 = t.floor() as usize;
        // A scan of a whole turn wraps from its last beam to its first.
        let whole_turn = n as f64 >= per_turn - 0.5;
        let k1 = if k0 + 1 < n {
            k0 + 1
        } else if whole_turn {
            0
        } else {
            return None;
        };
        (k0 < n).then_some((k0, k1))
    }
}

/// How a remembered cell stands in a scan's view.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Seen {
    /// Closer than the sensor's minimum range.
    Blind,
    /// Both beams passed beyond it.
    Through,
    /// No beam near it returned anything, within the blank evidence range.
    Blank,
    /// A beam near it returned from something nearer: it is behind that.
    Occluded,
    /// Anything else: no echo, out of range or view, a return about as far.
    Hidden,
}

/// The local world model of one robot ([module docs](self)).
#[derive(Debug, Default)]
pub struct LocalMemory {
    cells: HashMap<CellKey, Cell, BuildHasherDefault<CellHasher>>,
    scans: u64,
    /// Where the sensor stood at the last scan, world frame.
    last_origin: Option<Point2<f64>>,
    /// Whether a scan with returns was ever trusted: a LiDAR that has never returned anything
    /// is not taken for one looking at open space.
    seen_returns: bool,
    /// The cells no return of the last scan fell in, for the plan step.
    unseen: Vec<Point2<f64>>,
    stale: Vec<(f64, f64, CellKey)>,
    /// The memory's clock, s: it runs only over trusted scans (at most [`MAX_GAP_S`] between
    /// two), so that what a robot stopped by a blank LiDAR remembers does not age while it
    /// stands, and a robot clock that steps back cannot make a cell younger than now.
    clock_s: f64,
    last_now_s: Option<f64>,
}

/// The most the memory's clock moves between two trusted scans, s: a 5 Hz LiDAR's period
/// five times over.
const MAX_GAP_S: f64 = 1.0;

/// Cell key of `p` on a grid of `cell_m`.
fn key(p: &Point2<f64>, cell_m: f64) -> CellKey {
    ((p.x / cell_m).floor() as i32, (p.y / cell_m).floor() as i32)
}

impl LocalMemory {
    /// Cells held.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// Whether any trusted scan has had returns.
    pub fn has_seen_returns(&self) -> bool {
        self.seen_returns
    }

    /// Remembered points that the last scan did not return: what the memory adds to it.
    pub fn unseen(&self) -> &[Point2<f64>] {
        &self.unseen
    }

    /// Every remembered point, world frame (in no particular order).
    pub fn points(&self) -> impl Iterator<Item = Point2<f64>> + '_ {
        self.cells.values().map(|c| c.point)
    }

    /// Forgets everything (a new map frame, an odometry reset).
    pub fn clear(&mut self) {
        self.cells.clear();
        self.unseen.clear();
        self.last_origin = None;
    }

    /// Bytes the memory holds on the heap now (cells and buffers; the table's control bytes
    /// estimated at one per slot).
    pub fn heap_bytes(&self) -> usize {
        let slot = std::mem::size_of::<(CellKey, Cell)>() + 1;
        self.cells.capacity() * slot
            + self.unseen.capacity() * std::mem::size_of::<Point2<f64>>()
            + self.stale.capacity() * std::mem::size_of::<(f64, f64, CellKey)>()
    }

    /// Remembered cells near the sensor that no beam returns any more: evidence that a scan
    /// with (almost) no returns comes from a blank LiDAR. Does not change the memory.
    pub fn blank_cells(&self, view: &View<'_>, s: &MemorySettings) -> usize {
        self.cells
            .values()
            .filter(|c| judge(&c.point, view, s) == Seen::Blank)
            .count()
    }

    /// Takes in a trusted scan: its valid returns `points_in_world`, its `view`, taken at
    /// `now_s` (the robot's clock, s), with the robot's body at `robot` and the fleet's other
    /// robots as `exclusions`.
    pub fn update(
        &mut self,
        points_in_world: &[Point2<f64>],
        view: &View<'_>,
        robot: &Point2<f64>,
        exclusions: &[Exclusion],
        now_s: f64,
        s: &MemorySettings,
    ) -> MemoryUpdate {
        let mut out = MemoryUpdate::default();
        self.unseen.clear();
        self.seen_returns |= !points_in_world.is_empty();
        if !s.enabled {
            self.cells.clear();
            return out;
        }
        let gap_s = self
            .last_now_s
            .map_or(0.0, |last| (now_s - last).clamp(0.0, MAX_GAP_S));
        self.last_now_s = Some(now_s);
        self.clock_s += if gap_s.is_finite() { gap_s } else { 0.0 };
        let now_s = self.clock_s;
        let origin = view.origin();
        if self
            .last_origin
            .is_some_and(|o| (o - origin).norm() > s.jump_m)
        {
            out.forgotten += self.cells.len();
            self.cells.clear();
        }
        self.last_origin = Some(origin);
        self.scans += 1;
        let scan = self.scans;
        let excluded = |p: &Point2<f64>| {
            exclusions
                .iter()
                .any(|e| (p - e.center).norm_squared() <= e.radius_m * e.radius_m)
        };
        let radius2 = s.radius_m * s.radius_m;
        // Neighbouring beams mostly fall in the same cell: a run of them is one insert.
        let mut last_key = None;
        for p in points_in_world {
            let k = key(p, s.cell_m);
            if last_key == Some(k) || excluded(p) || (p - robot).norm_squared() > radius2 {
                continue;
            }
            last_key = Some(k);
            self.cells.insert(
                k,
                Cell {
                    point: *p,
                    seen_s: now_s,
                    scan,
                },
            );
        }
        let before = self.cells.len();
        let mut cleared = 0;
        let mut blind = 0;
        let unseen = &mut self.unseen;
        let mut cells = std::mem::take(&mut self.cells);
        cells.retain(|_, c| {
            if c.scan == scan {
                return true;
            }
            if (c.point - robot).norm_squared() > radius2 || excluded(&c.point) {
                return false;
            }
            let judged = judge(&c.point, view, s);
            match judged {
                Seen::Through => {
                    cleared += 1;
                    false
                }
                // What no beam can reach does not age: the robot stands beside it, or
                // something nearer stands in front of it (the far side of what the robot is
                // going round must outlast the way round).
                Seen::Blind | Seen::Occluded => {
                    blind += usize::from(judged == Seen::Blind);
                    c.seen_s = now_s;
                    unseen.push(c.point);
                    true
                }
                Seen::Blank | Seen::Hidden => {
                    let keep = now_s - c.seen_s <= s.max_age_s;
                    if keep {
                        unseen.push(c.point);
                    }
                    keep
                }
            }
        });
        out.cleared = cleared;
        out.blind = blind;
        out.seen = cells.len() - unseen.len();
        out.forgotten += before - cells.len() - cleared;
        if cells.len() > s.capacity {
            // The oldest go first; what the scan returned is newest of all.
            // Oldest first, and of equal age the farthest: cells the robot stands beside
            // (blind, refreshed at every scan) go last.
            self.stale.clear();
            self.stale.extend(
                cells
                    .iter()
                    .map(|(k, c)| (c.seen_s, -(c.point - robot).norm_squared(), *k)),
            );
            let excess = cells.len() - s.capacity;
            self.stale.select_nth_unstable_by(excess - 1, |a, b| {
                a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1))
            });
            for &(_, _, k) in &self.stale[..excess] {
                cells.remove(&k);
            }
            out.forgotten += excess;
            let cell_m = s.cell_m;
            unseen.retain(|p| cells.contains_key(&key(p, cell_m)));
        }
        self.cells = cells;
        out.kept = self.unseen.len();
        out
    }
}

/// How the remembered point `p` stands in `view` ([module docs](self)).
fn judge(p: &Point2<f64>, view: &View<'_>, s: &MemorySettings) -> Seen {
    let d = p - view.origin();
    let r = d.norm();
    if r < view.blind_m {
        return Seen::Blind;
    }
    if r > view.range_max_m {
        return Seen::Hidden;
    }
    let Some((k0, k1)) = view.bracket(d.y.atan2(d.x)) else {
        return Seen::Hidden;
    };
    match (view.range_of(k0), view.range_of(k1)) {
        (Some(a), Some(b)) if a.min(b) >= r + s.clear_margin_m => Seen::Through,
        // Nothing returned from this close: most likely the blind zone of a LiDAR whose
        // driver states a smaller minimum than it has (the LDS-02's publishes 0).
        (None, None) if r < s.blind_guard_m => Seen::Blind,
        (None, None) if r <= s.blank_range_m => Seen::Blank,
        (Some(a), _) | (_, Some(a)) if a < r - s.clear_margin_m => Seen::Occluded,
        _ => Seen::Hidden,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 360-beam scan from angle 0, LDS-01 limits, with every beam at `range_m` but those
    /// `f` overrides.
    fn scan(range_m: f32, f: impl Fn(usize) -> Option<f32>) -> LaserScan {
        LaserScan {
            angle_min_rad: 0.0,
            angle_increment_rad: TAU / 360.0,
            range_min_m: 0.12,
            range_max_m: 3.5,
            ranges_m: (0..360).map(|b| f(b).unwrap_or(range_m)).collect(),
        }
    }

    fn view(scan: &LaserScan, x_m: f64) -> View<'_> {
        View {
            scan,
            world_from_sensor: Pose2::new(x_m, 0.0, 0.0),
            blind_m: 0.12,
            range_max_m: 3.5,
        }
    }

    /// The scan's valid returns from a sensor at (`x_m`, 0) facing +x.
    fn points(scan: &LaserScan, x_m: f64) -> Vec<Point2<f64>> {
        scan.ranges_m
            .iter()
            .enumerate()
            .filter(|(_, r)| r.is_finite() && **r >= 0.12 && **r <= 3.5)
            .map(|(b, &r)| {
                let a = scan.beam_angle_rad(b);
                Point2::new(x_m + f64::from(r) * a.cos(), f64::from(r) * a.sin())
            })
            .collect()
    }

    fn take(
        m: &mut LocalMemory,
        scan: &LaserScan,
        x_m: f64,
        now_s: f64,
        s: &MemorySettings,
    ) -> MemoryUpdate {
        m.update(
            &points(scan, x_m),
            &view(scan, x_m),
            &Point2::new(x_m, 0.0),
            &[],
            now_s,
            s,
        )
    }

    /// A post 1 m ahead in a round room of 3 m: returns from beams 0 and 1.
    fn with_post(b: usize) -> Option<f32> {
        (b <= 1).then_some(1.0)
    }

    #[test]
    fn a_beam_that_passes_through_clears_what_it_passes() {
        let s = MemorySettings::default();
        let mut m = LocalMemory::default();
        take(&mut m, &scan(3.0, with_post), 0.0, 0.0, &s);
        let post = |m: &LocalMemory| m.points().filter(|p| (p.x - 1.0).abs() < 0.01).count();
        assert!(post(&m) >= 1);
        // The post is gone: the beams that saw it now reach the wall.
        let u = take(&mut m, &scan(3.0, |_| None), 0.0, 0.2, &s);
        assert_eq!(post(&m), 0);
        assert!(u.cleared >= 1, "{u:?}");
        assert!(m.unseen().is_empty(), "{:?}", m.unseen());
    }

    #[test]
    fn what_no_beam_can_see_is_kept_and_under_the_minimum_range_it_does_not_age() {
        let s = MemorySettings::default();
        let mut m = LocalMemory::default();
        // A post 0.3 m ahead, then the sensor 0.2 m on: 0.1 m, under the 0.12 m minimum,
        // the beams return nothing.
        take(
            &mut m,
            &scan(3.0, |b| (b <= 1).then_some(0.3)),
            0.0,
            0.0,
            &s,
        );
        let blind = scan(2.8, |b| (b <= 1 || b == 359).then_some(0.0));
        let post = |m: &LocalMemory| {
            m.points()
                .filter(|p| (p.x - 0.3).abs() < 0.01 && p.y.abs() < 0.1)
                .count()
        };
        let cells = post(&m);
        assert!(cells >= 1);
        for k in 1..200 {
            let u = take(&mut m, &blind, 0.2, 0.2 * k as f64, &s);
            assert_eq!(u.blind, cells, "step {k}: {u:?}");
        }
        assert_eq!(post(&m), cells);
        // A return hidden behind a nearer one is kept while it stays hidden, long past
        // max_age_s; one whose beams return nothing at all goes at max_age_s.
        let mut m = LocalMemory::default();
        take(&mut m, &scan(3.0, with_post), 0.0, 0.0, &s);
        let wall_behind = |m: &LocalMemory| {
            m.points()
                .filter(|p| (p.x - 3.0).abs() < 0.01 && p.y.abs() < 0.1)
                .count()
        };
        let seen = wall_behind(&m);
        assert!(seen >= 1);
        // Something steps in front of the post's beams, at 0.5 m: the wall behind is hidden.
        let hidden = scan(3.0, |b| (b <= 2 || b >= 358).then_some(0.5));
        // Scans at 5 Hz: the memory's clock runs over trusted scans only.
        let scans = |m: &mut LocalMemory, scan: &LaserScan, from_s: f64, seconds: f64| {
            let n = (seconds / 0.2).round() as usize;
            for k in 1..=n {
                take(m, scan, 0.0, from_s + 0.2 * k as f64, &s);
            }
            from_s + 0.2 * n as f64
        };
        let t = scans(&mut m, &hidden, 0.0, 3.0 * s.max_age_s);
        assert_eq!(wall_behind(&m), seen);
        // Those beams return nothing now (a dark cloth in front): no evidence either way.
        let dark = scan(3.0, |b| (b <= 2 || b >= 358).then_some(0.0));
        let t = scans(&mut m, &dark, t, s.max_age_s - 0.4);
        assert_eq!(wall_behind(&m), seen);
        scans(&mut m, &dark, t, 0.8);
        assert_eq!(wall_behind(&m), 0);
        // Time without trusted scans (a blank LiDAR, refused) does not age the memory, and a
        // clock that steps back does not make a cell younger.
        let mut m = LocalMemory::default();
        take(&mut m, &scan(3.0, with_post), 0.0, 0.0, &s);
        take(&mut m, &dark, 0.0, 1000.0, &s);
        assert_eq!(wall_behind(&m), seen);
        take(&mut m, &dark, 0.0, 10.0, &s);
        assert_eq!(wall_behind(&m), seen);
    }

    #[test]
    fn a_blank_lidar_beside_known_obstacles_is_evidence() {
        let s = MemorySettings::default();
        let mut m = LocalMemory::default();
        let room = scan(1.0, |_| None);
        take(&mut m, &room, 0.0, 0.0, &s);
        let blank = scan(0.0, |_| None);
        assert!(m.blank_cells(&view(&blank, 0.0), &s) > 100);
        // A room of 3 m is beyond blank_range_m: nothing to tell a blank LiDAR from open space.
        let mut m = LocalMemory::default();
        take(&mut m, &scan(3.0, |_| None), 0.0, 0.0, &s);
        assert_eq!(m.blank_cells(&view(&blank, 0.0), &s), 0);
    }

    #[test]
    fn other_robots_odometry_jumps_distance_and_capacity_bound_it() {
        let s = MemorySettings::default();
        let mut m = LocalMemory::default();
        let room = scan(1.0, |_| None);
        // Another robot stands 1 m ahead: its returns are not remembered.
        m.update(
            &points(&room, 0.0),
            &view(&room, 0.0),
            &Point2::origin(),
            &[Exclusion {
                center: Point2::new(1.05, 0.0),
                radius_m: 0.2,
            }],
            0.0,
            &s,
        );
        assert!(m
            .points()
            .all(|p| (p - Point2::new(1.05, 0.0)).norm() > 0.2));
        let before = m.len();
        assert!(before > 100);
        // A jump of 1 m between scans: all forgotten but the new scan's.
        let u = take(&mut m, &scan(3.0, |_| None), 1.0, 0.2, &s);
        assert_eq!(u.forgotten, before);
        assert!(m
            .points()
            .all(|p| ((p - Point2::new(1.0, 0.0)).norm() - 3.0).abs() < 1e-9));
        // Far cells go.
        let near = MemorySettings { radius_m: 2.0, ..s };
        let mut m = LocalMemory::default();
        take(&mut m, &scan(1.0, |_| None), 0.0, 0.0, &near);
        take(
            &mut m,
            &scan(3.0, |b| (b > 90 && b < 270).then_some(0.0)),
            0.4,
            0.2,
            &near,
        );
        assert!(m
            .points()
            .all(|p| (p - Point2::new(0.4, 0.0)).norm() <= 2.0 + 1e-9));
        // Past capacity the oldest go first.
        let small = MemorySettings { capacity: 50, ..s };
        let mut m = LocalMemory::default();
        take(&mut m, &scan(1.0, |_| None), 0.0, 0.0, &small);
        assert_eq!(m.len(), 50);
        assert!(m.heap_bytes() > 0);
    }

    #[test]
    fn settings_are_refused_by_field() {
        assert!(MemorySettings::default().validate().is_ok());
        let e = MemorySettings {
            cell_m: 0.0,
            ..Default::default()
        }
        .validate()
        .expect_err("refused");
        assert!(e.to_string().contains("memory.cell_m"), "{e}");
        let e = MemorySettings {
            blank_cells: 0,
            ..Default::default()
        }
        .validate()
        .expect_err("refused");
        assert!(e.to_string().contains("memory.blank_cells"), "{e}");
    }
}
