//! The simulated world in motion: unicycle robots at a fixed physics step, each holding its
//! last command, with contact detection against the true geometry. Deterministic for a seed.

use crate::geometry::Vec2;
use crate::lidar::cast_scan;
use crate::world::World;
use proto::{wrap_angle, LaserScan, Pose2, BURGER_ROBOT_FROM_SENSOR};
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
    /// Smallest clearance seen so far (body to nearest obstacle or robot), m.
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

    /// Distance from robot `i`'s body to the nearest obstacle or other robot body, m
    /// (negative or zero in contact).
    pub fn clearance_m(&self, i: usize) -> f64 {
        let p = [self.robots[i].pose.x_m, self.robots[i].pose.y_m];
        let r = self.world.robot_radius_m;
        let to_obstacles = self
            .world
            .shapes
            .iter()
            .map(|s| s.distance_m(p) - r)
            .fold(f64::INFINITY, f64::min);
        let to_robots = self
            .robots
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, o)| (o.pose.x_m - p[0]).hypot(o.pose.y_m - p[1]) - 2.0 * r)
            .fold(f64::INFINITY, f64::min);
        to_obstacles.min(to_robots)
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
        for i in 0..self.robots.len() {
            let c = self.clearance_m(i);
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
        let others: Vec<(Vec2, f64)> = self
            .robots
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, o)| ([o.pose.x_m, o.pose.y_m], self.world.robot_radius_m))
            .collect();
        let world_from_sensor = self.robots[i].pose.compose(&BURGER_ROBOT_FROM_SENSOR);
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

    #[test]
    fn driving_into_an_obstacle_is_a_contact_and_stops_the_robot() {
        let mut sim = Simulator::new(world(ONE), 1, 0.01);
        sim.set_command(0, 0.2, 0.0);
        for _ in 0..600 {
            sim.step();
        }
        let r = &sim.robots[0];
        assert!(r.collided);
        // Contact at 1.0 - 0.2 - 0.105 = 0.695 m; stopped within one step of it.
        assert!((r.pose.x_m - 0.695).abs() < 0.003, "{:?}", r.pose);
        assert!(r.min_clearance_m <= 0.0);
        sim.set_command(0, 0.2, 0.0);
        assert_eq!(sim.robots[0].command, (0.0, 0.0));
    }

    #[test]
    fn same_seed_same_scans() {
        let mut a = Simulator::new(world(ONE), 9, 0.01);
        let mut b = Simulator::new(world(ONE), 9, 0.01);
        assert_eq!(a.scan(0), b.scan(0));
        assert_eq!(a.scan(0), b.scan(0));
    }
}
