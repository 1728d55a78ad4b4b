//! A fleet no one else can drive: a real router loaded from the `router.json5` that
//! `planner-server fleet-credentials` generates, every role on its generated client config,
//! each trying the keys it must not use; wrong, missing and borrowed secrets; and the whole
//! fleet driving on the generated files. Each with and without `--tls` (over `quic/`, the link
//! the generator chooses with certificates).

use fleet_glue::flags::{Mode, TransportError, ZenohArgs};
use fleet_glue::Link;
use fleet_sim::sim::Simulator;
use planner_server::netsim::AgentFleet;
use planner_server::server::{query_status_until_answered, send_goal, ServerSettings};
use proto::clock::MonotonicClock;
use proto::keys::Keys;
use proto::msg::Goal;
use proto::RobotId;
use robot_agent::agent::AgentSettings;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use system_tests::{wait_for, within, world, Credentials, Planner};
use zenoh::qos::CongestionControl;

async fn open(args: &ZenohArgs, who: &str) -> zenoh::Session {
    within(Duration::from_secs(15), who, args.open())
        .await
        .unwrap_or_else(|e| panic!("{who}: {e}"))
}

/// What allowed traffic carries, and what attacks carry.
const OK: &[u8] = b"ok";
const ATTACK: &[u8] = b"attack";

type Log = Arc<Mutex<Vec<(String, Vec<u8>)>>>;

/// Every key (and payload) that arrives on a subscription, in order.
struct Ear {
    heard: Log,
    _sub: zenoh::pubsub::Subscriber<()>,
}

impl Ear {
    fn log() -> (Log, impl Fn(zenoh::sample::Sample) + Send + Sync) {
        let heard = Log::default();
        let h = heard.clone();
        let push = move |s: zenoh::sample::Sample| {
            let entry = (s.key_expr().to_string(), s.payload().to_bytes().to_vec());
            h.lock().expect("log").push(entry);
        };
        (heard, push)
    }

    async fn data(session: &zenoh::Session, key: &str) -> Self {
        let (heard, push) = Self::log();
        let sub = session
            .declare_subscriber(key.to_string())
            .callback(push)
            .await
            .expect("subscriber");
        Self { heard, _sub: sub }
    }

    async fn tokens(session: &zenoh::Session, key: &str) -> Self {
        let (heard, push) = Self::log();
        let sub = session
            .liveliness()
            .declare_subscriber(key.to_string())
            .callback(push)
            .await
            .expect("liveliness subscriber");
        Self { heard, _sub: sub }
    }

    /// The keys heard, in order.
    fn heard(&self) -> Vec<String> {
        self.heard
            .lock()
            .expect("log")
            .iter()
            .map(|(k, _)| k.clone())
            .collect()
    }

    fn has(&self, key: &str) -> bool {
        self.heard().iter().any(|k| k == key)
    }

    /// The keys of attack payloads heard.
    fn attacks(&self) -> Vec<String> {
        let log = self.heard.lock().expect("log");
        log.iter()
            .filter(|(_, p)| p == ATTACK)
            .map(|(k, _)| k.clone())
            .collect()
    }
}

