//! Between a TurtleBot3's ROS 2 messages and the agent's own types: scans checked and
//! re-expressed in the frame the planner assumes, odometry placed in the fleet's world frame,
//! velocity commands clamped to the robot's limits and scheduled so that a stop is heard.
//! Pure: no Zenoh, no clock reads.

use super::msgs::{self, Header, Time, Twist, TwistStamped, Vector3};
use crate::agent::OdomReading;
use crate::base::LidarMount;
use proto::lidar::LidarModel;
use proto::{LaserScan, Pose2};
use std::f64::consts::TAU;

/// Why a ROS `LaserScan` is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScanRefusal {
    #[error("scan has no beams")]
    NoBeams,
    #[error("scan `{field}` is {value}, not a finite number")]
    NotFinite { field: &'static str, value: f32 },
    #[error("scan `angle_increment` is 0")]
    ZeroIncrement,
    #[error(
        "scan has {beams} ranges, but angle_min {angle_min} + (beams - 1) x angle_increment \
         {angle_increment} is {implied_max}, not angle_max {angle_max}"
    )]
    AnglesDontFit {
        beams: usize,
        angle_min: f32,
        angle_increment: f32,
        angle_max: f32,
        implied_max: f64,
    },
    #[error("scan spans {span_rad} rad, more than one revolution")]
    MoreThanOneRevolution { span_rad: f64 },
}

/// How far the last beam's angle may be from `angle_max`, in beams.
///
/// hls_lfcd_lds_driver (LDS-01) writes `angle_max = angle_min + 359 x increment` exactly;
/// ld08_driver (LDS-02) takes the first and last points' angles and sizes the beam array by
/// rounding the span up to whole increments, so its last beam can fall up to one increment
/// past `angle_max`. Two beams covers both with float rounding to spare and still refuses a
/// scan whose ranges were cut or padded.
pub const ANGLE_FIT_TOLERANCE_BEAMS: f64 = 2.0;

/// A ROS scan as the planner reads scans: beams counter-clockwise (a positive increment) from
/// the Burger's `base_scan`, "no echo" left as the driver wrote it (0.0 or NaN, both of which
/// the planner discards).
///
/// A scan from a LiDAR mounted elsewhere is re-expressed from `base_scan`: a mount that only
/// turns is exact (the angles shift); a mount that moves re-projects each return to the beam
/// nearest its bearing from `base_scan`, keeping the nearer return when two land on one beam
/// and leaving beams without one empty (NaN). The point then lies within half a beam spacing
/// of where it was seen, tangentially (under 9 mm at 1 m with 1-degree beams).
///
/// The range window is the one the ROS driver wrote; [`scan_from_ros_as`] replaces it with a
/// model's rated window.
pub fn scan_from_ros(msg: &msgs::LaserScan, mount: &LidarMount) -> Result<LaserScan, ScanRefusal> {
    scan_from_ros_as(msg, mount, None)
}

/// [`scan_from_ros`] for a robot whose LiDAR is known to be `lidar`: the scan then carries the
/// model's rated range window in place of the one its driver wrote, and every return outside
/// it becomes the model's no return ([`LidarModel::with_rated_window`]), before the scan is
/// re-expressed from `base_scan` (the window is the sensor's, measured from the sensor). An
/// LDS-02 scan, published as 0.0 to 100.0 by ld08_driver, reaches the planner as 0.16 to
/// 8.0, so the planner knows that nothing nearer than 0.16 m is seen. `None` keeps the
/// driver's window.
pub fn scan_from_ros_as(
    msg: &msgs::LaserScan,
    mount: &LidarMount,
    lidar: Option<LidarModel>,
) -> Result<LaserScan, ScanRefusal> {
    let n = msg.ranges.len();
    if n == 0 {
        return Err(ScanRefusal::NoBeams);
    }
    for (field, value) in [
        ("angle_min", msg.angle_min),
        ("angle_max", msg.angle_max),
        ("angle_increment", msg.angle_increment),
    ] {
        if !value.is_finite() {
            return Err(ScanRefusal::NotFinite { field, value });
        }
    }
    if msg.angle_increment == 0.0 {
        return Err(ScanRefusal::ZeroIncrement);
    }
    let angle_min = f64::from(msg.angle_min);
    let increment = f64::from(msg.angle_increment);
    let implied_max = angle_min + (n - 1) as f64 * increment;
    if (implied_max - f64::from(msg.angle_max)).abs()
        > ANGLE_FIT_TOLERANCE_BEAMS * increment.abs() + 1e-6
    {
        return Err(ScanRefusal::AnglesDontFit {
            beams: n,
            angle_min: msg.angle_min,
            angle_increment: msg.angle_increment,
            angle_max: msg.angle_max,
            implied_max,
        });
    }
    let span_rad = (n - 1) as f64 * increment.abs();
    if span_rad > TAU + increment.abs() {
        return Err(ScanRefusal::MoreThanOneRevolution { span_rad });
    }
    // A clockwise scan (negative increment) is the same beams read backwards.
    let (angle_min_rad, angle_increment_rad, ranges_m) = if increment > 0.0 {
        (angle_min, increment, msg.ranges.clone())
    } else {
        let mut ranges = msg.ranges.clone();
        ranges.reverse();
        (implied_max, -increment, ranges)
    };
    let scan = LaserScan {
        angle_min_rad,
        angle_increment_rad,
        range_min_m: msg.range_min,
        range_max_m: msg.range_max,
        ranges_m,
    };
    let scan = match lidar {
        Some(model) => model.with_rated_window(scan),
        None => scan,
    };
    Ok(mount.reexpress(scan))
}

