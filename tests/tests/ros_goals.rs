//! Goals, frames and diagnostics as ROS users expect them, over the simulated ROS 2 robot
//! (`tb3-sim`) on both transports, with the fleet's planner behind a router:
//! - a `goal_pose` published on the robot's graph (as RViz's "2D Goal Pose" does) moves the
//!   robot there and turns it to the pose's heading;
//! - an operator's goal is waited for as `planner-server goal --wait` waits (the same
//!   `send_goal` and `GoalWatch`), and returns when the robot is there;
//! - an operator's cancel (`goal --cancel`) stops the robot on its way, and the wait on the
//!   cancelled goal ends as cancelled;
//! - `/diagnostics` carries the command gate's state: driving on the planner's commands,
//!   then held still once the planner is gone;
//! - with a `map` -> `odom` transform on `/tf` that moves, the planner's poses follow the map.
//!
//! Judged by the simulator's exact geometry and pose, and the planner's status. The robot
//! has tb3-sim's effects: the real delay of two routers, the agent's hold and watchdog, the
//! LDS-01's noise and range limits at 5 Hz; not scan skew, odometry drift or acceleration.

use planner_server::operator_goal;
use planner_server::server::{query_status_until_answered, send_goal, GoalOutcome, GoalWatch};
use proto::clock::MonotonicClock;
use proto::keys::Keys;
use proto::msg::{Goal, GoalTarget};
use proto::{Pose2, RobotId};
use robot_agent::agent::SimDriver;
use robot_agent::ros2::diagnostics::{DiagnosticArray, DiagnosticStatus};
use robot_agent::ros2::graph::Distro;
use robot_agent::ros2::link::{unix_now_ns, GraphSettings, RosNode, Transport};
use robot_agent::ros2::liveliness::Qos;
use robot_agent::ros2::msgs::{Header, Pose, Quaternion, Vector3};
use robot_agent::ros2::tb3_sim::LidarModel;
use robot_agent::ros2::viz::{PoseStamped, TfMessage, Transform, TransformStamped};
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime};
use system_tests::ros_chain::{agent_settings, RosAgent, SimRobot};
use system_tests::{wait_for, within, world, Planner, Router};

const ROBOT: &str = "tb3_0";

/// The robot of `ros_goals.toml` on one transport, its agent, a planner, and a node of the
/// ROS user's on the robot's graph.
struct GoalChain {
    prefix: String,
    fleet_router: Router,
    robot_router: Router,
    planner: Planner,
    sim: SimRobot,
    agent: RosAgent,
    operator: zenoh::Session,
    user: RosNode,
    _user_session: zenoh::Session,
    diagnostics: Arc<Mutex<Vec<DiagnosticArray>>>,
    _diagnostics_sub: zenoh::pubsub::Subscriber<()>,
}

impl GoalChain {
    async fn start(prefix: &str, graph: &GraphSettings) -> Self {
        let w = world("ros_goals.toml");
        let (fleet_router, robot_router) = (Router::start().await, Router::start().await);
        let planner = Planner::start(
            &fleet_router,
            &planner_server::server::ServerSettings {
                prefix: prefix.into(),
                ..Default::default()
            },
        )
        .await;
        let clock = MonotonicClock::starting_now();
        let id = RobotId::new(ROBOT).expect("id");
        let sim = SimDriver::alone(&w, &id, 0, 0.01).expect("robot in world");
        let sim = SimRobot::start(&robot_router, graph, sim, LidarModel::Lds01, clock).await;
        let start = w.robots[0].start;
        let settings = agent_settings(prefix, graph, start);
        let agent = RosAgent::start(
            &robot_router,
            &fleet_router,
            &settings,
            ROBOT,
            w.robots[0].goal,
            clock,
        )
        .await;
        let operator = within(
            Duration::from_secs(10),
            "operator session",
            fleet_router.client().open(),
        )
        .await
        .expect("operator session");
        let user_session = within(
            Duration::from_secs(10),
            "user session",
            robot_router.client().open(),
        )
        .await
        .expect("user session");
        let mut user = within(
            Duration::from_secs(10),
            "rviz node",
            RosNode::join(&user_session, graph, "rviz2"),
        )
        .await
        .expect("rviz joins");
        let diagnostics = Arc::new(Mutex::new(Vec::new()));
        let seen = diagnostics.clone();
        let diagnostics_sub = user
            .subscribe::<DiagnosticArray, _>("/diagnostics", Qos::DEFAULT, move |m| {
                if let Ok(m) = m {
                    seen.lock().expect("diagnostics").push(m);
                }
            })
            .await
            .expect("diagnostics subscriber");
        Self {
            prefix: prefix.into(),
            fleet_router,
            robot_router,
            planner,
            sim,
            agent,
            operator,
            user,
            _user_session: user_session,
            diagnostics,
            _diagnostics_sub: diagnostics_sub,
        }
    }

