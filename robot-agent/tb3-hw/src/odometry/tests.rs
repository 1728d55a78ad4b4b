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
