use super::*;
use crate::geometry::{rect_vertices, Footprint};
use crate::sim::Simulator;
use crate::world::World;
use proto::lidar::LidarModel;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn quiet() -> LidarSettings {
    LidarSettings {
        noise_std: 0.0,
        ..LidarSettings::default()
    }
}

#[test]
fn sees_a_wall_ahead_at_the_right_range_and_nothing_elsewhere() {
    let wall = Shape::Polygon {
        vertices: rect_vertices([1.05, 0.0], [0.1, 2.0], 0.0),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let scan = cast_scan(&quiet(), &Pose2::default(), &[wall], &[], &mut rng);
    assert_eq!(scan.ranges_m.len(), 360);
    assert!((scan.ranges_m[0] - 1.0).abs() < 1e-6);
    // 30 degrees off-axis the wall is 1 / cos(30) away.
    assert!((f64::from(scan.ranges_m[30]) - 1.0 / 30f64.to_radians().cos()).abs() < 1e-5);
    assert_eq!(
        scan.ranges_m[180], 0.0,
        "nothing behind: LDS-01 reports 0.0"
    );
}

#[test]
fn other_robots_are_seen_and_range_limits_apply() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let disc = Footprint::Disc { radius_m: 0.105 };
    let scan = cast_scan(
        &quiet(),
        &Pose2::default(),
        &[],
        &[disc.body_at(&Pose2::new(0.0, 2.0, 0.0))],
        &mut rng,
    );
    assert!((f64::from(scan.ranges_m[90]) - 1.895).abs() < 1e-5);
    let scan = cast_scan(
        &quiet(),
        &Pose2::default(),
        &[],
        &[disc.body_at(&Pose2::new(0.0, 5.0, 0.0))],
        &mut rng,
    );
    assert!(scan.ranges_m.iter().all(|&r| r == 0.0), "beyond range_max");
}

#[test]
fn other_burgers_are_seen_as_their_outline() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let burger = |x_m: f64, y_m: f64, theta_rad: f64| {
        Footprint::Burger.body_at(&Pose2::new(x_m, y_m, theta_rad))
    };
    // A Burger 2 m to the left, facing +x: straight to the left lies the outer face of its
    // right wheel, 0.089 m to the right of its axis (a disc would show 2 - 0.105 m).
    let scan = cast_scan(
        &quiet(),
        &Pose2::default(),
        &[],
        &[burger(0.0, 2.0, 0.0)],
        &mut rng,
    );
    assert!((f64::from(scan.ranges_m[90]) - 1.911).abs() < 1e-5);
    // Seen nose on, 2 m ahead and facing back: its front face at 2 - 0.038 m.
    let scan = cast_scan(
        &quiet(),
        &Pose2::default(),
        &[],
        &[burger(2.0, 0.0, std::f64::consts::PI)],
        &mut rng,
    );
    assert!((f64::from(scan.ranges_m[0]) - 1.962).abs() < 1e-5);
    // Seen from behind, 2 m ahead and facing away: its rear face at 2 - 0.102 m.
    let scan = cast_scan(
        &quiet(),
        &Pose2::default(),
        &[],
        &[burger(2.0, 0.0, 0.0)],
        &mut rng,
    );
    assert!((f64::from(scan.ranges_m[0]) - 1.898).abs() < 1e-5);
}

fn quiet_model(model: LidarModel) -> LidarSettings {
    LidarSettings {
        noise_std: 0.0,
        ..LidarSettings::for_model(model)
    }
}