    fn keys(&self) -> Keys {
        Keys::new(&self.prefix).expect("prefix")
    }

    /// The newest `/diagnostics` gate status.
    fn gate(&self) -> Option<DiagnosticStatus> {
        let seen = self.diagnostics.lock().expect("diagnostics");
        seen.last().map(|d| d.status[0].clone())
    }

    /// The robot's goal in the planner's status.
    async fn status_goal(&self) -> Option<GoalTarget> {
        let statuses =
            query_status_until_answered(&self.operator, &self.keys(), Duration::from_secs(5))
                .await
                .expect("status query");
        statuses
            .iter()
            .flat_map(|s| &s.robots)
            .find(|r| r.robot.as_str() == ROBOT && r.planning)
            .and_then(|r| {
                r.goal.map(|[x_m, y_m]| GoalTarget {
                    x_m,
                    y_m,
                    theta_rad: r.goal_theta_rad,
                })
            })
    }

    /// The robot's pose in the planner's status.
    async fn status_pose(&self) -> Option<Pose2> {
        let statuses =
            query_status_until_answered(&self.operator, &self.keys(), Duration::from_secs(5))
                .await
                .expect("status query");
        statuses
            .iter()
            .flat_map(|s| &s.robots)
            .find(|r| r.robot.as_str() == ROBOT)
            .and_then(|r| r.pose)
    }

    async fn end(self) {
        self.agent.stop().await;
        self.sim.stop().await;
        self.planner.kill().await;
        let _ = self.operator.close().await;
        for r in [self.fleet_router, self.robot_router] {
            let _ = within(Duration::from_secs(10), "router closes", r.session.close()).await;
        }
    }
}

fn graph(transport: Transport, distro: Distro) -> GraphSettings {
    GraphSettings {
        transport,
        distro,
        ..GraphSettings::default()
    }
}

fn quaternion(yaw: f64) -> Quaternion {
    Quaternion::from_yaw(yaw)
}

/// A goal as RViz's "2D Goal Pose" publishes it, in `frame`.
fn rviz_goal(frame: &str, x: f64, y: f64, yaw: f64) -> PoseStamped {
    PoseStamped {
        header: Header {
            frame_id: frame.into(),
            ..Default::default()
        },
        pose: Pose::planar(x, y, yaw),
    }
}

fn robot_goal(target: Option<GoalTarget>) -> Goal {
    operator_goal::at(RobotId::new(ROBOT).expect("id"), target, SystemTime::now())
}