/// Why a ROS `Odometry` is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OdomRefusal {
    #[error("odometry `{0}` is not a finite number")]
    NotFinite(&'static str),
    #[error("odometry orientation is not a rotation (quaternion norm {0})")]
    NotARotation(f64),
}

/// The robot's odometry in the fleet's world frame: `world_from_odom` is where the robot's
/// odometry frame sits (TurtleBot3 odometry starts at zero wherever the robot is switched on).
/// Only what turtlebot3_node fills is read: x, y, the yaw, `twist.linear.x`, `twist.angular.z`.
pub fn odom_from_ros(
    msg: &msgs::Odometry,
    world_from_odom: &Pose2,
) -> Result<OdomReading, OdomRefusal> {
    let p = &msg.pose.pose;
    let q = &p.orientation;
    let t = &msg.twist.twist;
    for (name, v) in [
        ("pose.pose.position.x", p.position.x),
        ("pose.pose.position.y", p.position.y),
        ("pose.pose.orientation.x", q.x),
        ("pose.pose.orientation.y", q.y),
        ("pose.pose.orientation.z", q.z),
        ("pose.pose.orientation.w", q.w),
        ("twist.twist.linear.x", t.linear.x),
        ("twist.twist.angular.z", t.angular.z),
    ] {
        if !v.is_finite() {
            return Err(OdomRefusal::NotFinite(name));
        }
    }
    let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
    // A quaternion far from unit length is a bug upstream, not a rotation to normalise away.
    if !(0.5..=1.5).contains(&norm) {
        return Err(OdomRefusal::NotARotation(norm));
    }
    let yaw_rad = (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z));
    let odom_from_robot = Pose2::new(p.position.x, p.position.y, yaw_rad);
    Ok(OdomReading {
        pose: world_from_odom.compose(&odom_from_robot),
        v_mps: t.linear.x,
        omega_radps: t.angular.z,
    })
}

/// The inverse of [`odom_from_ros`]'s reading, for a simulated robot: its odometry message for
/// the pose `odom_from_robot` (odometry frame) moving at `v_mps`, `omega_radps`.
pub fn odom_to_ros(
    odom_from_robot: &Pose2,
    v_mps: f64,
    omega_radps: f64,
    stamp: Time,
) -> msgs::Odometry {
    let half = 0.5 * odom_from_robot.theta_rad;
    let mut m = msgs::Odometry {
        header: Header {
            stamp,
            frame_id: "odom".into(),
        },
        child_frame_id: "base_footprint".into(),
        ..Default::default()
    };
    m.pose.pose.position.x = odom_from_robot.x_m;
    m.pose.pose.position.y = odom_from_robot.y_m;
    m.pose.pose.orientation = msgs::Quaternion {
        x: 0.0,
        y: 0.0,
        z: half.sin(),
        w: half.cos(),
    };
    m.twist.twist.linear.x = v_mps;
    m.twist.twist.angular.z = omega_radps;
    m
}

