//! The simulated world in motion: unicycle robots at a fixed physics step, each holding its
//! last command, with contact detection against the true geometry. Deterministic for a seed.

use crate::geometry::{shape_distance_capped_m, Shape};
use crate::lidar::cast_scan;
use crate::world::World;
use proto::{burger, wrap_angle, LaserScan, Pose2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// One simulated robot.
#[derive(Clone, Debug, PartialEq)]
pub struct SimRobot {
    pub pose: Pose2,
    /// The command being held, `(v_mps, omega_radps)`.
    pub command: (f64, f64),
    /// Set at the first contact; the robot is stopped from then on.
    pub collided: bool,
    pub path_length_m: f64,
    /// Smallest clearance seen so far (body to nearest obstacle or robot body), m; 0 once in
    /// contact.
    pub min_clearance_m: f64,
}

/// The world, its robots and the simulation clock.
#[derive(Debug)]
pub struct Simulator {
    pub world: World,
    pub robots: Vec<SimRobot>,
    pub time_s: f64,
    physics_dt_s: f64,
    rng: ChaCha8Rng,
}

impl Simulator {
    /// `physics_dt_s` is the integration step (for example 0.01 s); `seed` drives the LiDAR
    /// noise.
    pub fn new(world: World, seed: u64, physics_dt_s: f64) -> Self {
        let robots = world
            .robots
            .iter()
            .map(|r| SimRobot {
                pose: r.start,
                command: (0.0, 0.0),
                collided: false,
                path_length_m: 0.0,
                min_clearance_m: f64::INFINITY,
            })
            .collect();
        let mut sim = Self {
            world,
            robots,
            time_s: 0.0,
            physics_dt_s,
            rng: ChaCha8Rng::seed_from_u64(seed),
        };
        for i in 0..sim.robots.len() {
            let c = sim.clearance_m(i);
            sim.robots[i].min_clearance_m = c;
        }
        sim
    }

    pub fn physics_dt_s(&self) -> f64 {
        self.physics_dt_s
    }

    /// Replaces robot `i`'s held command. A collided robot stays stopped.
    pub fn set_command(&mut self, i: usize, v_mps: f64, omega_radps: f64) {
        let r = &mut self.robots[i];
        r.command = if r.collided || !(v_mps.is_finite() && omega_radps.is_finite()) {
            (0.0, 0.0)
        } else {
            (v_mps, omega_radps)
        };
    }

    /// Distance from robot `i`'s body ([`World::footprint`] at its pose) to the nearest
    /// obstacle or other robot's body, m: 0 in contact (touching or overlapping).
    pub fn clearance_m(&self, i: usize) -> f64 {
        self.clearance_among_m(i, &self.bodies())
    }

    /// Every robot's body at its current pose, in the world frame, index for index.
    fn bodies(&self) -> Vec<Shape> {
        self.robots
            .iter()
            .map(|r| self.world.footprint.body_at(&r.pose))
            .collect()
    }

    /// [`Self::clearance_m`] with the bodies already placed.
    fn clearance_among_m(&self, i: usize, bodies: &[Shape]) -> f64 {
        let body = &bodies[i];
        let others = bodies
            .iter()
            .enumerate()
            .filter(|&(j, _)| j != i)
            .map(|(_, b)| b);
        let mut clearance_m = f64::INFINITY;
        for other in self.world.shapes.iter().chain(others) {
            // The cap lets far shapes be dismissed on their bounding circles alone.
            clearance_m = shape_distance_capped_m(body, other, clearance_m);
            if clearance_m <= 0.0 {
                break;
            }
        }
        clearance_m
    }

    /// Advances every robot by one physics step along the exact arc of its held command.
    pub fn step(&mut self) {
        let dt = self.physics_dt_s;
        for r in self.robots.iter_mut() {
            let (v, w) = r.command;
            let th = r.pose.theta_rad;
            let (dx, dy) = if w.abs() > 1e-9 {
                (
                    v / w * ((th + w * dt).sin() - th.sin()),
                    -v / w * ((th + w * dt).cos() - th.cos()),
                )
            } else {
                (v * dt * th.cos(), v * dt * th.sin())
            };
            r.pose = Pose2::new(r.pose.x_m + dx, r.pose.y_m + dy, wrap_angle(th + w * dt));
            r.path_length_m += v.abs() * dt;
        }
        self.time_s += dt;
        let bodies = self.bodies();
        for i in 0..self.robots.len() {
            let c = self.clearance_among_m(i, &bodies);
            let r = &mut self.robots[i];
            r.min_clearance_m = r.min_clearance_m.min(c);
            if c <= 0.0 && !r.collided {
                r.collided = true;
                r.command = (0.0, 0.0);
            }
        }
    }

    /// The scan robot `i`'s LiDAR sees now; the other robots' bodies are in it.
    pub fn scan(&mut self, i: usize) -> LaserScan {
        let others: Vec<Shape> = self
            .robots
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, o)| self.world.footprint.body_at(&o.pose))
            .collect();
        let world_from_sensor = self.robots[i].pose.compose(&burger::ROBOT_FROM_SENSOR);
        cast_scan(
            &self.world.lidar,
            &world_from_sensor,
            &self.world.shapes,
            &others,
            &mut self.rng,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn world(text: &str) -> World {
        World::from_toml(Path::new("t.toml"), text).expect("valid")
    }

    const ONE: &str = r#"
name = "t"
[[obstacles]]
kind = "circle"
center = [1.0, 0.0]
radius = 0.2
[[robots]]
id = "a"
start = [0.0, 0.0, 0.0]
goal = [2.0, 0.0]
"#;

    #[test]
    fn a_full_circle_at_constant_command_returns_to_the_start() {
        let mut sim = Simulator::new(world(&ONE.replace("[1.0, 0.0]", "[5.0, 5.0]")), 1, 0.01);
        // v / omega = 0.2 m radius, period 2 pi / omega.
        let omega = 1.0;
        sim.set_command(0, 0.2, omega);
        let steps = (std::f64::consts::TAU / omega / 0.01).round() as usize;
        for _ in 0..steps {
            sim.step();
        }
        let p = sim.robots[0].pose;
        assert!(p.x_m.abs() < 2e-3 && p.y_m.abs() < 2e-3, "{p:?}");
        assert!((sim.robots[0].path_length_m - 0.2 * std::f64::consts::TAU).abs() < 3e-3);
    }

    /// Drives robot 0 of `text` straight at 0.2 m/s until it stops; its final x.
    fn contact_x_m(text: &str) -> f64 {
        let mut sim = Simulator::new(world(text), 1, 0.01);
        sim.set_command(0, 0.2, 0.0);
        for _ in 0..600 {
            sim.step();
        }
        let r = &sim.robots[0];
        assert!(r.collided);
        assert!(r.min_clearance_m <= 0.0);
        sim.set_command(0, 0.2, 0.0);
        assert_eq!(sim.robots[0].command, (0.0, 0.0));
        sim.robots[0].pose.x_m
    }

    #[test]
    fn driving_into_an_obstacle_is_a_contact_and_stops_the_robot() {
        // The Burger's front face (x = 0.038 m ahead of the axis, spanning y = +-0.070 m)
        // meets the circle's nearest point (0.8, 0): contact with the axis at 0.8 - 0.038 =
        // 0.762 m, stopped within one 0.002 m step of it. (A disc of 0.105 m touches at
        // 1.0 - 0.2 - 0.105 = 0.695 m: the next test.)
        let x_m = contact_x_m(ONE);
        assert!((x_m - 0.762).abs() < 0.003, "{x_m}");
    }

    #[test]
    fn the_disc_footprint_touches_at_the_disc_radius() {
        let x_m = contact_x_m(&format!("footprint = \"disc\"\n{ONE}"));
        assert!((x_m - 0.695).abs() < 0.003, "{x_m}");
    }

    const TWO: &str = r#"
name = "two"
[lidar]
noise_std = 0.0
[[robots]]
id = "a"
start = [0.0, 0.0, 0.0]
goal = [2.0, 0.0]
[[robots]]
id = "b"
start = [0.0, 0.2, 0.0]
goal = [2.0, 0.2]
"#;

    #[test]
    fn burgers_side_by_side_clear_by_the_wheel_gap_and_touch_wheel_to_wheel() {
        let mut sim = Simulator::new(world(TWO), 1, 0.01);
        // Axes 0.2 m apart, wheel faces at y = 0.089 and 0.2 - 0.089.
        for i in 0..2 {
            assert!((sim.clearance_m(i) - 0.022).abs() < 1e-12);
            assert!((sim.robots[i].min_clearance_m - 0.022).abs() < 1e-12);
        }
        // Moved to 0.17 m, the wheels overlap: both robots are in contact.
        sim.robots[1].pose = Pose2::new(0.0, 0.17, 0.0);
        assert_eq!(sim.clearance_m(0), 0.0);
        sim.step();
        assert!(sim
            .robots
            .iter()
            .all(|r| r.collided && r.min_clearance_m == 0.0));
    }

    #[test]
    fn burgers_nose_to_nose_touch_when_their_front_faces_meet() {
        let text = TWO.replace("[0.0, 0.2, 0.0]", "[0.1, 0.0, 3.141592653589793]");
        let mut sim = Simulator::new(world(&text), 1, 0.01);
        // Axes 0.1 m apart, front faces 0.038 m ahead of each: 0.024 m between them.
        assert!((sim.clearance_m(0) - 0.024).abs() < 1e-12);
        // Closing at 0.2 m/s, they meet after 0.12 s, each 0.012 m along.
        sim.set_command(0, 0.1, 0.0);
        sim.set_command(1, 0.1, 0.0);
        for _ in 0..100 {
            sim.step();
        }
        assert!(sim.robots.iter().all(|r| r.collided));
        let x_m = sim.robots[0].pose.x_m;
        assert!((x_m - 0.012).abs() < 0.0015, "{x_m}");
    }

    #[test]
    fn another_robot_is_scanned_as_its_burger_outline() {
        let text = TWO.replace("[0.0, 0.2, 0.0]", "[1.0, 0.0, 0.0]");
        let mut sim = Simulator::new(world(&text), 1, 0.01);
        // From `a`'s LiDAR (0.032 m behind its axis) straight ahead to `b`'s rear face
        // (0.102 m behind its axis): 1.0 + 0.032 - 0.102.
        let scan = sim.scan(0);
        assert!(
            (f64::from(scan.ranges_m[0]) - 0.930).abs() < 1e-5,
            "{}",
            scan.ranges_m[0]
        );
        // And back from `b`'s LiDAR to `a`'s front face: 1.0 - 0.032 - 0.038.
        let scan = sim.scan(1);
        assert!(
            (f64::from(scan.ranges_m[180]) - 0.930).abs() < 1e-5,
            "{}",
            scan.ranges_m[180]
        );
    }

    #[test]
    fn same_seed_same_scans() {
        let mut a = Simulator::new(world(ONE), 9, 0.01);
        let mut b = Simulator::new(world(ONE), 9, 0.01);
        assert_eq!(a.scan(0), b.scan(0));
        assert_eq!(a.scan(0), b.scan(0));
    }
}