/// RViz's goal, an operator's goal waited for, a cancel on the way, and the gate's state on
/// `/diagnostics`, on one transport.
async fn goals_as_ros_users_set_them(transport: Transport, distro: Distro) {
    let what = format!("{transport}/{distro}");
    let g = graph(transport, distro);
    let mut chain = GoalChain::start(&format!("goals-{transport}"), &g).await;
    let keys = chain.keys();
    let robot = RobotId::new(ROBOT).expect("id");

    // 1. RViz's goal, in odom (the robot's odometry starts at its start, the world's origin).
    let heading = std::f64::consts::FRAC_PI_2;
    let watch = GoalWatch::declare(&chain.operator, &keys, &robot)
        .await
        .expect("goal watch");
    let mut publisher = chain
        .user
        .publisher::<PoseStamped>("goal_pose", Qos::DEFAULT)
        .await
        .expect("goal_pose publisher");
    // Put until the agent has it: puts before the routes exist are lost, as `send_goal` knows.
    let goals_in = |c: &GoalChain| c.agent.stats().1.goals_received;
    for _ in 0..100 {
        publisher
            .put(&rviz_goal("odom", 1.0, 0.5, heading), unix_now_ns())
            .expect("goal put");
        tokio::time::sleep(Duration::from_millis(100)).await;
        if goals_in(&chain) > 0 {
            break;
        }
    }
    assert!(
        goals_in(&chain) > 0,
        "{what}: the agent never took RViz's goal"
    );
    // The goal as the planner holds it (as `goal --wait` waits only once a planner has it).
    let mut held = None;
    for _ in 0..50 {
        held = chain.status_goal().await.filter(|t| {
            (t.x_m - 1.0).hypot(t.y_m - 0.5) < 1e-9
                && t.theta_rad.is_some_and(|h| (h - heading).abs() < 1e-9)
        });
        if held.is_some() {
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert!(held.is_some(), "{what}: the planner never held RViz's goal");
    let rviz = Goal {
        target: held,
        ..robot_goal(None)
    };
    let outcome = within(
        Duration::from_secs(60),
        "RViz's goal reached",
        watch.wait(&chain.operator, &keys, &rviz, Some(Duration::from_secs(55))),
    )
    .await
    .expect("wait");
    let sim = chain.sim.stats();
    eprintln!("{what}: RViz goal {outcome:?}, truth {:?}", sim.pose);
    assert!(
        matches!(outcome, GoalOutcome::Reached(_)),
        "{what}: {outcome:?}"
    );
    assert!(
        (sim.pose.x_m - 1.0).hypot(sim.pose.y_m - 0.5) < 0.1,
        "{what}: ended at {:?}",
        sim.pose
    );
    assert!(
        proto::wrap_angle(sim.pose.theta_rad - heading).abs() < 0.2,
        "{what}: facing {:.3} rad, not {heading:.3}",
        sim.pose.theta_rad
    );
    // Driving, the gate said so on /diagnostics.
    let gate = chain.gate().expect("diagnostics came");
    assert_eq!(gate.name, "robot_agent: command gate");
    assert_eq!(gate.level, DiagnosticStatus::OK, "{what}: {gate:?}");
    assert!(
        gate.message.starts_with("driving on planner"),
        "{what}: {gate:?}"
    );

    // 2. An operator's goal, waited for as `goal --wait` does.
    let near = robot_goal(Some(GoalTarget::at(0.3, -0.3)));
    assert!(
        send_goal(&chain.operator, &keys, &near, Duration::from_secs(10))
            .await
            .expect("send"),
        "{what}: no planner confirmed the operator's goal"
    );
    let outcome = within(
        Duration::from_secs(60),
        "the operator's goal reached",
        watch.wait(&chain.operator, &keys, &near, Some(Duration::from_secs(55))),
    )
    .await
    .expect("wait");
    let sim = chain.sim.stats();
    eprintln!("{what}: operator goal {outcome:?}, truth {:?}", sim.pose);
    assert!(
        matches!(outcome, GoalOutcome::Reached(_)),
        "{what}: {outcome:?}"
    );
    assert!(
        (sim.pose.x_m - 0.3).hypot(sim.pose.y_m + 0.3) < 0.1,
        "{what}: {:?}",
        sim.pose
    );

    // 3. A far goal, cancelled once the robot is on its way: the wait ends as cancelled and
    // the robot stops where it is.
    let far = robot_goal(Some(GoalTarget::at(2.0, 0.0)));
    assert!(
        send_goal(&chain.operator, &keys, &far, Duration::from_secs(10))
            .await
            .expect("send")
    );
    wait_for(Duration::from_secs(20), "the robot on its way", || {
        chain.sim.stats().pose.x_m > 0.6
    })
    .await;
    let waiting = {
        let (operator, keys, far) = (chain.operator.clone(), keys.clone(), far.clone());
        let watch = GoalWatch::declare(&operator, &keys, &robot)
            .await
            .expect("goal watch");
        tokio::spawn(async move {
            watch
                .wait(&operator, &keys, &far, Some(Duration::from_secs(30)))
                .await
        })
    };
    let cancel = robot_goal(None);
    assert!(
        send_goal(&chain.operator, &keys, &cancel, Duration::from_secs(10))
            .await
            .expect("send")
    );
    let outcome = within(Duration::from_secs(35), "the cancelled wait ends", waiting)
        .await
        .expect("joined")
        .expect("wait");
    assert_eq!(outcome, GoalOutcome::Cancelled, "{what}");
    tokio::time::sleep(Duration::from_secs(1)).await;
    let stopped = chain.sim.stats().pose;
    tokio::time::sleep(Duration::from_secs(2)).await;
    let later = chain.sim.stats();
    eprintln!(
        "{what}: cancelled at {stopped:?}, 2 s later {:?}",
        later.pose
    );
    assert!(
        stopped.x_m < 1.9,
        "{what}: it went on to the goal: {stopped:?}"
    );
    assert!(
        (later.pose.x_m - stopped.x_m).hypot(later.pose.y_m - stopped.y_m) < 0.01,
        "{what}: still moving after the cancel: {stopped:?} then {:?}",
        later.pose
    );
    assert!(
        !later.collided && later.min_clearance_m > 0.0,
        "{what}: {later:?}"
    );

    // 4. The planner gone: the gate holds the robot still, and says so.
    chain.planner.kill().await;
    chain.diagnostics.lock().expect("diagnostics").clear();
    // The agent holds its cancel; a goal makes the stop a warning (it is asked to move).
    let mut again = chain
        .user
        .publisher::<PoseStamped>("goal_pose", Qos::DEFAULT)
        .await
        .expect("goal_pose publisher");
    again
        .put(&rviz_goal("odom", 1.0, 0.0, 0.0), unix_now_ns())
        .expect("goal put");
    wait_for(
        Duration::from_secs(10),
        "a held-still gate on /diagnostics",
        || {
            chain.gate().is_some_and(|g| {
                g.level == DiagnosticStatus::WARN && g.message.starts_with("stopped")
            })
        },
    )
    .await;
    chain.end().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn goals_from_rviz_and_the_operator_on_rmw_zenoh() {
    goals_as_ros_users_set_them(Transport::RmwZenoh, Distro::Jazzy).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn goals_from_rviz_and_the_operator_on_the_bridge() {
    goals_as_ros_users_set_them(Transport::Bridge, Distro::Humble).await;
}

/// `map` -> `odom` on `/tf`, moved three times as AMCL corrects itself: the planner's pose of
/// the standing robot follows the map each time, on both transports.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn with_a_moving_map_to_odom_the_planners_poses_follow_the_map() {
    for (transport, distro) in [
        (Transport::RmwZenoh, Distro::Jazzy),
        (Transport::Bridge, Distro::Humble),
    ] {
        let what = format!("{transport}/{distro}");
        let g = graph(transport, distro);
        let mut chain = GoalChain::start(&format!("map-{transport}"), &g).await;
        // No goal: its starting goal, the world's origin, would be a drive once the map
        // moves the robot away from it.
        let cancel = robot_goal(None);
        assert!(
            send_goal(
                &chain.operator,
                &chain.keys(),
                &cancel,
                Duration::from_secs(10)
            )
            .await
            .expect("send"),
            "{what}: no planner took the cancel"
        );
        let mut tf = chain
            .user
            .publisher::<TfMessage>("/tf", Qos::DEFAULT)
            .await
            .expect("tf publisher");
        for (k, (x, y, yaw)) in [(1.0, 2.0, 0.0), (1.05, 2.0, 0.02), (0.9, 1.9, -0.05)]
            .into_iter()
            .enumerate()
        {
            let msg = TfMessage {
                transforms: vec![TransformStamped {
                    header: Header {
                        frame_id: "map".into(),
                        ..Default::default()
                    },
                    child_frame_id: "odom".into(),
                    transform: Transform {
                        translation: Vector3 { x, y, z: 0.0 },
                        rotation: quaternion(yaw),
                    },
                }],
            };
            let mut seen = None;
            for _ in 0..100 {
                tf.put(&msg, unix_now_ns()).expect("tf put");
                tokio::time::sleep(Duration::from_millis(200)).await;
                // The standing robot's odometry is its start, the odometry frame's origin:
                // in the map it is where map->odom puts that origin.
                let pose = chain.status_pose().await;
                if pose.is_some_and(|p| {
                    (p.x_m - x).hypot(p.y_m - y) < 0.01 && (p.theta_rad - yaw).abs() < 0.01
                }) {
                    seen = pose;
                    break;
                }
            }
            eprintln!("{what}: map->odom #{k} ({x}, {y}, {yaw}): planner's pose {seen:?}");
            assert!(
                seen.is_some(),
                "{what}: the planner's pose never followed map->odom #{k}"
            );
        }
        assert!(chain.agent.stats().1.tf_map_applied >= 3, "{what}");
        chain.end().await;
    }
}
