//! The OpenCR firmware as the emulator plays it, with no I/O: the control table with its
//! access rules, the instructions Dynamixel2Arduino's slave answers (PING, READ, WRITE), the
//! command clamps, the heartbeat watchdog, and the physics step that turns the held command
//! into simulated motion and wheel ticks.
//!
//! The facts follow ROBOTIS's OpenCR firmware (`turtlebot3.cpp`,
//! `turtlebot3_motor_driver.cpp`, Dynamixel2Arduino `utility/slave.cpp`).

use crate::{EmulatorSettings, EmulatorState};
use fleet_sim::sim::Simulator;
use proto::burger::{FIRMWARE_MAX_ANGULAR_RADPS, FIRMWARE_MAX_LINEAR_MPS};
use std::f64::consts::TAU;
use std::time::{Duration, Instant};
use tb3_hw::dxl::{
    encode_status, error_byte, DeviceError, DxlError, Instruction, InstructionPacket, BROADCAST_ID,
    INST_PING,
};
use tb3_hw::odometry::{TICKS_PER_REVOLUTION, WHEEL_RADIUS_M, WHEEL_SEPARATION_M};
use tb3_hw::table::{
    Sensors, ADDR_CMD_VEL, ADDR_DEBUG_MODE, ADDR_FIRMWARE_VERSION, ADDR_HEARTBEAT, ADDR_ID,
    ADDR_IMU_CALIBRATION, ADDR_MODEL_INFO, ADDR_MODEL_NUMBER, ADDR_PROFILE_ACCELERATION,
    ADDR_TORQUE_ENABLE, OPENCR_ID, READ_START, WHEEL_VELOCITY_UNIT_MPS,
};

/// One past the last control-table byte (the right profile acceleration ends at 181).
pub(crate) const TABLE_END: usize = 182;
/// Address of the protocol version byte (reads 2).
const ADDR_PROTOCOL_VERSION: u16 = 9;
/// The firmware's wheel goal-velocity factor: m/s of rim speed to XL430 units
/// (`turtlebot3_motor_driver.cpp:19-26`).
const GOAL_VELOCITY_UNITS_PER_MPS: f64 = 1263.632956882;
/// The firmware clamps each wheel's goal velocity to +-337 units (`:222-241`).
const GOAL_VELOCITY_LIMIT_UNITS: f64 = 337.0;
/// The wheel rim speed that clamp allows, m/s (about 0.267).
const WHEEL_LIMIT_MPS: f64 = GOAL_VELOCITY_LIMIT_UNITS / GOAL_VELOCITY_UNITS_PER_MPS;
/// Battery percentage is linear between these voltages (firmware `:682-698`).
const BATTERY_EMPTY_V: f64 = 10.5;
const BATTERY_FULL_V: f64 = 12.3;
/// An accelerometer at rest reads +1 g upwards.
const GRAVITY_MPS2: f32 = 9.806_65;

/// Who may write an item.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Access {
    ReadOnly,
    ReadWrite,
}

/// One registered control-table item.
#[derive(Clone, Copy, Debug)]
struct Item {
    address: u16,
    size: u16,
    access: Access,
}

impl Item {
    const fn ro(address: u16, size: u16) -> Self {
        Self {
            address,
            size,
            access: Access::ReadOnly,
        }
    }

    const fn rw(address: u16, size: u16) -> Self {
        Self {
            address,
            size,
            access: Access::ReadWrite,
        }
    }

    fn start(&self) -> usize {
        usize::from(self.address)
    }

    fn end(&self) -> usize {
        usize::from(self.address) + usize::from(self.size)
    }

    /// Whether the range `[start, end)` holds the whole item (Dynamixel2Arduino reads and
    /// writes only such items).
    fn inside(&self, start: usize, end: usize) -> bool {
        self.start() >= start && self.end() <= end
    }
}

