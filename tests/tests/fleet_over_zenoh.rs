//! The fleet over real Zenoh on loopback: a router of its own per test (multicast scouting
//! off, a free port each), the planner and every robot in client mode with sessions of
//! their own, every await under a timeout.

use fleet_glue::flags::{Mode, ZenohArgs};
use fleet_sim::sim::Simulator;
use fleet_sim::world::World;
use planner_server::netsim::{run_over_zenoh, AgentFleet, NetSimOptions};
use planner_server::server::{query_status, ServerSettings};
use planner_server::sim::SimConfig;
use proto::clock::{Clock, MonotonicClock};
use proto::keys::Keys;
use proto::msg::{self, Message, Scan};
use proto::{LaserScan, RobotId};
use robot_agent::agent::AgentSettings;
use std::collections::BTreeSet;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use system_tests::{wait_for, within, world, Planner, Router};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

const MS: u64 = 1_000_000;

/// A router, a planner and the agents of `three.toml`, under a prefix of the test's own.
struct Scene {
    router: Router,
    keys: Keys,
    agents: AgentSettings,
    planner: Planner,
    fleet: AgentFleet,
}

impl Scene {
    /// Starts the planner and the agents of every robot not in `hold_back`, robot `i`
    /// connecting with `args(i)`.
    async fn start(
        router: Router,
        prefix: &str,
        hold_back: &[usize],
        args: impl Fn(usize) -> ZenohArgs,
    ) -> Self {
        let w = world("three.toml");
        let keys = Keys::new(prefix).expect("prefix");
        let planner = Planner::start(&router, &settings_with_prefix(prefix)).await;
        let agents = agent_settings(prefix);
        let fleet = AgentFleet::start(
            shared_world(&w),
            MonotonicClock::starting_now(),
            &agents,
            args,
            hold_back,
        )
        .await
        .expect("agents start");
        Self {
            router,
            keys,
            agents,
            planner,
            fleet,
        }
    }

    async fn end(mut self) {
        within(Duration::from_secs(30), "agents stop", self.fleet.stop())
            .await
            .expect("agents stop");
        self.planner.kill().await;
        self.router.session.close().await.expect("router closes");
    }
}

fn settings_with_prefix(prefix: &str) -> ServerSettings {
    ServerSettings {
        prefix: prefix.into(),
        ..ServerSettings::default()
    }
}

fn agent_settings(prefix: &str) -> AgentSettings {
    AgentSettings {
        prefix: prefix.into(),
        ..AgentSettings::default()
    }
}

fn shared_world(w: &World) -> Arc<Mutex<Simulator>> {
    Arc::new(Mutex::new(Simulator::new(w.clone(), 0, 0.01)))
}

/// The robots a planner reports, by id.
async fn robots_in_status(session: &zenoh::Session, keys: &Keys) -> BTreeSet<String> {
    let statuses = query_status(session, keys, Duration::from_millis(500))
        .await
        .expect("status query");
    statuses
        .iter()
        .flat_map(|s| &s.robots)
        .map(|r| r.robot.to_string())
        .collect()
}

/// (a) Three robots in one world through a router, each in client mode, in real time: all
/// reach their goals without contact.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn three_robots_through_a_router_reach_their_goals() {
    let router = Router::start().await;
    let w = world("three.toml");
    let opts = NetSimOptions {
        realtime: true,
        router: Some(router.endpoint.clone()),
        server: settings_with_prefix("fleet_a"),
        ..NetSimOptions::default()
    };
    let config = SimConfig {
        max_time_s: 60.0,
        ..SimConfig::default()
    };
    let runs = within(
        Duration::from_secs(120),
        "three-robot run",
        run_over_zenoh(&w, &config, &opts),
    )
    .await
    .expect("run over zenoh");
    assert_eq!(runs.len(), 3);
    for run in &runs {
        let s = &run.summary;
        assert!(s.reached, "{} did not reach its goal: {s:?}", s.id);
        assert!(!s.collided, "{} touched something: {s:?}", s.id);
        assert!(s.steps > 10, "{}: only {} plans", s.id, s.steps);
    }
    router.session.close().await.expect("router closes");
}

