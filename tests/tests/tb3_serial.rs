//! A bare TurtleBot3 end to end: the agent's `tb3` driver opens the emulator's
//! pseudo-terminals as it would open /dev/ttyACM0 and /dev/ttyUSB0, speaks DYNAMIXEL Protocol
//! 2.0 to the emulated OpenCR (its control table, clamps and heartbeat watchdog, wheel ticks
//! from the simulator's physics) and decodes the emulated LiDAR's packets (from the
//! simulator's ray cast); a planner behind a Zenoh router on loopback drives it through the
//! paper's obstacles. Once per LiDAR model, and once with every fault the emulator can inject
//! (noise, bad CRCs, corrupt LiDAR packets) on both lines; and once with a LiDAR turning far
//! too slowly, whose scans the driver refuses and the planner answers with stops.

use fleet_glue::lock_unpoisoned;
use planner_server::server::{query_status_until_answered, ServerSettings};
use proto::clock::MonotonicClock;
use proto::keys::Keys;
use proto::RobotId;
use robot_agent::agent::{self, AgentSettings, AgentStats};
use robot_agent::base::BaseSettings;
use robot_agent::settings::AgentFile;
use robot_agent::tb3::driver::{Tb3Driver, Tb3Stats};
use robot_agent::tb3::Tb3Settings;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use system_tests::{wait_for, within, world, AgentTask, Planner, Router};
use tb3_emulator::{EmulatorSettings, EmulatorState, Tb3Emulator};
use tb3_hw::lidar::LidarModel;

/// One robot's chain: its emulator, its planner (own prefix) and its agent.
struct Chain {
    name: String,
    emulator: Tb3Emulator,
    planner: Planner,
    agent: Tb3Agent,
    goal: [f64; 2],
}

/// The agent with the `tb3` driver, on a task of its own.
#[derive(Debug)]
struct Tb3Agent {
    task: AgentTask,
    tb3: Arc<Mutex<Tb3Stats>>,
}

impl Tb3Agent {
    async fn start(router: &Router, settings: AgentFile, robot: &str, goal: [f64; 2]) -> Self {
        let session = within(
            Duration::from_secs(10),
            "agent's session",
            router.client().open(),
        )
        .await
        .expect("agent session");
        let tb3 = Arc::new(Mutex::new(Tb3Stats::default()));
        let (t, b, st) = (settings.tb3.clone(), settings.base.clone(), tb3.clone());
        let driver = within(
            Duration::from_secs(20),
            "tb3 driver opens",
            tokio::task::spawn_blocking(move || Tb3Driver::open(&t, &b, st)),
        )
        .await
        .expect("joins")
        .expect("tb3 driver opens");
        // The driver's goodbye (zero, torque off, LiDAR stop) blocks on the ports.
        let goodbye = |driver: Tb3Driver| async move {
            tokio::task::spawn_blocking(move || drop(driver))
                .await
                .expect("driver dropped");
        };
        let clock = MonotonicClock::starting_now();
        let task = AgentTask::spawn(session, robot, driver, settings.agent, clock, goal, goodbye);
        Self { task, tb3 }
    }
}

/// Settings for the agent: the emulator's ports, a short gyro calibration, the robot's start
/// pose as its odometry origin.
fn agent_settings(prefix: &str, emulator: &Tb3Emulator, model: LidarModel) -> AgentFile {
    settings_with_imu(prefix, emulator, model, false)
}

/// As [`agent_settings`], with the heading from the wheels or (`use_imu`) the IMU.
fn settings_with_imu(
    prefix: &str,
    emulator: &Tb3Emulator,
    model: LidarModel,
    use_imu: bool,
) -> AgentFile {
    let start = world("paper.toml").robots[0].start;
    AgentFile {
        agent: AgentSettings {
            prefix: prefix.into(),
            ..AgentSettings::default()
        },
        base: BaseSettings {
            initial_pose: [start.x_m, start.y_m, start.theta_rad],
            ..BaseSettings::default()
        },
        tb3: Tb3Settings {
            opencr: emulator.opencr_path().display().to_string(),
            lidar: emulator.lidar_path().display().to_string(),
            lidar_model: model,
            gyro_calibration_s: 0.1,
            use_imu,
            ..Tb3Settings::default()
        },
        ..AgentFile::default()
    }
}

impl Chain {
    async fn start(router: &Router, name: &str, model: LidarModel, faulty: bool) -> Self {
        Self::start_in(router, name, model, faulty, world("paper.toml")).await
    }