/// The registered items (firmware `turtlebot3.cpp:127-189`). Bytes between them (8, 17,
/// 20..25, ...) are unregistered and read 0. Writable: debug mode, heartbeat, gyro
/// calibration, torque, cmd_vel, and the profile accelerations (read-write in the firmware,
/// stored here and otherwise without effect).
const ITEMS: &[Item] = &[
    Item::ro(ADDR_MODEL_NUMBER, 2),
    Item::ro(ADDR_MODEL_INFO, 4),
    Item::ro(ADDR_FIRMWARE_VERSION, 1),
    Item::ro(ADDR_ID, 1),
    Item::ro(ADDR_PROTOCOL_VERSION, 1),
    Item::ro(10, 4), // millis
    Item::rw(ADDR_DEBUG_MODE, 1),
    Item::ro(15, 1), // ROS2 connected
    Item::ro(16, 1), // manipulator connected
    Item::ro(18, 1), // device status
    Item::rw(ADDR_HEARTBEAT, 1),
    Item::ro(26, 1), // buttons and bumpers
    Item::ro(27, 1),
    Item::ro(28, 1),
    Item::ro(29, 1),
    Item::ro(42, 4), // battery voltage
    Item::ro(46, 4), // battery percentage
    Item::ro(50, 1), // sound
    Item::rw(ADDR_IMU_CALIBRATION, 1),
    Item::ro(60, 4), // gyro x, y, z
    Item::ro(64, 4),
    Item::ro(68, 4),
    Item::ro(72, 4), // acceleration x, y, z
    Item::ro(76, 4),
    Item::ro(80, 4),
    Item::ro(84, 4), // magnetometer x, y, z
    Item::ro(88, 4),
    Item::ro(92, 4),
    Item::ro(96, 4), // orientation w, x, y, z
    Item::ro(100, 4),
    Item::ro(104, 4),
    Item::ro(108, 4),
    Item::ro(120, 4), // current left, right
    Item::ro(124, 4),
    Item::ro(128, 4), // wheel velocity left, right
    Item::ro(132, 4),
    Item::ro(136, 4), // wheel position left, right
    Item::ro(140, 4),
    Item::rw(ADDR_TORQUE_ENABLE, 1),
    Item::rw(ADDR_CMD_VEL, 4), // linear x, y, z, angular x, y, z
    Item::rw(ADDR_CMD_VEL + 4, 4),
    Item::rw(ADDR_CMD_VEL + 8, 4),
    Item::rw(ADDR_CMD_VEL + 12, 4),
    Item::rw(ADDR_CMD_VEL + 16, 4),
    Item::rw(ADDR_CMD_VEL + 20, 4),
    Item::rw(ADDR_PROFILE_ACCELERATION, 4),
    Item::rw(ADDR_PROFILE_ACCELERATION + 4, 4),
];

/// The firmware's driven body velocity for the held command registers: each word x 0.01,
/// clamped to the firmware's limits (`turtlebot3.cpp:327-344,815-821`); nothing without
/// torque; then each wheel's rim speed v -+ omega x 0.080 clamped as the goal velocity is
/// (+-337 units, `turtlebot3_motor_driver.cpp:222-241`), which only bites when a large v and
/// a large omega are combined.
pub(crate) fn driven_velocity(cmd_vel_x100: &[i32; 6], torque_enabled: bool) -> (f64, f64) {
    if !torque_enabled {
        return (0.0, 0.0);
    }
    let v_mps = (f64::from(cmd_vel_x100[0]) * 0.01)
        .clamp(-FIRMWARE_MAX_LINEAR_MPS, FIRMWARE_MAX_LINEAR_MPS);
    let omega_radps = (f64::from(cmd_vel_x100[5]) * 0.01)
        .clamp(-FIRMWARE_MAX_ANGULAR_RADPS, FIRMWARE_MAX_ANGULAR_RADPS);
    let half_separation_m = WHEEL_SEPARATION_M / 2.0;
    let left_mps = v_mps - omega_radps * half_separation_m;
    let right_mps = v_mps + omega_radps * half_separation_m;
    if left_mps.abs() <= WHEEL_LIMIT_MPS && right_mps.abs() <= WHEEL_LIMIT_MPS {
        // Unsaturated: keep the clamped values exactly (no round trip through the wheels).
        return (v_mps, omega_radps);
    }
    let left_mps = left_mps.clamp(-WHEEL_LIMIT_MPS, WHEEL_LIMIT_MPS);
    let right_mps = right_mps.clamp(-WHEEL_LIMIT_MPS, WHEEL_LIMIT_MPS);
    (
        (left_mps + right_mps) / 2.0,
        (right_mps - left_mps) / WHEEL_SEPARATION_M,
    )
}

/// The firmware's writable registers.
#[derive(Clone, Debug)]
struct Registers {
    debug_mode: bool,
    heartbeat: u8,
    torque_enabled: bool,
    cmd_vel_x100: [i32; 6],
    profile_acceleration: [u32; 2],
}

