//! The messages of the fleet and their one codec: postcard, behind a protocol version.
//!
//! A frame is `postcard((PROTOCOL_VERSION, Message))`. [`decode`] is strict: a frame over
//! [`MAX_FRAME_BYTES`], an unknown version, bytes left over, malformed content or a
//! non-finite number where a finite one is required is a typed [`DecodeError`], never a
//! panic. Stamps are nanoseconds on the *robot's* monotonic clock: the planner echoes them and
//! adds a deadline on that same clock, so no clock synchronisation is needed.

use crate::{LaserScan, Pose2, RobotId};
use serde::{Deserialize, Serialize};

/// Bumped on any change to the encoding of any message.
pub const PROTOCOL_VERSION: u16 = 11;

/// The largest frame accepted: a 4096-beam scan is about 16 KiB.
pub const MAX_FRAME_BYTES: usize = 256 * 1024;

/// One LiDAR revolution from a robot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scan {
    pub robot: RobotId,
    /// A number the agent draws at each start: commands must echo it, so that an answer to a
    /// previous run of the agent (whose seqs and clock started over) is never applied.
    pub epoch: u64,
    pub seq: u64,
    /// When the revolution ended, robot clock.
    pub stamp_ns: u64,
    pub scan: LaserScan,
    /// Why the robot's driver does not trust this revolution, if it does not (packets
    /// refused, a turn too slow or too fast): the planner answers it with a stop.
    pub lidar_fault: Option<String>,
    /// In filter mode, the robot's newest nominal command (its Nav2 controller's, a
    /// joystick's): the planner answers with the safe command closest to it instead of
    /// steering to a goal. `None`: goal mode.
    pub nominal: Option<Nominal>,
}

/// A robot's nominal command as its agent sends it with a scan.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Nominal {
    /// 0 when the nominal is stale (older than the agent's `nominal_timeout_ms`) or none has
    /// come yet: a stop.
    pub v_mps: f64,
    pub omega_radps: f64,
    /// How long before the scan was sent the agent received it, robot clock, ns;
    /// `u64::MAX` when none has come yet.
    pub age_ns: u64,
}

/// A nominal command published on a robot's `nominal` key, by whatever drives the robot
/// (a teleop node, a controller on another machine): the agent passes the newest on with its
/// scans, judging its age on its own clock from when it arrived.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NominalCommand {
    pub robot: RobotId,
    /// Increasing per sender: an older one arriving late is dropped.
    pub seq: u64,
    pub v_mps: f64,
    pub omega_radps: f64,
}

/// What the safety filter did to one nominal command.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FilterReport {
    /// The nominal `[v_mps, omega_radps]` the robot sent.
    pub nominal: [f64; 2],
    /// The command sent back.
    pub command: [f64; 2],
}

impl FilterReport {
    /// Whether the filter changed the command by more than rounding (1e-6 in either input).
    pub fn changed(&self) -> bool {
        (self.nominal[0] - self.command[0]).abs() > 1e-6
            || (self.nominal[1] - self.command[1]).abs() > 1e-6
    }
}

/// Odometry: where the robot believes it is, and how it moves.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Odom {
    pub robot: RobotId,
    pub seq: u64,
    pub stamp_ns: u64,
    pub pose: Pose2,
    pub v_mps: f64,
    pub omega_radps: f64,
    /// What the robot base itself reports, when its driver reads it (the tb3 driver: the
    /// OpenCR board's battery and status); `None` from the simulator and the ROS 2 driver.
    pub base: Option<BaseReport>,
}

/// A robot base's own report of its health.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BaseReport {
    /// Battery voltage, V (a Burger's motors are cut below 11.0).
    pub battery_v: f32,
    /// The board's status: 0 running; on an OpenCR, -1 when its motors are missing.
    pub status: i8,
}

/// A velocity command, valid until `deadline_ns` on the robot's clock.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Command {
    pub robot: RobotId,
    /// The planner that sent it: the agent follows one planner at a time.
    pub planner: crate::PlannerId,
    /// `epoch` of the scan this answers, echoed.
    pub epoch: u64,
    /// `seq` of the scan this answers.
    pub scan_seq: u64,
    /// `stamp_ns` of that scan, echoed.
    pub scan_stamp_ns: u64,
    /// Absolute, robot clock: the agent drops the command after it.
    pub deadline_ns: u64,
    pub v_mps: f64,
    pub omega_radps: f64,
    /// The planner's last command to this robot: another planner now plans it (the fleet's
    /// planners changed), and the agent may follow that one from the next command on.
    pub release: bool,
}

