//! `--driver tb3`: a TurtleBot3 Burger with no ROS at all. The agent talks to the OpenCR board
//! (DYNAMIXEL Protocol 2.0 over USB serial, [`opencr`]) and reads the LiDAR's serial stream
//! ([`lidar`]) itself; [`driver::Tb3Driver`] puts both behind the agent's [`crate::agent::Driver`].
//! The protocols themselves are the pure `tb3-hw` crate; this module is the I/O around them.
//!
//! Safety on this path rests on two deadmen. The agent's gate stops the robot when commands go
//! stale, and the driver writes that zero to the board. The board's firmware holds its last
//! command for ever, except that it zeroes it when the heartbeat byte stops changing for 500 ms:
//! the driver changes it only while the agent's loop is alive, so a crashed, killed or hung
//! agent stops the wheels within half a second even when nothing could write a zero.
//!
//! Settings are the `[tb3]` table of `agent.toml`.

pub mod driver;
pub mod lidar;
pub mod opencr;

use serde::Deserialize;
use tb3_hw::lidar::{LidarModel, SerialLidar};

/// The `[tb3]` table of `agent.toml`: where the board and the LiDAR are and how to talk to
/// them. Every field has a default, a stock TurtleBot3 Burger's.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Tb3Settings {
    /// The OpenCR board's serial device. Default `/dev/ttyACM0` (the udev rule of
    /// turtlebot3_bringup keeps ModemManager off it). Also --opencr.
    pub opencr: String,
    /// The LiDAR's serial device. Default `/dev/ttyUSB0`. Also --lidar.
    pub lidar: String,
    /// `lds-01`, `lds-02` or `lds-03` (`lds01` etc. also): the serial protocol to decode, and
    /// the rated range window the scans carry (LDS-02 0.16 to 8.0 m, where its ROS driver
    /// would say 0.0 to 100.0). Default `lds-01`. Also --lidar-model.
    pub lidar_model: LidarModel,
    /// The OpenCR's baud rate. Default 1 000 000 (the firmware's; USB CDC ignores it).
    pub opencr_baud: u32,
    /// The LiDAR's baud rate; 0 for the model's own (LDS-01 and LDS-03 230 400, LDS-02
    /// 115 200). Default 0.
    pub lidar_baud: u32,
    /// One 172-byte sensor read (odometry, IMU, battery) every this many ms. Default 50, as
    /// turtlebot3_node.
    pub read_period_ms: u64,
    /// The heartbeat byte is changed every this many ms while the agent's loop runs; the
    /// firmware zeroes the command when it has not changed for 500 ms. Default 100, as
    /// turtlebot3_node; at most 250.
    pub heartbeat_period_ms: u64,
    /// How long to wait for the board's answer to one instruction, ms. Default 30.
    pub response_timeout_ms: u64,
    /// How many times an unanswered or garbled instruction is sent again. Default 2.
    pub retries: u32,
    /// When the board has answered nothing for this long, ms, the agent stops with an error
    /// (the firmware has stopped the wheels by then: no heartbeat reached it). Default 1000.
    pub device_timeout_ms: u64,
    /// When the agent's loop has not run for this long, ms, the driver writes a zero command
    /// and stops the heartbeat until it runs again. Default 200.
    pub agent_silence_ms: u64,
    /// Calibrate the gyro at start, as turtlebot3_node does (the robot must stand still).
    /// Default true.
    pub gyro_calibration: bool,
    /// How long the calibration is given, s. Default 5, the firmware's.
    pub gyro_calibration_s: f64,
    /// Take the heading change from the IMU's orientation rather than the wheels (as
    /// turtlebot3_bringup's burger.yaml does). Default false: the wheel odometry, exactly as
    /// turtlebot3_node's code computes it.
    pub use_imu: bool,
    /// Refuse a board whose model info is not the Burger's: the planner assumes the
    /// Burger's footprint and limits. Default true.
    pub require_burger: bool,
    /// Switch the motors' torque off when the agent leaves (the robot can then be pushed by
    /// hand). Default true.
    pub torque_off_on_exit: bool,
    /// A warning when no whole LiDAR revolution arrived for this long, ms. Default 2000.
    pub lidar_timeout_ms: u64,
}

impl Default for Tb3Settings {
    fn default() -> Self {
        Self {
            opencr: "/dev/ttyACM0".into(),
            lidar: "/dev/ttyUSB0".into(),
            lidar_model: LidarModel::Lds01,
            opencr_baud: 1_000_000,
            lidar_baud: 0,
            read_period_ms: 50,
            heartbeat_period_ms: 100,
            response_timeout_ms: 30,
            retries: 2,
            device_timeout_ms: 1000,
            agent_silence_ms: 200,
            gyro_calibration: true,
            gyro_calibration_s: 5.0,
            use_imu: false,
            require_burger: true,
            torque_off_on_exit: true,
            lidar_timeout_ms: 2000,
        }
    }
}

/// A refused `[tb3]` setting.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("tb3 setting `{field}`: {reason}")]
pub struct Tb3SettingError {
    pub field: &'static str,
    pub reason: String,
}

/// The firmware's heartbeat timeout: the command is zeroed when byte 19 has not changed for
/// this long (OpenCR `turtlebot3.cpp:107`).
pub const FIRMWARE_HEARTBEAT_TIMEOUT_MS: u64 = 500;