/// Everything the three threads share: the simulator, the firmware state and the counters.
#[derive(Debug)]
pub(crate) struct Core {
    pub(crate) sim: Simulator,
    robot: usize,
    settings: EmulatorSettings,
    /// When the board "booted" (millis counts from here).
    boot: Instant,
    /// The IMU's yaw reference: the robot's heading at boot.
    start_yaw_rad: f64,
    regs: Registers,
    last_heartbeat_change: Instant,
    calibrating_until: Option<Instant>,
    /// The velocity the firmware drives, x100 as the cmd_vel items: set from the items when
    /// they are written, zeroed while the heartbeat is stale (`goal_velocity_from_cmd`).
    /// The items themselves keep what was written.
    goal_x100: [i32; 6],
    /// How long the answer to the last instruction waits: the firmware calibrates the gyro
    /// inside the write's callback, before it answers (and does nothing else meanwhile).
    answer_delay: Option<Duration>,
    /// Accumulated wheel positions in ticks, left and right (f64 so that slow motion is not
    /// lost to rounding at each step).
    ticks: [f64; 2],
    /// Rim speeds of the last physics step, left and right.
    wheel_mps: [f64; 2],
    /// The velocity the simulated robot actually moved with in the last step (zero once it
    /// has collided).
    actual_mps_radps: (f64, f64),
    commanded_mps_radps: (f64, f64),
    last_moving_at: Option<Instant>,
    heartbeat_changes: u64,
    watchdog_stops: u64,
    calibrations: u64,
    instructions_answered: u64,
    instructions_refused: u64,
    cmd_vel_writes: u64,
    pub(crate) bad_bytes_from_host: u64,
    pub(crate) opencr_bytes_dropped: u64,
    pub(crate) lidar_running: bool,
    pub(crate) lidar_revolutions_sent: u64,
    pub(crate) lidar_start_commands: u64,
    pub(crate) lidar_stop_commands: u64,
    pub(crate) lidar_bytes_dropped: u64,
}

impl Core {
    pub(crate) fn new(sim: Simulator, robot: usize, settings: EmulatorSettings) -> Self {
        let now = Instant::now();
        let start_yaw_rad = sim.robots[robot].pose.theta_rad;
        Self {
            sim,
            robot,
            settings,
            boot: now,
            start_yaw_rad,
            // The firmware enables torque at boot (`turtlebot3.cpp:531-566`).
            regs: Registers {
                debug_mode: false,
                heartbeat: 0,
                torque_enabled: true,
                cmd_vel_x100: [0; 6],
                profile_acceleration: [0; 2],
            },
            last_heartbeat_change: now,
            calibrating_until: None,
            goal_x100: [0; 6],
            answer_delay: None,
            ticks: [0.0; 2],
            wheel_mps: [0.0; 2],
            actual_mps_radps: (0.0, 0.0),
            commanded_mps_radps: (0.0, 0.0),
            last_moving_at: None,
            heartbeat_changes: 0,
            watchdog_stops: 0,
            calibrations: 0,
            instructions_answered: 0,
            instructions_refused: 0,
            cmd_vel_writes: 0,
            bad_bytes_from_host: 0,
            opencr_bytes_dropped: 0,
            lidar_running: false,
            lidar_revolutions_sent: 0,
            lidar_start_commands: 0,
            lidar_stop_commands: 0,
            lidar_bytes_dropped: 0,
        }
    }

    fn calibrating(&self, now: Instant) -> bool {
        self.calibrating_until.is_some_and(|until| now < until)
    }

