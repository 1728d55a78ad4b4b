//! The two ends of a ROS 2 robot's chain that tests over `tb3-sim` share: the simulated
//! TurtleBot3 on the robot's router, and an agent with the `ros2` driver between the robot's
//! router and the fleet's.

use crate::{within, AgentTask, Router};
use fleet_glue::lock_unpoisoned;
use proto::clock::MonotonicClock;
use proto::Pose2;
use robot_agent::agent::{AgentMode, AgentSettings, AgentStats, SimDriver};
use robot_agent::base::BaseSettings;
use robot_agent::ros2::driver::{Ros2Driver, Ros2Stats};
use robot_agent::ros2::link::GraphSettings;
use robot_agent::ros2::tb3_sim::{run_tb3_sim, LidarModel, Tb3SimSettings, Tb3SimStats};
use robot_agent::settings::AgentFile;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// A `tb3-sim` on the robot's router, in a task of its own.
#[derive(Debug)]
pub struct SimRobot {
    stats: Arc<Mutex<Tb3SimStats>>,
    halt: tokio::sync::oneshot::Sender<()>,
    task: tokio::task::JoinHandle<()>,
}

impl SimRobot {
    pub async fn start(
        router: &Router,
        graph: &GraphSettings,
        sim: SimDriver,
        lidar: LidarModel,
        clock: MonotonicClock,
    ) -> Self {
        let session = within(
            Duration::from_secs(10),
            "tb3-sim session",
            router.client().open(),
        )
        .await
        .expect("tb3-sim session");
        let stats = Arc::new(Mutex::new(Tb3SimStats::default()));
        let (halt, halted) = tokio::sync::oneshot::channel::<()>();
        let (graph, st) = (graph.clone(), stats.clone());
        let task = tokio::spawn(async move {
            let settings = Tb3SimSettings {
                lidar,
                ..Default::default()
            };
            run_tb3_sim(
                &session,
                &graph,
                sim,
                &settings,
                Arc::new(clock),
                st,
                async {
                    let _ = halted.await;
                },
            )
            .await
            .expect("tb3-sim runs");
            let _ = session.close().await;
        });
        Self { stats, halt, task }
    }

    pub fn stats(&self) -> Tb3SimStats {
        lock_unpoisoned(&self.stats).clone()
    }

    pub async fn stop(self) {
        let _ = self.halt.send(());
        within(Duration::from_secs(10), "tb3-sim stops", self.task)
            .await
            .expect("tb3-sim task");
    }
}

/// An agent with the `ros2` driver: a session on the robot's router, one on the fleet's.
#[derive(Debug)]
pub struct RosAgent {
    pub task: AgentTask,
    pub ros: Arc<Mutex<Ros2Stats>>,
}

impl RosAgent {
    /// In filter mode (`settings.agent.mode`) the driver also takes nominal commands from
    /// the graph (`[ros2] cmd_in_topic`).
    pub async fn start(
        robot_router: &Router,
        fleet_router: &Router,
        settings: &AgentFile,
        robot: &str,
        goal: [f64; 2],
        clock: MonotonicClock,
    ) -> Self {
        let ros_session = within(
            Duration::from_secs(10),
            "agent's robot session",
            robot_router.client().open(),
        )
        .await
        .expect("robot session");
        let fleet_session = within(
            Duration::from_secs(10),
            "agent's fleet session",
            fleet_router.client().open(),
        )
        .await
        .expect("fleet session");
        let ros = Arc::new(Mutex::new(Ros2Stats::default()));
        let mut driver = within(
            Duration::from_secs(10),
            "ros2 driver",
            Ros2Driver::open(&ros_session, &settings.ros2, &settings.base, ros.clone()),
        )
        .await
        .expect("ros2 driver opens");
        if settings.agent.mode == AgentMode::Filter {
            within(
                Duration::from_secs(10),
                "cmd_in subscription",
                driver.take_nominals(&settings.ros2),
            )
            .await
            .expect("subscribes cmd_in");
        }
        let goodbye = |driver: Ros2Driver| async move {
            drop(driver);
            let _ = ros_session.close().await;
        };
        let task = AgentTask::spawn(
            fleet_session,
            robot,
            driver,
            settings.agent.clone(),
            clock,
            goal,
            goodbye,
        );
        Self { task, ros }
    }

    pub fn stats(&self) -> (AgentStats, Ros2Stats) {
        (
            lock_unpoisoned(&self.task.stats).clone(),
            lock_unpoisoned(&self.ros).clone(),
        )
    }

    pub async fn stop(self) {
        self.task.stop(Duration::from_secs(10)).await;
    }
}

/// Agent settings for robot `start` of a world under `prefix`: its odometry origin is its
/// start pose, as a user measures `--initial-pose`.
pub fn agent_settings(prefix: &str, graph: &GraphSettings, start: Pose2) -> AgentFile {
    AgentFile {
        agent: AgentSettings {
            prefix: prefix.into(),
            ..AgentSettings::default()
        },
        ros2: graph.clone(),
        base: BaseSettings {
            initial_pose: [start.x_m, start.y_m, start.theta_rad],
            ..BaseSettings::default()
        },
        ..AgentFile::default()
    }
}
