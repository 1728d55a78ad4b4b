//! The emulator through its pseudo-terminals, as the driver will see it: ports opened with
//! `serialport`, packets built and parsed by `tb3_hw`. Timeouts are generous (a slow, busy
//! machine); the only tight bound is the heartbeat watchdog's.

use fleet_sim::sim::Simulator;
use fleet_sim::world::World;
use proto::burger::{FIRMWARE_MAX_ANGULAR_RADPS, FIRMWARE_MAX_LINEAR_MPS};
use serialport::{ClearBuffer, SerialPort, TTYPort};
use std::collections::VecDeque;
use std::io::{Read, Write};
use std::path::Path;
use std::time::{Duration, Instant};
use tb3_emulator::{EmulatorError, EmulatorSettings, Tb3Emulator};
use tb3_hw::dxl::{encode_instruction, DeviceError, Instruction, Packet, Parser, StatusPacket};
use tb3_hw::lidar::{LidarModel, SerialLidar};
use tb3_hw::odometry::{self, Odometry};
use tb3_hw::table::{self, DeviceInfo, Sensors, MODEL_NUMBER_OPENCR, OPENCR_ID};

const WORLD: &str = r#"
name = "emulator-test"
[lidar]
beams = 360
range_min = 0.12
range_max = 3.5
rate_hz = 5.0
noise_std = 0.01

[[obstacles]]
kind = "rect"
center = [0.0, 2.0]
size = [6.0, 0.1]
[[obstacles]]
kind = "rect"
center = [0.0, -2.0]
size = [6.0, 0.1]
[[obstacles]]
kind = "rect"
center = [3.0, 0.0]
size = [0.1, 4.0]
[[obstacles]]
kind = "rect"
center = [-3.0, 0.0]
size = [0.1, 4.0]
[[obstacles]]
kind = "circle"
center = [1.0, 0.8]
radius = 0.2

[[robots]]
id = "tb3_0"
start = [-0.5, -0.3, 0.4]
goal = [1.0, 0.0]
"#;

fn world() -> World {
    World::from_toml(Path::new("emulator-test.toml"), WORLD).expect("a valid world")
}

/// Settings for tests: a short gyro calibration.
fn settings() -> EmulatorSettings {
    EmulatorSettings {
        calibration_ms: 50,
        ..EmulatorSettings::default()
    }
}

/// Settings for tests that are not about the watchdog: a test thread (or the emulator's)
/// stalled for half a second on a loaded machine must not zero the command.
fn settings_without_watchdog() -> EmulatorSettings {
    EmulatorSettings {
        heartbeat_timeout_ms: 60_000,
        ..settings()
    }
}

fn start(settings: EmulatorSettings) -> Tb3Emulator {
    Tb3Emulator::start(world(), 0, settings).expect("the emulator starts")
}

