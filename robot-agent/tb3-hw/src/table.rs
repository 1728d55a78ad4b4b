//! The OpenCR control table (firmware `libraries/turtlebot3_ros2`, as `turtlebot3_node` reads
//! it: `turtlebot3_node/include/turtlebot3_node/control_table.hpp:42-107`; firmware
//! `src/turtlebot3/turtlebot3.cpp:127-189,379-453`). All values are little-endian.
//!
//! `turtlebot3_node` reads the whole sensor block with one READ of [`READ_LEN`] bytes at
//! [`READ_START`] every 50 ms (`src/turtlebot3.cpp:69-73,232-246`); [`Sensors::decode`] decodes
//! that block. Commands are WRITEs: [`cmd_vel_bytes`] at [`ADDR_CMD_VEL`], the heartbeat at
//! [`ADDR_HEARTBEAT`], torque at [`ADDR_TORQUE_ENABLE`].

use crate::dxl::Instruction;
use thiserror::Error;

/// u16, read-only: the model number, [`MODEL_NUMBER_OPENCR`].
pub const ADDR_MODEL_NUMBER: u16 = 0;
/// u32, read-only: the model information, [`MODEL_INFO_BURGER`] for a Burger.
pub const ADDR_MODEL_INFO: u16 = 2;
/// u8, read-only: the firmware version.
pub const ADDR_FIRMWARE_VERSION: u16 = 6;
/// u8, read-only: the board's DYNAMIXEL ID (200).
pub const ADDR_ID: u16 = 7;
/// u32, read-only: milliseconds since the board booted.
pub const ADDR_MILLIS: u16 = 10;
/// u8 (bool), read-write: debug mode; while set, the firmware skips the heartbeat check.
pub const ADDR_DEBUG_MODE: u16 = 14;
/// i8, read-only: device status, 0 running, -1 motors missing.
pub const ADDR_DEVICE_STATUS: u16 = 18;
/// u8, read-write: heartbeat. If it does not change for 500 ms the firmware zeroes the
/// commanded velocity (firmware `turtlebot3.cpp:107,943-968,615-620`).
pub const ADDR_HEARTBEAT: u16 = 19;
/// u32, read-only: battery voltage in volts x 100.
pub const ADDR_BATTERY_VOLTAGE: u16 = 42;
/// u32, read-only: battery charge in percent x 100 (linear over 10.5-12.3 V).
pub const ADDR_BATTERY_PERCENTAGE: u16 = 46;
/// u8 (bool), read-write: write 1 to recalibrate the gyro (takes up to 5 s).
pub const ADDR_IMU_CALIBRATION: u16 = 59;
/// 3 x f32, read-only: angular velocity x, y, z in rad/s.
pub const ADDR_GYRO: u16 = 60;
/// 3 x f32, read-only: linear acceleration x, y, z in m/s^2.
pub const ADDR_ACCEL: u16 = 72;
/// 3 x f32, read-only: magnetometer x, y, z (raw x 15e-8; the unit is unconfirmed).
pub const ADDR_MAGNETOMETER: u16 = 84;
/// 4 x f32, read-only: orientation quaternion w, x, y, z.
pub const ADDR_ORIENTATION: u16 = 96;
/// 2 x i32, read-only: motor current left, right.
pub const ADDR_CURRENT: u16 = 120;
/// 2 x i32, read-only: wheel velocity left, right, in units of 0.229 rpm.
pub const ADDR_WHEEL_VELOCITY: u16 = 128;
/// 2 x i32, read-only: wheel position left, right, in encoder ticks (4096 per revolution).
pub const ADDR_WHEEL_POSITION: u16 = 136;
/// u8 (bool), read-write: motor torque enable.
pub const ADDR_TORQUE_ENABLE: u16 = 149;
/// 6 x i32, read-write: commanded linear x, y, z and angular x, y, z, each x 100.
pub const ADDR_CMD_VEL: u16 = 150;
/// 2 x u32, read-write: profile acceleration left, right (the last items of the read block).
pub const ADDR_PROFILE_ACCELERATION: u16 = 174;