impl Tb3Settings {
    pub fn validate(&self) -> Result<(), Tb3SettingError> {
        let bad = |field, reason: String| Err(Tb3SettingError { field, reason });
        for (field, path) in [("opencr", &self.opencr), ("lidar", &self.lidar)] {
            if path.trim().is_empty() {
                return bad(field, "must name a serial device, e.g. /dev/ttyACM0".into());
            }
        }
        if self.opencr == self.lidar {
            return bad(
                "lidar",
                format!(
                    "is the OpenCR's device too ({}): the two need their own ports",
                    self.lidar
                ),
            );
        }
        if self.opencr_baud == 0 {
            return bad("opencr_baud", "must be a baud rate, e.g. 1000000".into());
        }
        for (field, v) in [
            ("read_period_ms", self.read_period_ms),
            ("heartbeat_period_ms", self.heartbeat_period_ms),
            ("response_timeout_ms", self.response_timeout_ms),
            ("device_timeout_ms", self.device_timeout_ms),
            ("agent_silence_ms", self.agent_silence_ms),
            ("lidar_timeout_ms", self.lidar_timeout_ms),
        ] {
            if v == 0 {
                return bad(field, "must be at least 1 ms".into());
            }
        }
        // Two heartbeats may be lost (a retry each) and the third still lands well inside
        // the firmware's 500 ms.
        if self.heartbeat_period_ms > FIRMWARE_HEARTBEAT_TIMEOUT_MS / 2 {
            return bad(
                "heartbeat_period_ms",
                format!(
                    "{} ms is not well inside the firmware's {FIRMWARE_HEARTBEAT_TIMEOUT_MS} ms heartbeat timeout: at most {}",
                    self.heartbeat_period_ms,
                    FIRMWARE_HEARTBEAT_TIMEOUT_MS / 2
                ),
            );
        }
        if self.agent_silence_ms >= FIRMWARE_HEARTBEAT_TIMEOUT_MS {
            return bad(
                "agent_silence_ms",
                format!(
                    "{} ms: must be under the firmware's {FIRMWARE_HEARTBEAT_TIMEOUT_MS} ms, or the firmware would stop a silent agent's robot before the driver does",
                    self.agent_silence_ms
                ),
            );
        }
        if self.retries > 10 {
            return bad("retries", format!("{} is more than 10", self.retries));
        }
        // One instruction that goes unanswered, retries included, must still leave room for
        // the next heartbeat inside the firmware's timeout.
        let worst_ms = (u64::from(self.retries) + 1).saturating_mul(self.response_timeout_ms);
        if worst_ms > FIRMWARE_HEARTBEAT_TIMEOUT_MS / 2 {
            return bad(
                "response_timeout_ms",
                format!(
                    "{} attempts of {} ms (retries + 1) take {worst_ms} ms, more than half the firmware's {FIRMWARE_HEARTBEAT_TIMEOUT_MS} ms heartbeat timeout",
                    u64::from(self.retries) + 1,
                    self.response_timeout_ms
                ),
            );
        }
        if self.device_timeout_ms < 2 * self.read_period_ms {
            return bad(
                "device_timeout_ms",
                format!(
                    "{} ms is less than two sensor reads ({} ms apart, read_period_ms): a quiet but healthy board would be taken for a dead one",
                    self.device_timeout_ms, self.read_period_ms
                ),
            );
        }
        if self.device_timeout_ms < 2 * self.response_timeout_ms {
            return bad(
                "device_timeout_ms",
                format!(
                    "{} ms is less than two answers' wait ({} ms each, response_timeout_ms)",
                    self.device_timeout_ms, self.response_timeout_ms
                ),
            );
        }
        if !(self.gyro_calibration_s.is_finite() && (0.0..=60.0).contains(&self.gyro_calibration_s))
        {
            return bad(
                "gyro_calibration_s",
                format!("must be 0 to 60 s, got {}", self.gyro_calibration_s),
            );
        }
        Ok(())
    }

    /// The LiDAR's baud rate: the setting, or the model's own.
    pub fn lidar_baud_rate(&self) -> u32 {
        match self.lidar_baud {
            0 => self.lidar_model.baud_rate(),
            b => b,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_valid_and_bad_fields_are_named() {
        assert!(Tb3Settings::default().validate().is_ok());
        let refused = |s: Tb3Settings| s.validate().expect_err("refused").field;
        assert_eq!(
            refused(Tb3Settings {
                heartbeat_period_ms: 400,
                ..Default::default()
            }),
            "heartbeat_period_ms"
        );
        assert_eq!(
            refused(Tb3Settings {
                lidar: "/dev/ttyACM0".into(),
                ..Default::default()
            }),
            "lidar"
        );
        assert_eq!(
            refused(Tb3Settings {
                agent_silence_ms: 500,
                ..Default::default()
            }),
            "agent_silence_ms"
        );
        assert_eq!(
            refused(Tb3Settings {
                response_timeout_ms: 100,
                ..Default::default()
            }),
            "response_timeout_ms"
        );
        assert_eq!(
            refused(Tb3Settings {
                read_period_ms: 600,
                ..Default::default()
            }),
            "device_timeout_ms"
        );
        assert_eq!(
            refused(Tb3Settings {
                gyro_calibration_s: f64::NAN,
                ..Default::default()
            }),
            "gyro_calibration_s"
        );
    }

    #[test]
    fn the_table_reads_from_toml_and_names_an_unknown_model() {
        let s: Tb3Settings =
            toml::from_str("lidar_model = \"lds02\"\nopencr = \"/dev/opencr\"").expect("parses");
        assert_eq!(s.lidar_model, LidarModel::Lds02);
        assert_eq!(s.lidar_baud_rate(), 115_200);
        assert_eq!(s.opencr, "/dev/opencr");
        let s: Tb3Settings = toml::from_str("lidar_model = \"lds-03\"").expect("parses");
        assert_eq!(s.lidar_model, LidarModel::Lds03);
        let e = toml::from_str::<Tb3Settings>("lidar_model = \"lds09\"").expect_err("refused");
        assert!(e.to_string().contains("lds09"), "{e}");
    }
}
