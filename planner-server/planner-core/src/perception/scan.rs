//! Scan to points (eq. 6 of the paper), in the world frame.

use nalgebra::Point2;
use proto::{LaserScan, Pose2};

/// Where the LiDAR sits on the robot (`robot_from_sensor`).
///
/// The TurtleBot3 Burger's `base_scan` frame is 3.2 cm behind the base centre, facing forward.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorMount {
    pub robot_from_sensor: Pose2,
}

impl SensorMount {
    /// The mount a scan file names (`sensor_offset`), or the Burger's when it names none.
    pub fn or_burger(robot_from_sensor: Option<Pose2>) -> Self {
        robot_from_sensor
            .map(|robot_from_sensor| SensorMount { robot_from_sensor })
            .unwrap_or_default()
    }
}

impl Default for SensorMount {
    fn default() -> Self {
        Self {
            robot_from_sensor: proto::burger::ROBOT_FROM_SENSOR,
        }
    }
}

/// The valid returns of one scan, in the world frame, each with the beam that saw it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ScanPoints {
    pub points_in_world: Vec<Point2<f64>>,
    /// `beams[i]` is the index in `LaserScan::ranges_m` of `points_in_world[i]`.
    pub beams: Vec<u32>,
}

/// Whether a return is a real echo: LDS-01 reports "no echo" as 0.0, LDS-02 as NaN, and both
/// may report values outside their rated window, which we treat as unreliable.
pub fn is_valid_return(range_m: f32, range_min_m: f32, range_max_m: f32) -> bool {
    // Written so that a NaN anywhere (range or limits) rejects the return.
    range_m.is_finite() && range_m > 0.0 && range_m >= range_min_m && range_m <= range_max_m
}

/// The window `[lo, hi]` that [`is_valid_return`] amounts to for a scan's limits: two
/// comparisons a beam instead of four. `None` when no return can be valid (a NaN limit).
fn valid_window(range_min_m: f32, range_max_m: f32) -> Option<(f32, f32)> {
    if range_min_m.is_nan() || range_max_m.is_nan() {
        return None;
    }
    // `r > 0` is `r >= ` the least positive float, and a finite `r <= max` is `r <=` the
    // least of `max` and the greatest float; a NaN `r` fails both comparisons.
    Some((
        range_min_m.max(f32::from_bits(1)),
        range_max_m.min(f32::MAX),
    ))
}

/// Converts the valid returns of `scan`, taken at `world_from_robot`, to world-frame points.
///
/// `out` is cleared and refilled so that a planner loop can reuse its buffers.
pub fn scan_to_points(
    scan: &LaserScan,
    world_from_robot: &Pose2,
    mount: &SensorMount,
    out: &mut ScanPoints,
) {
    out.points_in_world.clear();
    out.beams.clear();
    out.points_in_world.reserve(scan.ranges_m.len());
    out.beams.reserve(scan.ranges_m.len());
    let world_from_sensor = world_from_robot.compose(&mount.robot_from_sensor);
    // Beam directions in the world frame by rotation rather than a sin_cos per beam: every
    // BLOCK beams the block's first direction turns by BLOCK increments, and each beam of the
    // block is that direction turned by its own offset, from a table. Turning beam by beam
    // would chain every beam's multiply on the one before it; this way only one in BLOCK
    // does. The drift over 256 beams is ~1e-13 rad, and every 256 beams the direction is
    // recomputed exactly anyway.
    const BLOCK: usize = 16;
    let step = scan.angle_increment_rad.sin_cos();
    let mut offsets = [(0.0, 1.0); BLOCK];
    for j in 1..BLOCK {
        offsets[j] = turned(offsets[j - 1], step);
    }
    let block_step = turned(offsets[BLOCK - 1], step);
    let mut block_direction = (0.0, 1.0);
    let (ox, oy) = (world_from_sensor.x_m, world_from_sensor.y_m);
    let Some((lo_m, hi_m)) = valid_window(scan.range_min_m, scan.range_max_m) else {
        return;
    };
    // With a finite origin and finite world angles for every beam, every point is finite:
    // directions are unit vectors, ranges at most f32::MAX, and adding so little to a finite
    // origin cannot overflow. The world angle of beam b is monotone in b, so it is finite for
    // every beam when it is at both ends (a finite sum has finite terms, so this also covers
    // the increment). Otherwise each point is checked.
    let world_angle_rad = |beam: usize| world_from_sensor.theta_rad + scan.beam_angle_rad(beam);
    let all_finite = ox.is_finite()
        && oy.is_finite()
        && world_angle_rad(0).is_finite()
        && world_angle_rad(scan.ranges_m.len()).is_finite();
    for (block, ranges_m) in scan.ranges_m.chunks(BLOCK).enumerate() {
        let first_beam = block * BLOCK;
        block_direction = if first_beam % 256 == 0 {
            world_angle_rad(first_beam).sin_cos()
        } else {
            turned(block_direction, block_step)
        };
        for ((j, &range_m), &offset) in ranges_m.iter().enumerate().zip(&offsets) {
            if !(range_m >= lo_m && range_m <= hi_m) {
                continue;
            }
            let (sin, cos) = turned(block_direction, offset);
            let r = f64::from(range_m);
            let (x_m, y_m) = (ox + r * cos, oy + r * sin);
            // A non-finite pose or angle would poison every model built from this point.
            if !(all_finite || (x_m.is_finite() && y_m.is_finite())) {
                continue;
            }
            out.points_in_world.push(Point2::new(x_m, y_m));
            out.beams.push((first_beam + j) as u32);
        }
    }
}

