//! The `ros2` driver through real routers on loopback: on the robot's side a Zenoh router
//! standing in for `rmw_zenohd` (or zenoh-bridge-ros2dds) with `tb3-sim`, the simulated
//! TurtleBot3, on it; on the fleet's side a router and the planner; the agent between them with
//! one session on each. Every await is under a timeout, scouting is off, ports are free ones.

use fleet_glue::lock_unpoisoned;
use fleet_sim::sim::Simulator;
use planner_server::server::ServerSettings;
use proto::clock::{Clock, MonotonicClock};
use proto::{Pose2, RobotId};
use robot_agent::agent::SimDriver;
use robot_agent::ros2::cdr::CdrMessage;
use robot_agent::ros2::graph::{self, Attachment, Distro};
use robot_agent::ros2::link::{GraphSettings, Transport};
use robot_agent::ros2::msgs;
use robot_agent::ros2::tb3_sim::{LidarModel, Tb3SimStats};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use system_tests::ros_chain::{agent_settings, RosAgent, SimRobot};
use system_tests::{wait_for, within, world, Planner, Router};
use zenoh::Wait;

const MS: u64 = 1_000_000;

fn graph(transport: Transport, distro: Distro, namespace: &str) -> GraphSettings {
    GraphSettings {
        transport,
        distro,
        namespace: namespace.into(),
        ..GraphSettings::default()
    }
}

fn planner_settings(prefix: &str) -> ServerSettings {
    ServerSettings {
        prefix: prefix.into(),
        ..ServerSettings::default()
    }
}

fn distance_m(p: &Pose2, goal: [f64; 2]) -> f64 {
    (p.x_m - goal[0]).hypot(p.y_m - goal[1])
}

/// One robot's whole chain: both routers, the planner, tb3-sim and the agent.
struct Chain {
    fleet_router: Router,
    robot_router: Router,
    planner: Planner,
    sim: SimRobot,
    agent: RosAgent,
    goal: [f64; 2],
    clock: MonotonicClock,
    hold_ns: u64,
}

impl Chain {
    /// Robot `robot` of `three.toml`, alone in its world.
    async fn start(prefix: &str, graph: &GraphSettings, robot: &str, lidar: LidarModel) -> Self {
        let w = world("three.toml");
        let (fleet_router, robot_router) = (Router::start().await, Router::start().await);
        let planner = Planner::start(&fleet_router, &planner_settings(prefix)).await;
        let clock = MonotonicClock::starting_now();
        let id = RobotId::new(robot).expect("id");
        let i = w.robot_index(robot).expect("robot in world");
        let sim = SimDriver::alone(&w, &id, 0, 0.01).expect("robot in world");
        let sim = SimRobot::start(&robot_router, graph, sim, lidar, clock).await;
        let settings = agent_settings(prefix, graph, w.robots[i].start);
        let goal = w.robots[i].goal;
        let agent =
            RosAgent::start(&robot_router, &fleet_router, &settings, robot, goal, clock).await;
        Self {
            fleet_router,
            robot_router,
            planner,
            sim,
            agent,
            goal,
            clock,
            hold_ns: settings.agent.hold_ns(),
        }
    }

    async fn end(self) -> Tb3SimStats {
        self.agent.stop().await;
        // The agent's last zero cmd_vel is on its way through the router.
        tokio::time::sleep(Duration::from_millis(300)).await;
        let st = self.sim.stats();
        self.sim.stop().await;
        self.planner.kill().await;
        for r in [self.fleet_router, self.robot_router] {
            let _ = within(Duration::from_secs(10), "router closes", r.session.close()).await;
        }
        st
    }
}

/// The liveliness tokens on the robot's router, as `ros2 node list` reads them.
async fn ros_tokens(router: &Router) -> Vec<String> {
    let replies = within(
        Duration::from_secs(5),
        "liveliness query",
        router
            .session
            .liveliness()
            .get("@ros2_lv/**")
            .timeout(Duration::from_secs(2)),
    )
    .await
    .expect("liveliness query");
    let mut keys = Vec::new();
    while let Ok(Ok(reply)) =
        tokio::time::timeout(Duration::from_secs(3), replies.recv_async()).await
    {
        if let Ok(sample) = reply.result() {
            keys.push(sample.key_expr().to_string());
        }
    }
    keys
}