    /// The 172-byte sensor block's values now.
    pub(crate) fn sensors(&self, now: Instant) -> Sensors {
        let pose = self.sim.robots[self.robot].pose;
        let yaw_rad = proto::wrap_angle(pose.theta_rad - self.start_yaw_rad);
        let half_yaw_rad = yaw_rad / 2.0;
        let battery_v = self.settings.battery_v;
        let battery_fraction =
            ((battery_v - BATTERY_EMPTY_V) / (BATTERY_FULL_V - BATTERY_EMPTY_V)).clamp(0.0, 1.0);
        // Wrapping: millis is a u32 that rolls over after 49.7 days.
        let uptime_ms = now.saturating_duration_since(self.boot).as_millis() as u32;
        let ticks = self.ticks.map(|t| t.round() as i64 as i32);
        Sensors {
            uptime_ms,
            device_status: 0,
            heartbeat: self.regs.heartbeat,
            battery_voltage_cv: (battery_v.max(0.0) * 100.0).round() as u32,
            battery_percentage_x100: (battery_fraction * 10_000.0).round() as u32,
            gyro_radps: [0.0, 0.0, self.actual_mps_radps.1 as f32],
            accel_mps2: [0.0, 0.0, GRAVITY_MPS2],
            orientation_wxyz: [
                half_yaw_rad.cos() as f32,
                0.0,
                0.0,
                half_yaw_rad.sin() as f32,
            ],
            wheel_velocity_0229rpm: self
                .wheel_mps
                .map(|mps| (mps / WHEEL_VELOCITY_UNIT_MPS).round() as i32),
            wheel_position_ticks: ticks,
            torque_enabled: self.regs.torque_enabled,
            cmd_vel_x100: self.regs.cmd_vel_x100,
        }
    }

    /// The whole control table as it reads now (registered items; other bytes 0).
    fn image(&self, now: Instant) -> [u8; TABLE_END] {
        let mut image = [0u8; TABLE_END];
        let mut put = |address: u16, bytes: &[u8]| {
            let at = usize::from(address);
            image[at..at + bytes.len()].copy_from_slice(bytes);
        };
        put(ADDR_MODEL_NUMBER, &self.settings.model_number.to_le_bytes());
        put(ADDR_MODEL_INFO, &self.settings.model_info.to_le_bytes());
        put(ADDR_FIRMWARE_VERSION, &[self.settings.firmware_version]);
        put(ADDR_ID, &[OPENCR_ID]);
        put(ADDR_PROTOCOL_VERSION, &[2]);
        put(READ_START, &self.sensors(now).encode());
        // Items the sensor block's struct does not hold.
        put(ADDR_DEBUG_MODE, &[u8::from(self.regs.debug_mode)]);
        put(ADDR_IMU_CALIBRATION, &[u8::from(self.calibrating(now))]);
        put(
            ADDR_PROFILE_ACCELERATION,
            &self.regs.profile_acceleration[0].to_le_bytes(),
        );
        put(
            ADDR_PROFILE_ACCELERATION + 4,
            &self.regs.profile_acceleration[1].to_le_bytes(),
        );
        image
    }

    /// READ: the bytes of every item wholly inside the range; everything else 0.
    fn read(&self, address: u16, length: u16, now: Instant) -> Result<Vec<u8>, DeviceError> {
        let start = usize::from(address);
        let end = start + usize::from(length);
        if end > TABLE_END {
            return Err(DeviceError::DataRange);
        }
        let image = self.image(now);
        let mut data = vec![0u8; usize::from(length)];
        for item in ITEMS.iter().filter(|item| item.inside(start, end)) {
            data[item.start() - start..item.end() - start]
                .copy_from_slice(&image[item.start()..item.end()]);
        }
        Ok(data)
    }

    /// WRITE: every item the data wholly covers, or nothing if one of them is read-only.
    fn write(&mut self, address: u16, data: &[u8], now: Instant) -> Result<(), DeviceError> {
        let start = usize::from(address);
        let end = start + data.len();
        if end > TABLE_END {
            return Err(DeviceError::DataRange);
        }
        let covered: Vec<&Item> = ITEMS
            .iter()
            .filter(|item| item.inside(start, end))
            .collect();
        if covered.iter().any(|item| item.access == Access::ReadOnly) {
            return Err(DeviceError::Access);
        }
        let mut wrote_cmd_vel = false;
        for item in covered {
            let bytes = &data[item.start() - start..item.end() - start];
            let word = || {
                let mut le = [0u8; 4];
                le.copy_from_slice(bytes);
                u32::from_le_bytes(le)
            };
            match item.address {
                ADDR_DEBUG_MODE => self.regs.debug_mode = bytes[0] != 0,
                ADDR_HEARTBEAT => {
                    // The watchdog looks for a change, not for a write.
                    if bytes[0] != self.regs.heartbeat {
                        self.heartbeat_changes += 1;
                        self.last_heartbeat_change = now;
                    }
                    self.regs.heartbeat = bytes[0];
                }
                // Only a 1 starts a calibration.
                ADDR_IMU_CALIBRATION if bytes[0] == 1 => {
                    self.calibrations += 1;
                    let calibration = Duration::from_millis(self.settings.calibration_ms);
                    self.calibrating_until = Some(now + calibration);
                    self.answer_delay = Some(calibration);
                }
                ADDR_TORQUE_ENABLE => self.regs.torque_enabled = bytes[0] != 0,
                a if (ADDR_CMD_VEL..ADDR_CMD_VEL + 24).contains(&a) => {
                    let k = usize::from((a - ADDR_CMD_VEL) / 4);
                    self.regs.cmd_vel_x100[k] = word() as i32;
                    self.goal_x100[k] = word() as i32;
                    wrote_cmd_vel = true;
                }
                a if a == ADDR_PROFILE_ACCELERATION || a == ADDR_PROFILE_ACCELERATION + 4 => {
                    let k = usize::from((a - ADDR_PROFILE_ACCELERATION) / 4);
                    self.regs.profile_acceleration[k] = word();
                }
                _ => {}
            }
        }
        if wrote_cmd_vel {
            self.cmd_vel_writes += 1;
        }
        Ok(())
    }

