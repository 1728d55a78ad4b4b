//! Filter mode (`robot-agent run --mode filter`) over the simulated ROS 2 robot: a teleop node
//! on the robot's graph publishes nominal commands on `cmd_vel_in` (or a client of the fleet's
//! router on the robot's `nominal` key), the agent passes the newest on with each scan, the
//! planner answers with the safe command closest to it, and `tb3-sim` drives what reaches its
//! `cmd_vel`. Judged by the simulator's exact geometry and the `cmd_vel` the base received.
//! The world is `filter_cases.toml`: each robot alone with the obstacle of its case.

use planner_server::server::query_status_until_answered;
use proto::clock::MonotonicClock;
use proto::keys::Keys;
use proto::msg::{self, Message, NominalCommand};
use proto::RobotId;
use robot_agent::agent::{AgentMode, SimDriver};
use robot_agent::ros2::convert;
use robot_agent::ros2::graph::Distro;
use robot_agent::ros2::link::{unix_now_ns, GraphSettings, RosNode, Transport};
use robot_agent::ros2::liveliness::Qos;
use robot_agent::ros2::msgs::{Twist, TwistStamped};
use robot_agent::ros2::tb3_sim::{LidarModel, Tb3SimStats};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use system_tests::ros_chain::{agent_settings, RosAgent, SimRobot};
use system_tests::{wait_for, within, world, Planner, Router};

/// How often the teleop node sends its nominal, as a joystick node does.
const TELEOP_PERIOD: Duration = Duration::from_millis(50);

/// Where the nominals come from.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Source {
    /// A node on the robot's ROS 2 graph, on `cmd_vel_in`.
    Graph,
    /// A client of the fleet's router, on `<prefix>/<robot>/nominal`.
    FleetKey,
}

/// One robot of `filter_cases.toml` in filter mode, and a teleop that sends a nominal.
struct FilterChain {
    fleet_router: Router,
    robot_router: Router,
    planner: Planner,
    sim: SimRobot,
    agent: RosAgent,
    nominal: Arc<Mutex<(f64, f64)>>,
    sending: Arc<AtomicBool>,
    teleop: tokio::task::JoinHandle<()>,
}

impl FilterChain {
    async fn start(
        prefix: &str,
        graph: &GraphSettings,
        robot: &str,
        source: Source,
        nominal: (f64, f64),
    ) -> Self {
        let w = world("filter_cases.toml");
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
        let id = RobotId::new(robot).expect("id");
        let i = w.robot_index(robot).expect("robot in world");
        let sim = SimDriver::alone(&w, &id, 0, 0.01).expect("robot in world");
        let sim = SimRobot::start(&robot_router, graph, sim, LidarModel::Lds01, clock).await;
        let mut settings = agent_settings(prefix, graph, w.robots[i].start);
        settings.agent.mode = AgentMode::Filter;
        let agent = RosAgent::start(
            &robot_router,
            &fleet_router,
            &settings,
            robot,
            w.robots[i].goal,
            clock,
        )
        .await;
        let nominal = Arc::new(Mutex::new(nominal));
        let sending = Arc::new(AtomicBool::new(true));
        let teleop = match source {
            Source::Graph => graph_teleop(&robot_router, graph, &nominal, &sending).await,
            Source::FleetKey => key_teleop(&fleet_router, prefix, &id, &nominal, &sending).await,
        };
        Self {
            fleet_router,
            robot_router,
            planner,
            sim,
            agent,
            nominal,
            sending,
            teleop,
        }
    }

    /// Stops the teleop sending: its last nominal goes stale.
    fn go_quiet(&self) {
        self.sending.store(false, Ordering::SeqCst);
    }