/// Puts `key` from `session` every 100 ms until `ear` hears it: routes take a moment to
/// settle after a subscriber is declared.
async fn reaches(session: &zenoh::Session, key: &str, ear: &Ear, what: &str) {
    within(Duration::from_secs(10), what, async {
        while !ear.has(key) {
            session.put(key, OK.to_vec()).await.expect("put");
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    })
    .await;
}

/// Puts `key` from `session` a few times, as an attacker would.
async fn try_put(session: &zenoh::Session, key: &str) {
    for _ in 0..3 {
        // A put the router drops still succeeds on the sender's side.
        session.put(key, ATTACK.to_vec()).await.expect("put");
        tokio::time::sleep(Duration::from_millis(30)).await;
    }
}

/// The status replies a session gets to one query.
async fn status_replies(session: &zenoh::Session) -> usize {
    let replies = session
        .get("fleet/planner/*/status")
        .timeout(Duration::from_millis(700))
        .await
        .expect("query");
    let mut n = 0;
    while let Ok(reply) = replies.recv_async().await {
        if reply.result().is_ok() {
            n += 1;
        }
    }
    n
}

/// Every role tries every key it must not use, after the same role's allowed traffic has
/// been seen to pass (so that silence means refusal, not a route not yet up).
async fn every_role_is_held_to_its_own_keys(link: Link) {
    let creds = Credentials::generate(&["tb3_0", "tb3_1"], "fleet", link);
    let router = creds.router().await;
    let role = |f: &str| creds.role(f, &router);
    let planner = open(&role("planner.json5"), "planner").await;
    let planner_b = open(&role("planner.json5"), "a second planner session").await;
    let operator = open(&role("operator.json5"), "operator").await;
    let operator_spy = open(&role("operator.json5"), "operator spy").await;
    let r0 = open(&role("robot-tb3_0.json5"), "tb3_0").await;
    let r0_again = open(&role("robot-tb3_0.json5"), "tb3_0, second session").await;
    let r0_spy = open(&role("robot-tb3_0.json5"), "tb3_0 spy").await;
    let r1 = open(&role("robot-tb3_1.json5"), "tb3_1").await;

    // The planner hears the fleet; each robot its own keys; spies listen to everything.
    let p_scan = Ear::data(&planner, "fleet/*/scan").await;
    let p_odom = Ear::data(&planner, "fleet/*/odom").await;
    let p_goal = Ear::data(&planner, "fleet/*/goal").await;
    let p_alive = Ear::tokens(&planner, "fleet/*/alive").await;
    let r0_cmd = Ear::data(&r0, "fleet/tb3_0/cmd").await;
    let r1_cmd = Ear::data(&r1, "fleet/tb3_1/cmd").await;
    let r1_goal = Ear::data(&r1, "fleet/tb3_1/goal").await;
    let r1_planners = Ear::tokens(&r1, "fleet/planner/*/alive").await;
    let o_telemetry = Ear::data(&operator, "fleet/*/telemetry").await;
    let r0_spy_data = Ear::data(&r0_spy, "fleet/**").await;
    let r0_spy_tokens = Ear::tokens(&r0_spy, "fleet/**").await;
    let o_spy_data = Ear::data(&operator_spy, "fleet/**").await;
    let _queryable = planner
        .declare_queryable("fleet/planner/main/status")
        .callback(|q| {
            let key = q.key_expr().clone();
            let _ = zenoh::Wait::wait(q.reply(key, b"ok".to_vec()));
        })
        .await
        .expect("queryable");

    // What each role may do passes.
    reaches(
        &r0,
        "fleet/tb3_0/scan",
        &p_scan,
        "tb3_0's scan to the planner",
    )
    .await;
    reaches(
        &r0,
        "fleet/tb3_0/odom",
        &p_odom,
        "tb3_0's odometry to the planner",
    )
    .await;
    reaches(
        &planner,
        "fleet/tb3_0/cmd",
        &r0_cmd,
        "the planner's command to tb3_0",
    )
    .await;
    reaches(
        &operator,
        "fleet/tb3_1/goal",
        &r1_goal,
        "the operator's goal to tb3_1",
    )
    .await;
    assert!(
        p_goal.has("fleet/tb3_1/goal"),
        "the planner hears goals too"
    );
    reaches(
        &planner,
        "fleet/tb3_1/telemetry",
        &o_telemetry,
        "telemetry to the operator",
    )
    .await;
    let _r0_token = r0
        .liveliness()
        .declare_token("fleet/tb3_0/alive")
        .await
        .expect("token");
    let _planner_token = planner
        .liveliness()
        .declare_token("fleet/planner/main/alive")
        .await
        .expect("token");
    wait_for(Duration::from_secs(10), "tokens seen", || {
        p_alive.has("fleet/tb3_0/alive") && r1_planners.has("fleet/planner/main/alive")
    })
    .await;
    within(
        Duration::from_secs(10),
        "the operator's status query answered",
        async { while status_replies(&operator).await == 0 {} },
    )
    .await;

    // What no role may do. (sender, key, what the attack is)
    let attacks: Vec<(&zenoh::Session, &str, &str)> = vec![
        (&r0, "fleet/tb3_1/scan", "tb3_0 sends tb3_1's scan"),
        (&r0, "fleet/tb3_1/odom", "tb3_0 sends tb3_1's odometry"),
        (&r0, "fleet/tb3_1/goal", "tb3_0 sets tb3_1's goal"),
        (&r0, "fleet/tb3_1/cmd", "tb3_0 commands tb3_1"),
        (&r0_again, "fleet/tb3_0/cmd", "tb3_0 commands itself"),
        (&r0, "fleet/tb3_0/telemetry", "tb3_0 forges its telemetry"),
        (&operator, "fleet/tb3_0/cmd", "the operator commands tb3_0"),
        (
            &operator,
            "fleet/tb3_0/scan",
            "the operator sends tb3_0's scan",
        ),
        (
            &planner_b,
            "fleet/tb3_0/scan",
            "a planner sends tb3_0's scan",
        ),
        (
            &planner_b,
            "fleet/tb3_1/goal",
            "a planner sets tb3_1's goal",
        ),
    ];
    for (session, key, _) in &attacks {
        try_put(session, key).await;
    }
    let _forged = [
        r0.liveliness()
            .declare_token("fleet/tb3_1/alive")
            .await
            .expect("token"),
        r0.liveliness()
            .declare_token("fleet/planner/rogue/alive")
            .await
            .expect("token"),
        operator
            .liveliness()
            .declare_token("fleet/tb3_0/alive")
            .await
            .expect("token"),
    ];
    assert_eq!(
        status_replies(&r0).await,
        0,
        "a robot's status query is answered"
    );
    // Canaries: the same ears still hear allowed traffic sent after the attacks.
    reaches(&planner, "fleet/tb3_1/cmd", &r1_cmd, "canary to tb3_1").await;
    reaches(&r1, "fleet/tb3_1/scan", &p_scan, "canary to the planner").await;
    reaches(&planner, "fleet/tb3_0/cmd", &r0_cmd, "canary to tb3_0").await;
    tokio::time::sleep(Duration::from_millis(500)).await;

    let ears = [
        &p_scan,
        &p_odom,
        &p_goal,
        &r0_cmd,
        &r1_cmd,
        &r1_goal,
        &o_telemetry,
        &r0_spy_data,
        &o_spy_data,
    ];
    for ear in ears {
        let passed = ear.attacks();
        let named: Vec<&str> = attacks
            .iter()
            .filter(|(_, key, _)| passed.iter().any(|k| k == key))
            .map(|(_, _, what)| *what)
            .collect();
        assert!(
            passed.is_empty(),
            "{link}: attacks passed: {named:?} ({passed:?})"
        );
    }
    eprintln!(
        "{link}: {} attacks on data keys, none arrived",
        attacks.len()
    );
    for token in ["fleet/tb3_1/alive", "fleet/planner/rogue/alive"] {
        assert!(
            !p_alive.has(token) && !r1_planners.has(token),
            "{link}: {token} passed"
        );
    }
    assert_eq!(
        p_alive.heard(),
        ["fleet/tb3_0/alive"],
        "{link}: the operator's forged token"
    );

    // The spies heard only their own role's keys.
    for k in r0_spy_data.heard() {
        assert!(
            k == "fleet/tb3_0/cmd" || k == "fleet/tb3_0/goal",
            "{link}: tb3_0 overheard {k}"
        );
    }
    assert!(r0_spy_data.has("fleet/tb3_0/cmd"), "the spy is connected");
    for k in r0_spy_tokens.heard() {
        assert_eq!(k, "fleet/planner/main/alive", "{link}: tb3_0 saw token {k}");
    }
    for k in o_spy_data.heard() {
        assert!(
            k.ends_with("/telemetry"),
            "{link}: the operator overheard {k}"
        );
    }
    assert!(
        o_spy_data.has("fleet/tb3_1/telemetry"),
        "the operator spy is connected"
    );

    for s in [
        planner,
        planner_b,
        operator,
        operator_spy,
        r0,
        r0_again,
        r0_spy,
        r1,
    ] {
        let _ = within(Duration::from_secs(10), "close", s.close()).await;
    }
    router.session.close().await.expect("router closes");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn every_role_is_held_to_its_own_keys_over_tcp() {
    every_role_is_held_to_its_own_keys(Link::Tcp).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn every_role_is_held_to_its_own_keys_over_quic() {
    every_role_is_held_to_its_own_keys(Link::Quic).await;
}

/// A generated config with `edit` applied, written beside it as `name`.
fn edited(
    creds: &Credentials,
    from: &str,
    name: &str,
    edit: impl FnOnce(&mut serde_json::Value),
) -> PathBuf {
    let text = std::fs::read_to_string(creds.file(from)).expect("config");
    let mut tree =
        planner_server::credentials::generated_json(&text).expect("generated configs are JSON");
    edit(&mut tree);
    let path = creds.file(name);
    std::fs::write(&path, serde_json::to_string_pretty(&tree).expect("json")).expect("write");
    path
}

/// Opening fails at the router (not on a config the test broke), or never completes.
async fn refused(args: &ZenohArgs, what: &str) {
    match tokio::time::timeout(Duration::from_secs(15), args.open()).await {
        Ok(Err(e @ TransportError::Open(_))) => eprintln!("{what}: refused: {e}"),
        Ok(Err(e)) => panic!("{what}: not a refusal but {e}"),
        Err(_) => eprintln!("{what}: never opened"),
        Ok(Ok(session)) => {
            let _ = session.close().await;
            panic!("{what}: the router let it in");
        }
    }
}

async fn secrets_are_checked(link: Link) {
    let creds = Credentials::generate(&["tb3_0", "tb3_1"], "fleet", link);
    rotation_locks_out_the_old_file(&creds).await;
    let router = creds.router().await;
    let wrong_password = edited(&creds, "robot-tb3_0.json5", "wrong.json5", |t| {
        t["transport"]["auth"]["usrpwd"]["password"] = "not-the-password".into();
    });
    refused(
        &creds.config_args(wrong_password, &router),
        "a wrong password",
    )
    .await;
    let nameless = edited(&creds, "robot-tb3_0.json5", "nameless.json5", |t| {
        t["transport"]
            .as_object_mut()
            .expect("transport")
            .remove("auth");
    });
    refused(&creds.config_args(nameless, &router), "no credentials").await;
    if link == Link::Tcp {
        let plain = ZenohArgs::loopback(Mode::Client, std::slice::from_ref(&router.endpoint), &[]);
        refused(&plain, "a client with no config at all").await;
        router.session.close().await.expect("router closes");
        return;
    }
    // TLS: no certificate, and a certificate of another fleet's CA.
    let no_cert = edited(&creds, "robot-tb3_0.json5", "no-cert.json5", |t| {
        let tls = t["transport"]["link"]["tls"].as_object_mut().expect("tls");
        tls.remove("connect_certificate_base64");
        tls.remove("connect_private_key_base64");
        tls.insert("enable_mtls".into(), false.into());
    });
    refused(
        &creds.config_args(no_cert, &router),
        "no client certificate",
    )
    .await;
    let other = Credentials::generate(&["tb3_0"], "fleet", link);
    refused(
        &other.role("robot-tb3_0.json5", &router),
        "another fleet's tb3_0",
    )
    .await;

    // tb3_0's certificate with tb3_1's user and password (stolen): let in, but as nobody.
    let users = std::fs::read_to_string(creds.file("router-users.txt")).expect("users");
    let tb3_1_password = planner_server::credentials::parse_users(&users)["tb3_1"].clone();
    let borrowed = edited(&creds, "robot-tb3_0.json5", "borrowed.json5", |t| {
        t["transport"]["auth"]["usrpwd"]["user"] = "tb3_1".into();
        t["transport"]["auth"]["usrpwd"]["password"] = tb3_1_password.into();
    });
    let planner = open(&creds.role("planner.json5", &router), "planner").await;
    let p_scan = Ear::data(&planner, "fleet/*/scan").await;
    let r1 = open(&creds.role("robot-tb3_1.json5", &router), "tb3_1").await;
    reaches(&r1, "fleet/tb3_1/scan", &p_scan, "the real tb3_1's scan").await;
    let before = p_scan.heard().len();
    match tokio::time::timeout(
        Duration::from_secs(15),
        creds.config_args(borrowed, &router).open(),
    )
    .await
    {
        Ok(Ok(mixed)) => {
            let cmd = Ear::data(&mixed, "fleet/tb3_1/cmd").await;
            try_put(&mixed, "fleet/tb3_1/scan").await;
            try_put(&planner, "fleet/tb3_1/cmd").await;
            tokio::time::sleep(Duration::from_millis(800)).await;
            assert_eq!(
                p_scan.heard().len(),
                before,
                "a scan passed under tb3_0's certificate"
            );
            assert!(
                cmd.heard().is_empty(),
                "tb3_1's commands reached tb3_0's certificate"
            );
            eprintln!("tb3_0's certificate with tb3_1's password: let in, nothing passes");
            let _ = mixed.close().await;
        }
        Ok(Err(e)) => eprintln!("tb3_0's certificate with tb3_1's password: refused: {e}"),
        Err(_) => eprintln!("tb3_0's certificate with tb3_1's password: never opened"),
    }
    let _ = planner.close().await;
    let _ = r1.close().await;
    router.session.close().await.expect("router closes");
}

/// After `--rotate tb3_1` and a router restart, tb3_1's old file is refused and its new one
/// accepted; tb3_0's file still works.
async fn rotation_locks_out_the_old_file(creds: &Credentials) {
    let old = creds.file("old-robot-tb3_1.json5");
    std::fs::copy(creds.file("robot-tb3_1.json5"), &old).expect("copy");
    let robot = RobotId::new("tb3_1").expect("id");
    planner_server::credentials::rotate_into(creds.dir(), &robot, 1).expect("rotates");
    let router = creds.router().await;
    refused(
        &creds.config_args(old, &router),
        "tb3_1's file before rotation",
    )
    .await;
    for file in ["robot-tb3_1.json5", "robot-tb3_0.json5"] {
        let s = open(&creds.role(file, &router), file).await;
        let _ = s.close().await;
    }
    router.session.close().await.expect("router closes");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn wrong_and_missing_secrets_are_refused_over_tcp() {
    secrets_are_checked(Link::Tcp).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn wrong_missing_and_borrowed_secrets_are_refused_over_quic() {
    secrets_are_checked(Link::Quic).await;
}

/// The whole fleet on the generated files: a planner, three agents, the operator's goals and
/// status.
///
/// With `planner_is_router` the planner serves on the router's own session (`planner-server
/// serve --config router.json5`): its own traffic is local, the robots' passes the ACL.
async fn the_fleet_drives_on_its_generated_files(link: Link, planner_is_router: bool) {
    let ids = ["tb3_0", "tb3_1", "tb3_2"];
    let creds = Credentials::generate(&ids, "fleet", link);
    let router = creds.router().await;
    let w = world("three.toml");
    let planner = if planner_is_router {
        Planner::on(router.session.clone(), &ServerSettings::default())
    } else {
        Planner::start_with(
            &creds.role("planner.json5", &router),
            &ServerSettings::default(),
        )
        .await
    };
    let sim = Arc::new(Mutex::new(Simulator::new(w.clone(), 0, 0.01)));
    let agents = AgentSettings::default();
    let mut fleet = AgentFleet::start(
        sim,
        MonotonicClock::starting_now(),
        &agents,
        |i| creds.role(&format!("robot-{}.json5", ids[i]), &router),
        &[],
    )
    .await
    .expect("agents start");
    let operator = open(&creds.role("operator.json5", &router), "operator").await;
    let keys = Keys::default();
    for (i, r) in w.robots.iter().enumerate() {
        let goal = Goal {
            robot: RobotId::new(ids[i]).expect("id"),
            seq: 1,
            target: Some(proto::msg::GoalTarget::at(r.goal[0], r.goal[1])),
        };
        let confirmed = within(
            Duration::from_secs(20),
            "goal",
            send_goal(&operator, &keys, &goal, Duration::from_secs(15)),
        )
        .await
        .expect("goal sent");
        assert!(
            confirmed,
            "{link}: the planner did not confirm {}'s goal",
            ids[i]
        );
    }
    wait_for(Duration::from_secs(90), "goals reached", || {
        (0..3).all(|i| fleet.distance_to_goal_m(i) < 0.06)
    })
    .await;
    let statuses = query_status_until_answered(&operator, &keys, Duration::from_secs(5))
        .await
        .expect("status");
    let seen: Vec<String> = statuses
        .iter()
        .flat_map(|s| &s.robots)
        .map(|r| r.robot.to_string())
        .collect();
    assert_eq!(seen.len(), 3, "{link}: {seen:?}");
    for (i, id) in ids.iter().enumerate() {
        let collided = fleet.world.lock().expect("world").robots[i].collided;
        assert!(!collided, "{link}: {id} touched something");
        let s = fleet.stats(i);
        let (p50, p99, _) = s.latency_p50_p99_max_ns();
        eprintln!(
            "{link}: {id}: {} commands applied, {} refused, scan to command p50 {:.2} ms p99 {:.2} ms",
            s.gate.applied,
            s.gate.rejected(),
            p50 as f64 * 1e-6,
            p99 as f64 * 1e-6
        );
        assert!(s.gate.applied > 20, "{link}: {id}: {:?}", s.gate);
        assert_eq!(s.gate.rejected(), 0, "{link}: {id}: {:?}", s.gate);
    }
    within(Duration::from_secs(30), "agents stop", fleet.stop())
        .await
        .expect("agents stop");
    let _ = operator.close().await;
    planner.kill().await;
    router.session.close().await.expect("router closes");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn the_fleet_drives_on_its_generated_files_over_tcp() {
    the_fleet_drives_on_its_generated_files(Link::Tcp, false).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn the_fleet_drives_on_its_generated_files_over_quic() {
    the_fleet_drives_on_its_generated_files(Link::Quic, false).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn the_fleet_drives_over_quic_with_the_planner_as_its_router() {
    the_fleet_drives_on_its_generated_files(Link::Quic, true).await;
}

/// Counts the samples that arrive on `key`: probes (the `OK` payload) and frames of `len`
/// bytes.
async fn counter(
    session: &zenoh::Session,
    key: &str,
    len: usize,
) -> (
    Arc<AtomicUsize>,
    Arc<AtomicUsize>,
    zenoh::pubsub::Subscriber<()>,
) {
    let (probes, frames) = (Arc::new(AtomicUsize::new(0)), Arc::new(AtomicUsize::new(0)));
    let (p, f) = (probes.clone(), frames.clone());
    let sub = session
        .declare_subscriber(key.to_string())
        .callback(move |s| match s.payload().len() {
            n if n == OK.len() => _ = p.fetch_add(1, Ordering::Relaxed),
            n if n == len => _ = f.fetch_add(1, Ordering::Relaxed),
            _ => {}
        })
        .await
        .expect("subscriber");
    (probes, frames, sub)
}

/// How a test floods a link: `frames` each way, paced or not, with a congestion control.
#[derive(Clone, Copy, Debug)]
struct Flood {
    frames: usize,
    /// Frames put back to back before a 1 ms tick; `None`: as fast as the puts return.
    burst: Option<usize>,
    congestion: CongestionControl,
    /// The share of frames that must arrive each way, in percent.
    arrive_pct: usize,
}

impl Flood {
    /// The fleet's own traffic, a hundred robots' worth: 2000 frames a second for 3 s,
    /// dropped when a queue is full, as scans and commands are.
    const FLEET: Flood = Flood {
        frames: 6_000,
        burst: Some(2),
        congestion: CongestionControl::Drop,
        arrive_pct: 95,
    };
    /// What the fleet sends with `Block` (declarations, liveliness, status replies), at the
    /// worst: unpaced both ways, so that each queue fills and every put waits for room.
    /// Nothing may be lost.
    const BLOCKING: Flood = Flood {
        frames: 20_000,
        burst: None,
        congestion: CongestionControl::Block,
        arrive_pct: 100,
    };
}

/// Puts `flood.frames` frames of `len` bytes on `key`, as `flood` says.
async fn flood(session: zenoh::Session, key: &'static str, len: usize, flood: Flood) {
    let frame = vec![0x5a_u8; len];
    let mut tick = tokio::time::interval(Duration::from_millis(1));
    for k in 0..flood.frames {
        if flood.burst.is_some_and(|b| k % b == 0) {
            tick.tick().await;
        }
        session
            .put(key, frame.clone())
            .congestion_control(flood.congestion)
            .await
            .expect("put");
    }
}

/// One robot's link carries scans in and commands out at the same moment, as every link of a
/// fleet does: 2 kB scans up and 200 B commands down, flooded as `how` says. At least
/// `how.arrive_pct` of the frames arrive each way, and the link is still up afterwards: a
/// probe each way passes.
///
/// zenoh 1.10's `tls/` link fails this (eclipse-zenoh/zenoh#2557): it reads and writes one
/// rustls connection from two threads without a lock, and the writer finds the state the
/// reader is in the middle of replacing. On this 2-core VM the `tls/` run of this test crashed
/// (SIGSEGV) in 8 runs of 9 and dropped its link in the ninth (4486 scans and 4430 commands of
/// 6000 arrived), where `quic/` and `tcp/` passed 9 of 9 with every frame, and 4 of 4 each
/// with both cores kept busy by other work. CI had crashed twice in the tests that used
/// `tls/` (`secure_fleet` on 2026-12-17, `credentials_cli` on 2026-12-18, in
/// `rustls::Error::clone` under `ConnectionCommon::write`).
async fn a_link_carries_traffic_both_ways_at_once(link: Link, how: Flood) {
    const SCAN_BYTES: usize = 2_048;
    const CMD_BYTES: usize = 200;
    let creds = Credentials::generate(&["tb3_0"], "fleet", link);
    let router = creds.router().await;
    let planner = open(&creds.role("planner.json5", &router), "planner").await;
    let robot = open(&creds.role("robot-tb3_0.json5", &router), "tb3_0").await;
    let (scan_probes, scans, _scans) = counter(&planner, "fleet/*/scan", SCAN_BYTES).await;
    let (cmd_probes, cmds, _cmds) = counter(&robot, "fleet/tb3_0/cmd", CMD_BYTES).await;
    // Probes each way until one more arrives each way than had before: before the flood,
    // that the routes are up; after it, that the link still is.
    let probe = |what: &'static str| {
        let before = (
            scan_probes.load(Ordering::Relaxed),
            cmd_probes.load(Ordering::Relaxed),
        );
        let (robot, planner) = (&robot, &planner);
        let (scan_probes, cmd_probes) = (&scan_probes, &cmd_probes);
        within(Duration::from_secs(10), what, async move {
            while scan_probes.load(Ordering::Relaxed) == before.0
                || cmd_probes.load(Ordering::Relaxed) == before.1
            {
                robot
                    .put("fleet/tb3_0/scan", OK.to_vec())
                    .await
                    .expect("put");
                planner
                    .put("fleet/tb3_0/cmd", OK.to_vec())
                    .await
                    .expect("put");
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
        })
    };
    probe("routes up before the flood").await;
    let up = tokio::spawn(flood(robot.clone(), "fleet/tb3_0/scan", SCAN_BYTES, how));
    let down = tokio::spawn(flood(planner.clone(), "fleet/tb3_0/cmd", CMD_BYTES, how));
    within(Duration::from_secs(60), "both floods sent", async {
        up.await.expect("scans sent");
        down.await.expect("commands sent");
    })
    .await;
    let arrived = || (scans.load(Ordering::Relaxed), cmds.load(Ordering::Relaxed));
    let frames = how.frames;
    let enough = frames * how.arrive_pct / 100;
    // The last frames may still be on their way.
    let _ = tokio::time::timeout(Duration::from_secs(5), async {
        while arrived() != (frames, frames) {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
    let (up_n, down_n) = arrived();
    eprintln!("{link}: of {frames} frames each way, {up_n} scans and {down_n} commands arrived");
    assert!(
        up_n >= enough && down_n >= enough,
        "{link}: of {frames} frames each way only {up_n} scans and {down_n} commands arrived: a link dropped"
    );
    probe("the link still up after the flood").await;
    let _ = robot.close().await;
    let _ = planner.close().await;
    router.session.close().await.expect("router closes");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_link_carries_traffic_both_ways_at_once_over_tcp() {
    a_link_carries_traffic_both_ways_at_once(Link::Tcp, Flood::FLEET).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_link_carries_blocking_floods_both_ways_over_tcp() {
    a_link_carries_traffic_both_ways_at_once(Link::Tcp, Flood::BLOCKING).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_link_carries_traffic_both_ways_at_once_over_quic() {
    a_link_carries_traffic_both_ways_at_once(Link::Quic, Flood::FLEET).await;
}

/// zenoh 1.10's `quic/` link under `Block` floods both ways: the router closes both of its
/// transports at the same instant after `wait_before_close` (5 s: "Unable to push non
/// droppable network message ... Closing transport!"): in 5 of 6 runs on this VM on
/// 2026-12-23 (684 to 11 037 of 20 000 frames arrived one way), where `tcp/` carried every
/// frame in 5 of 5, and 3 of 3 with both cores kept busy. Opening every session from a tokio
/// runtime of its own, so that quinn's endpoint drivers do not share threads with the
/// blocked puts, failed the same way: the cause is not that. The fleet's scans and commands are `Drop`, so this is not their
/// fault; what it sends with `Block` is a few frames. Kept runnable: `cargo test -p
/// system-tests --test secure_fleet -- --ignored blocking`.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
#[ignore = "zenoh 1.10's quic/ transport closes under Block floods both ways (see its doc)"]
async fn a_link_carries_blocking_floods_both_ways_over_quic() {
    a_link_carries_traffic_both_ways_at_once(Link::Quic, Flood::BLOCKING).await;
}

/// The fault the generator's warning names, kept runnable: `cargo test -p system-tests --test
/// secure_fleet -- --ignored`.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
#[ignore = "zenoh 1.10's tls/ link drops or crashes under traffic both ways (eclipse-zenoh/zenoh#2557)"]
async fn a_link_carries_traffic_both_ways_at_once_over_tls() {
    a_link_carries_traffic_both_ways_at_once(Link::Tls, Flood::FLEET).await;
}