/// Where an operator wants a robot to go, or that it go nowhere.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Goal {
    pub robot: RobotId,
    /// Orders goals from every source: the newest wins ([`Goal`]s of a lower seq are old).
    pub seq: u64,
    /// `None`: a cancel. The robot stops and holds no goal until one of a later seq comes.
    pub target: Option<GoalTarget>,
}

/// A goal's place, world frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GoalTarget {
    pub x_m: f64,
    pub y_m: f64,
    /// The heading to turn to on arrival, rad; `None`: any heading will do.
    pub theta_rad: Option<f64>,
}

impl GoalTarget {
    /// A goal at a point, any heading.
    pub fn at(x_m: f64, y_m: f64) -> Self {
        Self {
            x_m,
            y_m,
            theta_rad: None,
        }
    }

    pub fn xy(&self) -> [f64; 2] {
        [self.x_m, self.y_m]
    }

    fn is_finite(&self) -> bool {
        self.x_m.is_finite() && self.y_m.is_finite() && self.theta_rad.is_none_or(f64::is_finite)
    }
}

/// What became of a robot's goal, as its planner saw it: published once, on the robot's
/// `goal_event` key, when it happens.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GoalEvent {
    pub robot: RobotId,
    pub planner: crate::PlannerId,
    /// The goal's seq as the planner holds it (its own clock's, when the goal's was ahead).
    pub seq: u64,
    /// The goal it is about (`None` for a cancel).
    pub target: Option<GoalTarget>,
    pub kind: GoalEventKind,
    /// The robot's pose when it happened, world frame.
    pub pose: Pose2,
}

/// The ends a goal can come to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GoalEventKind {
    /// At the goal (and turned to its heading, if it has one).
    Reached,
    /// No progress, recoveries included: the robot gave up on it.
    Stuck,
    /// A cancel took it: the robot stopped.
    Cancelled,
}

impl GoalEventKind {
    /// `reached`, `stuck` or `cancelled`.
    pub fn name(self) -> &'static str {
        match self {
            GoalEventKind::Reached => "reached",
            GoalEventKind::Stuck => "stuck",
            GoalEventKind::Cancelled => "cancelled",
        }
    }
}

/// One obstacle model as the planner used it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelTelemetry {
    pub center: [f64; 2],
    pub a_m: f64,
    pub b_m: f64,
    pub phi_rad: f64,
    /// The barrier value of this obstacle at the planning state.
    pub h: f64,
}

/// How a plan step ended, as the wire and the files name it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlanStatus {
    /// Every safety row holds.
    Solved,
    /// No command satisfies every row: the robot got the fallback.
    Infeasible,
    /// The solver failed: the robot got the fallback.
    SolverError,
    /// Inside the goal tolerance: stopped.
    AtGoal,
    /// The scan or pose could not be trusted: stopped.
    SensorFault,
    /// No progress towards the goal for the progress watch's `give_up_s`, recoveries
    /// included: stopped until a goal is sent again.
    Stuck,
}

impl PlanStatus {
    /// `solved`, `infeasible`, `solver-error`, `at-goal`, `sensor-fault` or `stuck`.
    pub fn name(self) -> &'static str {
        match self {
            PlanStatus::Solved => "solved",
            PlanStatus::Infeasible => "infeasible",
            PlanStatus::SolverError => "solver-error",
            PlanStatus::AtGoal => "at-goal",
            PlanStatus::SensorFault => "sensor-fault",
            PlanStatus::Stuck => "stuck",
        }
    }
}

/// What the planner made of one scan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    pub robot: RobotId,
    pub scan_seq: u64,
    pub models: Vec<ModelTelemetry>,
    pub solve_ns: u64,
    pub status: PlanStatus,
    pub fallback: bool,
    /// Cells the robot's local world model holds.
    pub memory_cells: u32,
    /// Remembered points near the robot that the scan did not return (under the LiDAR's
    /// minimum range, occluded, no echo), world frame, m: obstacles the plan kept clear of
    /// beyond what the scan showed.
    pub remembered: Vec<[f64; 2]>,
    /// In filter mode, the nominal and what the filter made of it.
    pub filter: Option<FilterReport>,
}