/// `cmd_vel` on a differential-drive base: only `linear.x` and `angular.z` are read.
pub fn twist(v_mps: f64, omega_radps: f64) -> Twist {
    Twist {
        linear: Vector3 {
            x: v_mps,
            ..Default::default()
        },
        angular: Vector3 {
            z: omega_radps,
            ..Default::default()
        },
    }
}

/// [`twist`] with a header (Jazzy's `cmd_vel`): stamped `stamp`, in `base_footprint`.
pub fn twist_stamped(v_mps: f64, omega_radps: f64, stamp: Time) -> TwistStamped {
    TwistStamped {
        header: Header {
            stamp,
            frame_id: "base_footprint".into(),
        },
        twist: twist(v_mps, omega_radps),
    }
}

/// A ROS `Time` from nanoseconds since the Unix epoch (saturating at `i32::MAX` seconds).
pub fn ros_time(unix_ns: i64) -> Time {
    let unix_ns = unix_ns.max(0);
    Time {
        sec: i32::try_from(unix_ns / 1_000_000_000).unwrap_or(i32::MAX),
        nanosec: (unix_ns % 1_000_000_000) as u32,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::burger;
    use std::f32::consts::PI as PI32;

    /// An LDS-01 scan as hls_lfcd_lds_driver writes it.
    fn lds01(ranges: Vec<f32>) -> msgs::LaserScan {
        let inc = TAU as f32 / 360.0;
        msgs::LaserScan {
            angle_min: 0.0,
            angle_max: TAU as f32 - inc,
            angle_increment: inc,
            range_min: 0.12,
            range_max: 3.5,
            ranges,
            ..Default::default()
        }
    }

    #[test]
    fn an_lds01_scan_passes_unchanged_from_base_scan() {
        let mut ranges = vec![0.0f32; 360];
        ranges[90] = 1.25;
        let scan = scan_from_ros(&lds01(ranges.clone()), &LidarMount::default()).expect("fits");
        assert_eq!(scan.ranges_m, ranges);
        assert_eq!(scan.angle_min_rad, 0.0);
        assert!((scan.angle_increment_rad - TAU / 360.0).abs() < 1e-7);
        assert_eq!(scan.range_min_m, 0.12);
    }

    #[test]
    fn ld08_scans_of_varying_beam_counts_fit_and_nan_stays_no_echo() {
        // ld08_driver: increment from the rotation speed (so the count follows it), the array
        // sized by rounding the span up, so the last beam lies up to one increment past
        // angle_max.
        for beams in [455usize, 460, 467] {
            let inc = (TAU / beams as f64) as f32;
            let angle_min = 0.01f32;
            let angle_max = angle_min + (beams as f32 - 1.6) * inc;
            let mut ranges = vec![f32::NAN; beams];
            ranges[10] = 0.8;
            let msg = msgs::LaserScan {
                angle_min,
                angle_max,
                angle_increment: inc,
                range_min: 0.0,
                range_max: 100.0,
                ranges,
                ..Default::default()
            };
            let scan = scan_from_ros(&msg, &LidarMount::default()).expect("fits");
            assert_eq!(scan.ranges_m.len(), beams);
            assert!(scan.ranges_m[0].is_nan() && scan.ranges_m[10] == 0.8);
        }
    }

    #[test]
    fn a_known_lds02_reaches_the_planner_with_its_rated_window() {
        // ld08_driver says 0.0 to 100.0; the LDS-02 is rated 0.16 to 8.0 m. A return at
        // 0.15 m (inside the blind zone: a reflection, or a sensor out of its rating) and one
        // at 9 m become no returns, the rest pass.
        let inc = (TAU / 460.0) as f32;
        let mut ranges = vec![f32::NAN; 460];
        ranges[0] = 0.15;
        ranges[1] = 0.16;
        ranges[2] = 2.0;
        ranges[3] = 9.0;
        let msg = msgs::LaserScan {
            angle_min: 0.0,
            angle_max: 459.0 * inc,
            angle_increment: inc,
            range_min: 0.0,
            range_max: 100.0,
            ranges,
            ..Default::default()
        };
        let vendor = scan_from_ros(&msg, &LidarMount::default()).expect("fits");
        assert_eq!((vendor.range_min_m, vendor.range_max_m), (0.0, 100.0));
        assert_eq!(vendor.ranges_m[0], 0.15);
        let rated =
            scan_from_ros_as(&msg, &LidarMount::default(), Some(LidarModel::Lds02)).expect("fits");
        assert_eq!((rated.range_min_m, rated.range_max_m), (0.16, 8.0));
        assert!(rated.ranges_m[0].is_nan() && rated.ranges_m[3].is_nan());
        assert_eq!((rated.ranges_m[1], rated.ranges_m[2]), (0.16, 2.0));
        assert_eq!(rated.ranges_m.len(), 460);

        // A moved mount re-expresses after the window: the blind-zone return is gone before
        // it could be moved into the window.
        let mount = LidarMount {
            robot_from_sensor: Pose2::new(0.0, 0.0, 0.0),
        };
        let moved = scan_from_ros_as(&msg, &mount, Some(LidarModel::Lds02)).expect("fits");
        assert_eq!((moved.range_min_m, moved.range_max_m), (0.16, 8.0));
        let seen = moved.ranges_m.iter().filter(|r| r.is_finite()).count();
        assert_eq!(seen, 2, "{:?}", &moved.ranges_m[..5]);

        // An LDS-01 named as such keeps its window and says no return with 0.0.
        let mut ranges = vec![0.0f32; 360];
        ranges[5] = 4.0;
        ranges[6] = 1.0;
        let rated = scan_from_ros_as(
            &lds01(ranges),
            &LidarMount::default(),
            Some(LidarModel::Lds01),
        )
        .expect("fits");
        assert_eq!((rated.range_min_m, rated.range_max_m), (0.12, 3.5));
        assert_eq!((rated.ranges_m[5], rated.ranges_m[6]), (0.0, 1.0));
    }

    #[test]
    fn ranges_that_do_not_fit_the_angles_are_refused() {
        let mut cut = lds01(vec![1.0; 360]);
        cut.ranges.truncate(300);
        assert!(matches!(
            scan_from_ros(&cut, &LidarMount::default()),
            Err(ScanRefusal::AnglesDontFit { beams: 300, .. })
        ));
        let empty = lds01(Vec::new());
        assert_eq!(
            scan_from_ros(&empty, &LidarMount::default()),
            Err(ScanRefusal::NoBeams)
        );
        let mut zero = lds01(vec![1.0; 360]);
        zero.angle_increment = 0.0;
        assert_eq!(
            scan_from_ros(&zero, &LidarMount::default()),
            Err(ScanRefusal::ZeroIncrement)
        );
        let mut nan = lds01(vec![1.0; 360]);
        nan.angle_min = f32::NAN;
        assert!(matches!(
            scan_from_ros(&nan, &LidarMount::default()),
            Err(ScanRefusal::NotFinite {
                field: "angle_min",
                ..
            })
        ));
        // Two revolutions' worth of beams at one-degree spacing.
        let inc = TAU as f32 / 360.0;
        let twice = msgs::LaserScan {
            angle_min: 0.0,
            angle_max: 719.0 * inc,
            angle_increment: inc,
            ranges: vec![1.0; 720],
            ..Default::default()
        };
        assert!(matches!(
            scan_from_ros(&twice, &LidarMount::default()),
            Err(ScanRefusal::MoreThanOneRevolution { .. })
        ));
    }

    #[test]
    fn a_clockwise_scan_is_read_backwards() {
        let inc = -PI32 / 2.0;
        let msg = msgs::LaserScan {
            angle_min: PI32,
            angle_max: 0.0,
            angle_increment: inc,
            range_min: 0.1,
            range_max: 5.0,
            ranges: vec![1.0, 2.0, 3.0],
            ..Default::default()
        };
        let scan = scan_from_ros(&msg, &LidarMount::default()).expect("fits");
        assert_eq!(scan.ranges_m, vec![3.0, 2.0, 1.0]);
        assert!(scan.angle_min_rad.abs() < 1e-6);
        assert!((scan.angle_increment_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-6);
    }

    /// The world point each valid beam of `scan` (from `robot_from_sensor`) sees, robot frame.
    fn points(scan: &LaserScan, robot_from_sensor: &Pose2) -> Vec<(f64, f64)> {
        (0..scan.ranges_m.len())
            .filter(|&b| scan.ranges_m[b].is_finite() && scan.ranges_m[b] > 0.0)
            .map(|b| {
                let a = scan.beam_angle_rad(b);
                let r = f64::from(scan.ranges_m[b]);
                robot_from_sensor.transform_point(r * a.cos(), r * a.sin())
            })
            .collect()
    }

    #[test]
    fn a_turned_mount_shifts_the_angles_exactly() {
        let mount = LidarMount {
            robot_from_sensor: Pose2::new(-0.032, 0.0, 0.3),
        };
        let mut ranges = vec![0.0f32; 360];
        ranges[0] = 1.0;
        let scan = scan_from_ros(&lds01(ranges), &mount).expect("fits");
        let seen = points(&scan, &burger::ROBOT_FROM_SENSOR);
        let truth = points(
            &scan_from_ros(&lds01(scan.ranges_m.clone()), &LidarMount::default()).expect("fits"),
            &mount.robot_from_sensor,
        );
        assert_eq!(seen.len(), 1);
        assert!((seen[0].0 - truth[0].0).abs() < 1e-6 && (seen[0].1 - truth[0].1).abs() < 1e-6);
    }

    #[test]
    fn a_moved_mount_puts_each_return_within_half_a_beam_of_where_it_was_seen() {
        // A LiDAR 5 cm ahead of the centre and 2 cm to the left, a ring of returns at 0.3 to
        // 2.9 m: re-expressed from base_scan, every point is where the real sensor saw it,
        // up to half a beam spacing across the ray.
        let mount = LidarMount {
            robot_from_sensor: Pose2::new(0.05, 0.02, 0.0),
        };
        let ranges: Vec<f32> = (0..360).map(|b| 0.3 + (b % 27) as f32 * 0.1).collect();
        let original = scan_from_ros(&lds01(ranges), &LidarMount::default()).expect("fits");
        let truth = points(&original, &mount.robot_from_sensor);
        let scan = scan_from_ros(&lds01(original.ranges_m.clone()), &mount).expect("fits");
        let seen = points(&scan, &burger::ROBOT_FROM_SENSOR);
        // Two returns may share a beam (the nearer is kept): with ranges jumping by up to
        // 2.6 m between neighbours, about one in five does.
        assert!(seen.len() > 270, "{}", seen.len());
        for (x, y) in seen {
            let (d, range) = truth
                .iter()
                .map(|&(tx, ty)| ((tx - x).hypot(ty - y), (x + 0.032).hypot(y)))
                .fold((f64::INFINITY, 0.0), |a, b| if b.0 < a.0 { b } else { a });
            let half_beam_m = 0.5 * range * TAU / 360.0;
            assert!(d <= half_beam_m + 1e-6, "({x}, {y}) off by {d}");
        }
    }

    #[test]
    fn odometry_lands_in_the_world_through_the_initial_pose() {
        let stamp = Time::default();
        let m = odom_to_ros(&Pose2::new(1.0, 0.0, 0.5), 0.1, -0.2, stamp);
        let world_from_odom = Pose2::new(2.0, 3.0, std::f64::consts::FRAC_PI_2);
        let r = odom_from_ros(&m, &world_from_odom).expect("valid");
        assert!((r.pose.x_m - 2.0).abs() < 1e-12 && (r.pose.y_m - 4.0).abs() < 1e-12);
        assert!((r.pose.theta_rad - (0.5 + std::f64::consts::FRAC_PI_2)).abs() < 1e-12);
        assert_eq!((r.v_mps, r.omega_radps), (0.1, -0.2));
        let mut bad = m.clone();
        bad.pose.pose.orientation.w = f64::NAN;
        assert_eq!(
            odom_from_ros(&bad, &world_from_odom),
            Err(OdomRefusal::NotFinite("pose.pose.orientation.w"))
        );
        let mut zero = m;
        zero.pose.pose.orientation = msgs::Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        };
        assert!(matches!(
            odom_from_ros(&zero, &world_from_odom),
            Err(OdomRefusal::NotARotation(_))
        ));
    }

    #[test]
    fn ros_time_splits_unix_nanoseconds() {
        assert_eq!(
            ros_time(1_700_000_000_123_456_789),
            Time {
                sec: 1_700_000_000,
                nanosec: 123_456_789
            }
        );
        assert_eq!(ros_time(-5), Time::default());
    }
}
