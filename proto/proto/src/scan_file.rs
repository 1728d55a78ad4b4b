//! The JSON scan file: one `LaserScan` plus where it was taken, for `inspect`, recordings and
//! hand-made test cases.
//!
//! ```json
//! { "angle_min": 0.0, "angle_increment": 0.017453, "range_min": 0.12, "range_max": 3.5,
//!   "ranges": [0.0, 1.25, null, ...],
//!   "pose": [0.0, 0.0, 0.0], "sensor_offset": [-0.032, 0.0, 0.0] }
//! ```
//!
//! `ranges` in metres, `null` for a NaN bin (LDS-02) since JSON has no NaN; `pose` is the
//! robot's `[x_m, y_m, theta_rad]` in the world (default: the origin); `sensor_offset` is the
//! LiDAR's `[x_m, y_m, yaw_rad]` in the robot frame (default: the caller's mount).

use crate::{LaserScan, Pose2};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScanFile {
    pub angle_min: f64,
    pub angle_increment: f64,
    pub range_min: f32,
    pub range_max: f32,
    pub ranges: Vec<Option<f32>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor_offset: Option<[f64; 3]>,
}

/// A field of a scan file that holds an impossible value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("field `{field}`: {reason}")]
pub struct ScanFileError {
    pub field: &'static str,
    pub reason: String,
}

/// A checked scan file.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanRecord {
    pub scan: LaserScan,
    pub world_from_robot: Pose2,
    pub robot_from_sensor: Option<Pose2>,
}

impl ScanFile {
    pub fn new(scan: &LaserScan, world_from_robot: &Pose2, robot_from_sensor: &Pose2) -> Self {
        let p = |p: &Pose2| Some([p.x_m, p.y_m, p.theta_rad]);
        Self {
            angle_min: scan.angle_min_rad,
            angle_increment: scan.angle_increment_rad,
            range_min: scan.range_min_m,
            range_max: scan.range_max_m,
            ranges: scan
                .ranges_m
                .iter()
                .map(|r| (!r.is_nan()).then_some(*r))
                .collect(),
            pose: p(world_from_robot),
            sensor_offset: p(robot_from_sensor),
        }
    }

    /// Checks every field; individual ranges may be anything (perception filters them).
    pub fn check(self) -> Result<ScanRecord, ScanFileError> {
        let err = |field, reason| ScanFileError { field, reason };
        for (field, v) in [
            ("angle_min", self.angle_min),
            ("angle_increment", self.angle_increment),
            ("range_min", f64::from(self.range_min)),
            ("range_max", f64::from(self.range_max)),
        ] {
            if !v.is_finite() {
                return Err(err(field, format!("must be finite, got {v}")));
            }
        }
        if self.range_min < 0.0 || self.range_min >= self.range_max {
            return Err(err(
                "range_min",
                format!(
                    "must satisfy 0 <= range_min < range_max, got {} and {}",
                    self.range_min, self.range_max
                ),
            ));
        }
        let pose = |field, v: Option<[f64; 3]>| match v {
            None => Ok(None),
            Some([x, y, t]) if x.is_finite() && y.is_finite() && t.is_finite() => {
                Ok(Some(Pose2::new(x, y, t)))
            }
            Some(v) => Err(err(field, format!("must be finite, got {v:?}"))),
        };
        let world_from_robot = pose("pose", self.pose)?.unwrap_or_default();
        let robot_from_sensor = pose("sensor_offset", self.sensor_offset)?;
        Ok(ScanRecord {
            scan: LaserScan {
                angle_min_rad: self.angle_min,
                angle_increment_rad: self.angle_increment,
                range_min_m: self.range_min,
                range_max_m: self.range_max,
                ranges_m: self
                    .ranges
                    .into_iter()
                    .map(|r| r.unwrap_or(f32::NAN))
                    .collect(),
            },
            world_from_robot,
            robot_from_sensor,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_bins_survive_a_round_trip_as_null() {
        let scan = LaserScan {
            angle_min_rad: 0.0,
            angle_increment_rad: 0.5,
            range_min_m: 0.1,
            range_max_m: 4.0,
            ranges_m: vec![1.0, f32::NAN, 0.0],
        };
        let file = ScanFile::new(&scan, &Pose2::new(1.0, 2.0, 0.5), &Pose2::default());
        assert_eq!(file.ranges, vec![Some(1.0), None, Some(0.0)]);
        let back = file.check().expect("valid");
        assert!(back.scan.ranges_m[1].is_nan());
        assert_eq!(back.world_from_robot, Pose2::new(1.0, 2.0, 0.5));
    }

    #[test]
    fn impossible_fields_are_named() {
        let mut file = ScanFile::new(&LaserScan::default(), &Pose2::default(), &Pose2::default());
        file.range_max = 5.0;
        file.angle_increment = f64::NAN;
        assert_eq!(
            file.clone().check().expect_err("refused").field,
            "angle_increment"
        );
        file.angle_increment = 0.1;
        file.range_min = 6.0;
        assert_eq!(
            file.clone().check().expect_err("refused").field,
            "range_min"
        );
        file.range_min = 0.1;
        file.pose = Some([0.0, f64::INFINITY, 0.0]);
        assert_eq!(file.check().expect_err("refused").field, "pose");
    }
}
