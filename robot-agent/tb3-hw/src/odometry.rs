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
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    /// Ticks for a wheel rim distance.
    fn ticks_for_m(distance_m: f64) -> f64 {
        distance_m / WHEEL_RADIUS_M / TICK_TO_RAD
    }

    /// A quaternion for a yaw.
    fn yaw_quaternion(yaw_rad: f64) -> [f32; 4] {
        let half = yaw_rad / 2.0;
        [half.cos() as f32, 0.0, 0.0, half.sin() as f32]
    }

    #[test]
    fn first_reading_sets_the_reference_without_a_jump() {
        let mut odom = Odometry::new();
        odom.update(1_000_000, -5_000_000, None, 42 * MS);
        assert_eq!(odom.pose(), Pose2::default());
        assert_eq!(odom.twist(), Twist::default());
    }

    #[test]
    fn straight_line() {
        let mut odom = Odometry::new();
        odom.update(0, 0, None, 0);
        // 4096 ticks each: one wheel turn, 2 pi r forward, over 50 ms steps.
        for step in 1..=8 {
            odom.update(512 * step, 512 * step, None, 50 * MS * step as u64);
        }
        let pose = odom.pose();
        let expected_m = WHEEL_RADIUS_M * TICK_TO_RAD * 4096.0;
        assert!(close(pose.x_m, expected_m, 1e-12), "{pose:?}");
        assert!(close(pose.y_m, 0.0, 1e-12));
        assert!(close(pose.theta_rad, 0.0, 1e-12));
        let twist = odom.twist();
        assert!(close(twist.v_mps, expected_m / 0.4, 1e-9), "{twist:?}");
        assert!(close(twist.omega_radps, 0.0, 1e-12));
    }

    #[test]
    fn spin_in_place() {
        let mut odom = Odometry::new();
        odom.update(0, 0, None, 0);
        // A quarter turn: each wheel's rim travels (separation/2) * pi/2.
        let ticks = ticks_for_m(WHEEL_SEPARATION_M / 2.0 * PI / 2.0);
        let steps = 10;
        for step in 1..=steps {
            let t = (ticks * f64::from(step) / f64::from(steps)).round() as i32;
            odom.update(-t, t, None, 100 * MS * step as u64);
        }
        let pose = odom.pose();
        assert!(
            close(pose.x_m, 0.0, 1e-12) && close(pose.y_m, 0.0, 1e-12),
            "{pose:?}"
        );
        // Tick rounding: within one tick's turn.
        let one_tick_rad = WHEEL_RADIUS_M * TICK_TO_RAD * 2.0 / WHEEL_SEPARATION_M;
        assert!(close(pose.theta_rad, PI / 2.0, one_tick_rad), "{pose:?}");
        assert!(odom.twist().omega_radps > 0.0);
        assert!(close(odom.twist().v_mps, 0.0, 1e-12));
    }

    #[test]
    fn arc_follows_the_closed_form_circle() {
        // Radius R = 0.5 m, counter-clockwise, right wheel on the outside.
        let radius_m = 0.5;
        let half_sep = WHEEL_SEPARATION_M / 2.0;
        let arc_rad = 1.0; // one radian of the circle
        let right_ticks = ticks_for_m((radius_m + half_sep) * arc_rad);
        let left_ticks = ticks_for_m((radius_m - half_sep) * arc_rad);
        let mut odom = Odometry::new();
        odom.update(0, 0, None, 0);
        let steps = 200;
        for step in 1..=steps {
            let f = f64::from(step) / f64::from(steps);
            odom.update(
                (left_ticks * f).round() as i32,
                (right_ticks * f).round() as i32,
                None,
                20 * MS * step as u64,
            );
        }
        let pose = odom.pose();
        let theta = pose.theta_rad;
        assert!(close(theta, arc_rad, 2e-3), "{pose:?}");
        // On the circle centred at (0, R): x = R sin(theta), y = R (1 - cos(theta)).
        assert!(close(pose.x_m, radius_m * theta.sin(), 1e-3), "{pose:?}");
        assert!(
            close(pose.y_m, radius_m * (1.0 - theta.cos()), 1e-3),
            "{pose:?}"
        );
        let twist = odom.twist();
        assert!(
            close(twist.v_mps / twist.omega_radps, radius_m, 0.05),
            "{twist:?}"
        );
    }

    #[test]
    fn tick_wrap_around_is_continuous() {
        let mut odom = Odometry::new();
        odom.update(i32::MAX - 100, i32::MIN + 50, None, 0);
        // Both wheels move +200 ticks, across the i32 wrap for the left one.
        odom.update(
            (i32::MAX - 100).wrapping_add(200),
            i32::MIN + 250,
            None,
            50 * MS,
        );
        let pose = odom.pose();
        let expected_m = WHEEL_RADIUS_M * TICK_TO_RAD * 200.0;
        assert!(close(pose.x_m, expected_m, 1e-12), "{pose:?}");
        assert!(close(pose.theta_rad, 0.0, 1e-12));
    }

    #[test]
    fn zero_dt_integrates_and_keeps_the_velocity() {
        let mut odom = Odometry::new();
        odom.update(0, 0, None, 0);
        odom.update(100, 100, None, 50 * MS);
        let twist = odom.twist();
        odom.update(200, 200, None, 50 * MS);
        assert_eq!(odom.twist(), twist);
        let expected_m = WHEEL_RADIUS_M * TICK_TO_RAD * 200.0;
        assert!(close(odom.pose().x_m, expected_m, 1e-12));
        // A clock going backwards does the same, and the next step measures from the latest.
        odom.update(300, 300, None, 40 * MS);
        assert_eq!(odom.twist(), twist);
        odom.update(400, 400, None, 100 * MS);
        assert!(close(
            odom.twist().v_mps,
            WHEEL_RADIUS_M * TICK_TO_RAD * 100.0 / 0.05,
            1e-9
        ));
    }

    #[test]
    fn imu_yaw_replaces_the_wheel_heading() {
        assert!(close(imu_yaw_rad(yaw_quaternion(0.7)), 0.7, 1e-6));
        let mut odom = Odometry::new();
        odom.update(0, 0, Some(yaw_quaternion(0.2)), 0);
        // The wheels say straight; the IMU says 0.3 rad to the left.
        odom.update(1000, 1000, Some(yaw_quaternion(0.5)), 50 * MS);
        let pose = odom.pose();
        assert!(close(pose.theta_rad, 0.3, 1e-6), "{pose:?}");
        let ds = WHEEL_RADIUS_M * TICK_TO_RAD * 1000.0;
        assert!(close(pose.x_m, ds * 0.15f64.cos(), 1e-6));
        assert!(close(pose.y_m, ds * 0.15f64.sin(), 1e-6));
        assert!(close(odom.twist().omega_radps, 0.3 / 0.05, 1e-4));
    }

    #[test]
    fn imu_yaw_across_pi_is_a_small_step() {
        let mut odom = Odometry::new();
        odom.update(0, 0, Some(yaw_quaternion(PI - 0.05)), 0);
        odom.update(100, 100, Some(yaw_quaternion(-PI + 0.05)), 50 * MS);
        assert!(close(odom.pose().theta_rad, 0.1, 1e-5), "{:?}", odom.pose());
        assert!(odom.pose().x_m > 0.0, "still moving forward");
    }

    #[test]
    fn non_finite_imu_falls_back_to_the_wheels() {
        let mut odom = Odometry::new();
        odom.update(0, 0, Some(yaw_quaternion(0.0)), 0);
        odom.update(-100, 100, Some([f32::NAN, 0.0, 0.0, 0.0]), 50 * MS);
        let wheel_dtheta = WHEEL_RADIUS_M * TICK_TO_RAD * 200.0 / WHEEL_SEPARATION_M;
        assert!(close(odom.pose().theta_rad, wheel_dtheta, 1e-12));
        // The IMU returns: that step still uses the wheels (no reference yaw), then the IMU.
        odom.update(-200, 200, Some(yaw_quaternion(1.0)), 100 * MS);
        assert!(close(odom.pose().theta_rad, 2.0 * wheel_dtheta, 1e-12));
        odom.update(-200, 200, Some(yaw_quaternion(1.1)), 150 * MS);
        assert!(close(odom.pose().theta_rad, 2.0 * wheel_dtheta + 0.1, 1e-6));
        let pose = odom.pose();
        assert!(pose.x_m.is_finite() && pose.y_m.is_finite() && pose.theta_rad.is_finite());
    }

    #[test]
    fn with_pose_and_reset() {
        let start = Pose2 {
            x_m: 1.0,
            y_m: 2.0,
            theta_rad: PI / 2.0,
        };
        let mut odom = Odometry::with_pose(start);
        odom.update(0, 0, None, 0);
        odom.update(1000, 1000, None, 50 * MS);
        let ds = WHEEL_RADIUS_M * TICK_TO_RAD * 1000.0;
        assert!(close(odom.pose().x_m, 1.0, 1e-12));
        assert!(close(odom.pose().y_m, 2.0 + ds, 1e-12));
        odom.reset(Pose2::default());
        assert_eq!(odom.pose(), Pose2::default());
        assert_eq!(odom.twist(), Twist::default());
        // The tick reference stays: the next reading moves from 1000, not from 0.
        odom.update(1100, 1100, None, 100 * MS);
        assert!(close(odom.pose().x_m, ds / 10.0, 1e-12));
    }

    #[test]
    fn wrap_angle_range() {
        for angle in [-7.0, -PI, -3.0, 0.0, 3.0, PI, 7.0, 100.0] {
            let wrapped = wrap_angle(angle);
            assert!(wrapped > -PI && wrapped <= PI, "{angle} -> {wrapped}");
            assert!(close(wrapped.sin(), f64::sin(angle), 1e-9));
        }
    }
}