/// The model number the OpenCR reports at [`ADDR_MODEL_NUMBER`].
pub const MODEL_NUMBER_OPENCR: u16 = 0x5000;
/// The model information of a Burger at [`ADDR_MODEL_INFO`] (firmware `turtlebot3.cpp:32-60`).
pub const MODEL_INFO_BURGER: u32 = 1;
/// The firmware version of the OpenCR snapshot read (`include/turtlebot3/turtlebot3.h:39`);
/// other versions may work, this is what was checked.
pub const FIRMWARE_VERSION_CHECKED: u8 = 5;
/// The board's DYNAMIXEL ID (`turtlebot3_node` `src/turtlebot3.cpp:54`).
pub const OPENCR_ID: u8 = 200;

/// First address of the sensor block `turtlebot3_node` polls.
pub const READ_START: u16 = ADDR_MILLIS;
/// Length of the sensor block: millis (10) through the right profile acceleration (178..181).
pub const READ_LEN: u16 = 172;
/// Bytes of the device-information block at address 0: model number, model info, firmware.
pub const INFO_LEN: u16 = 7;
/// Length of the `cmd_vel` write: six i32.
pub const CMD_VEL_LEN: usize = 24;

/// Errors decoding control-table blocks.
#[derive(Clone, Debug, Error, PartialEq, Eq)]
pub enum TableError {
    /// The block does not have the length of the read it should come from.
    #[error("control-table block of {got} bytes, expected {expected}")]
    WrongLength {
        /// The length the read asked for.
        expected: usize,
        /// The length received.
        got: usize,
    },
}

/// The OpenCR's identity, from the [`INFO_LEN`] bytes at address 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DeviceInfo {
    /// [`MODEL_NUMBER_OPENCR`] on an OpenCR.
    pub model_number: u16,
    /// [`MODEL_INFO_BURGER`] on a Burger.
    pub model_info: u32,
    /// The firmware version.
    pub firmware_version: u8,
}

impl DeviceInfo {
    /// The READ that fetches the block [`DeviceInfo::decode`] takes.
    pub fn read() -> Instruction {
        Instruction::Read {
            address: ADDR_MODEL_NUMBER,
            length: INFO_LEN,
        }
    }

    /// Decodes the [`INFO_LEN`] bytes read at address 0.
    pub fn decode(block: &[u8]) -> Result<Self, TableError> {
        let block: &[u8; INFO_LEN as usize] =
            block.try_into().map_err(|_| TableError::WrongLength {
                expected: usize::from(INFO_LEN),
                got: block.len(),
            })?;
        Ok(Self {
            model_number: u16::from_le_bytes([block[0], block[1]]),
            model_info: u32::from_le_bytes([block[2], block[3], block[4], block[5]]),
            firmware_version: block[6],
        })
    }

    /// Whether this is an OpenCR running the Burger firmware.
    pub fn is_burger(&self) -> bool {
        self.model_number == MODEL_NUMBER_OPENCR && self.model_info == MODEL_INFO_BURGER
    }
}

/// `turtlebot3_node`'s wheel velocity factor: 0.229 rpm per unit, in m/s per unit
/// (`include/turtlebot3_node/sensors/joint_state.hpp:36`; despite the joint state's field
/// name, the product is a rim speed in m/s for r = 0.033 m).
pub const WHEEL_VELOCITY_UNIT_MPS: f64 = 0.229 * 0.003_455_751_918_948_772_5;