    async fn end(self) -> Tb3SimStats {
        self.teleop.abort();
        self.agent.stop().await;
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

/// A teleop node on the robot's graph: `cmd_vel_in` of the graph's type, every
/// [`TELEOP_PERIOD`] while `sending`.
async fn graph_teleop(
    robot_router: &Router,
    graph: &GraphSettings,
    nominal: &Arc<Mutex<(f64, f64)>>,
    sending: &Arc<AtomicBool>,
) -> tokio::task::JoinHandle<()> {
    let session = within(
        Duration::from_secs(10),
        "teleop session",
        robot_router.client().open(),
    )
    .await
    .expect("teleop session");
    let mut node = within(
        Duration::from_secs(10),
        "teleop node",
        RosNode::join(&session, graph, "teleop"),
    )
    .await
    .expect("teleop joins");
    let topic = &graph.cmd_in_topic;
    // One put of the graph's type.
    let mut put: Box<dyn FnMut(f64, f64) + Send> = if graph.stamped_cmd_in() {
        let mut p = node
            .publisher::<TwistStamped>(topic, Qos::DEFAULT)
            .await
            .expect("publisher");
        Box::new(move |v, w| {
            let now = unix_now_ns();
            let _ = p.put(&convert::twist_stamped(v, w, convert::ros_time(now)), now);
        })
    } else {
        let mut p = node
            .publisher::<Twist>(topic, Qos::DEFAULT)
            .await
            .expect("publisher");
        Box::new(move |v, w| {
            let _ = p.put(&convert::twist(v, w), unix_now_ns());
        })
    };
    let (nominal, sending) = (nominal.clone(), sending.clone());
    tokio::spawn(async move {
        let _node = node;
        loop {
            if sending.load(Ordering::SeqCst) {
                let (v, w) = *nominal.lock().expect("nominal");
                put(v, w);
            }
            tokio::time::sleep(TELEOP_PERIOD).await;
        }
    })
}

/// A client of the fleet's router sending `NominalCommand`s on the robot's `nominal` key.
async fn key_teleop(
    fleet_router: &Router,
    prefix: &str,
    robot: &RobotId,
    nominal: &Arc<Mutex<(f64, f64)>>,
    sending: &Arc<AtomicBool>,
) -> tokio::task::JoinHandle<()> {
    let session = within(
        Duration::from_secs(10),
        "teleop session",
        fleet_router.client().open(),
    )
    .await
    .expect("teleop session");
    let key = Keys::new(prefix).expect("prefix").nominal(robot);
    let (nominal, sending, robot) = (nominal.clone(), sending.clone(), robot.clone());
    tokio::spawn(async move {
        let mut seq = 0u64;
        loop {
            if sending.load(Ordering::SeqCst) {
                let (v_mps, omega_radps) = *nominal.lock().expect("nominal");
                seq += 1;
                let frame = Message::Nominal(NominalCommand {
                    robot: robot.clone(),
                    seq,
                    v_mps,
                    omega_radps,
                });
                let _ = session
                    .put(key.clone(), msg::encode(&frame).expect("encodes"))
                    .await;
            }
            tokio::time::sleep(TELEOP_PERIOD).await;
        }
    })
}

fn graph(transport: Transport, distro: Distro) -> GraphSettings {
    GraphSettings {
        transport,
        distro,
        ..GraphSettings::default()
    }
}

/// A nominal that drives straight at a wall at full speed, on both transports: the robot
/// closes in and stops short of it, never touching it.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_nominal_straight_at_a_wall_never_touches_it() {
    let cases = [
        (Transport::RmwZenoh, Distro::Jazzy),
        (Transport::Bridge, Distro::Humble),
    ];
    let mut chains = Vec::new();
    for (k, (transport, distro)) in cases.iter().enumerate() {
        let g = graph(*transport, *distro);
        let chain =
            FilterChain::start(&format!("wall{k}"), &g, "tb3_0", Source::Graph, (0.22, 0.0)).await;
        chains.push((format!("{transport}/{distro}"), chain));
    }
    // The wall's face is 1.0 m ahead of the axis: at about 0.2 m/s the robot gets there in
    // under 5 s. Give it 12.
    tokio::time::sleep(Duration::from_secs(12)).await;
    for (what, chain) in chains {
        let (agent, ros) = chain.agent.stats();
        let sim = chain.end().await;
        let (p50, p99, _) = proto::stats::p50_p99_max(agent.nominal_latencies_ns.iter().copied());
        eprintln!(
            "{what}: at x = {:.3} m, closest approach {:.3} m, {} nominals in, nominal to base p50 {:.1} ms p99 {:.1} ms ({} samples)",
            sim.pose.x_m,
            sim.min_clearance_m,
            ros.cmd_in_received,
            p50 as f64 * 1e-6,
            p99 as f64 * 1e-6,
            agent.nominal_latencies_ns.len()
        );
        assert!(
            !sim.collided && sim.min_clearance_m > 0.0,
            "{what}: {sim:?}"
        );
        // It drove most of the way rather than refusing to move.
        assert!(
            sim.pose.x_m > 0.5,
            "{what}: stopped at x = {}",
            sim.pose.x_m
        );
        assert!(
            sim.min_clearance_m < 0.15,
            "{what}: stopped {:.3} m short",
            sim.min_clearance_m
        );
        assert!(ros.cmd_in_received > 100, "{what}: {ros:?}");
        assert!(agent.nominal_latencies_ns.len() > 10, "{what}: {agent:?}");
        // Standing at the wall (before the agent's own stop on exit), it was not creeping on.
        let before_exit = sim.cmd_log.iter().rev().nth(3).expect("cmd_vel received");
        assert!(before_exit.v_mps.abs() < 0.02, "{what}: {before_exit:?}");
    }
}

/// A nominal that curves away from a pole, every barrier row slack, reaches the base unchanged
/// (within 1e-6); once the teleop goes quiet its last nominal goes stale and the base stops.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_slack_nominal_passes_unchanged_and_a_stale_one_stops_the_base() {
    let g = graph(Transport::RmwZenoh, Distro::Jazzy);
    let nominal = (0.15, -0.1);
    let chain = FilterChain::start("slack", &g, "tb3_1", Source::Graph, nominal).await;
    // The base is sent a cmd_vel when the command changes: once the nominal arrives, the one
    // it gets is the nominal itself, and no other follows while the filter leaves it be.
    wait_for(Duration::from_secs(20), "the nominal at the base", || {
        chain.sim.stats().cmd_log.iter().any(|c| c.v_mps != 0.0)
    })
    .await;
    tokio::time::sleep(Duration::from_secs(3)).await;
    let during = chain.sim.stats();
    let moving: Vec<(f64, f64)> = during
        .cmd_log
        .iter()
        .map(|c| (c.v_mps, c.omega_radps))
        .skip_while(|&(v, _)| v == 0.0)
        .collect();
    assert!(!moving.is_empty());
    for (v, w) in &moving {
        assert!(
            (v - nominal.0).abs() < 1e-6 && (w - nominal.1).abs() < 1e-6,
            "changed: ({v}, {w}) for {nominal:?}; the base got {moving:?}"
        );
    }
    assert!(during.path_length_m > 0.3, "{during:?}");
    // The planner's own account: every plan step on a nominal left it as it was.
    let keys = Keys::new("slack").expect("prefix");
    let statuses =
        query_status_until_answered(&chain.fleet_router.session, &keys, Duration::from_secs(5))
            .await
            .expect("status");
    let st = statuses
        .iter()
        .flat_map(|s| &s.robots)
        .find(|r| r.robot.as_str() == "tb3_1")
        .expect("the robot's status");
    assert!(st.filtered > 10, "{st:?}");
    assert_eq!(st.filter_changed, 0, "{st:?}");
    let (agent, _) = chain.agent.stats();
    assert!(agent.nominal.received > 20, "{agent:?}");