/// The direction `(sin, cos)` turned by the angle whose `(sin, cos)` is `by`.
#[inline]
fn turned((sin, cos): (f64, f64), (by_sin, by_cos): (f64, f64)) -> (f64, f64) {
    (sin * by_cos + cos * by_sin, cos * by_cos - sin * by_sin)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn scan(ranges_m: Vec<f32>) -> LaserScan {
        LaserScan {
            angle_min_rad: 0.0,
            angle_increment_rad: 2.0 * PI / ranges_m.len() as f64,
            range_min_m: 0.12,
            range_max_m: 3.5,
            ranges_m,
        }
    }

    #[test]
    fn drops_lds01_zeros_lds02_nans_and_out_of_window_returns() {
        let s = scan(vec![
            1.0,
            0.0,
            f32::NAN,
            f32::INFINITY,
            0.05,
            4.0,
            3.5,
            0.12,
        ]);
        let mut out = ScanPoints::default();
        scan_to_points(&s, &Pose2::default(), &SensorMount::default(), &mut out);
        assert_eq!(out.beams, vec![0, 6, 7]);
    }

    proptest::proptest! {
        #[test]
        fn the_window_is_the_validity_rule(
            range in proptest::num::f32::ANY,
            min in proptest::num::f32::ANY,
            max in proptest::num::f32::ANY,
            pick in 0usize..8,
        ) {
            // Arbitrary floats rarely hit the edges: pick some ranges at the limits too.
            let edge = [range, min, max, 0.0, -0.0, f32::INFINITY, f32::NAN, f32::from_bits(1)];
            let r = edge[pick];
            let in_window = valid_window(min, max).is_some_and(|(lo, hi)| r >= lo && r <= hi);
            proptest::prop_assert_eq!(in_window, is_valid_return(r, min, max));
        }
    }

    #[test]
    fn applies_sensor_offset_then_robot_pose() {
        // One beam straight ahead of a robot at (1, 2) facing +y; sensor 3.2 cm behind centre.
        let s = LaserScan {
            angle_min_rad: 0.0,
            angle_increment_rad: 0.1,
            range_min_m: 0.1,
            range_max_m: 10.0,
            ranges_m: vec![1.0],
        };
        let mut out = ScanPoints::default();
        scan_to_points(
            &s,
            &Pose2::new(1.0, 2.0, FRAC_PI_2),
            &SensorMount::default(),
            &mut out,
        );
        let p = out.points_in_world[0];
        assert!((p.x - 1.0).abs() < 1e-9, "{p}");
        assert!((p.y - (2.0 - 0.032 + 1.0)).abs() < 1e-6, "{p}");
    }

    #[test]
    fn incremental_beam_directions_match_direct_trigonometry() {
        // 2000 beams with an awkward increment and a turned, offset robot.
        let n = 2000;
        let s = LaserScan {
            angle_min_rad: -3.0,
            angle_increment_rad: 6.1 / n as f64,
            range_min_m: 0.0,
            range_max_m: 100.0,
            ranges_m: (0..n).map(|i| 1.0 + (i % 7) as f32).collect(),
        };
        let pose = Pose2::new(0.4, -1.0, 2.5);
        let mount = SensorMount::default();
        let mut out = ScanPoints::default();
        scan_to_points(&s, &pose, &mount, &mut out);
        let sensor = pose.compose(&mount.robot_from_sensor);
        for (p, &beam) in out.points_in_world.iter().zip(&out.beams) {
            let r = f64::from(s.ranges_m[beam as usize]);
            let a = sensor.theta_rad + s.beam_angle_rad(beam as usize);
            let want = (sensor.x_m + r * a.cos(), sensor.y_m + r * a.sin());
            assert!(
                (p.x - want.0).abs() < 1e-9 && (p.y - want.1).abs() < 1e-9,
                "beam {beam}"
            );
        }
    }

    #[test]
    fn non_finite_pose_gives_no_points_rather_than_nan_points() {
        let s = scan(vec![1.0; 40]);
        for pose in [
            Pose2::new(f64::NAN, 0.0, 0.0),
            Pose2::new(0.0, f64::INFINITY, 0.0),
            Pose2::new(0.0, 0.0, f64::NAN),
        ] {
            let mut out = ScanPoints::default();
            scan_to_points(&s, &pose, &SensorMount::default(), &mut out);
            assert!(out.points_in_world.is_empty(), "{pose:?}");
        }
    }

    #[test]
    fn beam_angles_that_overflow_give_no_nan_points() {
        // Every number finite, but heading plus the first beam's angle overflows while
        // heading plus the last beam's does not.
        let s = LaserScan {
            angle_min_rad: 1e308,
            angle_increment_rad: -1e307,
            range_min_m: 0.1,
            range_max_m: 10.0,
            ranges_m: vec![1.0; 8],
        };
        let mut out = ScanPoints::default();
        scan_to_points(
            &s,
            &Pose2::new(0.0, 0.0, 1e308),
            &SensorMount::default(),
            &mut out,
        );
        assert!(
            out.points_in_world
                .iter()
                .all(|p| p.x.is_finite() && p.y.is_finite()),
            "{:?}",
            out.points_in_world
        );
    }
}
