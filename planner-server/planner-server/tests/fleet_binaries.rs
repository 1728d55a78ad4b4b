//! The real binaries as separate processes, as on a fleet: a Zenoh router (this test's
//! own, on a free loopback port), `planner-server serve` and `robot-agent run` as its
//! clients, then `goal` and `status` from the command line; the planner is killed with
//! SIGKILL and the agent stops the robot on its own.

use fleet_glue::flags::open_on_free_loopback_port;
use fleet_glue::flags::{Mode, ZenohArgs};
use serde_json::Value;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};
use zenoh::Wait;

mod common;
use common::{agent_bin, planner_bin, run, spawn, PAPER_AGENT};

fn zenoh_flags(endpoint: &str) -> Vec<String> {
    ["-m", "client", "-e", endpoint, "--no-multicast-scouting"]
        .iter()
        .map(|s| s.to_string())
        .collect()
}

fn status_json(endpoint: &str, prefix: &str) -> Option<Value> {
    let mut args: Vec<String> = ["status", "--json", "--timeout", "1", "--prefix", prefix]
        .iter()
        .map(|s| s.to_string())
        .collect();
    args.extend(zenoh_flags(endpoint));
    let out = run(&planner_bin(), &args);
    out.status
        .success()
        .then(|| serde_json::from_slice(&out.stdout).ok())
        .flatten()
}

fn robot_status<'a>(status: &'a Value, robot: &str) -> Option<&'a Value> {
    status
        .as_array()?
        .iter()
        .flat_map(|p| p["robots"].as_array().into_iter().flatten())
        .find(|r| r["robot"] == robot)
}

