//! Which driver `run --driver` opens and with what: the simulator's on a world file, the
//! `ros2` driver on the robot's own Zenoh router, the `tb3` driver on the serial ports, each
//! from its part of [`AgentFile`]; and, once the agent's loop has ended, the driver's counters
//! for the exit summary.

use crate::agent::{Driver, SimDriver};
use crate::ros2::driver::{Ros2Driver, Ros2Stats};
use crate::ros2::link::GraphSettings;
use crate::settings::AgentFile;
use crate::tb3::driver::{Tb3Driver, Tb3Stats};
use anyhow::{Context, Result};
use fleet_glue::{Mode, ZenohArgs};
use fleet_sim::world::World;
use proto::choice::Choice;
use proto::RobotId;
use std::fmt;
use std::path::Path;
use std::sync::{Arc, Mutex};

/// The robot's hardware interface.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DriverKind {
    /// The built-in simulator: the robot alone in the world file, in real time.
    Sim,
    /// A robot's own ROS 2 graph over Zenoh: its scan and odom in, cmd_vel out.
    Ros2,
    /// A bare TurtleBot3, no ROS: the OpenCR board and the LiDAR on their serial ports.
    Tb3,
}

/// The names and help lines `--driver` lists.
impl Choice for DriverKind {
    const CHOICES: &'static [(Self, &'static str, &'static str)] = &[
        (
            DriverKind::Sim,
            "sim",
            "The built-in simulator: the robot alone in the world file, in real time",
        ),
        (
            DriverKind::Ros2,
            "ros2",
            "A robot's own ROS 2 graph over Zenoh (a TurtleBot3 with rmw_zenoh or zenoh-bridge-ros2dds): its scan and odom in, cmd_vel out (--lidar-model names its LiDAR, so that scans carry the model's rated range window)",
        ),
        (
            DriverKind::Tb3,
            "tb3",
            "A bare TurtleBot3, no ROS: the OpenCR board and the LiDAR on their serial ports (--opencr, --lidar, --lidar-model; the `[tb3]` table of --settings)",
        ),
    ];
}

impl fmt::Display for DriverKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.choice_name())
    }
}

/// The world the sim driver simulates, and the path or name it was opened from (for errors).
#[derive(Clone, Copy, Debug)]
pub struct SimWorld<'a> {
    pub world: &'a World,
    pub path: &'a Path,
}

/// A client session on the robot's own Zenoh router: separate from the fleet's.
pub async fn robot_router_session(graph: &GraphSettings) -> Result<zenoh::Session> {
    ZenohArgs::loopback(Mode::Client, std::slice::from_ref(&graph.connect), &[])
        .open()
        .await
        .with_context(|| {
            format!(
                "the robot's Zenoh router at {} (--ros-connect): is rmw_zenohd or zenoh-bridge-ros2dds running there?",
                graph.connect
            )
        })
}

/// An open driver, and what its exit summary needs from it.
pub struct OpenDriver {
    kind: DriverKind,
    /// Dropped before `ros_session`: the ros2 driver's subscriptions live on that session.
    driver: Box<dyn Driver>,
    ros_session: Option<zenoh::Session>,
    ros2_stats: Arc<Mutex<Ros2Stats>>,
    tb3_stats: Arc<Mutex<Tb3Stats>>,
}

impl fmt::Debug for OpenDriver {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("OpenDriver")
            .field("kind", &self.kind)
            .field("ros_session", &self.ros_session.is_some())
            .finish_non_exhaustive()
    }
}

/// A driver's own counters at exit: the ros2 driver's, or the tb3 driver's, or neither (sim).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DriverCounters {
    pub ros2: Option<Ros2Stats>,
    pub tb3: Option<Tb3Stats>,
}

