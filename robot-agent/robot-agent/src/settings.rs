//! `agent.toml`: the agent loop's keys at the top level ([`AgentSettings`], agent-core's) and
//! one table per driver concern: `[base]`, `[ros2]`, `[tb3]`.

use crate::base::BaseSettings;
use crate::ros2::link::GraphSettings;
use crate::tb3::Tb3Settings;
use agent_core::agent::{AgentSettings, SettingError};
use serde::de::Error as _;
use serde::{Deserialize, Deserializer};

/// The whole of `agent.toml`; every key has a default.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AgentFile {
    /// The top-level keys: the fleet's prefix, the hold, the loop's rates and limits.
    pub agent: AgentSettings,
    /// The robot base a hardware driver drives (`[base]`).
    pub base: BaseSettings,
    /// The robot's ROS 2 graph, for the `ros2` driver (`[ros2]`).
    pub ros2: GraphSettings,
    /// A bare TurtleBot3's serial ports, for the `tb3` driver (`[tb3]`).
    pub tb3: Tb3Settings,
}

impl<'de> Deserialize<'de> for AgentFile {
    /// The driver tables are taken out by name and the rest is the loop's: each part refuses
    /// the keys it does not know (serde's `flatten` cannot, with `deny_unknown_fields`).
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        fn part<T: Default + serde::de::DeserializeOwned, E: serde::de::Error>(
            table: &mut toml::Table,
            key: &str,
        ) -> Result<T, E> {
            match table.remove(key) {
                None => Ok(T::default()),
                Some(value) => value
                    .try_into()
                    .map_err(|e| E::custom(format!("[{key}] {e}"))),
            }
        }
        let mut table = toml::Table::deserialize(deserializer)?;
        let base = part(&mut table, "base")?;
        let ros2 = part(&mut table, "ros2")?;
        let tb3 = part(&mut table, "tb3")?;
        let agent = toml::Value::Table(table)
            .try_into()
            .map_err(D::Error::custom)?;
        Ok(Self {
            agent,
            base,
            ros2,
            tb3,
        })
    }
}

impl AgentFile {
    /// Every key, then the rules across tables.
    pub fn validate(&self) -> Result<(), SettingError> {
        self.agent.validate()?;
        self.base.validate().map_err(|e| SettingError {
            field: e.field,
            reason: format!("[base] {}", e.reason),
        })?;
        self.ros2.validate().map_err(|e| SettingError {
            field: "ros2",
            reason: e.to_string(),
        })?;
        self.tb3.validate().map_err(|e| SettingError {
            field: e.field,
            reason: format!("[tb3] {}", e.reason),
        })?;
        // The tb3 driver's odometry must come often enough for scans to pass, and the agent's
        // own loop must run often enough not to look silent to it.
        if self.tb3.read_period_ms >= self.base.max_odom_age_ms {
            return Err(SettingError {
                field: "read_period_ms",
                reason: format!(
                    "[tb3] a sensor read every {} ms is not within [base] max_odom_age_ms ({} ms): every scan would be held back",
                    self.tb3.read_period_ms, self.base.max_odom_age_ms
                ),
            });
        }
        let control_period_ms = 1000.0 / self.agent.control_rate_hz;
        if (self.tb3.agent_silence_ms as f64) < 2.0 * control_period_ms {
            return Err(SettingError {
                field: "agent_silence_ms",
                reason: format!(
                    "[tb3] {} ms is less than two turns of the agent's loop ({control_period_ms:.1} ms each, control_rate_hz): the driver would stop the robot between turns",
                    self.tb3.agent_silence_ms
                ),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<AgentFile, toml::de::Error> {
        toml::from_str(text)
    }

    #[test]
    fn every_part_reads_its_keys_and_refuses_unknown_ones() {
        let file =
            parse("hold_ms = 250\n[base]\nmax_odom_age_ms = 400\n[tb3]\nread_period_ms = 20\n")
                .expect("parses");
        assert_eq!(file.agent.hold_ms, 250);
        assert_eq!(file.base.max_odom_age_ms, 400);
        assert_eq!(file.tb3.read_period_ms, 20);
        assert_eq!(parse("").expect("empty"), AgentFile::default());
        let top = parse("hold_msec = 250\n").expect_err("unknown top-level key");
        assert!(top.to_string().contains("hold_msec"), "{top}");
        let nested = parse("[tb3]\nopencr_port = \"/dev/x\"\n").expect_err("unknown [tb3] key");
        let nested = nested.to_string();
        assert!(
            nested.contains("[tb3]") && nested.contains("opencr_port"),
            "{nested}"
        );
    }

    #[test]
    fn rules_across_tables_name_the_field() {
        let mut file = AgentFile::default();
        file.tb3.read_period_ms = file.base.max_odom_age_ms;
        let err = file.validate().expect_err("refused");
        assert_eq!(err.field, "read_period_ms");
        assert!(AgentFile::default().validate().is_ok());
    }
}