#[test]
fn planner_and_agent_binaries_drive_a_robot_to_its_goal_through_a_router() {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .expect("runtime");
    let router_args = ZenohArgs::loopback(Mode::Router, &[], &[]);
    let (router, endpoint) = runtime
        .block_on(open_on_free_loopback_port(&router_args))
        .expect("router opens");
    let prefix = "fleet_bin";
    let logs = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fleet_binaries");
    std::fs::create_dir_all(&logs).expect("log dir");

    let mut serve_args: Vec<String> = ["serve", "--prefix", prefix, "--id", "bin"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    serve_args.extend(zenoh_flags(&endpoint));
    let mut planner = spawn(&planner_bin(), &serve_args, &logs.join("serve.log"));

    let mut agent_args: Vec<String> = [&PAPER_AGENT[..], &["--prefix", prefix, "--json"]]
        .concat()
        .iter()
        .map(|s| s.to_string())
        .collect();
    agent_args.extend(zenoh_flags(&endpoint));
    let mut agent = spawn(&agent_bin(), &agent_args, &logs.join("agent.log"));

    // An operator's goal with a heading, confirmed by the planner and waited for: `goal
    // --wait` returns 0 once the robot is there and turned.
    let mut goal_args: Vec<String> = [
        "goal",
        "tb3_0",
        "-1.2",
        "1.2",
        "--theta",
        "1.0",
        "--wait",
        "--timeout",
        "90",
        "--prefix",
        prefix,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    goal_args.extend(zenoh_flags(&endpoint));
    let goal = run(&planner_bin(), &goal_args);
    let said = String::from_utf8_lossy(&goal.stdout);
    assert!(
        goal.status.success(),
        "goal: {said} {}",
        String::from_utf8_lossy(&goal.stderr)
    );
    assert!(said.contains("goal (-1.2, 1.2, 1.000 rad) set"), "{said}");
    assert!(said.contains("tb3_0: reached, at ("), "{said}");

    let start = Instant::now();
    let reached = loop {
        if let Some(r) = status_json(&endpoint, prefix)
            .as_ref()
            .and_then(|s| robot_status(s, "tb3_0").cloned())
        {
            if r["at_goal"] == true {
                break r;
            }
        }
        assert!(
            start.elapsed() < Duration::from_secs(90),
            "tb3_0 did not reach its goal; agent log in {}",
            logs.display()
        );
        std::thread::sleep(Duration::from_millis(500));
    };
    assert!(
        reached["commands_sent"].as_u64().expect("count") > 20,
        "{reached}"
    );
    assert_eq!(reached["rejected"], 0, "{reached}");
    let pose = &reached["pose"];
    let d = (pose["x_m"].as_f64().expect("x") + 1.2).hypot(pose["y_m"].as_f64().expect("y") - 1.2);
    assert!(d < 0.1, "pose {pose} is {d} m from the goal");
    let theta = pose["theta_rad"].as_f64().expect("theta");
    assert!(
        proto::wrap_angle(theta - 1.0).abs() < 0.15,
        "pose {pose}: not turned to 1.0 rad"
    );

    // The planner dies without a word; the agent stops the robot and keeps running.
    planner.0.kill().expect("SIGKILL");
    let _ = planner.0.wait();
    std::thread::sleep(Duration::from_millis(1500));
    assert!(
        agent.0.try_wait().expect("wait").is_none(),
        "the agent survives the planner"
    );
    let term = Command::new("kill")
        .args(["-TERM", &agent.0.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(term.success());
    let start = Instant::now();
    let exit = loop {
        if let Some(code) = agent.0.try_wait().expect("wait") {
            break code;
        }
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "agent ignores SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(exit.success(), "agent exit {exit:?}");
    let mut summary = String::new();
    if let Some(mut out) = agent.0.stdout.take() {
        use std::io::Read;
        out.read_to_string(&mut summary).expect("agent stdout");
    }
    let summary_json: Value = serde_json::from_str(summary.trim()).expect("--json summary");
    assert_eq!(summary_json["rejected"], 0, "{summary}");
    assert!(
        summary_json["gate"]["applied"].as_u64() > Some(10),
        "{summary}"
    );
    let stops = summary_json["gate"]["watchdog_stops"].as_u64().unwrap_or(0);
    assert!(stops >= 1, "the watchdog stopped the robot: {summary}");
    let log = std::fs::read_to_string(logs.join("agent.log")).expect("agent log");
    assert!(log.contains("robot stopped"), "{log}");
    eprintln!("{summary}");
    router.close().wait().expect("router closes");
}

/// Issue 31: frames mutated on a live robot's keys (a fleet without credentials) set a goal's
/// seq near `u64::MAX`, with absurd coordinates, and a scan's and an odometry's stamps
/// centuries ahead. None of them may take the robot from its operator: the forged frames are
/// refused and counted, the operator's next goal applies at once, and the robot drives to it.
#[test]
fn forged_goals_and_stamps_do_not_take_a_robot_from_its_operator() {
    use proto::keys::Keys;
    use proto::msg::{self, Goal, Message};
    use proto::RobotId;

    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .expect("runtime");
    let router_args = ZenohArgs::loopback(Mode::Router, &[], &[]);
    let (_router, endpoint) = runtime
        .block_on(open_on_free_loopback_port(&router_args))
        .expect("router opens");
    let prefix = "fleet_forged";
    let logs = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fleet_forged");
    std::fs::create_dir_all(&logs).expect("log dir");
    let with_flags = |args: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = args.iter().map(|s| s.to_string()).collect();
        v.extend(zenoh_flags(&endpoint));
        v
    };
    let _planner = spawn(
        &planner_bin(),
        &with_flags(&["serve", "--prefix", prefix, "--id", "forged"]),
        &logs.join("serve.log"),
    );
    let agent_args: Vec<&str> = [&PAPER_AGENT[..], &["--prefix", prefix]].concat();
    let _agent = spawn(
        &agent_bin(),
        &with_flags(&agent_args),
        &logs.join("agent.log"),
    );

    // The forger: a client of the same router, as anyone on an open fleet's network can be.
    let forger_args = ZenohArgs::loopback(Mode::Client, std::slice::from_ref(&endpoint), &[]);
    let session = runtime
        .block_on(forger_args.open())
        .expect("the forger's session");
    let keys = Keys::new(prefix).expect("prefix");
    let robot = RobotId::new("tb3_0").expect("id");
    // A real scan, for the robot's epoch: a forged stamp of another epoch would only start
    // the robot's clock over.
    let scans = session
        .declare_subscriber(keys.scan(&robot))
        .wait()
        .expect("subscribed");
    let real = loop {
        let sample = scans
            .recv_timeout(Duration::from_secs(30))
            .expect("the subscriber")
            .expect("a scan of the robot within 30 s");
        if let Ok(Message::Scan(s)) = msg::decode(&sample.payload().to_bytes()) {
            break s;
        }
    };
    // The robot is live: its planner drives it before the frames are forged. (Forged
    // scans that reach a planner before the robot's first real one are the transit unit
    // tests' case.)
    let live = Instant::now();
    let driven = || {
        status_json(&endpoint, prefix)
            .as_ref()
            .and_then(|s| robot_status(s, "tb3_0").cloned())
            .is_some_and(|r| r["commands_sent"].as_u64().unwrap_or(0) > 0)
    };
    while !driven() {
        assert!(
            live.elapsed() < Duration::from_secs(60),
            "the planner never drove tb3_0; logs in {}",
            logs.display()
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let put = |key: &str, m: &Message| {
        session
            .put(key.to_owned(), msg::encode(m).expect("encodes"))
            .wait()
            .expect("put");
    };
    let far = 9_200_000_000_000_000_000u64;
    for i in 0..20u64 {
        put(
            &keys.goal(&robot),
            &Message::Goal(Goal {
                robot: robot.clone(),
                seq: far + i,
                target: Some(proto::msg::GoalTarget::at(3.4e10, 1.7e-316)),
            }),
        );
        // A plausible place, a seq from the future.
        put(
            &keys.goal(&robot),
            &Message::Goal(Goal {
                robot: robot.clone(),
                seq: far + i,
                target: Some(proto::msg::GoalTarget::at(-1.0, 0.0)),
            }),
        );
        let mut scan = real.clone();
        scan.seq = far + i;
        scan.stamp_ns = far + i;
        put(&keys.scan(&robot), &Message::Scan(scan));
        std::thread::sleep(Duration::from_millis(50));
    }

    // The operator's goal, somewhere else than the world's: confirmed at once.
    let asked = Instant::now();
    let goal = run(
        &planner_bin(),
        &with_flags(&["goal", "tb3_0", "0.3", "0.9", "--prefix", prefix]),
    );
    assert!(
        goal.status.success(),
        "the operator's goal after the forged frames: {}",
        String::from_utf8_lossy(&goal.stderr)
    );
    assert!(String::from_utf8_lossy(&goal.stdout).contains("goal (0.3, 0.9) set"));
    assert!(
        asked.elapsed() < Duration::from_secs(15),
        "{:?}",
        asked.elapsed()
    );

    let start = Instant::now();
    let reached = loop {
        if let Some(r) = status_json(&endpoint, prefix)
            .as_ref()
            .and_then(|s| robot_status(s, "tb3_0").cloned())
        {
            let at = |k: &str| r["pose"][k].as_f64().unwrap_or(f64::NAN);
            if r["at_goal"] == true && (at("x_m") - 0.3).hypot(at("y_m") - 0.9) < 0.1 {
                break r;
            }
        }
        assert!(
            start.elapsed() < Duration::from_secs(90),
            "tb3_0 did not reach the operator's goal; logs in {}",
            logs.display()
        );
        std::thread::sleep(Duration::from_millis(500));
    };
    // Every forged goal and the forged scans were refused and counted against the robot.
    assert!(
        reached["rejected"].as_u64().expect("count") >= 60
            && reached["commands_sent"].as_u64().expect("count") > 10,
        "{reached}"
    );
    assert_eq!(reached["goal"], serde_json::json!([0.3, 0.9]), "{reached}");
}
