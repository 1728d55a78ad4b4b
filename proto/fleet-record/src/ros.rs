//! The project's types as the ROS 2 messages a recording carries. Frames: `world` is the
//! fleet's world frame, `<robot>/base_footprint` a robot's wheel axis on the ground, and
//! `<robot>/base_scan` its LiDAR.

use proto::{LaserScan, Pose2};
use ros_msgs::msgs::{self, Header, Pose, Time, Twist};
use ros_msgs::viz::{TfMessage, Transform, TransformStamped};

/// The world frame's name.
pub const WORLD_FRAME: &str = "world";

/// A robot's frame: `<robot>/<frame>`.
pub fn robot_frame(robot: &str, frame: &str) -> String {
    format!("{robot}/{frame}")
}

/// A header stamped `stamp_ns` in `frame`.
pub fn header(stamp_ns: u64, frame: impl Into<String>) -> Header {
    Header {
        stamp: Time::from_ns(i64::try_from(stamp_ns).unwrap_or(i64::MAX)),
        frame_id: frame.into(),
    }
}

/// A scan as the planner received it, in `<robot>/base_scan`. "No echo" stays as the robot
/// sent it (0 or NaN), which ROS readers take as out of range either way. `revolution_s` is
/// the LiDAR's revolution time where known (0: unknown, an instant).
pub fn scan(robot: &str, stamp_ns: u64, scan: &LaserScan, revolution_s: f64) -> msgs::LaserScan {
    let n = scan.ranges_m.len();
    let last = scan.beam_angle_rad(n.max(1) - 1);
    msgs::LaserScan {
        header: header(stamp_ns, robot_frame(robot, "base_scan")),
        angle_min: scan.angle_min_rad as f32,
        angle_max: last as f32,
        angle_increment: scan.angle_increment_rad as f32,
        time_increment: if n > 0 {
            (revolution_s / n as f64) as f32
        } else {
            0.0
        },
        scan_time: revolution_s as f32,
        range_min: scan.range_min_m,
        range_max: scan.range_max_m,
        ranges: scan.ranges_m.clone(),
        intensities: Vec::new(),
    }
}

/// The robot's odometry in the world frame: its wheel axis at `pose`, moving at `v_mps`,
/// `omega_radps` (in its own frame).
pub fn odometry(
    robot: &str,
    stamp_ns: u64,
    pose: &Pose2,
    v_mps: f64,
    omega_radps: f64,
) -> msgs::Odometry {
    let mut m = msgs::Odometry {
        header: header(stamp_ns, WORLD_FRAME),
        child_frame_id: robot_frame(robot, "base_footprint"),
        ..Default::default()
    };
    m.pose.pose = Pose::planar(pose.x_m, pose.y_m, pose.theta_rad);
    m.twist.twist = Twist::planar(v_mps, omega_radps);
    m
}

/// `world -> <robot>/base_footprint` at `pose`, and `<robot>/base_footprint ->
/// <robot>/base_scan` at the LiDAR's mount, so that a viewer places scans and markers.
pub fn transforms(
    robot: &str,
    stamp_ns: u64,
    pose: &Pose2,
    robot_from_sensor: &Pose2,
) -> TfMessage {
    let link = |parent: String, child: String, p: &Pose2| {
        let planar = Pose::planar(p.x_m, p.y_m, p.theta_rad);
        TransformStamped {
            header: header(stamp_ns, parent),
            child_frame_id: child,
            transform: Transform {
                translation: msgs::Vector3 {
                    x: p.x_m,
                    y: p.y_m,
                    z: 0.0,
                },
                rotation: planar.orientation,
            },
        }
    };
    TfMessage {
        transforms: vec![
            link(
                WORLD_FRAME.into(),
                robot_frame(robot, "base_footprint"),
                pose,
            ),
            link(
                robot_frame(robot, "base_footprint"),
                robot_frame(robot, "base_scan"),
                robot_from_sensor,
            ),
        ],
    }
}