/// Per-robot figures of a planner, answered on its status queryable.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobotStatus {
    pub robot: RobotId,
    /// Since the newest scan arrived, planner clock; `u64::MAX` before the first.
    pub scan_age_ns: u64,
    /// Plan step (perception and QP) over the recent window.
    pub solve_median_ns: u64,
    pub solve_p99_ns: u64,
    /// Commands not sent because they could only have arrived past their deadline.
    pub deadline_misses: u64,
    pub fallbacks: u64,
    /// Frames on this robot's keys that were refused (undecodable, wrong robot, non-finite).
    pub rejected: u64,
    pub scans_received: u64,
    pub commands_sent: u64,
    /// Scans dropped for a newer one of the same robot before they were planned.
    pub scans_skipped: u64,
    /// Scans dropped because the planner could not plan them in time: at the door (the
    /// planners' queue already holds more than they can plan within the scan budget), or
    /// found past the budget when a planner got to them.
    pub scans_shed: u64,
    pub qp_infeasible: u64,
    /// Scans that could not be trusted (too few valid returns, inconsistent geometry): each
    /// was answered with a stop.
    pub sensor_faults: u64,
    /// Why the newest such scan was refused, if any was.
    pub last_sensor_fault: Option<String>,
    pub goal: Option<[f64; 2]>,
    /// The goal's heading on arrival, rad, when it has one.
    pub goal_theta_rad: Option<f64>,
    /// The goal's seq (0 without one; a cancel's seq after a cancel): a planner joining the fleet takes goals from the
    /// others' status, newest seq first.
    pub goal_seq: u64,
    /// The last plan found the robot at its goal.
    pub at_goal: bool,
    /// The robot made no progress towards its goal and has given up on it (status `stuck`).
    pub stuck: bool,
    /// Recoveries (backing off and turning after no progress) started for the robot.
    pub recoveries: u64,
    /// From the newest odometry.
    pub pose: Option<Pose2>,
    /// The base's own report, from the newest odometry that carried one.
    pub base: Option<BaseReport>,
    /// This planner plans the robot (with several planners, each robot has one).
    pub planning: bool,
    /// Plan steps on a nominal command (filter mode), and how many of them the filter
    /// changed ([`FilterReport::changed`]).
    pub filtered: u64,
    pub filter_changed: u64,
    /// The newest filter step's nominal and command.
    pub last_filter: Option<FilterReport>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Status {
    pub planner: crate::PlannerId,
    /// Robots with a live token, by id.
    pub robots: Vec<RobotStatus>,
    /// Frames on fleet keys that named no live robot or did not decode at all.
    pub rejected_unattributed: u64,
}

/// Every message of the wire contract.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Message {
    Scan(Scan),
    Odom(Odom),
    Command(Command),
    Goal(Goal),
    Telemetry(Telemetry),
    Status(Status),
    Nominal(NominalCommand),
    GoalEvent(GoalEvent),
}

/// Why bytes are not a message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    #[error("frame of {len} bytes is over the {max}-byte limit")]
    Oversize { len: usize, max: usize },
    #[error("protocol version {found}, this build speaks {expected}")]
    UnknownVersion { found: u16, expected: u16 },
    #[error("malformed frame: {0}")]
    Malformed(String),
    #[error("{0} bytes left over after the message")]
    TrailingBytes(usize),
    #[error("field `{0}` is not finite")]
    NonFinite(&'static str),
}

/// Why a message could not be encoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EncodeError {
    #[error("cannot encode: {0}")]
    Postcard(String),
    #[error("encoded frame of {len} bytes is over the {max}-byte limit")]
    Oversize { len: usize, max: usize },
}

/// The one encoder.
pub fn encode(message: &Message) -> Result<Vec<u8>, EncodeError> {
    let bytes = postcard::to_allocvec(&(PROTOCOL_VERSION, message))
        .map_err(|e| EncodeError::Postcard(e.to_string()))?;
    if bytes.len() > MAX_FRAME_BYTES {
        return Err(EncodeError::Oversize {
            len: bytes.len(),
            max: MAX_FRAME_BYTES,
        });
    }
    Ok(bytes)
}

