//! The TurtleBot3 Burger in numbers, in one place: its outline, where its LiDAR sits, its
//! wheels, and its velocity limits. Sources: ROBOTIS's URDF (`turtlebot3_burger.urdf`), the
//! e-manual's specifications, and the OpenCR ROS 2 firmware (`turtlebot3_ros2`).

use crate::Pose2;

/// Where the TurtleBot3 Burger's LiDAR (`base_scan`) sits in its base frame: 3.2 cm behind
/// the centre, facing forward. The simulator mounts its LiDAR there and perception assumes it
/// unless told otherwise.
pub const ROBOT_FROM_SENSOR: Pose2 = Pose2::new(-0.032, 0.0, 0.0);

/// The TurtleBot3 Burger's outline seen from above, in its base frame (x forward from the wheel
/// axis, y to the left), metres, counter-clockwise: the body box (0.14 x 0.14 m, centred 3.2 cm
/// behind the axis, like the LiDAR) and the two wheels (radius 0.033 m, 0.160 m apart, outer
/// faces at y = +-0.089 m) that stick out of its sides. The rear corners are 0.124 m from the
/// axis: a 0.105 m disc about the axis does not cover the robot.
pub const OUTLINE_IN_ROBOT: [[f64; 2]; 12] = [
    [0.038, -0.070],
    [0.038, 0.070],
    [0.033, 0.070],
    [0.033, 0.089],
    [-0.033, 0.089],
    [-0.033, 0.070],
    [-0.102, 0.070],
    [-0.102, -0.070],
    [-0.033, -0.070],
    [-0.033, -0.089],
    [0.033, -0.089],
    [0.033, -0.070],
];

/// The radius the paper and ROBOTIS's ROS 1 firmware give the Burger (`ROBOT_RADIUS`), m: the
/// disc model's radius. It does not cover the rear corners ([`OUTLINE_IN_ROBOT`]).
pub const RADIUS_M: f64 = 0.105;

/// Wheel radius and the distance between the wheels, m (URDF; turtlebot3_node's odometry).
pub const WHEEL_RADIUS_M: f64 = 0.033;
pub const WHEEL_SEPARATION_M: f64 = 0.160;

/// The published limits (e-manual specifications, `turtlebot3_teleop`): 0.22 m/s, 2.84 rad/s.
pub const MAX_LINEAR_MPS: f64 = 0.22;
pub const MAX_ANGULAR_RADPS: f64 = 2.84;

/// What the ROS 2 firmware actually allows: 61 rpm wheels, so about 0.211 m/s, and that over
/// half the wheel separation, about 2.635 rad/s. It clamps every command to these.
pub const FIRMWARE_MAX_LINEAR_MPS: f64 = WHEEL_RADIUS_M * std::f64::consts::TAU * 61.0 / 60.0;
pub const FIRMWARE_MAX_ANGULAR_RADPS: f64 = FIRMWARE_MAX_LINEAR_MPS / (0.5 * WHEEL_SEPARATION_M);