/// Every transport with every distro, each with the other LiDAR on one of them: the robot
/// reaches its goal without contact, every sample it sent decoded, and on rmw_zenoh the agent
/// shows in the graph as a node with a publisher and two subscriptions.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn each_transport_and_distro_drives_a_robot_to_its_goal() {
    let cases = [
        (
            Transport::RmwZenoh,
            Distro::Jazzy,
            "/tb3_1",
            "tb3_1",
            LidarModel::Lds01,
        ),
        (
            Transport::RmwZenoh,
            Distro::Humble,
            "",
            "tb3_0",
            LidarModel::Lds02,
        ),
        (
            Transport::Bridge,
            Distro::Jazzy,
            "",
            "tb3_2",
            LidarModel::Lds02,
        ),
        (
            Transport::Bridge,
            Distro::Humble,
            "/tb3_1",
            "tb3_1",
            LidarModel::Lds01,
        ),
    ];
    let mut chains = Vec::new();
    for (k, (transport, distro, ns, robot, lidar)) in cases.iter().enumerate() {
        let g = graph(*transport, *distro, ns);
        let chain = Chain::start(&format!("ros_case{k}"), &g, robot, *lidar).await;
        chains.push(((transport, distro, robot), chain));
    }
    for ((transport, distro, robot), chain) in &chains {
        if **transport != Transport::RmwZenoh {
            continue;
        }
        let tokens = ros_tokens(&chain.robot_router).await;
        let agent: Vec<&String> = tokens
            .iter()
            .filter(|k| k.contains("/robot_agent"))
            .collect();
        let kinds = |kind: &str| agent.iter().filter(|k| k.contains(kind)).count();
        // Publishers cmd_vel and /diagnostics; subscriptions scan, odom, goal_pose,
        // goal_cancel, /tf and /tf_static.
        assert_eq!(
            (kinds("/NN/"), kinds("/MP/"), kinds("/MS/")),
            (1, 2, 6),
            "{transport}/{distro}/{robot}: {agent:#?}"
        );
        for topic in [
            "%diagnostics/",
            "%goal_pose/",
            "%goal_cancel/",
            "%tf/",
            "%tf_static/",
        ] {
            assert!(
                agent.iter().any(|k| k.contains(topic)),
                "{transport}/{distro}/{robot}: no {topic}: {agent:#?}"
            );
        }
        let cmd_type = match distro {
            Distro::Jazzy => "geometry_msgs::msg::dds_::TwistStamped_",
            Distro::Humble => "geometry_msgs::msg::dds_::Twist_",
        };
        assert!(
            agent
                .iter()
                .any(|k| k.contains("/MP/") && k.contains(cmd_type)),
            "{agent:#?}"
        );
        assert!(tokens
            .iter()
            .any(|k| k.contains("/NN/") && k.ends_with("/turtlebot3_node")));
    }
    wait_for(Duration::from_secs(90), "every robot at its goal", || {
        chains
            .iter()
            .all(|(_, c)| distance_m(&c.sim.stats().pose, c.goal) < 0.06)
    })
    .await;
    for ((transport, distro, robot), chain) in chains {
        let (agent, ros) = chain.agent.stats();
        let what = format!("{transport}/{distro}/{robot}");
        let sim = chain.end().await;
        eprintln!(
            "{what}: {} scans, {} cmd_vel, closest approach {:.3} m",
            sim.scans_published, sim.cmd_vel_received, sim.min_clearance_m
        );
        assert!(
            !sim.collided && sim.min_clearance_m > 0.0,
            "{what}: {sim:?}"
        );
        assert!(agent.gate.applied > 10, "{what}: {agent:?}");
        assert_eq!(
            (
                ros.scans_undecodable,
                ros.scans_refused,
                ros.odom_undecodable,
                ros.odom_refused
            ),
            (0, 0, 0, 0),
            "{what}: {ros:?}"
        );
        assert_eq!(sim.cmd_vel_undecodable, 0, "{what}: {sim:?}");
        let last = sim.cmd_log.back().expect("cmd_vel received");
        assert_eq!(
            (last.v_mps, last.omega_radps),
            (0.0, 0.0),
            "{what}: stopped on exit"
        );
    }
}