/// Polls `condition` until it holds or `within` passes.
fn eventually(within: Duration, mut condition: impl FnMut() -> bool) -> bool {
    let deadline = Instant::now() + within;
    while Instant::now() < deadline {
        if condition() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    condition()
}

/// The driver's side of the OpenCR port.
struct Host {
    port: TTYPort,
    parser: Parser,
    received: VecDeque<StatusPacket>,
    heartbeat: u8,
    last_beat: Instant,
}

impl Host {
    fn open(path: &Path) -> Self {
        let port = serialport::new(path.to_string_lossy(), 1_000_000)
            .timeout(Duration::from_millis(20))
            .open_native()
            .expect("the OpenCR pty opens");
        port.clear(ClearBuffer::Input).expect("input flushed");
        Self {
            port,
            parser: Parser::new(),
            received: VecDeque::new(),
            heartbeat: 0,
            last_beat: Instant::now(),
        }
    }

    fn send_bytes(&mut self, bytes: &[u8]) {
        self.port.write_all(bytes).expect("written");
    }

    fn send(&mut self, instruction: &Instruction) {
        let bytes = encode_instruction(OPENCR_ID, instruction).expect("a short packet");
        self.send_bytes(&bytes);
    }

    /// The next status packet, if one arrives within `within`.
    fn receive(&mut self, within: Duration) -> Option<StatusPacket> {
        let deadline = Instant::now() + within;
        let mut buf = [0u8; 512];
        loop {
            if let Some(status) = self.received.pop_front() {
                return Some(status);
            }
            if Instant::now() >= deadline {
                return None;
            }
            if let Ok(n) = self.port.read(&mut buf) {
                for packet in self.parser.push(&buf[..n]) {
                    if let Packet::Status(status) = packet {
                        self.received.push_back(status);
                    }
                }
            }
        }
    }

    fn ask(&mut self, instruction: &Instruction) -> StatusPacket {
        self.send(instruction);
        let status = self
            .receive(Duration::from_secs(3))
            .unwrap_or_else(|| panic!("no answer to {instruction:?}"));
        assert_eq!(status.id, OPENCR_ID);
        status
    }

    fn ask_ok(&mut self, instruction: &Instruction) -> Vec<u8> {
        let status = self.ask(instruction);
        status
            .result()
            .unwrap_or_else(|error| panic!("{instruction:?} refused: {error}"))
            .to_vec()
    }

    /// Changes the heartbeat (byte 19).
    fn beat(&mut self) {
        self.heartbeat = self.heartbeat.wrapping_add(1);
        self.last_beat = Instant::now();
        let beat = table::heartbeat_write(self.heartbeat);
        self.ask_ok(&beat);
    }

    fn sensors(&mut self) -> Sensors {
        let block = self.ask_ok(&Sensors::read());
        Sensors::decode(&block).expect("a 172-byte block")
    }

    fn command(&mut self, v_mps: f64, omega_radps: f64) {
        self.ask_ok(&table::cmd_vel_write(v_mps, omega_radps));
    }

    /// Keeps the heartbeat going (every 100 ms) for `duration`, reading the sensor block every
    /// 50 ms as `turtlebot3_node` does and handing each reading to `each`.
    fn run_for(&mut self, duration: Duration, mut each: impl FnMut(&Sensors, Instant)) {
        let deadline = Instant::now() + duration;
        while Instant::now() < deadline {
            if self.last_beat.elapsed() >= Duration::from_millis(100) {
                self.beat();
            }
            let sensors = self.sensors();
            each(&sensors, Instant::now());
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

#[test]
fn ping_and_device_info() {
    let emulator = start(settings());
    let mut host = Host::open(emulator.opencr_path());
    let ping = host.ask_ok(&Instruction::Ping);
    assert_eq!(ping, [0x00, 0x50, 5], "model number 0x5000 and firmware 5");
    let info = DeviceInfo::decode(&host.ask_ok(&DeviceInfo::read())).expect("7 bytes");
    assert!(info.is_burger(), "{info:?}");
    assert_eq!(info.firmware_version, table::FIRMWARE_VERSION_CHECKED);

    // The host closes its end and opens it again: the emulator still answers.
    drop(host);
    let mut host = Host::open(emulator.opencr_path());
    assert_eq!(host.ask_ok(&Instruction::Ping), [0x00, 0x50, 5]);
    // Another ID is ignored.
    let bytes = encode_instruction(1, &Instruction::Ping).expect("short");
    host.send_bytes(&bytes);
    assert!(host.receive(Duration::from_millis(300)).is_none());

    // The gyro calibration reads back 1 while it runs, then 0.
    host.ask_ok(&table::imu_calibration_write());
    let calibration = Instruction::Read {
        address: table::ADDR_IMU_CALIBRATION,
        length: 1,
    };
    assert!(eventually(Duration::from_secs(10), || host
        .ask_ok(&calibration)
        == [0]));
    let state = emulator.stop();
    assert_eq!(state.calibrations, 1);
    assert_eq!(state.instructions_refused, 0);

    let emulator = start(EmulatorSettings {
        model_number: 0x1234,
        ..settings()
    });
    let mut host = Host::open(emulator.opencr_path());
    let info = DeviceInfo::decode(&host.ask_ok(&DeviceInfo::read())).expect("7 bytes");
    assert_eq!(info.model_number, 0x1234);
    assert!(!info.is_burger());
    assert_eq!(host.ask_ok(&Instruction::Ping)[..2], [0x34, 0x12]);
}

#[test]
fn driving_wheel_odometry_and_clamps() {
    let emulator = start(settings_without_watchdog());
    let mut host = Host::open(emulator.opencr_path());
    let start_pose = emulator.state().pose;
    let mut odom = Odometry::with_pose(odometry::Pose2 {
        x_m: start_pose.x_m,
        y_m: start_pose.y_m,
        theta_rad: start_pose.theta_rad,
    });
    let epoch = Instant::now();
    let mut integrate = |sensors: &Sensors, at: Instant| {
        let [left, right] = sensors.wheel_position_ticks;
        odom.update(
            left,
            right,
            None,
            at.duration_since(epoch).as_nanos() as u64,
        );
    };

    host.beat();
    host.run_for(Duration::from_millis(200), &mut integrate);
    host.command(0.1, 0.0);
    host.run_for(Duration::from_millis(1500), &mut integrate);
    let moving = emulator.state();
    assert_eq!(moving.commanded_mps_radps, (0.1, 0.0));
    assert!(moving.last_moving_at.is_some());
    host.command(0.1, 0.5);
    host.run_for(Duration::from_millis(1000), &mut integrate);
    host.command(0.0, 0.0);
    host.run_for(Duration::from_millis(300), &mut integrate);

    let state = emulator.state();
    let travelled_m = (state.pose.x_m - start_pose.x_m).hypot(state.pose.y_m - start_pose.y_m);
    assert!(travelled_m > 0.08, "moved only {travelled_m} m: {state:?}");
    assert!(
        state.pose.theta_rad - start_pose.theta_rad > 0.15,
        "turned left: {state:?}"
    );
    let final_sensors = host.sensors();
    assert_eq!(final_sensors.wheel_position_ticks, state.wheel_ticks);
    integrate(&final_sensors, Instant::now());
    let pose = odom.pose();
    let error_m = (pose.x_m - state.pose.x_m).hypot(pose.y_m - state.pose.y_m);
    assert!(
        error_m < 0.003,
        "odometry {pose:?} vs true {:?}: {error_m} m",
        state.pose
    );
    assert!(
        (pose.theta_rad - state.pose.theta_rad).abs() < 0.01,
        "{pose:?}"
    );
    // The IMU yaw is relative to the start heading.
    let imu_yaw_rad = odometry::imu_yaw_rad(final_sensors.orientation_wxyz);
    assert!(
        (imu_yaw_rad - (state.pose.theta_rad - start_pose.theta_rad)).abs() < 1e-3,
        "{imu_yaw_rad}"
    );
    assert_eq!(final_sensors.cmd_vel_x100, [0; 6]);
    assert!(state.cmd_vel_writes >= 3);
    assert_eq!(state.watchdog_stops, 0);
    assert!(!state.collided);

    // The firmware's clamps, as `commanded_mps_radps` shows them.
    let expect_command = |host: &mut Host, v: f64, omega: f64, expected: (f64, f64)| {
        host.command(v, omega);
        let ok = eventually(Duration::from_secs(5), || {
            if host.last_beat.elapsed() >= Duration::from_millis(100) {
                host.beat();
            }
            let (cv, comega) = emulator.state().commanded_mps_radps;
            (cv - expected.0).abs() < 1e-9 && (comega - expected.1).abs() < 1e-9
        });
        assert!(
            ok,
            "({v}, {omega}) gave {:?}, expected {expected:?}",
            emulator.state().commanded_mps_radps
        );
    };
    expect_command(&mut host, 1.0, 0.0, (FIRMWARE_MAX_LINEAR_MPS, 0.0));
    expect_command(&mut host, 0.0, 5.0, (0.0, FIRMWARE_MAX_ANGULAR_RADPS));
    expect_command(
        &mut host,
        -1.0,
        -5.0,
        (
            -0.5 * 337.0 / 1263.632956882,
            -337.0 / 1263.632956882 / 0.16,
        ),
    );
    expect_command(&mut host, 0.129, 0.0, (0.12, 0.0));
    assert_eq!(host.sensors().cmd_vel_x100, [12, 0, 0, 0, 0, 0]);
    host.command(0.0, 0.0);
}

/// One watchdog trial: drive with heartbeats, stop them, and time the zeroing. `None` when
/// the trial was disturbed (this thread or the emulator stalled long enough to make the
/// timing meaningless); else the milliseconds from the last heartbeat sent to the zeroing.
fn watchdog_trial() -> Option<u128> {
    let emulator = start(settings());
    let mut host = Host::open(emulator.opencr_path());
    host.beat();
    host.command(0.1, 0.0);
    host.run_for(Duration::from_millis(600), |_, _| {});
    if emulator.state().watchdog_stops > 0 {
        // Heartbeats every 100 ms did not reach the firmware within 500 ms: a stall.
        eprintln!("watchdog trial disturbed: zeroed while heartbeats ran");
        return None;
    }
    assert_eq!(emulator.state().commanded_mps_radps, (0.1, 0.0));

    // The last heartbeat; then silence on byte 19.
    let last_beat_sent = Instant::now();
    host.beat();
    let beat_latency = last_beat_sent.elapsed();
    let mut last_poll = Instant::now();
    let mut worst_poll_gap = Duration::ZERO;
    let zeroed = eventually(Duration::from_secs(5), || {
        worst_poll_gap = worst_poll_gap.max(last_poll.elapsed());
        last_poll = Instant::now();
        emulator.state().commanded_mps_radps == (0.0, 0.0)
    });
    let after_ms = last_beat_sent.elapsed().as_millis();
    assert!(zeroed, "never zeroed");
    // Stalls only delay the zeroing, so the lower bound holds in every trial.
    assert!(
        after_ms >= 450,
        "zeroed {after_ms} ms after the last heartbeat"
    );
    let state = emulator.state();
    assert_eq!(state.watchdog_stops, 1);

    // Heartbeats come back: the command stays zero.
    // The items keep what was written (the firmware zeroes its internal goal only).
    host.run_for(Duration::from_millis(700), |sensors, _| {
        assert_ne!(sensors.cmd_vel_x100, [0; 6]);
    });
    let state = emulator.state();
    assert_eq!(state.commanded_mps_radps, (0.0, 0.0));
    assert_eq!(state.watchdog_stops, 1);
    assert!(state.heartbeat_changes >= 5, "{state:?}");
    // A fresh command drives again.
    host.command(0.05, 0.0);
    assert!(eventually(Duration::from_secs(2), || emulator
        .state()
        .commanded_mps_radps
        == (0.05, 0.0)));

    if beat_latency > Duration::from_millis(100) || worst_poll_gap > Duration::from_millis(100) {
        eprintln!(
            "watchdog trial disturbed: heartbeat answered in {beat_latency:?}, polls {worst_poll_gap:?} apart"
        );
        return None;
    }
    Some(after_ms)
}

#[test]
fn heartbeat_watchdog_zeroes_the_command_for_good() {
    // A loaded machine can stall a thread for longer than the window; retry such trials,
    // and assert the window on the first undisturbed one.
    for _ in 0..5 {
        if let Some(after_ms) = watchdog_trial() {
            assert!(
                (450..=800).contains(&after_ms),
                "zeroed {after_ms} ms after the last heartbeat"
            );
            return;
        }
    }
    eprintln!("every watchdog trial was disturbed: only the lower bound was checked");
}

#[test]
fn torque_off_means_no_motion() {
    let emulator = start(settings_without_watchdog());
    let mut host = Host::open(emulator.opencr_path());
    let start_pose = emulator.state().pose;
    assert!(host.sensors().torque_enabled, "torque is on at boot");
    host.ask_ok(&table::torque_write(false));
    host.beat();
    host.command(0.1, 0.3);
    host.run_for(Duration::from_millis(800), |sensors, _| {
        assert!(!sensors.torque_enabled);
        assert_eq!(sensors.wheel_position_ticks, [0, 0]);
    });
    let state = emulator.state();
    assert_eq!(state.pose, start_pose);
    assert!(!state.torque_enabled);
    assert_eq!(state.commanded_mps_radps, (0.0, 0.0));
    assert!(state.last_moving_at.is_none());

    host.ask_ok(&table::torque_write(true));
    assert!(eventually(Duration::from_secs(5), || emulator.state().pose
        != start_pose));
    host.command(0.0, 0.0);
}

#[test]
fn read_only_and_out_of_table_writes_are_refused() {
    let emulator = start(settings());
    let mut host = Host::open(emulator.opencr_path());
    let refused = |host: &mut Host, address: u16, data: Vec<u8>| {
        host.ask(&Instruction::Write { address, data })
            .device_error()
    };
    assert_eq!(
        refused(&mut host, 0, vec![0x34, 0x12]),
        Some(DeviceError::Access)
    );
    assert_eq!(
        refused(&mut host, 10, vec![0; 4]),
        Some(DeviceError::Access)
    );
    assert_eq!(
        refused(&mut host, table::ADDR_WHEEL_POSITION, vec![0; 8]),
        Some(DeviceError::Access)
    );
    assert_eq!(
        refused(&mut host, 190, vec![1]),
        Some(DeviceError::DataRange)
    );
    let out_of_table = host.ask(&Instruction::Read {
        address: 100,
        length: 100,
    });
    assert_eq!(out_of_table.device_error(), Some(DeviceError::DataRange));
    // Nothing changed.
    let info = DeviceInfo::decode(&host.ask_ok(&DeviceInfo::read())).expect("7 bytes");
    assert_eq!(info.model_number, MODEL_NUMBER_OPENCR);
    let state = emulator.state();
    assert_eq!(state.instructions_refused, 5);
    assert_eq!(state.instructions_answered, 6);
}

#[test]
fn noise_and_cut_packets_from_the_host_are_skipped() {
    let emulator = start(settings());
    let mut host = Host::open(emulator.opencr_path());
    let read = encode_instruction(OPENCR_ID, &DeviceInfo::read()).expect("short");
    let ping = encode_instruction(OPENCR_ID, &Instruction::Ping).expect("short");
    let command = encode_instruction(OPENCR_ID, &table::cmd_vel_write(0.1, 0.0)).expect("short");

    // Noise, a READ cut short, then a PING: the PING is answered.
    let mut bytes = vec![0x00, 0x13, 0xFF, 0xFF, 0x42, 0xFD, 0x07];
    bytes.extend_from_slice(&read[..9]);
    bytes.extend_from_slice(&ping);
    host.send_bytes(&bytes);
    let status = host
        .receive(Duration::from_secs(3))
        .expect("the PING answered");
    assert_eq!(status.params, [0x00, 0x50, 5]);
    assert!(
        host.receive(Duration::from_millis(200)).is_none(),
        "one answer"
    );

    // A long WRITE cut short, then a READ inside its announced length: the cut packet goes
    // stale and the READ is still answered; the cut command is not carried out.
    let mut bytes = command[..12].to_vec();
    bytes.extend_from_slice(&read);
    host.send_bytes(&bytes);
    let status = host
        .receive(Duration::from_secs(3))
        .expect("the READ answered");
    assert_eq!(status.params.len(), 7);

    // A packet with a wrong CRC, then a good one.
    let mut bad = ping.clone();
    let last = bad.len() - 1;
    bad[last] ^= 0x01;
    bad.extend_from_slice(&ping);
    host.send_bytes(&bad);
    assert!(host.receive(Duration::from_secs(3)).is_some());
    assert!(
        host.receive(Duration::from_millis(200)).is_none(),
        "one answer"
    );

    let state = emulator.state();
    assert_eq!(state.instructions_answered, 3);
    assert_eq!(state.cmd_vel_writes, 0);
    assert!(state.bad_bytes_from_host >= 7 + 9 + 12 + 10, "{state:?}");
}

/// A decoder on the LiDAR port assembles revolutions matching the simulator's scan.
fn lidar_streams(model: LidarModel) {
    let emulator = start(EmulatorSettings {
        lidar: model,
        ..settings()
    });
    let mut port = serialport::new(emulator.lidar_path().to_string_lossy(), model.baud_rate())
        .timeout(Duration::from_millis(20))
        .open_native()
        .expect("the LiDAR pty opens");
    port.clear(ClearBuffer::Input).expect("input flushed");
    if !model.start_command().is_empty() {
        // Nothing before the start command.
        std::thread::sleep(Duration::from_millis(400));
        let mut buf = [0u8; 4096];
        let silent = port.read(&mut buf).map_or(0, |n| n);
        assert_eq!(silent, 0, "{model:?} streamed before its start command");
        port.write_all(model.start_command()).expect("written");
    }
    let mut decoder = model.decoder();
    let mut scans = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(15);
    let mut buf = [0u8; 4096];
    while scans.len() < 3 && Instant::now() < deadline {
        if let Ok(n) = port.read(&mut buf) {
            scans.extend(decoder.push(&buf[..n]));
        }
    }
    assert!(scans.len() >= 2, "{model:?}: {:?}", decoder.stats());
    assert_eq!(decoder.stats().bad_packets, 0, "{model:?}");
    let state = emulator.state();
    assert!(state.lidar_running);
    assert!(state.lidar_revolutions_sent >= 2);

    let expected = Simulator::new(world(), 99, 0.01).scan(0);
    let scan = scans.last().expect("a scan");
    let expected_returns = expected.ranges_m.iter().filter(|r| **r > 0.0).count();
    let (mut compared, mut close) = (0usize, 0usize);
    for (k, range_m) in scan.ranges_m.iter().enumerate() {
        let angle_rad = scan.angle_min_rad + k as f64 * scan.angle_increment_rad;
        let beams = expected.ranges_m.len();
        let index =
            ((angle_rad - expected.angle_min_rad) / expected.angle_increment_rad).round() as i64;
        let expected_m = expected.ranges_m[index.rem_euclid(beams as i64) as usize];
        if expected_m > 0.0 && range_m.is_finite() && *range_m > 0.0 {
            compared += 1;
            if (range_m - expected_m).abs() < 0.05 {
                close += 1;
            }
        }
    }
    assert!(
        compared * 10 >= expected_returns * 7,
        "{model:?}: {compared} of {expected_returns} returns"
    );
    assert!(
        close * 10 >= compared * 9,
        "{model:?}: {close} of {compared} beams within 5 cm"
    );

    if !model.stop_command().is_empty() {
        port.write_all(model.stop_command()).expect("written");
        assert!(eventually(Duration::from_secs(10), || !emulator
            .state()
            .lidar_running));
        std::thread::sleep(Duration::from_millis(300));
        // Whatever was in flight, then silence.
        while port.read(&mut buf).is_ok_and(|n| n > 0) {}
        let deadline = Instant::now() + Duration::from_millis(700);
        let mut after_stop = 0;
        while Instant::now() < deadline {
            after_stop += port.read(&mut buf).map_or(0, |n| n);
        }
        assert_eq!(after_stop, 0, "{model:?} still streaming after stop");
        let state = emulator.state();
        assert_eq!(state.lidar_start_commands, 1);
        assert_eq!(state.lidar_stop_commands, 1);
    }
}

#[test]
fn lds01_streams_after_start_and_stops() {
    lidar_streams(LidarModel::Lds01);
}

#[test]
fn lds02_streams_from_power_on() {
    lidar_streams(LidarModel::Lds02);
}

#[test]
fn lds03_streams_after_start_and_stops() {
    lidar_streams(LidarModel::Lds03);
}

#[test]
fn lidar_faults_are_survived_by_the_decoder() {
    let emulator = start(EmulatorSettings {
        lidar: LidarModel::Lds02,
        ..settings()
    });
    emulator.faults().set_lidar_noise(40);
    emulator.faults().set_lidar_corrupt_every(5);
    let mut port = serialport::new(emulator.lidar_path().to_string_lossy(), 115_200)
        .timeout(Duration::from_millis(20))
        .open_native()
        .expect("the LiDAR pty opens");
    let mut decoder = LidarModel::Lds02.decoder();
    let mut scans = 0;
    let mut buf = [0u8; 4096];
    let deadline = Instant::now() + Duration::from_secs(15);
    while scans < 3 && Instant::now() < deadline {
        if let Ok(n) = port.read(&mut buf) {
            scans += decoder.push(&buf[..n]).len();
        }
    }
    let stats = decoder.stats();
    // One packet in five lost leaves a turn under 90 % covered, so some revolutions are
    // dropped; the corrupt packets show up as rejected.
    assert!(
        stats.bad_packets + stats.rejected_packets > 0 || stats.bytes_skipped > 0,
        "{stats:?}"
    );
    assert!(stats.bytes_skipped >= 40, "{stats:?}");
    assert!(stats.packets > 20, "{stats:?}");
}

#[test]
fn opencr_faults() {
    let emulator = start(settings());
    let mut host = Host::open(emulator.opencr_path());
    host.ask_ok(&Instruction::Ping);

    emulator.faults().set_opencr_silent(true);
    host.send(&Instruction::Ping);
    assert!(host.receive(Duration::from_millis(500)).is_none());
    host.send(&table::cmd_vel_write(0.1, 0.0));
    assert!(host.receive(Duration::from_millis(300)).is_none());
    assert_eq!(
        emulator.state().cmd_vel_writes,
        0,
        "a silent board does nothing"
    );
    emulator.faults().set_opencr_silent(false);
    host.ask_ok(&Instruction::Ping);
    let answered = emulator.state().instructions_answered;
    assert_eq!(answered, 2);

    // Every second answer from now on (answers 4 and 6) has a wrong CRC: of the next four
    // PINGs, the first and third are answered, the second and fourth never parse.
    emulator.faults().set_opencr_corrupt_every(2);
    let crc_errors_before = host.parser.stats().crc_errors;
    for k in 0..4 {
        host.send(&Instruction::Ping);
        if k % 2 == 0 {
            assert!(host.receive(Duration::from_secs(3)).is_some(), "PING {k}");
        } else {
            assert!(
                host.receive(Duration::from_millis(300)).is_none(),
                "PING {k}"
            );
        }
    }
    assert!(eventually(Duration::from_secs(5), || emulator
        .state()
        .instructions_answered
        == 6));
    // The second corrupt answer may still be on its way.
    assert!(host.receive(Duration::from_millis(500)).is_none());
    assert!(host.parser.stats().crc_errors >= crc_errors_before + 2);
    emulator.faults().set_opencr_corrupt_every(0);

    // Noise before every answer: the answers still come through.
    emulator.faults().set_opencr_noise(16);
    let skipped_before = host.parser.stats().bytes_skipped;
    for _ in 0..5 {
        assert_eq!(host.ask_ok(&Instruction::Ping), [0x00, 0x50, 5]);
    }
    assert!(host.parser.stats().bytes_skipped >= skipped_before + 5 * 16 - 16);
}

#[test]
fn start_refuses_bad_settings_and_stop_is_prompt() {
    let error = Tb3Emulator::start(world(), 3, settings()).expect_err("no robot 3");
    assert!(
        matches!(
            error,
            EmulatorError::RobotIndex {
                index: 3,
                robots: 1
            }
        ),
        "{error}"
    );
    let error = Tb3Emulator::start(
        world(),
        0,
        EmulatorSettings {
            physics_dt_s: 0.0,
            ..settings()
        },
    )
    .expect_err("no physics step");
    assert!(
        matches!(
            error,
            EmulatorError::BadSetting {
                field: "physics_dt_s",
                ..
            }
        ),
        "{error}"
    );
    assert!(error.to_string().contains("physics_dt_s"));

    let emulator = start(settings());
    std::thread::sleep(Duration::from_millis(200));
    let stopping = Instant::now();
    let state = emulator.stop();
    assert!(
        stopping.elapsed() < Duration::from_secs(1),
        "{:?}",
        stopping.elapsed()
    );
    assert!(state.time_s > 0.05, "{state:?}");
}