/// The sensor block, decoded. Raw integer fields keep the firmware's units (in their names);
/// floats are as the firmware sends them, possibly non-finite.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sensors {
    /// Milliseconds since the board booted (wraps after 49.7 days).
    pub uptime_ms: u32,
    /// 0 running, -1 motors missing.
    pub device_status: i8,
    /// The last heartbeat value written.
    pub heartbeat: u8,
    /// Battery voltage, volts x 100.
    pub battery_voltage_cv: u32,
    /// Battery charge, percent x 100.
    pub battery_percentage_x100: u32,
    /// Angular velocity x, y, z.
    pub gyro_radps: [f32; 3],
    /// Linear acceleration x, y, z.
    pub accel_mps2: [f32; 3],
    /// Orientation quaternion w, x, y, z.
    pub orientation_wxyz: [f32; 4],
    /// Wheel velocity left, right, in units of 0.229 rpm.
    pub wheel_velocity_0229rpm: [i32; 2],
    /// Wheel position left, right, in ticks (4096 per revolution; wraps as i32).
    pub wheel_position_ticks: [i32; 2],
    /// Motor torque enabled.
    pub torque_enabled: bool,
    /// The commanded velocity the firmware holds: linear x, y, z, angular x, y, z, each x 100.
    pub cmd_vel_x100: [i32; 6],
}

/// Offset of an address inside the sensor block.
const fn at(address: u16) -> usize {
    (address - READ_START) as usize
}

fn u32_at(block: &[u8; READ_LEN as usize], address: u16) -> u32 {
    let i = at(address);
    u32::from_le_bytes([block[i], block[i + 1], block[i + 2], block[i + 3]])
}

fn i32_at(block: &[u8; READ_LEN as usize], address: u16) -> i32 {
    u32_at(block, address) as i32
}

fn f32_at(block: &[u8; READ_LEN as usize], address: u16) -> f32 {
    f32::from_bits(u32_at(block, address))
}

fn put(block: &mut [u8; READ_LEN as usize], address: u16, bytes: &[u8]) {
    let i = at(address);
    block[i..i + bytes.len()].copy_from_slice(bytes);
}

impl Sensors {
    /// The READ `turtlebot3_node` sends every 50 ms.
    pub fn read() -> Instruction {
        Instruction::Read {
            address: READ_START,
            length: READ_LEN,
        }
    }

    /// Decodes the [`READ_LEN`] bytes read at [`READ_START`].
    pub fn decode(block: &[u8]) -> Result<Self, TableError> {
        let block: &[u8; READ_LEN as usize] =
            block.try_into().map_err(|_| TableError::WrongLength {
                expected: usize::from(READ_LEN),
                got: block.len(),
            })?;
        let f32s = |address: u16, out: &mut [f32]| {
            for (k, value) in out.iter_mut().enumerate() {
                *value = f32_at(block, address + 4 * k as u16);
            }
        };
        let mut sensors = Self {
            uptime_ms: u32_at(block, ADDR_MILLIS),
            device_status: block[at(ADDR_DEVICE_STATUS)] as i8,
            heartbeat: block[at(ADDR_HEARTBEAT)],
            battery_voltage_cv: u32_at(block, ADDR_BATTERY_VOLTAGE),
            battery_percentage_x100: u32_at(block, ADDR_BATTERY_PERCENTAGE),
            wheel_velocity_0229rpm: [
                i32_at(block, ADDR_WHEEL_VELOCITY),
                i32_at(block, ADDR_WHEEL_VELOCITY + 4),
            ],
            wheel_position_ticks: [
                i32_at(block, ADDR_WHEEL_POSITION),
                i32_at(block, ADDR_WHEEL_POSITION + 4),
            ],
            torque_enabled: block[at(ADDR_TORQUE_ENABLE)] != 0,
            ..Self::default()
        };
        f32s(ADDR_GYRO, &mut sensors.gyro_radps);
        f32s(ADDR_ACCEL, &mut sensors.accel_mps2);
        f32s(ADDR_ORIENTATION, &mut sensors.orientation_wxyz);
        for (k, value) in sensors.cmd_vel_x100.iter_mut().enumerate() {
            *value = i32_at(block, ADDR_CMD_VEL + 4 * k as u16);
        }
        Ok(sensors)
    }

