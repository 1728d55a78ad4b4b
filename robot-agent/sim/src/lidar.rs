//! Ray-cast LiDAR against the true geometry of a world.

use crate::geometry::Shape;
use crate::world::LidarSettings;
use proto::{LaserScan, Pose2};
use rand::Rng;
use rand_distr::{Distribution, Normal};

/// Casts one revolution from `world_from_sensor` against `shapes` and `other_bodies` (the
/// other robots' bodies in the world frame, as [`crate::geometry::Footprint::body_at`] gives
/// them).
///
/// Returns behave as on an LDS-01: the true range plus Gaussian noise, and 0.0 where nothing
/// lies within `[range_min, range_max]`. The noise comes from `rng`, so a seeded generator
/// gives a reproducible scan.
pub fn cast_scan(
    settings: &LidarSettings,
    world_from_sensor: &Pose2,
    shapes: &[Shape],
    other_bodies: &[Shape],
    rng: &mut impl Rng,
) -> LaserScan {
    let angle_increment_rad = std::f64::consts::TAU / settings.beams as f64;
    let noise = Normal::new(0.0, settings.noise_std).ok();
    let origin = [world_from_sensor.x_m, world_from_sensor.y_m];
    let ranges_m = (0..settings.beams)
        .map(|beam| {
            let angle = world_from_sensor.theta_rad
                + settings.angle_min
                + beam as f64 * angle_increment_rad;
            let dir = [angle.cos(), angle.sin()];
            let hit = shapes
                .iter()
                .chain(other_bodies)
                .filter_map(|s| s.ray_hit_m(origin, dir))
                .fold(f64::INFINITY, f64::min);
            // Draw noise for every beam, hit or not, so that one obstacle moving does not
            // reshuffle the noise of all the others.
            let n = match noise {
                Some(d) if settings.noise_std > 0.0 => d.sample(rng),
                _ => 0.0,
            };
            if hit < settings.range_min || hit > settings.range_max {
                return 0.0;
            }
            let r = hit + n;
            if r < settings.range_min || r > settings.range_max {
                0.0
            } else {
                r as f32
            }
        })
        .collect();
    LaserScan {
        angle_min_rad: settings.angle_min,
        angle_increment_rad,
        range_min_m: settings.range_min as f32,
        range_max_m: settings.range_max as f32,
        ranges_m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{rect_vertices, Footprint};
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
}
