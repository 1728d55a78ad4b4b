//! The agent's health as ROS users read it: a `diagnostic_msgs/msg/DiagnosticArray` on
//! `/diagnostics` once a second (`rqt_robot_monitor`, the diagnostic aggregator, Foxglove's
//! diagnostics panel), one status per part: the command gate, the LiDAR, the odometry.
//!
//! Levels: the gate is OK while a fresh command is in force or nothing is asked of the robot
//! (no goal, goal mode), WARN while it holds the robot still with a goal or in filter mode
//! (no planner answers in time); the LiDAR and odometry are OK while fresh, WARN while some
//! arrive but are refused, ERROR when none came within [`STALE_NS`].
//!
//! Pure: the stamp is passed in.

use super::diagnostics::{DiagnosticArray, DiagnosticStatus, KeyValue};
use super::msgs::{Header, Time};
use crate::agent::{AgentHealth, AgentMode};
use proto::Pose2;

/// A sensor silent for this long is reported as an error, ns.
pub const STALE_NS: u64 = 1_000_000_000;

/// What the ROS 2 driver itself knows of the robot's sensors.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorHealth {
    /// Since the driver last took a scan in, agent clock; `None` before the first.
    pub scan_age_ns: Option<u64>,
    pub scans_received: u64,
    /// Refused (ranges that do not fit their angles) or undecodable.
    pub scans_refused: u64,
    /// Held back: no fresh odometry, or no map yet with `frame = map`.
    pub scans_held_back: u64,
    pub odom_age_ns: Option<u64>,
    pub odom_received: u64,
    pub odom_refused: u64,
    /// Where the LiDAR sits on the base, and whether `/tf_static` said so.
    pub mount: Pose2,
    pub mount_from_tf: bool,
    /// The frame the fleet sees the robot in: `map` once localised, else `odom`.
    pub localised: bool,
}

fn kv(key: &str, value: impl ToString) -> KeyValue {
    KeyValue {
        key: key.into(),
        value: value.to_string(),
    }
}

fn ms(ns: Option<u64>) -> String {
    ns.map_or_else(|| "none".into(), |ns| format!("{:.1}", ns as f64 * 1e-6))
}

/// `(level, message)` of a sensor that last delivered `age_ns` ago, with `refused` of its
/// samples refused.
fn sensor_level(what: &str, age_ns: Option<u64>, refused: u64) -> (u8, String) {
    match age_ns {
        Some(a) if a <= STALE_NS && refused == 0 => (DiagnosticStatus::OK, format!("{what} fresh")),
        Some(a) if a <= STALE_NS => (
            DiagnosticStatus::WARN,
            format!("{what} fresh, {refused} refused so far"),
        ),
        Some(a) => (
            DiagnosticStatus::ERROR,
            format!("no {what} for {:.1} s", a as f64 * 1e-9),
        ),
        None => (DiagnosticStatus::ERROR, format!("no {what} yet")),
    }
}