impl OpenDriver {
    /// Opens the `kind` driver for `robot`: the simulator on `sim` (required) with LiDAR noise
    /// seed `seed`; the robot's ROS 2 graph with `settings.ros2` and `settings.base`; the
    /// TurtleBot3's ports with `settings.tb3` and `settings.base`, blocking on a worker
    /// thread while the board is checked and the gyro calibrated.
    pub async fn open(
        kind: DriverKind,
        settings: &AgentFile,
        robot: &RobotId,
        sim: Option<SimWorld<'_>>,
        seed: u64,
    ) -> Result<Self> {
        let ros2_stats = Arc::new(Mutex::new(Ros2Stats::default()));
        let tb3_stats = Arc::new(Mutex::new(Tb3Stats::default()));
        let mut ros_session = None;
        let driver: Box<dyn Driver> = match kind {
            DriverKind::Sim => {
                let Some(SimWorld { world, path }) = sim else {
                    anyhow::bail!("--driver sim needs --world FILE.toml");
                };
                Box::new(
                    SimDriver::alone(world, robot, seed, 0.01).with_context(|| {
                        format!("{}: no robot with id `{robot}`", path.display())
                    })?,
                )
            }
            DriverKind::Ros2 => {
                let session = robot_router_session(&settings.ros2).await?;
                let mut driver =
                    Ros2Driver::open(&session, &settings.ros2, &settings.base, ros2_stats.clone())
                        .await?;
                if settings.agent.mode == crate::agent::AgentMode::Filter {
                    driver.take_nominals(&settings.ros2).await?;
                }
                ros_session = Some(session);
                Box::new(driver)
            }
            DriverKind::Tb3 => {
                let (tb3, base, stats) = (
                    settings.tb3.clone(),
                    settings.base.clone(),
                    tb3_stats.clone(),
                );
                // Opening blocks: the board's check and the gyro calibration (5 s by default).
                let driver =
                    tokio::task::spawn_blocking(move || Tb3Driver::open(&tb3, &base, stats))
                        .await
                        .context("opening the TurtleBot3")??;
                Box::new(driver)
            }
        };
        Ok(Self {
            kind,
            driver,
            ros_session,
            ros2_stats,
            tb3_stats,
        })
    }

    pub fn kind(&self) -> DriverKind {
        self.kind
    }

    /// The driver, for the agent's loop.
    pub fn driver(&mut self) -> &mut dyn Driver {
        self.driver.as_mut()
    }

    /// Ends the driver and hands back its counters, and the robot's router session (ros2) to
    /// close once the summary is out. The tb3 driver's threads say goodbye to the hardware
    /// (zero, torque off, LiDAR stop) when it is dropped, so its counters are read after the
    /// drop, to count them.
    pub fn finish(self) -> (DriverCounters, Option<zenoh::Session>) {
        let Self {
            kind,
            driver,
            ros_session,
            ros2_stats,
            tb3_stats,
        } = self;
        let ros2 = ros_session
            .is_some()
            .then(|| fleet_glue::lock_unpoisoned(&ros2_stats).clone());
        drop(driver);
        let tb3 =
            (kind == DriverKind::Tb3).then(|| fleet_glue::lock_unpoisoned(&tb3_stats).clone());
        (DriverCounters { ros2, tb3 }, ros_session)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn driver_names_round_trip() {
        let names: Vec<&str> = DriverKind::CHOICES.iter().map(|c| c.1).collect();
        assert_eq!(names, ["sim", "ros2", "tb3"]);
        for &(kind, name, help) in DriverKind::CHOICES {
            assert_eq!(DriverKind::from_choice_name(name), Some(kind));
            assert_eq!(kind.to_string(), name);
            assert!(!help.is_empty() && !help.ends_with('.'), "{name}: {help}");
        }
        assert_eq!(DriverKind::from_choice_name("Sim"), None);
    }

    #[tokio::test]
    async fn the_sim_driver_needs_a_world_with_the_robot() {
        let settings = AgentFile::default();
        let robot = RobotId::new("tb3_0".to_owned()).expect("valid id");
        let err = OpenDriver::open(DriverKind::Sim, &settings, &robot, None, 0)
            .await
            .expect_err("no world");
        assert_eq!(err.to_string(), "--driver sim needs --world FILE.toml");

        let world = World::open(Path::new("paper")).expect("built-in world");
        let sim = SimWorld {
            world: &world,
            path: Path::new("paper"),
        };
        let nobody = RobotId::new("nobody".to_owned()).expect("valid id");
        let err = OpenDriver::open(DriverKind::Sim, &settings, &nobody, Some(sim), 0)
            .await
            .expect_err("no such robot");
        assert_eq!(err.to_string(), "paper: no robot with id `nobody`");

        let mut open = OpenDriver::open(DriverKind::Sim, &settings, &robot, Some(sim), 0)
            .await
            .expect("opens");
        assert_eq!(open.kind(), DriverKind::Sim);
        // The simulator's odometry is the world pose: the robot stands at its start.
        let start = world.robots[world.robot_index("tb3_0").expect("in the world")].start;
        assert_eq!(open.driver().odometry().pose, start);
        // The simulator has no counters of its own and no router session.
        let (counters, session) = open.finish();
        assert_eq!(counters, DriverCounters::default());
        assert!(session.is_none());
    }
}