    chain.go_quiet();
    let quiet_at = chain.sim.stats().last_scan_ns;
    // The timeout (500 ms), a scan's wait (200 ms) and the answer's way.
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let after = chain.sim.stats();
    let (agent, _) = chain.agent.stats();
    let sim = chain.end().await;
    let last = after.cmd_log.back().expect("cmd_vel");
    assert_eq!((last.v_mps, last.omega_radps), (0.0, 0.0), "{last:?}");
    assert!(
        after
            .cmd_log
            .iter()
            .any(|c| c.at_ns > quiet_at && c.v_mps == 0.0),
        "no stop after the nominal went stale"
    );
    assert!(agent.nominal.stale_scans > 0, "{agent:?}");
    assert!(!sim.collided, "{sim:?}");
}

/// A nominal backing up towards a wall behind the robot, sent on the fleet's `nominal` key:
/// the robot backs off and stops short of the wall (the LiDAR sees all round, so the rows hold
/// behind it too).
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_nominal_backing_into_a_wall_is_stopped() {
    let g = graph(Transport::RmwZenoh, Distro::Jazzy);
    let chain = FilterChain::start("reverse", &g, "tb3_2", Source::FleetKey, (-0.15, 0.0)).await;
    tokio::time::sleep(Duration::from_secs(8)).await;
    let (agent, _) = chain.agent.stats();
    *chain.nominal.lock().expect("nominal") = (0.0, 0.0);
    let sim = chain.end().await;
    eprintln!(
        "reverse: at x = {:.3} m, closest approach {:.3} m",
        sim.pose.x_m, sim.min_clearance_m
    );
    assert!(!sim.collided && sim.min_clearance_m > 0.0, "{sim:?}");
    assert!(sim.pose.x_m < -0.05, "never backed up: {:?}", sim.pose);
    assert!(
        agent.nominal.received > 50,
        "the key's nominals: {:?}",
        agent.nominal
    );
    let before_exit = sim.cmd_log.iter().rev().nth(3).expect("cmd_vel received");
    assert!(before_exit.v_mps.abs() < 0.02, "{before_exit:?}");
}
