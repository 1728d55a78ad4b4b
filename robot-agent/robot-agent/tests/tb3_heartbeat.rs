//! The `robot-agent` binary with `--driver tb3` against the TurtleBot3 emulator's
//! pseudo-terminals, the agent's real serial code paths end to end. A fake planner on a Zenoh
//! router on loopback answers every scan with "forward at 0.08 m/s", so the wheels turn;
//! then the agent is killed (SIGKILL: no code of its own runs) and the emulated firmware must
//! stop the wheels within 0.6 s, because the heartbeat stopped with the process. A second run
//! ends the agent with SIGTERM: it writes the zero itself at once, switches torque off and
//! stops the LiDAR.

use fleet_glue::flags::{open_on_free_loopback_port, Mode, ZenohArgs};
use proto::keys::Keys;
use proto::msg::{self, Command, Message};
use proto::{PlannerId, RobotId};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};
use tb3_emulator::{EmulatorSettings, Tb3Emulator};
use tb3_hw::lidar::LidarModel;

const ROBOT: &str = "tb3_0";

fn paper_world() -> fleet_sim::world::World {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../proto/fleet-sim/worlds/paper.toml");
    fleet_sim::world::World::from_file(&path).expect("paper world")
}

/// A planner that is not one: every scan gets "forward, slowly" with a 150 ms deadline.
async fn fake_planner(session: &zenoh::Session) -> zenoh::pubsub::Subscriber<()> {
    let keys = Keys::default();
    let robot = RobotId::new(ROBOT).expect("id");
    let cmd_key = keys.cmd(&robot);
    let s = session.clone();
    session
        .declare_subscriber(keys.scan(&robot))
        .callback(move |sample| {
            let Ok(Message::Scan(scan)) = msg::decode(&sample.payload().to_bytes()) else {
                return;
            };
            let command = Command {
                robot: scan.robot.clone(),
                planner: PlannerId::new("fake").expect("id"),
                epoch: scan.epoch,
                scan_seq: scan.seq,
                scan_stamp_ns: scan.stamp_ns,
                deadline_ns: scan.stamp_ns + 150_000_000,
                v_mps: 0.08,
                omega_radps: 0.0,
                release: false,
            };
            let bytes = msg::encode(&Message::Command(command)).expect("encodes");
            let s = s.clone();
            let key = cmd_key.clone();
            // The callback runs on zenoh's thread: publish from a task, not blocking it.
            tokio::spawn(async move {
                let _ = s.put(key, bytes).await;
            });
        })
        .await
        .expect("subscriber")
}

struct Rig {
    emulator: Tb3Emulator,
    router: zenoh::Session,
    endpoint: String,
    planner: Option<zenoh::pubsub::Subscriber<()>>,
    /// A settings file that skips most of the gyro calibration's 5 s.
    settings: tempfile::NamedTempFile,
}

impl Rig {
    async fn start(lidar: LidarModel) -> Self {
        let emulator = Tb3Emulator::start(
            paper_world(),
            0,
            EmulatorSettings {
                lidar,
                calibration_ms: 50,
                ..EmulatorSettings::default()
            },
        )
        .expect("emulator starts");
        let (router, endpoint) = tokio::time::timeout(
            Duration::from_secs(20),
            open_on_free_loopback_port(&ZenohArgs::loopback(Mode::Router, &[], &[])),
        )
        .await
        .expect("router in time")
        .expect("router opens");
        let planner = fake_planner(&router).await;
        let mut settings = tempfile::Builder::new()
            .prefix("tb3-heartbeat-")
            .suffix(".toml")
            .tempfile()
            .expect("settings file");
        std::io::Write::write_all(&mut settings, b"[tb3]\ngyro_calibration_s = 0.1\n")
            .expect("settings written");
        Self {
            emulator,
            router,
            endpoint,
            planner: Some(planner),
            settings,
        }
    }