/// Three robots in namespaces on one robot-side graph, in one simulated world (they see and
/// can touch each other), one planner: every robot reaches its goal, nobody touches anything.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn three_namespaced_robots_share_one_graph() {
    let w = world("three.toml");
    let (fleet_router, robot_router) = (Router::start().await, Router::start().await);
    let prefix = "ros_three";
    let planner = Planner::start(&fleet_router, &planner_settings(prefix)).await;
    let clock = MonotonicClock::starting_now();
    let shared = Arc::new(Mutex::new(Simulator::new(w.clone(), 0, 0.01)));
    let mut robots = Vec::new();
    for (i, r) in w.robots.iter().enumerate() {
        let g = graph(Transport::RmwZenoh, Distro::Jazzy, &format!("/{}", r.id));
        let sim = SimDriver::new(shared.clone(), i);
        let sim = SimRobot::start(&robot_router, &g, sim, LidarModel::Lds01, clock).await;
        let settings = agent_settings(prefix, &g, r.start);
        let agent = RosAgent::start(
            &robot_router,
            &fleet_router,
            &settings,
            r.id.as_str(),
            r.goal,
            clock,
        )
        .await;
        robots.push((sim, agent));
    }
    wait_for(Duration::from_secs(90), "every robot at its goal", || {
        let sim = lock_unpoisoned(&shared);
        w.robots
            .iter()
            .enumerate()
            .all(|(i, r)| distance_m(&sim.robots[i].pose, r.goal) < 0.06)
    })
    .await;
    {
        let sim = lock_unpoisoned(&shared);
        for (i, r) in sim.robots.iter().enumerate() {
            eprintln!(
                "{}: closest approach {:.3} m",
                w.robots[i].id, r.min_clearance_m
            );
            assert!(!r.collided, "{}: contact", w.robots[i].id);
        }
    }
    for (sim, agent) in robots {
        let (a, ros) = agent.stats();
        assert!(a.gate.applied > 10, "{a:?}");
        assert_eq!(ros.scans_undecodable + ros.odom_undecodable, 0, "{ros:?}");
        agent.stop().await;
        sim.stop().await;
    }
    planner.kill().await;
    for r in [fleet_router, robot_router] {
        let _ = within(Duration::from_secs(10), "router closes", r.session.close()).await;
    }
}

/// The planner dies while the robot drives: a zero `cmd_vel` reaches the robot within hold
/// time + 100 ms, is repeated for about a second, and the robot stands still.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn planner_death_stops_the_base_through_cmd_vel() {
    let g = graph(Transport::RmwZenoh, Distro::Jazzy, "");
    let chain = Chain::start("ros_death", &g, "tb3_0", LidarModel::Lds01).await;
    wait_for(Duration::from_secs(60), "robot under way", || {
        chain.sim.stats().path_length_m > 0.3
    })
    .await;
    let killed_ns = chain.clock.now_ns();
    chain.planner.kill().await;
    tokio::time::sleep(Duration::from_millis(1800)).await;
    let st = chain.sim.stats();
    let after: Vec<_> = st.cmd_log.iter().filter(|e| e.at_ns >= killed_ns).collect();
    let first_zero = after
        .iter()
        .find(|e| (e.v_mps, e.omega_radps) == (0.0, 0.0))
        .expect("a zero cmd_vel after the planner died");
    let after_ms = (first_zero.at_ns - killed_ns) as f64 * 1e-6;
    eprintln!("zero cmd_vel at the robot {after_ms:.1} ms after the planner died");
    assert!(
        first_zero.at_ns - killed_ns <= chain.hold_ns + 100 * MS,
        "zero cmd_vel {after_ms:.1} ms after the planner died"
    );
    let zeros: Vec<u64> = after
        .iter()
        .filter(|e| e.at_ns >= first_zero.at_ns)
        .map(|e| {
            assert_eq!(
                (e.v_mps, e.omega_radps),
                (0.0, 0.0),
                "nothing but zeros after"
            );
            e.at_ns - first_zero.at_ns
        })
        .collect();
    // The stop, then its repetitions every 100 ms for one second.
    assert!((9..=12).contains(&zeros.len()), "{zeros:?}");
    assert!(*zeros.last().expect("zeros") <= 1100 * MS, "{zeros:?}");
    let pose = chain.sim.stats().pose;
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert_eq!(chain.sim.stats().pose, pose, "the robot stands still");
    chain.end().await;
}

