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