    /// The status packet answering `packet`, or `None` when the OpenCR would stay silent
    /// (another ID, or a broadcast READ or WRITE, which the firmware does not answer).
    pub(crate) fn answer(&mut self, packet: &InstructionPacket, now: Instant) -> Option<Vec<u8>> {
        let addressed = packet.id == OPENCR_ID;
        // Protocol 2.0 devices answer a broadcast PING; nothing else broadcast.
        let broadcast_ping = packet.id == BROADCAST_ID && packet.code == INST_PING;
        if !addressed && !broadcast_ping {
            return None;
        }
        let result = match packet.instruction() {
            Ok(Instruction::Ping) => {
                let mut params = self.settings.model_number.to_le_bytes().to_vec();
                params.push(self.settings.firmware_version);
                Ok(params)
            }
            Ok(Instruction::Read { address, length }) => self.read(address, length, now),
            Ok(Instruction::Write { address, data }) => {
                self.write(address, &data, now).map(|()| Vec::new())
            }
            Err(DxlError::UnsupportedInstruction { .. }) => Err(DeviceError::Instruction),
            Err(DxlError::MalformedParams { .. } | DxlError::TooLong { .. }) => {
                Err(DeviceError::DataLength)
            }
        };
        let (error, params) = match result {
            Ok(params) => (None, params),
            Err(error) => (Some(error), Vec::new()),
        };
        let encoded = match encode_status(OPENCR_ID, error_byte(error, false), &params) {
            Ok(encoded) => encoded,
            Err(error) => {
                tracing::warn!(%error, "tb3 emulator: cannot encode a status packet");
                return None;
            }
        };
        self.instructions_answered += 1;
        if error.is_some() {
            self.instructions_refused += 1;
        }
        Some(encoded)
    }

    /// How long the OpenCR thread holds the answer it just got from [`Self::answer`].
    pub(crate) fn take_answer_delay(&mut self) -> Option<Duration> {
        self.answer_delay.take()
    }

    /// One physics step of `physics_dt_s`: the firmware's watchdog and clamps, then the
    /// simulator, then the wheel encoders from the motion that actually happened.
    pub(crate) fn step(&mut self, now: Instant) {
        if self.calibrating_until.is_some_and(|until| now >= until) {
            self.calibrating_until = None;
        }
        let heartbeat_timeout = Duration::from_millis(self.settings.heartbeat_timeout_ms);
        let heartbeat_stale =
            now.saturating_duration_since(self.last_heartbeat_change) >= heartbeat_timeout;
        // While the heartbeat is stale the firmware zeroes the velocity it drives
        // (`goal_velocity_from_cmd`, in `TurtleBot3Core::run`), not the cmd_vel items, which
        // keep what was written: the command is gone for good, fresh heartbeats do not bring
        // it back, and only a new cmd_vel write does.
        if !self.regs.debug_mode && heartbeat_stale && self.goal_x100 != [0; 6] {
            self.goal_x100 = [0; 6];
            self.watchdog_stops += 1;
            tracing::debug!("tb3 emulator: heartbeat watchdog zeroed the command");
        }
        let (v_mps, omega_radps) = driven_velocity(&self.goal_x100, self.regs.torque_enabled);
        self.commanded_mps_radps = (v_mps, omega_radps);
        self.sim.set_command(self.robot, v_mps, omega_radps);
        // A collided robot holds (0, 0) whatever is commanded.
        let (actual_v_mps, actual_omega_radps) = self.sim.robots[self.robot].command;
        self.sim.step();

        let dt_s = self.sim.physics_dt_s();
        let half_separation_m = WHEEL_SEPARATION_M / 2.0;
        let left_mps = actual_v_mps - actual_omega_radps * half_separation_m;
        let right_mps = actual_v_mps + actual_omega_radps * half_separation_m;
        let ticks_per_m = f64::from(TICKS_PER_REVOLUTION) / (TAU * WHEEL_RADIUS_M);
        // Both counts increase driving forward (the right motor runs in reverse drive mode).
        self.ticks[0] += left_mps * dt_s * ticks_per_m;
        self.ticks[1] += right_mps * dt_s * ticks_per_m;
        self.wheel_mps = [left_mps, right_mps];
        self.actual_mps_radps = (actual_v_mps, actual_omega_radps);
        if actual_v_mps != 0.0 || actual_omega_radps != 0.0 {
            self.last_moving_at = Some(now);
        }
    }