/// Lockstep over Zenoh through a router is the in-process run, file for file.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn lockstep_over_a_router_matches_the_in_process_run() {
    let router = Router::start().await;
    let w = world("three.toml");
    let opts = NetSimOptions {
        router: Some(router.endpoint.clone()),
        server: settings_with_prefix("fleet_lockstep"),
        ..NetSimOptions::default()
    };
    // Rows for the other robots included: over Zenoh every robot's odometry of a tick is
    // published before any of its scans, and the planner takes each neighbour's pose of the
    // scan's instant by its stamp, as the in-process run does.
    let config = SimConfig {
        max_time_s: 30.0,
        ..SimConfig::default()
    };
    let over_zenoh = within(
        Duration::from_secs(120),
        "lockstep run",
        run_over_zenoh(&w, &config, &opts),
    )
    .await
    .expect("run over zenoh");
    use proto::clock::NoClock;
    let in_process = planner_server::sim::run(&w, &config, &NoClock).expect("valid settings");
    for (z, p) in over_zenoh.iter().zip(&in_process) {
        assert_eq!(z.summary, p.summary);
        assert_eq!(
            planner_server::report::trace_csv(&z.trace),
            planner_server::report::trace_csv(&p.trace)
        );
    }
    router.session.close().await.expect("router closes");
}

/// (b) The planner dies mid-run: every robot is commanded to zero within hold time + 100 ms
/// of the death; a new planner brings them to their goals.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn planner_death_stops_every_robot_and_a_restart_resumes_them() {
    let router = Router::start().await;
    let client = router.client();
    let mut scene = Scene::start(router, "fleet_b", &[], |_| client.clone()).await;
    let (fleet, agents) = (&scene.fleet, scene.agents.clone());
    let moved = |f: &AgentFleet| {
        (0..3).all(|i| f.world.lock().expect("world").robots[i].path_length_m > 0.3)
    };
    wait_for(Duration::from_secs(60), "robots under way", || moved(fleet)).await;

    let killed_ns = fleet.clock.now_ns();
    scene.planner.kill().await;
    let hold_ns = agents.hold_ns();
    wait_for(Duration::from_secs(10), "watchdog stops", || {
        (0..3).all(|i| {
            let s = fleet.stats(i);
            s.velocity == (0.0, 0.0) && s.last_stop_ns.is_some_and(|t| t >= killed_ns)
        })
    })
    .await;
    for i in 0..3 {
        let stop_ns = fleet.stats(i).last_stop_ns.expect("stopped");
        let after_ms = (stop_ns - killed_ns) as f64 * 1e-6;
        eprintln!(
            "{}: commanded to zero {after_ms:.1} ms after the planner died",
            fleet.ids[i]
        );
        assert!(
            stop_ns - killed_ns <= hold_ns + 100 * MS,
            "{}: stopped {after_ms:.1} ms after the planner died (hold {} ms)",
            fleet.ids[i],
            agents.hold_ms
        );
    }
    // Stopped means stopped: nobody moves while there is no planner.
    let poses: Vec<_> = (0..3)
        .map(|i| fleet.world.lock().expect("world").robots[i].pose)
        .collect();
    tokio::time::sleep(Duration::from_millis(500)).await;
    for (i, before) in poses.iter().enumerate() {
        assert_eq!(fleet.world.lock().expect("world").robots[i].pose, *before);
    }

    // A fresh planner learns the goals from the robots' announcements.
    scene.planner = Planner::start(&scene.router, &settings_with_prefix("fleet_b")).await;
    let fleet = &scene.fleet;
    wait_for(
        Duration::from_secs(90),
        "goals reached after restart",
        || (0..3).all(|i| fleet.distance_to_goal_m(i) < 0.06),
    )
    .await;
    let sim_collided = (0..3).any(|i| fleet.world.lock().expect("world").robots[i].collided);
    assert!(!sim_collided, "no contact");
    let seen = robots_in_status(&scene.planner.session, &scene.keys).await;
    assert_eq!(seen.len(), 3, "{seen:?}");
    scene.end().await;
}

