//! Wheel odometry as `turtlebot3_node` integrates it (`src/odometry.cpp:222-306`,
//! `src/sensors/joint_state.cpp:65-107`):
//!
//! - wheel angle change = `TICK_TO_RAD` x tick change, per wheel;
//! - ds = r (dR + dL) / 2;
//! - dtheta = r (dR - dL) / separation, or, with the IMU, the change of
//!   yaw = atan2(qx qy + qw qz, 0.5 - qy^2 - qz^2);
//! - x += ds cos(theta + dtheta/2), y += ds sin(theta + dtheta/2), theta += dtheta;
//! - v = ds / dt, omega = dtheta / dt.
//!
//! Where `turtlebot3_node` misbehaves this differs, on purpose:
//! - the IMU yaw change is wrapped into (-pi, pi] (the node subtracts raw yaws, so crossing
//!   +-pi makes a 2 pi step, which turns that step's displacement around and spikes omega);
//! - dt = 0 (or a clock going backwards) still integrates the pose and keeps the last velocity
//!   (the node returns early and loses that step's ticks);
//! - a non-finite quaternion falls back to the wheels for that step (the node would put NaN
//!   into the pose);
//! - the node's published joint position lags one read; here each reading is used at once.

use std::f64::consts::PI;

/// Wheel radius of the Burger (`turtlebot3_bringup/param/burger.yaml:14`, `wheels.radius`).
pub const WHEEL_RADIUS_M: f64 = 0.033;
/// Wheel separation of the Burger (`turtlebot3_bringup/param/burger.yaml:13`).
pub const WHEEL_SEPARATION_M: f64 = 0.160;
/// Encoder ticks per wheel revolution (XL430-W250).
pub const TICKS_PER_REVOLUTION: u32 = 4096;
/// `turtlebot3_node`'s tick-to-radian factor, 2 pi / 4096 rounded as the node writes it
/// (`include/turtlebot3_node/sensors/joint_state.hpp:39`).
pub const TICK_TO_RAD: f64 = 0.001_533_981;

/// A planar pose in the odometry frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose2 {
    /// Position x.
    pub x_m: f64,
    /// Position y.
    pub y_m: f64,
    /// Heading, wrapped into (-pi, pi].
    pub theta_rad: f64,
}

/// The body velocity of the last step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist {
    /// Forward speed.
    pub v_mps: f64,
    /// Turn rate, counter-clockwise positive.
    pub omega_radps: f64,
}

/// The IMU yaw of a quaternion w, x, y, z, computed in f32 as the node's `atan2f` does.
pub fn imu_yaw_rad(orientation_wxyz: [f32; 4]) -> f64 {
    let [w, x, y, z] = orientation_wxyz;
    f64::from((x * y + w * z).atan2(0.5 - y * y - z * z))
}

/// Wraps an angle into (-pi, pi].
fn wrap_angle(angle_rad: f64) -> f64 {
    let wrapped = (angle_rad + PI).rem_euclid(2.0 * PI) - PI;
    if wrapped <= -PI {
        wrapped + 2.0 * PI
    } else {
        wrapped
    }
}

/// The previous reading the next one is differenced against.
#[derive(Clone, Copy, Debug)]
struct Last {
    ticks_left: i32,
    ticks_right: i32,
    t_ns: u64,
}

/// The odometry integrator: feed it each reading of the wheel positions (and optionally the
/// IMU orientation) with its time.
#[derive(Clone, Debug, Default)]
pub struct Odometry {
    pose: Pose2,
    twist: Twist,
    last: Option<Last>,
    /// The IMU yaw of the previous reading, when that reading had a usable quaternion.
    last_imu_yaw_rad: Option<f64>,
}

impl Odometry {
    /// Odometry starting at the origin.
    pub fn new() -> Self {
        Self::default()
    }

    /// Odometry starting at `pose` (where the odometry frame's origin sits is the caller's).
    pub fn with_pose(pose: Pose2) -> Self {
        Self {
            pose: Pose2 {
                theta_rad: wrap_angle(pose.theta_rad),
                ..pose
            },
            ..Self::default()
        }
    }

    /// Integrates one reading. `orientation_wxyz` chooses the heading source for this step:
    /// `Some` (use_imu, as `burger.yaml:35` sets it) takes the IMU yaw change, `None` (the node's
    /// code default) the wheel difference. The first reading only sets the reference: no jump.
    pub fn update(
        &mut self,
        ticks_left: i32,
        ticks_right: i32,
        orientation_wxyz: Option<[f32; 4]>,
        t_ns: u64,
    ) {
        let imu_yaw_rad = orientation_wxyz
            .map(imu_yaw_rad)
            .filter(|yaw| yaw.is_finite());
        let Some(last) = self.last else {
            self.last = Some(Last {
                ticks_left,
                ticks_right,
                t_ns,
            });
            self.last_imu_yaw_rad = imu_yaw_rad;
            return;
        };

        // i32 positions wrap; the difference of two readings is still right.
        let wheel_left_rad = f64::from(ticks_left.wrapping_sub(last.ticks_left)) * TICK_TO_RAD;
        let wheel_right_rad = f64::from(ticks_right.wrapping_sub(last.ticks_right)) * TICK_TO_RAD;
        let delta_s_m = WHEEL_RADIUS_M * (wheel_right_rad + wheel_left_rad) / 2.0;
        let wheel_delta_theta_rad =
            WHEEL_RADIUS_M * (wheel_right_rad - wheel_left_rad) / WHEEL_SEPARATION_M;
        let delta_theta_rad = match (imu_yaw_rad, self.last_imu_yaw_rad) {
            (Some(yaw), Some(last_yaw)) => wrap_angle(yaw - last_yaw),
            // No usable IMU yaw now or at the last reading: the wheels, for this step.
            _ => wheel_delta_theta_rad,
        };

        let heading_rad = self.pose.theta_rad + delta_theta_rad / 2.0;
        self.pose.x_m += delta_s_m * heading_rad.cos();
        self.pose.y_m += delta_s_m * heading_rad.sin();
        self.pose.theta_rad = wrap_angle(self.pose.theta_rad + delta_theta_rad);

        // A clock that stalls or goes backwards keeps the last velocity.
        if t_ns > last.t_ns {
            let dt_s = (t_ns - last.t_ns) as f64 * 1e-9;
            self.twist = Twist {
                v_mps: delta_s_m / dt_s,
                omega_radps: delta_theta_rad / dt_s,
            };
        }
        self.last = Some(Last {
            ticks_left,
            ticks_right,
            t_ns: t_ns.max(last.t_ns),
        });
        self.last_imu_yaw_rad = imu_yaw_rad;
    }

    /// The current pose.
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// The velocity of the last step with a positive dt.
    pub fn twist(&self) -> Twist {
        self.twist
    }

    /// Moves the pose to `pose` and zeroes the velocity, keeping the tick reference (the
    /// node's `reset_odometry` service).
    pub fn reset(&mut self, pose: Pose2) {
        self.pose = Pose2 {
            theta_rad: wrap_angle(pose.theta_rad),
            ..pose
        };
        self.twist = Twist::default();
    }
}

#[cfg(test)]
mod tests;