/// The one decoder.
pub fn decode(bytes: &[u8]) -> Result<Message, DecodeError> {
    if bytes.len() > MAX_FRAME_BYTES {
        return Err(DecodeError::Oversize {
            len: bytes.len(),
            max: MAX_FRAME_BYTES,
        });
    }
    let (version, rest): (u16, &[u8]) =
        postcard::take_from_bytes(bytes).map_err(|e| DecodeError::Malformed(e.to_string()))?;
    if version != PROTOCOL_VERSION {
        return Err(DecodeError::UnknownVersion {
            found: version,
            expected: PROTOCOL_VERSION,
        });
    }
    let (message, rest): (Message, &[u8]) =
        postcard::take_from_bytes(rest).map_err(|e| DecodeError::Malformed(e.to_string()))?;
    if !rest.is_empty() {
        return Err(DecodeError::TrailingBytes(rest.len()));
    }
    check_finite(&message)?;
    Ok(message)
}

fn finite(field: &'static str, values: &[f64]) -> Result<(), DecodeError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(DecodeError::NonFinite(field))
    }
}

/// Ranges may be NaN (LDS-02 empty bins); everything else a receiver computes with must be
/// finite.
fn check_finite(message: &Message) -> Result<(), DecodeError> {
    match message {
        Message::Scan(s) => {
            finite("scan.angle_min", &[s.scan.angle_min_rad])?;
            finite("scan.angle_increment", &[s.scan.angle_increment_rad])?;
            finite(
                "scan.range_min/range_max",
                &[f64::from(s.scan.range_min_m), f64::from(s.scan.range_max_m)],
            )?;
            match s.nominal {
                Some(n) => finite("scan.nominal", &[n.v_mps, n.omega_radps]),
                None => Ok(()),
            }
        }
        Message::Odom(o) => {
            finite("odom.pose", &[o.pose.x_m, o.pose.y_m, o.pose.theta_rad])?;
            finite("odom.v_mps/omega_radps", &[o.v_mps, o.omega_radps])?;
            match o.base {
                Some(b) => finite("odom.base.battery_v", &[f64::from(b.battery_v)]),
                None => Ok(()),
            }
        }
        Message::Command(c) => finite("command.v_mps/omega_radps", &[c.v_mps, c.omega_radps]),
        Message::Goal(g) => match g.target {
            Some(t) if !t.is_finite() => Err(DecodeError::NonFinite("goal.target")),
            _ => Ok(()),
        },
        Message::GoalEvent(e) => {
            finite(
                "goal_event.pose",
                &[e.pose.x_m, e.pose.y_m, e.pose.theta_rad],
            )?;
            match e.target {
                Some(t) if !t.is_finite() => Err(DecodeError::NonFinite("goal_event.target")),
                _ => Ok(()),
            }
        }
        Message::Nominal(n) => finite("nominal.v_mps/omega_radps", &[n.v_mps, n.omega_radps]),
        Message::Telemetry(t) => {
            for m in &t.models {
                finite(
                    "telemetry.models",
                    &[m.center[0], m.center[1], m.a_m, m.b_m, m.phi_rad],
                )?;
            }
            Ok(())
        }
        Message::Status(st) => {
            for r in &st.robots {
                if let Some(g) = r.goal {
                    finite("status.goal", &g)?;
                }
                if let Some(theta) = r.goal_theta_rad {
                    finite("status.goal_theta_rad", &[theta])?;
                }
                if let Some(p) = r.pose {
                    finite("status.pose", &[p.x_m, p.y_m, p.theta_rad])?;
                }
            }
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn id(s: &str) -> RobotId {
        RobotId::new(s).expect("valid id")
    }

    fn command() -> Message {
        Message::Command(Command {
            robot: id("tb3_0"),
            planner: crate::PlannerId::new("p1").expect("valid id"),
            epoch: 7,
            scan_seq: 42,
            scan_stamp_ns: 1_000_000_000,
            deadline_ns: 1_150_000_000,
            v_mps: 0.2,
            omega_radps: -1.5,
            release: false,
        })
    }

    /// Pinned bytes: a change here is a wire-format change and must bump the version.
    /// Worked by hand: 0b version, 02 variant Command, 05 "tb3_0", 02 "p1", 07 epoch, 2a seq 42, varints of
    /// 1e9 and 1.15e9 ns, then 0.2 and -1.5 as little-endian f64, 00 release false.
    #[test]
    fn golden_command_bytes() {
        let bytes = encode(&command()).expect("encodes");
        let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(
            hex,
            "0b02057462335f30027031072a8094ebdc0380b7aea4049a9999999999c93f000000000000f8bf00"
        );
        assert_eq!(decode(&bytes), Ok(command()));
    }

    #[test]
    fn strict_decoding() {
        let good = encode(&command()).expect("encodes");
        let mut wrong_version = good.clone();
        wrong_version[0] = 1;
        assert_eq!(
            decode(&wrong_version),
            Err(DecodeError::UnknownVersion {
                found: 1,
                expected: PROTOCOL_VERSION
            })
        );
        let mut trailing = good.clone();
        trailing.push(0);
        assert_eq!(decode(&trailing), Err(DecodeError::TrailingBytes(1)));
        assert!(matches!(
            decode(&vec![0u8; MAX_FRAME_BYTES + 1]),
            Err(DecodeError::Oversize { .. })
        ));
        assert!(matches!(
            decode(&good[..good.len() - 1]),
            Err(DecodeError::Malformed(_))
        ));
        for target in [
            GoalTarget::at(f64::NAN, 0.0),
            GoalTarget {
                theta_rad: Some(f64::INFINITY),
                ..GoalTarget::at(1.0, 2.0)
            },
        ] {
            let nan = Message::Goal(Goal {
                robot: id("a"),
                seq: 1,
                target: Some(target),
            });
            let bytes = encode(&nan).expect("NaN encodes");
            assert_eq!(decode(&bytes), Err(DecodeError::NonFinite("goal.target")));
        }
        // A robot id that would break key expressions is refused on decode.
        let mut bad_id = good.clone();
        bad_id[3] = b'*';
        assert!(matches!(decode(&bad_id), Err(DecodeError::Malformed(_))));
    }

    fn id_strategy() -> impl Strategy<Value = RobotId> {
        "[a-z0-9_-]{1,16}".prop_map(|s| RobotId::new(s).expect("alphabet"))
    }

    fn message_strategy() -> impl Strategy<Value = Message> {
        let f = -1e6f64..1e6;
        prop_oneof![
            (
                id_strategy(),
                any::<u64>(),
                any::<u64>(),
                prop::collection::vec(0.0f32..10.0, 0..50),
                f.clone()
            )
                .prop_map(|(robot, seq, stamp_ns, ranges_m, a)| Message::Scan(Scan {
                    epoch: seq.rotate_left(17),
                    robot,
                    seq,
                    stamp_ns,
                    scan: LaserScan {
                        angle_min_rad: a,
                        angle_increment_rad: 0.01,
                        range_min_m: 0.12,
                        range_max_m: 3.5,
                        ranges_m,
                    },
                    lidar_fault: (seq % 3 == 0)
                        .then(|| format!("{} of 60 packets refused", seq % 60)),
                    nominal: (seq % 2 == 0).then_some(Nominal {
                        v_mps: a / 1e7,
                        omega_radps: -a / 1e6,
                        age_ns: stamp_ns / 3,
                    }),
                })),
            (
                id_strategy(),
                any::<u64>(),
                any::<u64>(),
                f.clone(),
                f.clone(),
                f.clone()
            )
                .prop_map(|(robot, seq, stamp_ns, x, y, t)| Message::Odom(Odom {
                    robot,
                    seq,
                    stamp_ns,
                    pose: Pose2::new(x, y, t),
                    v_mps: x / 1e6,
                    omega_radps: y / 1e6,
                    base: (seq % 2 == 0).then_some(BaseReport {
                        battery_v: 11.5,
                        status: (seq % 3) as i8 - 1,
                    }),
                })),
            (
                id_strategy(),
                any::<u64>(),
                any::<u64>(),
                any::<u64>(),
                f.clone(),
                f.clone()
            )
                .prop_map(
                    |(robot, scan_seq, scan_stamp_ns, deadline_ns, v_mps, omega_radps)| {
                        Message::Command(Command {
                            epoch: scan_stamp_ns.rotate_left(9),
                            planner: crate::PlannerId::new(robot.as_str()).expect("same rules"),
                            robot,
                            scan_seq,
                            scan_stamp_ns,
                            deadline_ns,
                            v_mps,
                            omega_radps,
                            release: deadline_ns % 2 == 0,
                        })
                    }
                ),
            (id_strategy(), any::<u64>(), f.clone(), f.clone()).prop_map(
                |(robot, seq, x_m, y_m)| Message::Goal(Goal {
                    robot,
                    seq,
                    target: (seq % 3 != 0).then_some(GoalTarget {
                        x_m,
                        y_m,
                        theta_rad: (seq % 2 == 0).then_some(x_m / 1e6),
                    }),
                })
            ),
            (id_strategy(), any::<u64>(), f.clone(), f.clone()).prop_map(
                |(robot, seq, x_m, y_m)| Message::GoalEvent(GoalEvent {
                    planner: crate::PlannerId::new(robot.as_str()).expect("same rules"),
                    robot,
                    seq,
                    target: (seq % 3 != 0).then_some(GoalTarget::at(x_m, y_m)),
                    kind: [
                        GoalEventKind::Reached,
                        GoalEventKind::Stuck,
                        GoalEventKind::Cancelled
                    ][(seq % 3) as usize],
                    pose: Pose2::new(y_m, x_m, 0.5),
                })
            ),
            (id_strategy(), any::<u64>(), f.clone(), f.clone()).prop_map(
                |(robot, seq, v_mps, omega_radps)| Message::Nominal(NominalCommand {
                    robot,
                    seq,
                    v_mps,
                    omega_radps,
                })
            ),
            (
                id_strategy(),
                any::<u64>(),
                prop::collection::vec((f.clone(), f.clone()), 0..5),
                any::<bool>()
            )
                .prop_map(|(robot, scan_seq, c, fallback)| Message::Telemetry(
                    Telemetry {
                        robot,
                        scan_seq,
                        models: c
                            .into_iter()
                            .map(|(x, y)| ModelTelemetry {
                                center: [x, y],
                                a_m: 0.1,
                                b_m: 0.05,
                                phi_rad: 0.3,
                                h: x
                            })
                            .collect(),
                        solve_ns: scan_seq / 2,
                        status: if fallback {
                            PlanStatus::Stuck
                        } else {
                            PlanStatus::Solved
                        },
                        fallback,
                        memory_cells: (scan_seq % 1000) as u32,
                        remembered: vec![[0.5, -0.25]; (scan_seq % 3) as usize],
                        filter: fallback.then_some(FilterReport {
                            nominal: [0.2, 0.1],
                            command: [0.05, 0.4],
                        }),
                    }
                )),
            (
                id_strategy(),
                prop::collection::vec((id_strategy(), any::<u64>()), 0..5)
            )
                .prop_map(|(planner, rs)| Message::Status(Status {
                    planner: crate::PlannerId::new(planner.as_str()).expect("same rules"),
                    robots: rs
                        .into_iter()
                        .map(|(robot, n)| RobotStatus {
                            robot,
                            scan_age_ns: n,
                            solve_median_ns: n / 3,
                            solve_p99_ns: n / 2,
                            deadline_misses: n % 7,
                            fallbacks: n % 5,
                            rejected: n % 3,
                            scans_received: n / 5,
                            commands_sent: n / 6,
                            scans_skipped: n % 11,
                            scans_shed: n % 5,
                            qp_infeasible: n % 13,
                            sensor_faults: n % 7,
                            last_sensor_fault: None,
                            goal: (n % 2 == 0).then_some([n as f64 * 1e-3, -1.5]),
                            goal_theta_rad: (n % 4 == 0).then_some(0.25),
                            goal_seq: n / 9,
                            at_goal: n % 2 == 1,
                            stuck: n % 3 == 1,
                            recoveries: n % 4,
                            pose: (n % 3 == 0).then_some(Pose2::new(1.0, 2.0, 0.5)),
                            base: (n % 5 == 0).then_some(BaseReport {
                                battery_v: 12.1,
                                status: 0,
                            }),
                            planning: n % 4 == 0,
                            filtered: n / 4,
                            filter_changed: n / 8,
                            last_filter: (n % 3 == 1).then_some(FilterReport {
                                nominal: [-0.1, 0.0],
                                command: [0.0, 0.0],
                            }),
                        })
                        .collect(),
                    rejected_unattributed: 4,
                })),
        ]
    }

    proptest! {
        #[test]
        fn every_message_round_trips(m in message_strategy()) {
            let bytes = encode(&m).expect("encodes");
            prop_assert_eq!(decode(&bytes), Ok(m));
        }

        #[test]
        fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
            let _ = decode(&bytes);
        }

        #[test]
        fn mutated_frames_never_panic(m in message_strategy(), at in any::<prop::sample::Index>(), byte in any::<u8>()) {
            let mut bytes = encode(&m).expect("encodes");
            let i = at.index(bytes.len());
            bytes[i] = byte;
            let _ = decode(&bytes);
        }
    }
}