/// Two planners share one fleet: each robot is planned by one of them (rendezvous of the
/// robot's id over the live planners' ids: here tb3_0 and tb3_2 by "main", tb3_1 by
/// "second") and follows it; when "main" goes, its token goes, "second" takes its robots and
/// they follow it at once: no watchdog stop, no pause, no contact.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn two_planners_share_the_fleet_and_one_takes_over_when_the_other_goes() {
    let router = Router::start().await;
    let client = router.client();
    let scene = Scene::start(router, "fleet_g", &[], |_| client.clone()).await;
    let second = Planner::start(
        &scene.router,
        &ServerSettings {
            planner_id: "second".into(),
            ..settings_with_prefix("fleet_g")
        },
    )
    .await;
    let (main, other) = (
        proto::PlannerId::new("main").expect("id"),
        proto::PlannerId::new("second").expect("id"),
    );
    let fleet = &scene.fleet;
    let shares = [&main, &other, &main];
    wait_for(
        Duration::from_secs(60),
        "robots under way, each with its planner",
        || {
            (0..3).all(|i| {
                fleet.stats(i).following.as_ref() == Some(shares[i])
                    && fleet.world.lock().expect("world").robots[i].path_length_m > 0.2
            })
        },
    )
    .await;
    let before: Vec<_> = (0..3).map(|i| fleet.stats(i)).collect();
    let killed_ns = fleet.clock.now_ns();
    let paths: Vec<f64> = (0..3)
        .map(|i| fleet.world.lock().expect("world").robots[i].path_length_m)
        .collect();
    scene.planner.kill().await;
    wait_for(
        Duration::from_secs(5),
        "every robot follows the second planner",
        || (0..3).all(|i| fleet.stats(i).following.as_ref() == Some(&other)),
    )
    .await;
    tokio::time::sleep(Duration::from_millis(1000)).await;
    for (i, b) in before.iter().enumerate() {
        let s = fleet.stats(i);
        let id = &fleet.ids[i];
        eprintln!(
            "{id}: followed {:?}, now {:?}; {} switches, {} refused from another planner",
            b.following, s.following, s.gate.planner_switches, s.gate.other_planner
        );
        assert!(
            s.last_stop_ns.is_none_or(|t| t < killed_ns),
            "{id}: stopped by its watchdog {:.0} ms after the planner went",
            s.last_stop_ns.map_or(0, |t| t - killed_ns) as f64 * 1e-6
        );
        if b.following.as_ref() == Some(&main) {
            assert!(
                s.gate.planner_switches > b.gate.planner_switches,
                "{id}: {:?}",
                s.gate
            );
        }
        let moved = fleet.world.lock().expect("world").robots[i].path_length_m - paths[i];
        let at_goal = fleet.distance_to_goal_m(i) < 0.06;
        assert!(
            moved > 0.05 || at_goal,
            "{id}: moved only {moved:.3} m in the second after"
        );
    }
    wait_for(
        Duration::from_secs(90),
        "goals reached on the second planner",
        || (0..3).all(|i| fleet.distance_to_goal_m(i) < 0.06),
    )
    .await;
    let collided = (0..3).any(|i| fleet.world.lock().expect("world").robots[i].collided);
    assert!(!collided, "no contact");
    second.kill().await;
    scene.end().await;
}

/// Forwards TCP between `listener`'s clients and `upstream`, delaying everything that flows
/// towards the client (router to robot) by `delay`.
async fn delay_proxy(listener: tokio::net::TcpListener, upstream: SocketAddr, delay: Duration) {
    loop {
        let Ok((down, _)) = listener.accept().await else {
            return;
        };
        let Ok(up) = tokio::net::TcpStream::connect(upstream).await else {
            return;
        };
        let _ = down.set_nodelay(true);
        let _ = up.set_nodelay(true);
        let (mut down_r, mut down_w) = down.into_split();
        let (mut up_r, mut up_w) = up.into_split();
        tokio::spawn(async move {
            let _ = tokio::io::copy(&mut down_r, &mut up_w).await;
        });
        let (tx, mut rx) =
            tokio::sync::mpsc::unbounded_channel::<(tokio::time::Instant, Vec<u8>)>();
        tokio::spawn(async move {
            while let Some((due, bytes)) = rx.recv().await {
                tokio::time::sleep_until(due).await;
                if down_w.write_all(&bytes).await.is_err() {
                    return;
                }
            }
        });
        tokio::spawn(async move {
            let mut buf = vec![0u8; 64 * 1024];
            loop {
                match up_r.read(&mut buf).await {
                    Ok(0) | Err(_) => return,
                    Ok(n) => {
                        let due = tokio::time::Instant::now() + delay;
                        if tx.send((due, buf[..n].to_vec())).is_err() {
                            return;
                        }
                    }
                }
            }
        });
    }
}

/// Starts a delaying proxy in front of `router`; returns the endpoint to connect to.
async fn proxy_to(router: &Router, delay: Duration) -> String {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .expect("proxy port");
    let port = listener.local_addr().expect("addr").port();
    let upstream: SocketAddr = format!("127.0.0.1:{}", router.port)
        .parse()
        .expect("router address");
    tokio::spawn(delay_proxy(listener, upstream, delay));
    format!("tcp/127.0.0.1:{port}")
}

