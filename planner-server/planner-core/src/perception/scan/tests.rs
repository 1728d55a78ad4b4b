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