    fn agent(&self, lidar: LidarModel) -> Child {
        let start = paper_world().robots[0].start;
        std::process::Command::new(env!("CARGO_BIN_EXE_robot-agent"))
            .args([
                "run",
                "--driver",
                "tb3",
                "--robot",
                ROBOT,
                "--lidar-model",
                lidar.name(),
            ])
            .arg("--opencr")
            .arg(self.emulator.opencr_path())
            .arg("--lidar")
            .arg(self.emulator.lidar_path())
            .arg("--settings")
            .arg(self.settings.path())
            .arg(format!(
                "--initial-pose={},{},{}",
                start.x_m, start.y_m, start.theta_rad
            ))
            .args([
                "-m",
                "client",
                "-e",
                &self.endpoint,
                "--no-multicast-scouting",
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("robot-agent starts")
    }

    /// Waits until the emulated firmware drives the planner's 0.08 m/s.
    async fn wait_driving(&self, child: &mut Child) {
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            let state = self.emulator.state();
            if (state.commanded_mps_radps.0 - 0.08).abs() < 1e-9 {
                return;
            }
            if let Ok(Some(status)) = child.try_wait() {
                let out = child.wait_with_output_now();
                panic!("the agent exited ({status}) before driving: {out}");
            }
            assert!(
                Instant::now() < deadline,
                "the wheels never turned: {state:?}"
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }
}

trait Output {
    fn wait_with_output_now(&mut self) -> String;
}

impl Output for Child {
    fn wait_with_output_now(&mut self) -> String {
        use std::io::Read;
        let mut text = String::new();
        if let Some(mut out) = self.stdout.take() {
            let _ = out.read_to_string(&mut text);
        }
        if let Some(mut err) = self.stderr.take() {
            let _ = err.read_to_string(&mut text);
        }
        text
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn killing_the_agent_stops_the_wheels_within_0_6_s() {
    let rig = Rig::start(LidarModel::Lds01).await;
    let mut agent = rig.agent(LidarModel::Lds01);
    rig.wait_driving(&mut agent).await;
    // Drive a little, so that the heartbeat is in its steady rhythm.
    tokio::time::sleep(Duration::from_millis(500)).await;
    let before = rig.emulator.state();
    assert!(
        (before.commanded_mps_radps.0 - 0.08).abs() < 1e-9,
        "not driving when killed: {before:?}"
    );
    assert!(
        before.heartbeat_changes > 3,
        "no heartbeat while driving: {before:?}"
    );
    agent.kill().expect("SIGKILL");
    let killed_at = Instant::now();
    let _ = agent.wait();
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let after = rig.emulator.state();
    assert_eq!(
        after.commanded_mps_radps,
        (0.0, 0.0),
        "the wheels still turn: {after:?}"
    );
    let moving_at = after.last_moving_at.expect("it moved");
    let stopped_after_s = moving_at.saturating_duration_since(killed_at).as_secs_f64();
    eprintln!(
        "killed the agent: the wheels stopped {:.3} s later (firmware heartbeat watchdog)",
        stopped_after_s
    );
    assert!(
        stopped_after_s <= 0.6,
        "the wheels turned for {stopped_after_s:.3} s after the kill"
    );
    assert!(
        after.watchdog_stops > before.watchdog_stops,
        "the firmware's watchdog did not fire: {after:?}"
    );
    assert!(
        after.torque_enabled,
        "nobody switched torque off: {after:?}"
    );
    let _ = rig.router.close().await;
    rig.emulator.stop();
}

/// The planner goes quiet while the robot drives: the agent's gate stops the robot after its
/// hold time, and the driver writes that zero to the board itself (the heartbeat goes on, so
/// the firmware's watchdog has no part in it).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_quiet_planner_gets_the_robot_stopped_by_the_agent_not_the_firmware() {
    let mut rig = Rig::start(LidarModel::Lds02).await;
    let mut agent = rig.agent(LidarModel::Lds02);
    rig.wait_driving(&mut agent).await;
    let before = rig.emulator.state();
    if let Some(planner) = rig.planner.take() {
        planner.undeclare().await.expect("planner gone");
    }
    let quiet_at = Instant::now();
    let deadline = quiet_at + Duration::from_secs(5);
    while rig.emulator.state().commanded_mps_radps != (0.0, 0.0) {
        assert!(
            Instant::now() < deadline,
            "still driving: {:?}",
            rig.emulator.state()
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let stopped_after_s = quiet_at.elapsed().as_secs_f64();
    // Let the watchdog's 500 ms pass: it must not fire, the heartbeat goes on.
    tokio::time::sleep(Duration::from_millis(800)).await;
    let after = rig.emulator.state();
    eprintln!("the planner went quiet: the board had the zero {stopped_after_s:.3} s later");
    assert!(
        stopped_after_s < 1.0,
        "the gate's 300 ms hold should stop the robot well within a second: {stopped_after_s:.3} s"
    );
    assert_eq!(after.commanded_mps_radps, (0.0, 0.0), "{after:?}");
    assert_eq!(after.watchdog_stops, before.watchdog_stops, "{after:?}");
    assert!(
        after.heartbeat_changes > before.heartbeat_changes + 5,
        "the heartbeat stopped: {after:?}"
    );
    assert!(
        agent.try_wait().expect("waits").is_none(),
        "the agent should still run"
    );
    agent.kill().expect("SIGKILL");
    let _ = agent.wait();
    let _ = rig.router.close().await;
    rig.emulator.stop();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_stops_the_wheels_switches_torque_off_and_stops_the_lidar() {
    let rig = Rig::start(LidarModel::Lds03).await;
    let mut agent = rig.agent(LidarModel::Lds03);
    rig.wait_driving(&mut agent).await;
    let before = rig.emulator.state();
    assert!(before.lidar_running && before.torque_enabled, "{before:?}");
    let status = std::process::Command::new("kill")
        .args(["-TERM", &agent.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(status.success());
    let asked_at = Instant::now();
    let deadline = asked_at + Duration::from_secs(20);
    let exit = loop {
        if let Some(exit) = agent.try_wait().expect("waits") {
            break exit;
        }
        assert!(
            Instant::now() < deadline,
            "the agent did not exit on SIGTERM"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    let output = agent.wait_with_output_now();
    assert!(exit.success(), "{exit}: {output}");
    // The emulator's drive follows its registers at its next physics step.
    tokio::time::sleep(Duration::from_millis(100)).await;
    let after = rig.emulator.state();
    assert_eq!(after.commanded_mps_radps, (0.0, 0.0), "{after:?}");
    assert_eq!(
        after.watchdog_stops, before.watchdog_stops,
        "the agent's own zero should have stopped the robot, not the firmware's watchdog: {after:?}"
    );
    assert!(!after.torque_enabled, "torque still on: {after:?}");
    assert!(!after.lidar_running, "the LiDAR still spins: {after:?}");
    assert!(after.lidar_stop_commands >= 1, "{after:?}");
    assert!(
        output.contains("TurtleBot3: battery"),
        "no tb3 summary: {output}"
    );
    let _ = rig.router.close().await;
    rig.emulator.stop();
}