    /// A snapshot for [`crate::Tb3Emulator::state`].
    pub(crate) fn state(&self) -> EmulatorState {
        let robot = &self.sim.robots[self.robot];
        EmulatorState {
            time_s: self.sim.time_s,
            pose: robot.pose,
            collided: robot.collided,
            min_clearance_m: robot.min_clearance_m,
            path_length_m: robot.path_length_m,
            torque_enabled: self.regs.torque_enabled,
            commanded_mps_radps: self.commanded_mps_radps,
            last_moving_at: self.last_moving_at,
            heartbeat_changes: self.heartbeat_changes,
            watchdog_stops: self.watchdog_stops,
            calibrations: self.calibrations,
            instructions_answered: self.instructions_answered,
            instructions_refused: self.instructions_refused,
            bad_bytes_from_host: self.bad_bytes_from_host,
            lidar_running: self.lidar_running,
            lidar_revolutions_sent: self.lidar_revolutions_sent,
            lidar_start_commands: self.lidar_start_commands,
            lidar_stop_commands: self.lidar_stop_commands,
            cmd_vel_writes: self.cmd_vel_writes,
            wheel_ticks: self.ticks.map(|t| t.round() as i64 as i32),
            opencr_bytes_dropped: self.opencr_bytes_dropped,
            lidar_bytes_dropped: self.lidar_bytes_dropped,
        }
    }

