//! `planner-server fleet-credentials` as a user runs it: the files it writes and refuses to
//! overwrite, rotation, its errors, and then the real binaries driving a robot on those files
//! exactly as written (a router loaded from `router.json5` with `--tls`, so mutual
//! TLS over QUIC, `serve`, `robot-agent
//! run`, `goal` and `status` each on its own generated config).

use fleet_glue::flags::ZenohArgs;
use std::os::unix::fs::PermissionsExt as _;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::{Duration, Instant};
use zenoh::Wait;

mod common;
use common::{agent_bin, planner_bin, run, spawn, PAPER_AGENT};

fn out_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn read(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn writes_private_files_refuses_to_overwrite_them_and_rotates_one_robot() {
    let dir = out_dir("creds_cli");
    let d = dir.to_str().expect("utf-8 path");
    let args = [
        "fleet-credentials",
        "--robots",
        "tb3_0,tb3_1",
        "--out",
        d,
        "--listen",
        "tcp/127.0.0.1:7447",
    ];
    let first = run(&planner_bin(), &args);
    assert!(first.status.success(), "{}", stderr(&first));
    let names = [
        "router.json5",
        "router-users.txt",
        "planner.json5",
        "operator.json5",
        "robot-tb3_0.json5",
        "robot-tb3_1.json5",
    ];
    for name in names {
        let mode = std::fs::metadata(dir.join(name))
            .expect(name)
            .permissions()
            .mode()
            & 0o777;
        assert_eq!(mode, 0o600, "{name}");
    }
    let dir_mode = std::fs::metadata(&dir).expect("dir").permissions().mode() & 0o777;
    assert_eq!(dir_mode, 0o700);
    let router = read(&dir, "router.json5");
    let users_path = std::path::absolute(dir.join("router-users.txt")).expect("absolute");
    assert!(
        router.contains(&users_path.display().to_string()),
        "{router}"
    );
    assert!(router.contains("\"default_permission\": \"deny\""));

    // A second run must not replace a fleet's secrets by accident.
    let before: Vec<String> = names.iter().map(|n| read(&dir, n)).collect();
    let again = run(&planner_bin(), &args);
    assert!(!again.status.success());
    assert!(
        stderr(&again).contains("--force") && stderr(&again).contains("router.json5"),
        "{}",
        stderr(&again)
    );
    let after: Vec<String> = names.iter().map(|n| read(&dir, n)).collect();
    assert_eq!(before, after, "a refused run changed nothing");

    // Rotation: tb3_1 gets a new password; everything else stays.
    let rotate = run(
        &planner_bin(),
        &["fleet-credentials", "--rotate", "tb3_1", "--out", d],
    );
    assert!(rotate.status.success(), "{}", stderr(&rotate));
    for (i, name) in names.iter().enumerate() {
        let same = read(&dir, name) == before[i];
        let rotated = *name == "router-users.txt" || *name == "robot-tb3_1.json5";
        assert_eq!(same, !rotated, "{name}");
    }
    let users = planner_server::credentials::parse_users(&read(&dir, "router-users.txt"));
    let old = planner_server::credentials::parse_users(&before[1]);
    assert_ne!(users["tb3_1"], old["tb3_1"]);
    assert_eq!(users["tb3_0"], old["tb3_0"]);

    let forced = run(&planner_bin(), &[&args[..], &["--force"]].concat());
    assert!(forced.status.success(), "{}", stderr(&forced));
    assert_ne!(
        read(&dir, "router-users.txt"),
        before[1],
        "--force draws new passwords"
    );
}

#[test]
fn bad_requests_name_the_flag_and_write_nothing() {
    let dir = out_dir("creds_cli_bad");
    let d = dir.to_str().expect("utf-8 path");
    for (extra, says) in [
        (vec!["--robots", "tb3_0,planner"], "--robots"),
        (vec!["--robots", "tb3_0,tb3_0"], "twice"),
        (vec!["--robots", "tb3_0"], "--connect"),
        // With --tls the router listens on quic/ unless told otherwise.
        (
            vec!["--robots", "tb3_0", "--tls"],
            "--connect quic/192.168.1.10:7447",
        ),
        (
            vec![
                "--robots",
                "tb3_0",
                "--tls",
                "--listen",
                "tcp/127.0.0.1:7447",
            ],
            "--listen",
        ),
        (
            vec!["--robots", "tb3_0", "--listen", "udp/127.0.0.1:7447"],
            "--listen",
        ),
        (vec!["--rotate", "tb3_9"], "robot-tb3_9.json5"),
    ] {
        let out = run(
            &planner_bin(),
            &[&["fleet-credentials", "--out", d][..], &extra].concat(),
        );
        assert!(!out.status.success(), "{extra:?}");
        assert!(stderr(&out).contains(says), "{extra:?}: {}", stderr(&out));
        assert!(!dir.join("router.json5").exists(), "{extra:?} wrote files");
    }
}

#[test]
fn the_binaries_drive_a_robot_on_the_generated_tls_files_as_written() {
    // What --tls generates when no endpoint is given is quic/ on every interface; here the
    // same link on a free loopback UDP port.
    let dir = out_dir("creds_cli_fleet");
    let d = dir.to_str().expect("utf-8 path");
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a free port")
        .port();
    let listen = format!("quic/127.0.0.1:{port}");
    let made = run(
        &planner_bin(),
        &[
            "fleet-credentials",
            "--robots",
            "tb3_0",
            "--out",
            d,
            "--listen",
            &listen,
            "--tls",
        ],
    );
    assert!(made.status.success(), "{}", stderr(&made));
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .expect("runtime");
    let router_args = ZenohArgs {
        config: Some(dir.join("router.json5")),
        ..ZenohArgs::default()
    };
    let router = runtime
        .block_on(router_args.open())
        .expect("the router opens on router.json5");

    let config = |name: &str| dir.join(name).display().to_string();
    let _planner = spawn(
        &planner_bin(),
        &["serve", "--config", &config("planner.json5")],
        &dir.join("serve.log"),
    );
    let _agent = spawn(
        &agent_bin(),
        &[
            &PAPER_AGENT[..],
            &["--config", &config("robot-tb3_0.json5")],
        ]
        .concat(),
        &dir.join("agent.log"),
    );
    let operator = config("operator.json5");
    let goal = run(
        &planner_bin(),
        &[
            "goal",
            "tb3_0",
            "-1.2",
            "1.2",
            "--timeout",
            "20",
            "--config",
            &operator,
        ],
    );
    assert!(goal.status.success(), "goal: {}", stderr(&goal));
    let start = Instant::now();
    loop {
        let out = run(
            &planner_bin(),
            &["status", "--json", "--timeout", "1", "--config", &operator],
        );
        let status: Option<serde_json::Value> = serde_json::from_slice(&out.stdout).ok();
        let robot = status.as_ref().and_then(|s| {
            s.as_array()?
                .iter()
                .flat_map(|p| p["robots"].as_array().into_iter().flatten())
                .find(|r| r["robot"] == "tb3_0")
                .cloned()
        });
        if robot.as_ref().is_some_and(|r| r["at_goal"] == true) {
            let r = robot.expect("robot");
            assert_eq!(r["rejected"], 0, "{r}");
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(90),
            "tb3_0 did not reach its goal over TLS; its status {robot:?} (frames rejected: is {} older than this build?); logs in {}",
            agent_bin().display(),
            dir.display()
        );
        std::thread::sleep(Duration::from_millis(500));
    }
    // A robot's file cannot operate the fleet: its status query gets no answer.
    let as_robot = run(
        &planner_bin(),
        &[
            "status",
            "--json",
            "--timeout",
            "1",
            "--config",
            &config("robot-tb3_0.json5"),
        ],
    );
    let answered = serde_json::from_slice::<serde_json::Value>(&as_robot.stdout)
        .ok()
        .and_then(|v| v.as_array().map(|a| !a.is_empty()))
        .unwrap_or(false);
    assert!(!answered, "a robot's credentials got a status answer");
    router.close().wait().expect("router closes");
}