/// (c) A delay between planner and robot: commands that arrive past their deadline are
/// discarded and counted, and the robot stays stopped rather than act on them; a robot
/// behind a small delay drives on.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn commands_past_their_deadline_are_discarded_and_the_robot_stays_stopped() {
    let router = Router::start().await;
    let slow = proxy_to(&router, Duration::from_millis(400)).await;
    let quick = proxy_to(&router, Duration::from_millis(30)).await;
    let args = move |i: usize| match i {
        0 => ZenohArgs::loopback(Mode::Client, std::slice::from_ref(&slow), &[]),
        _ => ZenohArgs::loopback(Mode::Client, std::slice::from_ref(&quick), &[]),
    };
    let scene = Scene::start(router, "fleet_c", &[2], args).await;
    let fleet = &scene.fleet;
    // 400 ms behind, every command is past the agent's own age limit (200 ms) before its
    // deadline (150 ms) is even looked at: refused as too old.
    wait_for(Duration::from_secs(30), "late commands", || {
        let g = fleet.stats(0).gate;
        g.late + g.too_old >= 10
    })
    .await;
    wait_for(Duration::from_secs(30), "the quick robot drives", || {
        fleet.world.lock().expect("world").robots[1].path_length_m > 0.2
    })
    .await;
    let slow_robot = fleet.stats(0);
    assert_eq!(slow_robot.gate.applied, 0, "{slow_robot:?}");
    assert_eq!(slow_robot.velocity, (0.0, 0.0));
    let path_m = fleet.world.lock().expect("world").robots[0].path_length_m;
    assert_eq!(path_m, 0.0, "the robot behind the slow link never moved");
    let quick_robot = fleet.stats(1);
    assert!(quick_robot.gate.applied > 5, "{quick_robot:?}");
    assert_eq!(
        quick_robot.gate.late + quick_robot.gate.too_old,
        0,
        "{quick_robot:?}"
    );
    // The planner sent them: it cannot tell a slow link from a fast one.
    let statuses = query_status(
        &scene.planner.session,
        &scene.keys,
        Duration::from_millis(500),
    )
    .await
    .expect("status");
    let r0 = statuses
        .iter()
        .flat_map(|s| &s.robots)
        .find(|r| r.robot.as_str() == "tb3_0")
        .expect("tb3_0 in status");
    assert!(r0.commands_sent >= 10, "{r0:?}");
    scene.end().await;
}

/// (d) A robot that joins and one that leaves show in `status`.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn robots_joining_and_leaving_show_in_status() {
    let router = Router::start().await;
    let client = router.client();
    let mut scene = Scene::start(router, "fleet_d", &[1, 2], |_| client.clone()).await;
    let keys = scene.keys.clone();
    let expect = |ids: &[&str]| ids.iter().map(|s| s.to_string()).collect::<BTreeSet<_>>();
    let session = &scene.planner.session.clone();
    within(Duration::from_secs(30), "tb3_0 shows", async {
        while robots_in_status(session, &keys).await != expect(&["tb3_0"]) {
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    })
    .await;
    scene
        .fleet
        .start_one(1, &scene.agents, &scene.router.client())
        .await
        .expect("tb3_1 starts");
    within(Duration::from_secs(30), "tb3_1 joins", async {
        while robots_in_status(session, &keys).await != expect(&["tb3_0", "tb3_1"]) {
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    })
    .await;
    scene.fleet.stop_one(0).await.expect("tb3_0 stops");
    within(Duration::from_secs(30), "tb3_0 leaves", async {
        while robots_in_status(session, &keys).await != expect(&["tb3_1"]) {
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    })
    .await;
    scene.end().await;
}

/// Frames that must all be refused: random bytes, a wrong version, oversize, trailing bytes,
/// an empty payload, and a scan that names another robot.
fn garbage(round: u64) -> Vec<Vec<u8>> {
    let mut state = 0x9e37_79b9_7f4a_7c15u64 ^ round;
    let random: Vec<u8> = (0..97)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state as u8
        })
        .collect();
    let other = RobotId::new("ghost").expect("id");
    let valid = msg::encode(&Message::Scan(Scan {
        robot: other,
        epoch: 0,
        seq: round,
        stamp_ns: 0,
        scan: LaserScan {
            angle_min_rad: 0.0,
            angle_increment_rad: 0.1,
            range_min_m: 0.1,
            range_max_m: 3.5,
            ranges_m: vec![1.0; 8],
        },
        lidar_fault: None,
        nominal: None,
    }))
    .expect("encodes");
    let mut wrong_version = valid.clone();
    wrong_version[0] = 0x07;
    let mut trailing = valid.clone();
    trailing.push(0);
    vec![
        random,
        wrong_version,
        vec![0u8; msg::MAX_FRAME_BYTES + 1],
        trailing,
        Vec::new(),
        valid,
    ]
}