    /// The scan the LiDAR sees now, resampled (if the world's beams do not start at 0) onto
    /// the counter-clockwise grid from 0 that the encoders take.
    pub(crate) fn scan_from_zero(&mut self) -> Vec<f32> {
        let scan = self.sim.scan(self.robot);
        let beams = scan.ranges_m.len();
        if scan.angle_min_rad == 0.0 || beams == 0 || scan.angle_increment_rad <= 0.0 {
            return scan.ranges_m;
        }
        (0..beams)
            .map(|k| {
                let angle_rad = k as f64 * scan.angle_increment_rad;
                let source =
                    ((angle_rad - scan.angle_min_rad) / scan.angle_increment_rad).round() as i64;
                scan.ranges_m[source.rem_euclid(beams as i64) as usize]
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fleet_sim::world::World;
    use std::path::Path;
    use tb3_hw::dxl::{Packet, Parser, StatusPacket};
    use tb3_hw::table;

    fn core() -> Core {
        let world = World::from_toml(
            Path::new("t.toml"),
            r#"
name = "t"
[[obstacles]]
kind = "circle"
center = [2.0, 0.0]
radius = 0.2
[[robots]]
id = "a"
start = [0.0, 0.0, 0.0]
goal = [1.0, 0.0]
"#,
        )
        .expect("a valid world");
        Core::new(
            Simulator::new(world, 1, 0.01),
            0,
            EmulatorSettings::default(),
        )
    }

    fn ask(core: &mut Core, instruction: Instruction) -> StatusPacket {
        let bytes = tb3_hw::dxl::encode_instruction(OPENCR_ID, &instruction).expect("short");
        let packets = Parser::new().push(&bytes);
        let Some(Packet::Instruction(packet)) = packets.first() else {
            panic!("no instruction parsed");
        };
        let answer = core.answer(packet, Instant::now()).expect("an answer");
        match Parser::new().push(&answer).first() {
            Some(Packet::Status(status)) => status.clone(),
            other => panic!("not a status: {other:?}"),
        }
    }

    #[test]
    fn items_do_not_overlap_and_fit_the_table() {
        for pair in ITEMS.windows(2) {
            assert!(pair[0].end() <= pair[1].start(), "{pair:?}");
        }
        assert_eq!(ITEMS.last().map(Item::end), Some(TABLE_END));
    }

    #[test]
    fn partial_items_read_zero_and_whole_ones_read_their_value() {
        let mut core = core();
        // Model number 0x5000 is at 0..2: reading 1..3 covers neither it nor model info.
        let status = ask(
            &mut core,
            Instruction::Read {
                address: 1,
                length: 2,
            },
        );
        assert_eq!(status.result(), Ok(&[0u8, 0][..]));
        let status = ask(
            &mut core,
            Instruction::Read {
                address: 7,
                length: 3,
            },
        );
        assert_eq!(status.result(), Ok(&[200u8, 0, 2][..]));
    }

    #[test]
    fn writes_change_only_writable_items() {
        let mut core = core();
        // Heartbeat (19, writable) and device status (18, read-only) together: refused whole.
        let status = ask(
            &mut core,
            Instruction::Write {
                address: 18,
                data: vec![0, 7],
            },
        );
        assert_eq!(status.device_error(), Some(DeviceError::Access));
        assert_eq!(core.regs.heartbeat, 0);
        // A write covering only part of cmd_vel's first word and nothing else: no change.
        let status = ask(
            &mut core,
            Instruction::Write {
                address: ADDR_CMD_VEL + 1,
                data: vec![1, 1],
            },
        );
        assert_eq!(status.device_error(), None);
        assert_eq!(core.regs.cmd_vel_x100, [0; 6]);
        let status = ask(&mut core, table::cmd_vel_write(0.1, -0.5));
        assert_eq!(status.device_error(), None);
        assert_eq!(core.regs.cmd_vel_x100, [10, 0, 0, 0, 0, -50]);
        let status = ask(
            &mut core,
            Instruction::Write {
                address: 181,
                data: vec![0, 0],
            },
        );
        assert_eq!(status.device_error(), Some(DeviceError::DataRange));
        let state = core.state();
        assert_eq!(state.instructions_answered, 4);
        assert_eq!(state.instructions_refused, 2);
        assert_eq!(state.cmd_vel_writes, 1);
    }

    #[test]
    fn clamps_and_wheel_saturation() {
        let words = |v: i32, w: i32| [v, 0, 0, 0, 0, w];
        assert_eq!(driven_velocity(&words(12, 0), true), (0.12, 0.0));
        assert_eq!(
            driven_velocity(&words(100, 0), true),
            (FIRMWARE_MAX_LINEAR_MPS, 0.0)
        );
        assert_eq!(
            driven_velocity(&words(0, -500), true),
            (0.0, -FIRMWARE_MAX_ANGULAR_RADPS)
        );
        assert_eq!(driven_velocity(&words(10, 10), false), (0.0, 0.0));
        // Full speed and full turn: the outer wheel saturates at 337 units.
        let (v, w) = driven_velocity(&words(100, 500), true);
        let right = v + w * 0.08;
        let left = v - w * 0.08;
        assert!((right - WHEEL_LIMIT_MPS).abs() < 1e-12, "{v} {w}");
        assert!(left.abs() < 1e-12, "{v} {w}");
    }

    #[test]
    fn ticks_follow_the_motion() {
        let mut core = core();
        let now = Instant::now();
        core.write(ADDR_HEARTBEAT, &[1], now).expect("writable");
        core.write(ADDR_CMD_VEL, &table::cmd_vel_bytes(0.1, 0.0), now)
            .expect("writable");
        for _ in 0..100 {
            core.step(now);
        }
        let ticks = core.sensors(now).wheel_position_ticks;
        // 0.1 m of rim travel.
        let expected = 0.1 / (TAU * WHEEL_RADIUS_M) * 4096.0;
        assert!((f64::from(ticks[0]) - expected).abs() <= 1.0, "{ticks:?}");
        assert_eq!(ticks[0], ticks[1]);
        assert!((core.sim.robots[0].pose.x_m - 0.1).abs() < 1e-9);
    }
}