#[test]
fn an_lds02_is_blind_under_its_rated_minimum_and_publishes_its_drivers_window() {
    // A post whose face is 0.14 m ahead of the sensor, one 1 m to the left, and a wall
    // 9 m behind: under the LDS-02's 0.16 m, inside its window, past its 8 m.
    let shapes = [
        Shape::Circle {
            center: [0.19, 0.0],
            radius_m: 0.05,
        },
        Shape::Circle {
            center: [0.0, 1.05],
            radius_m: 0.05,
        },
        Shape::Polygon {
            vertices: rect_vertices([-9.05, 0.0], [0.1, 4.0], 0.0),
        },
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let s = quiet_model(LidarModel::Lds02);
    assert_eq!((s.beams, s.range_min, s.range_max), (460, 0.16, 8.0));
    let scan = cast_scan(&s, &Pose2::default(), &shapes, &[], &mut rng);
    assert_eq!(scan.ranges_m.len(), 460);
    assert!(scan.ranges_m[0].is_nan(), "0.14 m: no return, NaN");
    assert!(
        (scan.ranges_m[115] - 1.0).abs() < 1e-5,
        "{}",
        scan.ranges_m[115]
    );
    assert!(scan.ranges_m[230].is_nan(), "9 m: beyond range_max");
    assert!(scan.ranges_m[345].is_nan(), "nothing there");
    assert_eq!((scan.range_min_m, scan.range_max_m), (0.0, 100.0));

    // The LDS-01 sees the post (0.14 m is inside 0.12 to 3.5) and says 0.0 for nothing.
    let s = LidarSettings {
        beams: 460,
        ..quiet_model(LidarModel::Lds01)
    };
    let scan = cast_scan(&s, &Pose2::default(), &shapes, &[], &mut rng);
    assert!(
        (scan.ranges_m[0] - 0.14).abs() < 1e-6,
        "{}",
        scan.ranges_m[0]
    );
    assert_eq!(scan.ranges_m[230], 0.0);
    assert_eq!((scan.range_min_m, scan.range_max_m), (0.12, 3.5));

    // The LDS-03 is rated from 0.05 m and its driver says 0.10 to 100.
    let s = quiet_model(LidarModel::Lds03);
    let scan = cast_scan(&s, &Pose2::default(), &shapes, &[], &mut rng);
    assert_eq!(scan.ranges_m.len(), 400);
    assert!((scan.ranges_m[0] - 0.14).abs() < 1e-6);
    assert!(
        (scan.ranges_m[200] - 9.0).abs() < 1e-5,
        "9 m is inside its 12 m"
    );
    assert!(scan.ranges_m[300].is_nan());
    assert_eq!((scan.range_min_m, scan.range_max_m), (0.10, 100.0));
}

#[test]
fn a_world_that_widens_an_lds01_publishes_what_it_casts() {
    let s = LidarSettings {
        range_max: 8.0,
        ..LidarSettings::default()
    };
    assert_eq!(s.published_window_m(), (0.12, 8.0));
    // An LDS-02's driver writes its constants whatever the sensor does.
    let s = LidarSettings {
        range_min: 0.3,
        range_max: 4.0,
        ..LidarSettings::for_model(LidarModel::Lds02)
    };
    assert_eq!(s.published_window_m(), (0.0, 100.0));
}

/// FNV-1a over every field of the scans, bit for bit.
fn fingerprint(scans: &[LaserScan]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for b in bytes {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    for s in scans {
        eat(&s.angle_min_rad.to_bits().to_le_bytes());
        eat(&s.angle_increment_rad.to_bits().to_le_bytes());
        eat(&s.range_min_m.to_bits().to_le_bytes());
        eat(&s.range_max_m.to_bits().to_le_bytes());
        for r in &s.ranges_m {
            eat(&r.to_bits().to_le_bytes());
        }
    }
    h
}

/// Two robots among a slanted box, a post nearer the sensor than 0.12 m, a far circle and a
/// triangle partly beyond 3.5 m.
const GOLDEN_WORLD: &str = r#"
name = "golden"
[[obstacles]]
kind = "rect"
center = [1.2, 0.3]
size = [0.3, 1.0]
yaw = 0.4
[[obstacles]]
kind = "circle"
center = [-0.032, -0.15]
radius = 0.04
[[obstacles]]
kind = "circle"
center = [-3.0, 1.0]
radius = 0.3
[[obstacles]]
kind = "polygon"
points = [[-0.5, 2.0], [0.5, 2.2], [0.0, 3.7]]
[[robots]]
id = "a"
start = [0.0, 0.0, 0.0]
goal = [2.0, 0.0]
[[robots]]
id = "b"
start = [-1.0, -1.0, 1.0]
goal = [2.0, 0.2]
"#;

#[test]
fn lds01_worlds_give_the_scans_they_gave_before_lidar_models() {
    // Fingerprints taken with the simulator as it was before `[lidar] model` existed:
    // the LDS-01 default must not change one bit of any scan for a seed.
    let w = World::from_toml(std::path::Path::new("golden.toml"), GOLDEN_WORLD).expect("valid");
    assert_eq!(w.lidar.model, LidarModel::Lds01);
    let mut sim = Simulator::new(w, 7, 0.01);
    let scans = [sim.scan(0), sim.scan(1), sim.scan(0)];
    assert!(
        scans[0].ranges_m[260..280].iter().all(|&r| r == 0.0),
        "the near post"
    );
    assert_eq!(fingerprint(&scans), 0xca7b_e8e2_6866_9ad7);

    let paper = World::from_toml(
        std::path::Path::new("paper.toml"),
        crate::builtin::world("paper").expect("built in"),
    )
    .expect("valid");
    let mut sim = Simulator::new(paper, 3, 0.01);
    let scans = [sim.scan(0), sim.scan(0)];
    assert_eq!(fingerprint(&scans), 0x7eed_b23f_9ba8_b6a7);
}

#[test]
fn same_seed_same_scan() {
    let c = Shape::Circle {
        center: [1.0, 1.0],
        radius_m: 0.3,
    };
    let s = LidarSettings::default();
    let a = cast_scan(
        &s,
        &Pose2::default(),
        std::slice::from_ref(&c),
        &[],
        &mut ChaCha8Rng::seed_from_u64(7),
    );
    let b = cast_scan(
        &s,
        &Pose2::default(),
        std::slice::from_ref(&c),
        &[],
        &mut ChaCha8Rng::seed_from_u64(7),
    );
    assert_eq!(a, b);
    let d = cast_scan(
        &s,
        &Pose2::default(),
        &[c],
        &[],
        &mut ChaCha8Rng::seed_from_u64(8),
    );
    assert_ne!(a, d);
}
