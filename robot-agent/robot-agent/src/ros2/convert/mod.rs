//! Between a TurtleBot3's ROS 2 messages and the agent's own types: scans checked and
//! re-expressed in the frame the planner assumes, odometry placed in the fleet's world frame,
//! velocity commands clamped to the robot's limits and scheduled so that a stop is heard.
//! Pure: no Zenoh, no clock reads.

use super::msgs::{self, Header, Time, Twist, TwistStamped};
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

/// Why a ROS `Pose` is not a planar pose; the fields are named as in `Odometry` and
/// `PoseWithCovarianceStamped`, which share them (`pose.pose.*`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseRefusal {
    #[error("`{0}` is not a finite number")]
    NotFinite(&'static str),
    #[error("orientation is not a rotation (quaternion norm {0})")]
    NotARotation(f64),
}

/// The planar pose (x, y, yaw) of a ROS pose: z, roll and pitch are left out, as a ground
/// robot has none to speak of.
pub fn planar_pose(p: &msgs::Pose) -> Result<Pose2, PoseRefusal> {
    let q = &p.orientation;
    for (name, v) in [
        ("pose.pose.position.x", p.position.x),
        ("pose.pose.position.y", p.position.y),
        ("pose.pose.orientation.x", q.x),
        ("pose.pose.orientation.y", q.y),
        ("pose.pose.orientation.z", q.z),
        ("pose.pose.orientation.w", q.w),
    ] {
        if !v.is_finite() {
            return Err(PoseRefusal::NotFinite(name));
        }
    }
    check_rotation(q)?;
    Ok(Pose2::new(p.position.x, p.position.y, yaw_rad(q)))
}

/// Refuses a quaternion far from unit length (its components finite): a bug upstream, not a
/// rotation to normalise away.
pub fn check_rotation(q: &msgs::Quaternion) -> Result<(), PoseRefusal> {
    let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
    if (0.5..=1.5).contains(&norm) {
        Ok(())
    } else {
        Err(PoseRefusal::NotARotation(norm))
    }
}

/// The yaw of a rotation, rad: about z, after which pitch and roll come.
pub fn yaw_rad(q: &msgs::Quaternion) -> f64 {
    (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z))
}

/// The robot's odometry in the fleet's world frame: `world_from_odom` is where the robot's
/// odometry frame sits (TurtleBot3 odometry starts at zero wherever the robot is switched on).
/// Only what turtlebot3_node fills is read: x, y, the yaw, `twist.linear.x`, `twist.angular.z`.
pub fn odom_from_ros(
    msg: &msgs::Odometry,
    world_from_odom: &Pose2,
) -> Result<OdomReading, OdomRefusal> {
    let odom_from_robot = planar_pose(&msg.pose.pose).map_err(|e| match e {
        PoseRefusal::NotFinite(name) => OdomRefusal::NotFinite(name),
        PoseRefusal::NotARotation(norm) => OdomRefusal::NotARotation(norm),
    })?;
    let t = &msg.twist.twist;
    for (name, v) in [
        ("twist.twist.linear.x", t.linear.x),
        ("twist.twist.angular.z", t.angular.z),
    ] {
        if !v.is_finite() {
            return Err(OdomRefusal::NotFinite(name));
        }
    }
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
    let mut m = msgs::Odometry {
        header: Header {
            stamp,
            frame_id: "odom".into(),
        },
        child_frame_id: "base_footprint".into(),
        ..Default::default()
    };
    m.pose.pose = msgs::Pose::planar(
        odom_from_robot.x_m,
        odom_from_robot.y_m,
        odom_from_robot.theta_rad,
    );
    m.twist.twist = Twist::planar(v_mps, omega_radps);
    m
}

/// `cmd_vel` on a differential-drive base: only `linear.x` and `angular.z` are read.
pub fn twist(v_mps: f64, omega_radps: f64) -> Twist {
    Twist::planar(v_mps, omega_radps)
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

/// A ROS `Time` in nanoseconds (since the epoch of the clock that stamped it).
pub fn stamp_ns(t: Time) -> i64 {
    t.as_ns()
}

/// A ROS `Time` from nanoseconds since the Unix epoch (saturating at `i32::MAX` seconds).
pub fn ros_time(unix_ns: i64) -> Time {
    Time::from_ns(unix_ns)
}

#[cfg(test)]
mod tests;