    /// [`Chain::start`] in world `w`.
    async fn start_in(
        router: &Router,
        name: &str,
        model: LidarModel,
        faulty: bool,
        w: fleet_sim::world::World,
    ) -> Self {
        let goal = w.robots[0].goal;
        let emulator = Tb3Emulator::start(
            w,
            0,
            EmulatorSettings {
                lidar: model,
                calibration_ms: 50,
                ..EmulatorSettings::default()
            },
        )
        .expect("emulator starts");
        if faulty {
            let f = emulator.faults();
            f.set_opencr_noise(5);
            f.set_opencr_corrupt_every(7);
            f.set_lidar_noise(40);
            f.set_lidar_corrupt_every(9);
        }
        let prefix = format!("tb3serial_{name}");
        let planner = Planner::start(
            router,
            &ServerSettings {
                prefix: prefix.clone(),
                ..ServerSettings::default()
            },
        )
        .await;
        // One case takes its heading from the IMU (burger.yaml's use_imu), the others from
        // the wheels.
        let use_imu = name == "lds03";
        let settings = settings_with_imu(&prefix, &emulator, model, use_imu);
        let agent = Tb3Agent::start(router, settings, "tb3_0", goal).await;
        Self {
            name: name.into(),
            emulator,
            planner,
            agent,
            goal,
        }
    }

    fn distance_to_goal_m(&self) -> f64 {
        let p = self.emulator.state().pose;
        (p.x_m - self.goal[0]).hypot(p.y_m - self.goal[1])
    }