    /// The block these readings decode from (for the emulator); bytes this struct does not
    /// hold are 0, as the firmware reads unregistered bytes.
    pub fn encode(&self) -> [u8; READ_LEN as usize] {
        let mut block = [0u8; READ_LEN as usize];
        put(&mut block, ADDR_MILLIS, &self.uptime_ms.to_le_bytes());
        put(
            &mut block,
            ADDR_DEVICE_STATUS,
            &self.device_status.to_le_bytes(),
        );
        put(&mut block, ADDR_HEARTBEAT, &[self.heartbeat]);
        put(
            &mut block,
            ADDR_BATTERY_VOLTAGE,
            &self.battery_voltage_cv.to_le_bytes(),
        );
        put(
            &mut block,
            ADDR_BATTERY_PERCENTAGE,
            &self.battery_percentage_x100.to_le_bytes(),
        );
        let floats = [
            (ADDR_GYRO, &self.gyro_radps[..]),
            (ADDR_ACCEL, &self.accel_mps2[..]),
            (ADDR_ORIENTATION, &self.orientation_wxyz[..]),
        ];
        for (address, values) in floats {
            for (k, value) in values.iter().enumerate() {
                put(&mut block, address + 4 * k as u16, &value.to_le_bytes());
            }
        }
        for (k, ticks) in self.wheel_velocity_0229rpm.iter().enumerate() {
            put(
                &mut block,
                ADDR_WHEEL_VELOCITY + 4 * k as u16,
                &ticks.to_le_bytes(),
            );
        }
        for (k, ticks) in self.wheel_position_ticks.iter().enumerate() {
            put(
                &mut block,
                ADDR_WHEEL_POSITION + 4 * k as u16,
                &ticks.to_le_bytes(),
            );
        }
        put(
            &mut block,
            ADDR_TORQUE_ENABLE,
            &[u8::from(self.torque_enabled)],
        );
        for (k, value) in self.cmd_vel_x100.iter().enumerate() {
            put(
                &mut block,
                ADDR_CMD_VEL + 4 * k as u16,
                &value.to_le_bytes(),
            );
        }
        block
    }

    /// Battery voltage in volts (`turtlebot3_node` `src/sensors/battery_state.cpp:45-53`).
    pub fn battery_voltage_v(&self) -> f64 {
        f64::from(self.battery_voltage_cv) * 0.01
    }

    /// Wheel rim speeds left, right in m/s, as `turtlebot3_node` scales them.
    pub fn wheel_velocity_mps(&self) -> [f64; 2] {
        self.wheel_velocity_0229rpm
            .map(|units| f64::from(units) * WHEEL_VELOCITY_UNIT_MPS)
    }

    /// The orientation, if every component is finite.
    pub fn finite_orientation_wxyz(&self) -> Option<[f32; 4]> {
        self.orientation_wxyz
            .iter()
            .all(|c| c.is_finite())
            .then_some(self.orientation_wxyz)
    }
}

/// The 24 bytes `turtlebot3_node` writes at [`ADDR_CMD_VEL`] for a command
/// (`src/turtlebot3.cpp:348-363`): `[i32(vx*100), 0, 0, 0, 0, i32(wz*100)]`, little-endian.
///
/// The cast truncates toward zero, as the C++ `static_cast<int32_t>` does. Where C++ is
/// undefined (out of range, NaN) this saturates, and NaN gives 0. The firmware clamps the
/// result itself (v to +-0.2108 m/s, omega to +-2.635 rad/s).
pub fn cmd_vel_bytes(v_mps: f64, omega_radps: f64) -> [u8; CMD_VEL_LEN] {
    // `as` truncates toward zero, saturates at the i32 range and maps NaN to 0.
    let words = [
        (v_mps * 100.0) as i32,
        0,
        0,
        0,
        0,
        (omega_radps * 100.0) as i32,
    ];
    let mut bytes = [0u8; CMD_VEL_LEN];
    for (chunk, word) in bytes.chunks_exact_mut(4).zip(words) {
        chunk.copy_from_slice(&word.to_le_bytes());
    }
    bytes
}