/// (e) Garbage, wrong-version and oversize frames on every fleet key: the planner and the
/// agents keep running, count the rejects, and the robots still reach their goals.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn garbage_on_every_fleet_key_is_counted_and_survived() {
    let router = Router::start().await;
    let client = router.client();
    let scene = Scene::start(router, "fleet_e", &[], |_| client.clone()).await;
    let (fleet, keys) = (&scene.fleet, &scene.keys);
    let vandal = within(Duration::from_secs(10), "vandal session", client.open())
        .await
        .expect("vandal session");
    wait_for(Duration::from_secs(30), "robots under way", || {
        (0..3).all(|i| fleet.stats(i).gate.applied > 0)
    })
    .await;
    let ghost = RobotId::new("ghost").expect("id");
    let status_key = keys.status(&proto::PlannerId::new("main").expect("id"));
    for round in 0..10u64 {
        for id in fleet.ids.iter().chain([&ghost]) {
            let frames = garbage(round);
            let targets = [
                keys.scan(id),
                keys.odom(id),
                keys.goal(id),
                keys.cmd(id),
                keys.telemetry(id),
                status_key.clone(),
            ];
            for key in &targets {
                for f in &frames {
                    within(
                        Duration::from_secs(5),
                        "vandal put",
                        vandal
                            .put(key.as_str(), f.clone())
                            // Every frame must arrive for the counts below to be exact.
                            .congestion_control(zenoh::qos::CongestionControl::Block),
                    )
                    .await
                    .expect("put");
                }
            }
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    wait_for(
        Duration::from_secs(90),
        "goals reached despite the garbage",
        || (0..3).all(|i| fleet.distance_to_goal_m(i) < 0.06),
    )
    .await;
    let statuses = query_status(&scene.planner.session, keys, Duration::from_millis(500))
        .await
        .expect("the planner still answers");
    let status = statuses.first().expect("one planner");
    assert!(status.rejected_unattributed > 0, "{status:?}");
    for r in &status.robots {
        // Six frames per key and round, all refused (by decode, or as another robot's), on
        // scan, odom and goal.
        assert!(r.rejected >= 3 * 6 * 10, "{r:?}");
    }
    for i in 0..3 {
        let s = fleet.stats(i);
        // On the command and goal keys every one of the six frames is not what belongs there.
        assert!(s.gate.undecodable >= 6 * 10, "{}: {s:?}", fleet.ids[i]);
        assert!(s.goals_undecodable >= 6 * 10, "{}: {s:?}", fleet.ids[i]);
        assert!(!fleet.world.lock().expect("world").robots[i].collided);
    }
    let _ = vandal.close().await;
    scene.end().await;
}

/// (f) Telemetry goes out once someone subscribes, even to one robot's key after the robots
/// are under way: the planner's one fleet-wide matching listener sees the subscriber, and
/// the robot's telemetry publisher is declared then.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn telemetry_reaches_a_viewer_that_subscribes_late() {
    let router = Router::start().await;
    let client = router.client();
    let scene = Scene::start(router, "fleet_t", &[], |_| client.clone()).await;
    let (fleet, keys) = (&scene.fleet, &scene.keys);
    wait_for(Duration::from_secs(30), "robots under way", || {
        (0..3).all(|i| fleet.stats(i).gate.applied > 0)
    })
    .await;
    let viewer = within(Duration::from_secs(10), "viewer session", client.open())
        .await
        .expect("viewer session");
    let watched = &fleet.ids[1];
    let frames = viewer
        .declare_subscriber(keys.telemetry(watched))
        .await
        .expect("telemetry subscriber");
    let mut seqs = Vec::new();
    while seqs.len() < 3 {
        let sample = within(Duration::from_secs(10), "telemetry", frames.recv_async())
            .await
            .expect("a telemetry frame");
        match msg::decode(&sample.payload().to_bytes()) {
            Ok(Message::Telemetry(t)) => {
                assert_eq!(&t.robot, watched);
                seqs.push(t.scan_seq);
            }
            other => panic!("not telemetry on {}: {other:?}", sample.key_expr()),
        }
    }
    assert!(seqs.windows(2).all(|w| w[0] < w[1]), "{seqs:?}");
    drop(frames);
    let _ = viewer.close().await;
    scene.end().await;
}