/// What a robot's graph must survive, as `(what, payload)`: each fails to decode.
fn malformed_payloads(valid: &[u8]) -> Vec<(&'static str, Vec<u8>)> {
    let mut absurd = valid.to_vec();
    // The first sequence length of a LaserScan or the first string length of any of the
    // types lies somewhere in the message: blow up every u32 at a 4-aligned offset in turn is
    // too many cases; a huge length right after the header's stamp hits `frame_id`.
    absurd[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
    vec![
        ("empty", Vec::new()),
        ("header only", vec![0, 1, 0, 0]),
        (
            "big-endian encapsulation",
            [&[0u8, 0, 0, 0][..], &valid[4..]].concat(),
        ),
        ("truncated", valid[..valid.len() / 2].to_vec()),
        ("absurd length", absurd),
        ("trailing garbage", [valid, &[1u8; 16][..]].concat()),
    ]
}

/// Malformed CDR, broken attachments and wrong keys on every topic, both transports: each
/// bad sample is counted where it lands, nothing else is, and the robot still reaches its goal
/// without contact.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn malformed_samples_and_wrong_keys_are_counted_and_survived() {
    for (k, transport) in [Transport::RmwZenoh, Transport::Bridge]
        .into_iter()
        .enumerate()
    {
        let g = graph(transport, Distro::Jazzy, "/tb3_0");
        let chain = Chain::start(&format!("ros_garbage{k}"), &g, "tb3_0", LidarModel::Lds01).await;
        wait_for(Duration::from_secs(30), "robot under way", || {
            chain.sim.stats().cmd_vel_received > 3
        })
        .await;
        let rogue = within(
            Duration::from_secs(10),
            "rogue",
            chain.robot_router.client().open(),
        )
        .await
        .expect("rogue session");
        let key = |ns: &str, topic: &str, type_name: &str| {
            match transport {
                Transport::RmwZenoh => {
                    graph::rmw_zenoh_publisher_key(0, Some(ns), topic, type_name, Distro::Jazzy)
                }
                Transport::Bridge => graph::resolve_topic(Some(ns), topic)
                    .and_then(|fq| graph::bridge_key(None, &fq)),
            }
            .expect("key")
        };
        let attachment = Attachment {
            sequence_number: 1,
            source_timestamp_ns: 0,
            gid: [7; 16],
        }
        .encode()
        .to_vec();
        let put = |key: &str, payload: Vec<u8>, att: Option<Vec<u8>>| {
            let p = rogue.put(key.to_owned(), payload);
            match att {
                Some(a) => p.attachment(a).wait(),
                None => p.wait(),
            }
            .expect("put");
        };
        let with_att = (transport == Transport::RmwZenoh).then(|| attachment.clone());
        let valid_scan = msgs::LaserScan {
            angle_increment: 0.1,
            angle_max: 0.1,
            ranges: vec![1.0; 2],
            ..Default::default()
        };
        let misfit = msgs::LaserScan {
            angle_max: 3.0,
            ..valid_scan.clone()
        };
        let valid_odom = msgs::Odometry::default().encode();
        let valid_cmd = msgs::TwistStamped::default().encode();
        let mut expect = (0u64, 0u64, 0u64, 0u64); // scan bad, scan refused, odom bad, cmd bad
        for (topic, type_name, valid) in [
            ("scan", msgs::LaserScan::TYPE_NAME, valid_scan.encode()),
            ("odom", msgs::Odometry::TYPE_NAME, valid_odom.clone()),
            ("cmd_vel", msgs::TwistStamped::TYPE_NAME, valid_cmd.clone()),
        ] {
            let here = key("/tb3_0", topic, type_name);
            let mut bad = 0;
            for (_, payload) in malformed_payloads(&valid) {
                put(&here, payload, with_att.clone());
                bad += 1;
            }
            if transport == Transport::RmwZenoh {
                put(&here, valid.clone(), None);
                put(&here, valid.clone(), Some(vec![1, 2, 3]));
                bad += 2;
            }
            // Wrong keys: another robot's namespace, and on rmw_zenoh another domain. Nobody
            // here listens there, so nothing may count them.
            put(
                &key("/tb3_9", topic, type_name),
                Vec::new(),
                with_att.clone(),
            );
            if transport == Transport::RmwZenoh {
                let other_domain = graph::rmw_zenoh_publisher_key(
                    7,
                    Some("/tb3_0"),
                    topic,
                    type_name,
                    Distro::Jazzy,
                )
                .expect("key");
                put(&other_domain, Vec::new(), with_att.clone());
            }
            match topic {
                "scan" => {
                    expect.0 = bad;
                    put(&here, misfit.encode(), with_att.clone());
                    expect.1 = 1;
                }
                "odom" => expect.2 = bad,
                _ => expect.3 = bad,
            }
        }
        let counted = || {
            let (_, ros) = chain.agent.stats();
            (
                ros.scans_undecodable,
                ros.scans_refused,
                ros.odom_undecodable,
                chain.sim.stats().cmd_vel_undecodable,
            )
        };
        wait_for(Duration::from_secs(10), "every bad sample counted", || {
            counted() == expect
        })
        .await;
        let _ = rogue.close().await;
        wait_for(Duration::from_secs(90), "robot at its goal", || {
            distance_m(&chain.sim.stats().pose, chain.goal) < 0.06
        })
        .await;
        assert_eq!(counted(), expect, "{transport}: counted once, nothing else");
        let (_, ros) = chain.agent.stats();
        eprintln!("{transport}: {ros:?}");
        let sim = chain.end().await;
        assert!(
            !sim.collided && sim.min_clearance_m > 0.0,
            "{transport}: {sim:?}"
        );
    }
}