/// The WRITE of a command.
pub fn cmd_vel_write(v_mps: f64, omega_radps: f64) -> Instruction {
    Instruction::Write {
        address: ADDR_CMD_VEL,
        data: cmd_vel_bytes(v_mps, omega_radps).to_vec(),
    }
}

/// The WRITE of a heartbeat value (it must change at least every 500 ms).
pub fn heartbeat_write(counter: u8) -> Instruction {
    Instruction::Write {
        address: ADDR_HEARTBEAT,
        data: vec![counter],
    }
}

/// The WRITE that switches motor torque on or off.
pub fn torque_write(enabled: bool) -> Instruction {
    Instruction::Write {
        address: ADDR_TORQUE_ENABLE,
        data: vec![u8::from(enabled)],
    }
}

/// The WRITE that starts a gyro calibration (the firmware takes up to 5 s).
pub fn imu_calibration_write() -> Instruction {
    Instruction::Write {
        address: ADDR_IMU_CALIBRATION,
        data: vec![1],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn read_block_spans_millis_to_profile_acceleration() {
        assert_eq!(READ_START, 10);
        assert_eq!(READ_LEN, 172);
        assert_eq!(
            READ_START + READ_LEN,
            ADDR_PROFILE_ACCELERATION + 8,
            "the block ends after the right profile acceleration (178..181)"
        );
        assert_eq!(ADDR_CMD_VEL + CMD_VEL_LEN as u16, ADDR_PROFILE_ACCELERATION);
    }

    #[test]
    fn sensors_decode_a_hand_built_block() {
        let mut block = [0u8; 172];
        let mut set = |address: usize, bytes: &[u8]| {
            block[address - 10..address - 10 + bytes.len()].copy_from_slice(bytes);
        };
        set(10, &123_456u32.to_le_bytes());
        set(18, &[0xFF]); // -1: motors missing
        set(19, &[7]);
        set(42, &1_180u32.to_le_bytes()); // 11.80 V
        set(46, &7_500u32.to_le_bytes());
        set(60, &0.5f32.to_le_bytes());
        set(68, &(-1.25f32).to_le_bytes());
        set(80, &9.81f32.to_le_bytes());
        set(96, &1.0f32.to_le_bytes());
        set(108, &0.25f32.to_le_bytes());
        set(128, &(-10i32).to_le_bytes());
        set(132, &20i32.to_le_bytes());
        set(136, &i32::MIN.to_le_bytes());
        set(140, &4096i32.to_le_bytes());
        set(149, &[1]);
        set(150, &21i32.to_le_bytes());
        set(170, &(-263i32).to_le_bytes());

        let sensors = Sensors::decode(&block).expect("172 bytes");
        assert_eq!(sensors.uptime_ms, 123_456);
        assert_eq!(sensors.device_status, -1);
        assert_eq!(sensors.heartbeat, 7);
        assert_eq!(sensors.battery_voltage_cv, 1_180);
        assert!((sensors.battery_voltage_v() - 11.8).abs() < 1e-9);
        assert_eq!(sensors.battery_percentage_x100, 7_500);
        assert_eq!(sensors.gyro_radps, [0.5, 0.0, -1.25]);
        assert_eq!(sensors.accel_mps2, [0.0, 0.0, 9.81]);
        assert_eq!(sensors.orientation_wxyz, [1.0, 0.0, 0.0, 0.25]);
        assert_eq!(sensors.wheel_velocity_0229rpm, [-10, 20]);
        assert_eq!(sensors.wheel_position_ticks, [i32::MIN, 4096]);
        assert!(sensors.torque_enabled);
        assert_eq!(sensors.cmd_vel_x100, [21, 0, 0, 0, 0, -263]);
        assert_eq!(sensors.encode(), block);
    }

    #[test]
    fn sensors_refuse_a_wrong_length() {
        assert_eq!(
            Sensors::decode(&[0u8; 171]),
            Err(TableError::WrongLength {
                expected: 172,
                got: 171
            })
        );
        assert!(Sensors::decode(&[0u8; 173]).is_err());
        assert!(DeviceInfo::decode(&[0u8; 6]).is_err());
    }

    #[test]
    fn non_finite_floats_decode_without_panicking() {
        let mut block = [0u8; 172];
        block[96 - 10..100 - 10].copy_from_slice(&f32::NAN.to_le_bytes());
        block[60 - 10..64 - 10].copy_from_slice(&f32::INFINITY.to_le_bytes());
        let sensors = Sensors::decode(&block).expect("172 bytes");
        assert!(sensors.orientation_wxyz[0].is_nan());
        assert!(sensors.gyro_radps[0].is_infinite());
        assert_eq!(sensors.finite_orientation_wxyz(), None);
        assert_eq!(Sensors::default().finite_orientation_wxyz(), Some([0.0; 4]));
    }

    #[test]
    fn device_info_recognises_a_burger() {
        let info = DeviceInfo::decode(&[0x00, 0x50, 1, 0, 0, 0, 5]).expect("7 bytes");
        assert_eq!(
            info,
            DeviceInfo {
                model_number: 0x5000,
                model_info: 1,
                firmware_version: 5
            }
        );
        assert!(info.is_burger());
        assert!(!DeviceInfo::decode(&[0x00, 0x50, 2, 0, 0, 0, 5])
            .expect("7 bytes")
            .is_burger());
    }

    #[test]
    fn cmd_vel_truncates_like_turtlebot3_node() {
        let words = |bytes: [u8; 24]| -> Vec<i32> {
            bytes
                .chunks_exact(4)
                .map(|c| i32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect()
        };
        assert_eq!(words(cmd_vel_bytes(0.2, -1.5)), [20, 0, 0, 0, 0, -150]);
        // Truncation toward zero, not rounding: 0.219 -> 21, -0.019 -> -1, 0.009 -> 0.
        assert_eq!(words(cmd_vel_bytes(0.219, -0.019)), [21, 0, 0, 0, 0, -1]);
        assert_eq!(words(cmd_vel_bytes(0.009, 0.0)), [0, 0, 0, 0, 0, 0]);
        // Saturation and NaN.
        assert_eq!(
            words(cmd_vel_bytes(1e300, f64::NEG_INFINITY)),
            [i32::MAX, 0, 0, 0, 0, i32::MIN]
        );
        assert_eq!(words(cmd_vel_bytes(f64::NAN, f64::NAN)), [0; 6]);
        assert_eq!(cmd_vel_bytes(0.2, 0.0)[..4], [20, 0, 0, 0], "little-endian");
    }

    #[test]
    fn command_writes_hit_the_right_addresses() {
        assert_eq!(
            heartbeat_write(9),
            Instruction::Write {
                address: 19,
                data: vec![9]
            }
        );
        assert_eq!(
            torque_write(false),
            Instruction::Write {
                address: 149,
                data: vec![0]
            }
        );
        assert_eq!(
            imu_calibration_write(),
            Instruction::Write {
                address: 59,
                data: vec![1]
            }
        );
        let Instruction::Write { address, data } = cmd_vel_write(0.1, 0.5) else {
            panic!("not a write");
        };
        assert_eq!((address, data.len()), (150, 24));
    }

    #[test]
    fn wheel_velocity_scales_like_turtlebot3_node() {
        let sensors = Sensors {
            wheel_velocity_0229rpm: [100, -100],
            ..Sensors::default()
        };
        let [left, right] = sensors.wheel_velocity_mps();
        // 100 units = 22.9 rpm; the rim of a 0.033 m wheel: 22.9 * 2 pi * 0.033 / 60.
        let expected = 22.9 * 2.0 * std::f64::consts::PI * 0.033 / 60.0;
        assert!((left - expected).abs() < 1e-6, "{left} vs {expected}");
        assert!((right + expected).abs() < 1e-6);
    }
}