    /// Stops the agent and the planner; the emulator's state after the agent's goodbye.
    async fn end(self) -> (String, EmulatorState, AgentStats, Tb3Stats) {
        let stats = self.agent.task.stats.clone();
        let tb3 = self.agent.tb3.clone();
        self.agent.task.stop(Duration::from_secs(20)).await;
        // Let the physics see the last zero.
        tokio::time::sleep(Duration::from_millis(100)).await;
        self.planner.kill().await;
        let state = self.emulator.stop();
        let agent = lock_unpoisoned(&stats).clone();
        let tb3 = lock_unpoisoned(&tb3).clone();
        (self.name, state, agent, tb3)
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn each_lidar_model_drives_the_serial_robot_to_its_goal_without_contact() {
    let router = Router::start().await;
    let cases = [
        ("lds01", LidarModel::Lds01, false),
        ("lds02", LidarModel::Lds02, false),
        ("lds03", LidarModel::Lds03, false), // with use_imu
        ("lds02_faults", LidarModel::Lds02, true),
    ];
    let mut chains = Vec::new();
    for (name, model, faulty) in cases {
        chains.push(Chain::start(&router, name, model, faulty).await);
    }
    wait_for(Duration::from_secs(120), "every robot at its goal", || {
        chains.iter().all(|c| c.distance_to_goal_m() < 0.06)
    })
    .await;
    // The board's battery and status travel with the odometry to each planner's status.
    let operator = within(Duration::from_secs(10), "operator", router.client().open())
        .await
        .expect("operator session");
    for (name, ..) in cases {
        let keys = Keys::new(&format!("tb3serial_{name}")).expect("prefix");
        let statuses = query_status_until_answered(&operator, &keys, Duration::from_secs(5))
            .await
            .expect("status");
        let base = statuses
            .iter()
            .flat_map(|s| &s.robots)
            .find_map(|r| r.base)
            .unwrap_or_else(|| panic!("{name}: no base report in {statuses:?}"));
        assert!(
            (base.battery_v - 12.0).abs() < 0.02 && base.status == 0,
            "{name}: {base:?}"
        );
    }
    let _ = operator.close().await;
    for chain in chains {
        let (name, state, agent, tb3) = chain.end().await;
        let (p50, p99, _) = agent.latency_p50_p99_max_ns();
        eprintln!(
            "{name}: at the goal, {:.1} s after the start of the emulators, closest approach {:.3} m, {} commands applied; scan to command p50 {:.2} ms p99 {:.2} ms; OpenCR {:?}; LiDAR {:?}; {} heartbeats, {} cmd_vel writes",
            state.time_s,
            state.min_clearance_m,
            agent.gate.applied,
            p50 as f64 * 1e-6,
            p99 as f64 * 1e-6,
            tb3.opencr,
            tb3.lidar,
            tb3.heartbeats,
            tb3.cmd_vel_writes,
        );
        assert!(!state.collided, "{name}: the robot touched an obstacle");
        assert!(state.min_clearance_m > 0.0, "{name}: {state:?}");
        assert!(agent.gate.applied > 20, "{name}: {:?}", agent.gate);
        assert_eq!(agent.gate.rejected(), 0, "{name}: {:?}", agent.gate);
        assert_eq!(
            state.watchdog_stops, 0,
            "{name}: the heartbeat lapsed: {state:?}"
        );
        assert!(
            tb3.heartbeats > 10 && tb3.sensor_reads > 20,
            "{name}: {tb3:?}"
        );
        assert!(tb3.lidar.revolutions > 10, "{name}: {tb3:?}");
        assert_eq!((tb3.model_number, tb3.model_info), (0x5000, 1), "{name}");
        assert!((tb3.battery_v - 12.0).abs() < 0.02, "{name}: {tb3:?}");
        if name.ends_with("faults") {
            assert!(
                tb3.opencr.retries > 0 && tb3.opencr.bytes_skipped > 0,
                "{name}: the faults were not seen: {tb3:?}"
            );
            assert!(tb3.lidar.bad_packets > 0, "{name}: {tb3:?}");
        } else {
            assert_eq!(tb3.opencr.retries, 0, "{name}: {tb3:?}");
            assert_eq!(tb3.lidar.bad_packets, 0, "{name}: {tb3:?}");
        }
        // The agent's goodbye reached the board and the LiDAR.
        assert_eq!(state.commanded_mps_radps, (0.0, 0.0), "{name}: {state:?}");
        assert!(!state.torque_enabled, "{name}: torque still on");
        if name != "lds02" && name != "lds02_faults" {
            assert!(!state.lidar_running, "{name}: the LiDAR still spins");
        }
    }
    let _ = within(
        Duration::from_secs(10),
        "router closes",
        router.session.close(),
    )
    .await;
    // The driver (its goodbye unanswered) and then the emulator are dropped here.
}

/// A board that is not an OpenCR, and one that says nothing, are refused at start with a
/// message naming the port; nothing moves.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_wrong_or_silent_board_is_refused_naming_the_port() {
    let w = world("paper.toml");
    let emulator = Tb3Emulator::start(
        w.clone(),
        0,
        EmulatorSettings {
            model_number: 0x0406,
            ..EmulatorSettings::default()
        },
    )
    .expect("emulator starts");
    let settings = agent_settings("tb3serial_wrong", &emulator, LidarModel::Lds01).tb3;
    let path = settings.opencr.clone();
    let stats = Arc::new(Mutex::new(Tb3Stats::default()));
    let base = BaseSettings::default();
    let (s, b, st) = (settings.clone(), base.clone(), stats.clone());
    let e = tokio::task::spawn_blocking(move || Tb3Driver::open(&s, &b, st))
        .await
        .expect("joins")
        .expect_err("not an OpenCR");
    let text = e.to_string();
    assert!(text.contains(&path) && text.contains("0x0406"), "{text}");
    // Refused before anything was written: no command, no torque, no calibration.
    let state = emulator.state();
    assert_eq!(
        (state.cmd_vel_writes, state.calibrations),
        (0, 0),
        "{state:?}"
    );
    emulator.stop();

    let emulator = Tb3Emulator::start(w, 0, EmulatorSettings::default()).expect("emulator");
    emulator.faults().set_opencr_silent(true);
    let settings = agent_settings("tb3serial_silent", &emulator, LidarModel::Lds01).tb3;
    let path = settings.opencr.clone();
    let e = tokio::task::spawn_blocking(move || Tb3Driver::open(&settings, &base, stats))
        .await
        .expect("joins")
        .expect_err("silent");
    let text = e.to_string();
    assert!(
        text.contains(&path) && text.contains("no status packet"),
        "{text}"
    );
    emulator.stop();
}

/// A board that stops answering mid-drive: the agent ends with an error naming the port, and
/// the emulated firmware, whose heartbeat stopped with the answers, has the wheels stopped.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_board_that_stops_answering_ends_the_agent_and_the_wheels_stop() {
    let router = Router::start().await;
    let w = world("paper.toml");
    let goal = w.robots[0].goal;
    let emulator = Tb3Emulator::start(
        w,
        0,
        EmulatorSettings {
            calibration_ms: 50,
            ..EmulatorSettings::default()
        },
    )
    .expect("emulator starts");
    let prefix = "tb3serial_gone";
    let planner = Planner::start(
        &router,
        &ServerSettings {
            prefix: prefix.into(),
            ..ServerSettings::default()
        },
    )
    .await;
    let settings = agent_settings(prefix, &emulator, LidarModel::Lds01);
    let session = within(Duration::from_secs(10), "session", router.client().open())
        .await
        .expect("session");
    let tb3 = Arc::new(Mutex::new(Tb3Stats::default()));
    let (t, b, st) = (settings.tb3.clone(), settings.base.clone(), tb3.clone());
    let mut driver = tokio::task::spawn_blocking(move || Tb3Driver::open(&t, &b, st))
        .await
        .expect("joins")
        .expect("opens");
    let stats = Arc::new(Mutex::new(AgentStats::default()));
    let clock = MonotonicClock::starting_now();
    let robot = RobotId::new("tb3_0").expect("id");
    let run = agent::run_agent(
        &session,
        robot,
        &mut driver,
        &settings.agent,
        &clock,
        Some(goal),
        stats,
        std::future::pending::<()>(),
    );
    tokio::pin!(run);
    // Drive until the wheels turn, then cut the board off.
    let driving = async {
        loop {
            if emulator.state().commanded_mps_radps.0.abs() > 0.01 {
                return;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    };
    tokio::select! {
        r = &mut run => panic!("the agent ended before driving: {r:?}"),
        _ = tokio::time::timeout(Duration::from_secs(30), driving) => {}
    }
    assert!(
        emulator.state().commanded_mps_radps.0.abs() > 0.01,
        "never drove"
    );
    emulator.faults().set_opencr_silent(true);
    let result = within(Duration::from_secs(10), "agent ends", &mut run).await;
    let e = result.expect_err("the agent fails");
    let text = e.to_string();
    assert!(
        text.contains(&settings.tb3.opencr) && text.contains("stopped answering"),
        "{text}"
    );
    tokio::time::sleep(Duration::from_millis(700)).await;
    let state = emulator.state();
    assert_eq!(state.commanded_mps_radps, (0.0, 0.0), "{state:?}");
    assert!(state.watchdog_stops >= 1, "{state:?}");
    let _ = session.close().await;
    planner.kill().await;
    let _ = within(
        Duration::from_secs(10),
        "router closes",
        router.session.close(),
    )
    .await;
    // The driver (its goodbye unanswered) and then the emulator are dropped here.
}

/// A LiDAR that reports turning far too slowly (1 Hz, a motor failing: the beams of one scan
/// taken over a whole second of driving) has every revolution refused by the tb3 driver, and
/// the planner answers each with a stop that names the rate: the robot does not move.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_lidar_its_driver_does_not_trust_keeps_the_robot_stopped() {
    let router = Router::start().await;
    let mut w = world("paper.toml");
    w.lidar.rate_hz = 1.0;
    let chain = Chain::start_in(&router, "lds01_slow", LidarModel::Lds01, false, w).await;
    let start_m = chain.distance_to_goal_m();
    let operator = within(Duration::from_secs(10), "operator", router.client().open())
        .await
        .expect("operator session");
    let keys = Keys::new("tb3serial_lds01_slow").expect("prefix");
    let mut refused = None;
    for _ in 0..60 {
        let statuses = query_status_until_answered(&operator, &keys, Duration::from_secs(5))
            .await
            .expect("status");
        refused = statuses
            .iter()
            .flat_map(|s| &s.robots)
            .find(|r| r.sensor_faults >= 3)
            .cloned();
        if refused.is_some() {
            break;
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
    let _ = operator.close().await;
    let robot = refused.expect("the planner refused the slow LiDAR's scans");
    let reason = robot.last_sensor_fault.clone().unwrap_or_default();
    assert!(
        reason.contains("the robot's driver") && reason.contains("Hz"),
        "{robot:?}"
    );
    assert!(robot.commands_sent >= 3, "the stops were sent: {robot:?}");
    let moved_m = (chain.distance_to_goal_m() - start_m).abs();
    let (name, state, agent, _) = chain.end().await;
    assert!(moved_m < 0.01, "{name}: moved {moved_m} m: {state:?}");
    assert!(!state.collided, "{name}: {state:?}");
    assert_eq!(agent.gate.rejected(), 0, "{name}: {:?}", agent.gate);
}