/// The robot's `/diagnostics` message, stamped `stamp` (ROS time).
pub fn diagnostic_array(
    agent: &AgentHealth,
    sensors: &SensorHealth,
    stamp: Time,
) -> DiagnosticArray {
    let robot = agent.robot.to_string();
    let asked = agent.goal.is_some() || agent.mode == AgentMode::Filter;
    let (level, message) = match (agent.commanded, &agent.following, asked) {
        (true, Some(p), _) => (DiagnosticStatus::OK, format!("driving on planner {p}'s commands")),
        (true, None, _) => (DiagnosticStatus::OK, "driving".to_string()),
        (false, _, false) => (DiagnosticStatus::OK, "stopped: no goal".to_string()),
        (false, _, true) => (
            DiagnosticStatus::WARN,
            match agent.command_age_ns {
                Some(a) => format!(
                    "stopped: no fresh command for {:.1} s (the planner, the fleet's router or the link)",
                    a as f64 * 1e-9
                ),
                None => "stopped: no command yet (is a planner serving the fleet?)".to_string(),
            },
        ),
    };
    let mode = match agent.mode {
        AgentMode::Goal => "goal",
        AgentMode::Filter => "filter",
    };
    let gate = DiagnosticStatus {
        level,
        name: "robot_agent: command gate".into(),
        message,
        hardware_id: robot.clone(),
        values: vec![
            kv("mode", mode),
            kv("commanded", agent.commanded),
            kv(
                "following",
                agent
                    .following
                    .as_ref()
                    .map_or("none".into(), |p| p.to_string()),
            ),
            kv("command_age_ms", ms(agent.command_age_ns)),
            kv("latency_p50_ms", ms(agent.latency_p50_ns)),
            kv("applied", agent.gate.applied),
            kv("rejected", agent.gate.rejected()),
            kv("watchdog_stops", agent.gate.watchdog_stops),
            kv("v_mps", format!("{:.3}", agent.velocity.0)),
            kv("omega_radps", format!("{:.3}", agent.velocity.1)),
            kv(
                "goal",
                agent
                    .goal
                    .map_or("none".into(), |[x, y]| format!("{x:.3} {y:.3}")),
            ),
            kv("scans_published", agent.scans_published),
        ],
    };
    let (level, message) = sensor_level("scans", sensors.scan_age_ns, sensors.scans_refused);
    let m = sensors.mount;
    let lidar = DiagnosticStatus {
        level,
        name: "robot_agent: lidar".into(),
        message,
        hardware_id: robot.clone(),
        values: vec![
            kv("scan_age_ms", ms(sensors.scan_age_ns)),
            kv("received", sensors.scans_received),
            kv("refused", sensors.scans_refused),
            kv("held_back", sensors.scans_held_back),
            kv(
                "mount",
                format!("{:.3} {:.3} {:.3}", m.x_m, m.y_m, m.theta_rad),
            ),
            kv(
                "mount_from",
                if sensors.mount_from_tf {
                    "tf_static"
                } else {
                    "settings"
                },
            ),
        ],
    };
    let (level, message) = sensor_level("odometry", sensors.odom_age_ns, sensors.odom_refused);
    let odometry = DiagnosticStatus {
        level,
        name: "robot_agent: odometry".into(),
        message,
        hardware_id: robot,
        values: vec![
            kv("odom_age_ms", ms(sensors.odom_age_ns)),
            kv("received", sensors.odom_received),
            kv("refused", sensors.odom_refused),
            kv("frame", if sensors.localised { "map" } else { "odom" }),
        ],
    };
    DiagnosticArray {
        header: Header {
            stamp,
            frame_id: String::new(),
        },
        status: vec![gate, lidar, odometry],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gate::GateStats;
    use crate::ros2::cdr::CdrMessage;
    use proto::RobotId;

    fn agent(commanded: bool, goal: Option<[f64; 2]>) -> AgentHealth {
        AgentHealth {
            robot: RobotId::new("tb3_1").expect("id"),
            mode: AgentMode::Goal,
            commanded,
            following: proto::PlannerId::new("p1").ok(),
            command_age_ns: Some(if commanded { 80_000_000 } else { 2_500_000_000 }),
            latency_p50_ns: Some(21_000_000),
            gate: GateStats::default(),
            scans_published: 50,
            velocity: (0.1, 0.0),
            goal,
        }
    }

    fn sensors(scan_age_ns: Option<u64>) -> SensorHealth {
        SensorHealth {
            scan_age_ns,
            scans_received: 50,
            scans_refused: 0,
            scans_held_back: 0,
            odom_age_ns: Some(40_000_000),
            odom_received: 200,
            odom_refused: 0,
            mount: Pose2::new(-0.032, 0.0, 0.0),
            mount_from_tf: true,
            localised: false,
        }
    }

    fn value<'a>(s: &'a DiagnosticStatus, key: &str) -> &'a str {
        &s.values.iter().find(|kv| kv.key == key).expect(key).value
    }

    #[test]
    fn a_driving_robot_is_ok_and_a_held_one_with_a_goal_warns() {
        let d = diagnostic_array(
            &agent(true, Some([1.0, 2.0])),
            &sensors(Some(100_000_000)),
            Time::default(),
        );
        assert_eq!(d.status.len(), 3);
        assert!(
            d.status.iter().all(|s| s.level == DiagnosticStatus::OK),
            "{d:?}"
        );
        assert_eq!(d.status[0].message, "driving on planner p1's commands");
        assert_eq!(value(&d.status[0], "command_age_ms"), "80.0");
        assert_eq!(value(&d.status[1], "mount_from"), "tf_static");
        let held = diagnostic_array(
            &agent(false, Some([1.0, 2.0])),
            &sensors(Some(100_000_000)),
            Time::default(),
        );
        assert_eq!(held.status[0].level, DiagnosticStatus::WARN);
        assert!(held.status[0]
            .message
            .starts_with("stopped: no fresh command for 2.5 s"));
        // Nothing asked: standing still is what it should do.
        let idle = diagnostic_array(
            &agent(false, None),
            &sensors(Some(100_000_000)),
            Time::default(),
        );
        assert_eq!(idle.status[0].level, DiagnosticStatus::OK);
    }

    #[test]
    fn a_silent_lidar_is_an_error_and_the_message_round_trips() {
        let d = diagnostic_array(
            &agent(true, None),
            &sensors(Some(3_000_000_000)),
            Time { sec: 5, nanosec: 1 },
        );
        assert_eq!(d.status[1].level, DiagnosticStatus::ERROR);
        assert_eq!(d.status[1].message, "no scans for 3.0 s");
        let none = diagnostic_array(&agent(true, None), &sensors(None), Time::default());
        assert_eq!(none.status[1].message, "no scans yet");
        assert_eq!(DiagnosticArray::decode(&d.encode()).expect("decodes"), d);
    }
}
