//! The agent loop on the robot: publish scans and odometry, declare liveliness, pass every
//! command through the [`CommandGate`], drive, and stop on its own when commands stop.
//!
//! The hardware sits behind [`Driver`], so a ROS 2 driver can replace the simulator without
//! touching this loop. The robot's clock is passed in ([`Clock`]).

use crate::gate::{CommandGate, GateStats, Verdict};
use crate::nominal::{DriverNominal, NominalInbox, NominalReading, NominalStats};
use fleet_glue::{declare_error, declared_key, lock_unpoisoned, TransportError};
use fleet_sim::sim::Simulator;
use fleet_sim::world::World;
use proto::clock::Clock;
use proto::keys::Keys;
use proto::msg::{self, BaseReport, Command, Goal, GoalTarget, Message, Odom, Scan};
use proto::{LaserScan, PlannerId, Pose2, RobotId};
use serde::Deserialize;
use std::collections::VecDeque;
use std::future::Future;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Odometry as a driver reports it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OdomReading {
    pub pose: Pose2,
    pub v_mps: f64,
    pub omega_radps: f64,
}

/// Why a driver failed.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    #[error("driver: {0}")]
    Failed(String),
}

/// Why the agent loop ended other than by its shutdown signal.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    #[error(transparent)]
    Transport(#[from] TransportError),
    #[error(transparent)]
    Driver(#[from] DriverError),
}

/// The robot's hardware, or a simulation of it.
pub trait Driver: Send {
    /// Brings the robot up to `now_ns` on its clock (a simulator integrates to it, hardware
    /// reads its sensors). Returns a scan when a LiDAR revolution has completed.
    fn advance(&mut self, now_ns: u64) -> Result<Option<LaserScan>, DriverError>;
    fn odometry(&self) -> OdomReading;
    /// The velocity to drive at from `now_ns` on. Called on every loop turn and every
    /// command, changed or not: the driver decides what reaches the hardware.
    fn set_velocity(
        &mut self,
        v_mps: f64,
        omega_radps: f64,
        now_ns: u64,
    ) -> Result<(), DriverError>;
    /// Stops the robot for good: the agent is leaving. A driver that sends commands over a
    /// link sends the stop whatever it sent before.
    fn stop(&mut self, now_ns: u64) -> Result<(), DriverError> {
        self.set_velocity(0.0, 0.0, now_ns)
    }
    /// Notified when the driver has a scan ready, so that the agent passes it on at once
    /// rather than at its next loop turn. `None`: scans come only at loop turns.
    fn scan_ready(&self) -> Option<Arc<tokio::sync::Notify>> {
        None
    }
    /// Why the driver does not trust the LiDAR revolution `advance` returned last, if it does
    /// not (packets refused, a turn too slow or too fast): it travels with the scan, and the
    /// planner answers with a stop. Drivers that cannot tell say nothing.
    fn lidar_fault(&self) -> Option<String> {
        None
    }
    /// What the base itself reports (battery, status), when the driver reads it; it travels
    /// with the odometry to the planner's status.
    fn base_report(&self) -> Option<BaseReport> {
        None
    }
    /// In filter mode, the newest nominal command the driver's own side received (the ROS 2
    /// driver's `cmd_vel_in`); `None` when it has none. Asked at every loop turn.
    fn nominal(&self) -> Option<DriverNominal> {
        None
    }
    /// Once a second, how the agent is doing, for a driver that reports the robot's health
    /// where its users look (the ROS 2 driver's `/diagnostics`). Most drivers report nothing.
    fn health(&mut self, _health: &AgentHealth, _now_ns: u64) {}
    /// The newest goal the driver's own side was given (the ROS 2 driver's `goal_pose`,
    /// already in the fleet's frame), or a cancel; `None` when it has had none. Asked at
    /// every loop turn: a new `count` is a new goal, which outranks every goal before it.
    fn goal(&self) -> Option<DriverGoal> {
        None
    }
}

/// How the agent is doing ([`Driver::health`]).
#[derive(Clone, Debug, PartialEq)]
pub struct AgentHealth {
    pub robot: RobotId,
    pub mode: AgentMode,
    /// A fresh command is in force: the robot moves on the planner's word. False: the robot
    /// is held still (no command yet, or none fresh within the hold).
    pub commanded: bool,
    pub following: Option<proto::PlannerId>,
    /// Since the last command applied, robot clock; `None` before the first.
    pub command_age_ns: Option<u64>,
    /// Scan to command over the last applied commands (up to [`HEALTH_LATENCIES`]), median.
    pub latency_p50_ns: Option<u64>,
    pub gate: GateStats,
    pub scans_published: u64,
    pub velocity: (f64, f64),
    pub goal: Option<[f64; 2]>,
}

/// How many of the latest latencies [`AgentHealth::latency_p50_ns`] is over.
pub const HEALTH_LATENCIES: usize = 50;

/// A goal from the driver's own side ([`Driver::goal`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriverGoal {
    /// Goals the driver has taken so far: a new count, a new goal.
    pub count: u64,
    /// `None`: a cancel.
    pub target: Option<GoalTarget>,
}

/// A robot of a simulated world that may be shared with other robots' drivers: whichever
/// driver advances first moves the whole world.
#[derive(Debug)]
pub struct SimDriver {
    world: Arc<Mutex<Simulator>>,
    index: usize,
    scan_period_ns: u64,
    next_scan_ns: u64,
}

impl SimDriver {
    /// Robot `index` of a shared simulated world. Its first scan is at time 0.
    pub fn new(world: Arc<Mutex<Simulator>>, index: usize) -> Self {
        let rate_hz = lock_unpoisoned(&world).world.lidar.rate_hz;
        Self {
            world,
            index,
            scan_period_ns: (1e9 / rate_hz).round() as u64,
            next_scan_ns: 0,
        }
    }

    /// A world of its own holding only robot `id` of `world`: what one agent process
    /// simulates. Other robots of the file are other processes' business.
    pub fn alone(world: &World, id: &RobotId, seed: u64, physics_dt_s: f64) -> Option<Self> {
        let mut own = world.clone();
        own.robots.retain(|r| &r.id == id);
        if own.robots.is_empty() {
            return None;
        }
        let sim = Simulator::new(own, seed, physics_dt_s);
        Some(Self::new(Arc::new(Mutex::new(sim)), 0))
    }

    pub fn world(&self) -> &Arc<Mutex<Simulator>> {
        &self.world
    }

    /// Which robot of the world this driver drives.
    pub fn index(&self) -> usize {
        self.index
    }
}

impl Driver for SimDriver {
    fn advance(&mut self, now_ns: u64) -> Result<Option<LaserScan>, DriverError> {
        let mut sim = lock_unpoisoned(&self.world);
        let now_s = now_ns as f64 * 1e-9;
        let half_step_s = 0.5 * sim.physics_dt_s();
        while sim.time_s + half_step_s < now_s {
            sim.step();
        }
        if now_ns < self.next_scan_ns {
            return Ok(None);
        }
        // A late loop skips revolutions rather than bursting them out.
        while self.next_scan_ns <= now_ns {
            self.next_scan_ns += self.scan_period_ns;
        }
        Ok(Some(sim.scan(self.index)))
    }

    fn odometry(&self) -> OdomReading {
        let sim = lock_unpoisoned(&self.world);
        let r = &sim.robots[self.index];
        // What wheel odometry reports: the true pose and speed unless the simulator's profile
        // drifts it or limits the acceleration.
        OdomReading {
            pose: r.odom,
            v_mps: r.velocity.0,
            omega_radps: r.velocity.1,
        }
    }

    fn set_velocity(
        &mut self,
        v_mps: f64,
        omega_radps: f64,
        _now_ns: u64,
    ) -> Result<(), DriverError> {
        lock_unpoisoned(&self.world).set_command(self.index, v_mps, omega_radps);
        Ok(())
    }
}

/// Settings of the agent loop: the top-level keys of `agent.toml` (its driver tables are
/// `robot-agent`'s); every field has a default.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AgentSettings {
    /// Key prefix of the fleet. Default `fleet`.
    pub prefix: String,
    /// Longest time a command is driven without a fresh one, ms. Default 300 (1.5 LiDAR
    /// periods at 5 Hz: one lost answer is ridden through, two stop the robot).
    pub hold_ms: u64,
    /// Odometry publishing rate, Hz. Default 20.
    pub odom_rate_hz: f64,
    /// Rate of the loop that drives the robot and checks the hold, Hz. Default 100.
    pub control_rate_hz: f64,
    /// How often the robot re-announces its goal, s, so that a restarted planner picks it up.
    /// Default 1.
    pub goal_announce_s: f64,
    /// Shortest time between two log lines about rejected messages, s. Default 1.
    pub reject_log_interval_s: f64,
    /// The oldest a command's scan may be when the command arrives, ms on the robot's own
    /// clock, whatever deadline the planner wrote. Default 200 (one LiDAR period at 5 Hz; the
    /// planner's own deadline is 150).
    pub max_command_age_ms: u64,
    /// `goal` (the default): the planner steers the robot to its goal. `filter`: something
    /// else drives the robot (Nav2's controller, a joystick) and sends nominal commands, to
    /// the driver's side (ROS 2: `cmd_vel_in`) or to the robot's `nominal` key; each scan
    /// carries the newest, and the planner answers with the safe command closest to it.
    pub mode: AgentMode,
    /// In filter mode, a nominal older than this when a scan goes out is sent as a stop, ms.
    /// Default 500.
    pub nominal_timeout_ms: u64,
}

/// What drives the robot: the planner to a goal, or someone else through the safety filter.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum AgentMode {
    #[default]
    Goal,
    Filter,
}

impl proto::choice::Choice for AgentMode {
    const CHOICES: &'static [(Self, &'static str, &'static str)] = &[
        (
            AgentMode::Goal,
            "goal",
            "The planner steers the robot to its goal (the default)",
        ),
        (
            AgentMode::Filter,
            "filter",
            "A safety filter: nominal commands in (cmd_vel_in, or the robot's `nominal` key), the safe command closest to each out",
        ),
    ];
}

impl std::fmt::Display for AgentMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(proto::choice::Choice::choice_name(*self))
    }
}

impl Default for AgentSettings {
    fn default() -> Self {
        Self {
            prefix: "fleet".into(),
            hold_ms: 300,
            odom_rate_hz: 20.0,
            control_rate_hz: 100.0,
            goal_announce_s: 1.0,
            reject_log_interval_s: 1.0,
            max_command_age_ms: 200,
            mode: AgentMode::Goal,
            nominal_timeout_ms: 500,
        }
    }
}

/// A refused agent setting.
#[derive(Debug, thiserror::Error)]
#[error("agent setting `{field}`: {reason}")]
pub struct SettingError {
    pub field: &'static str,
    pub reason: String,
}

impl AgentSettings {
    pub fn validate(&self) -> Result<(), SettingError> {
        let positive = |field: &'static str, v: f64| {
            proto::positive(field, v).map_err(|e| SettingError {
                field,
                reason: format!("must be a positive number, got {}", e.value),
            })
        };
        Keys::new(&self.prefix).map_err(|e| SettingError {
            field: "prefix",
            reason: e.to_string(),
        })?;
        positive("hold_ms", self.hold_ms as f64)?;
        positive("odom_rate_hz", self.odom_rate_hz)?;
        positive("control_rate_hz", self.control_rate_hz)?;
        positive("goal_announce_s", self.goal_announce_s)?;
        positive("reject_log_interval_s", self.reject_log_interval_s)?;
        positive("max_command_age_ms", self.max_command_age_ms as f64)?;
        positive("nominal_timeout_ms", self.nominal_timeout_ms as f64)?;
        Ok(())
    }

    pub fn hold_ns(&self) -> u64 {
        self.hold_ms.saturating_mul(1_000_000)
    }
}

/// Stops the robot when dropped, unless the agent stopped it itself: any way out of the
/// agent loop (an error returned with `?`, a panic unwinding) leaves the base commanded to
/// zero.
struct StopOnExit<'a> {
    driver: &'a mut dyn Driver,
    clock: &'a dyn Clock,
    done: bool,
}

impl Drop for StopOnExit<'_> {
    fn drop(&mut self) {
        if !self.done {
            if let Err(e) = self.driver.stop(self.clock.now_ns()) {
                tracing::error!(error = %e, "could not stop the robot on the way out");
            }
        }
    }
}

/// Latencies kept for the figures: the most recent ones.
const LATENCY_WINDOW: usize = 10_000;

/// What an agent has done so far; shared with whoever started it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AgentStats {
    pub gate: GateStats,
    pub scans_published: u64,
    pub odom_published: u64,
    /// Frames on the goal key that did not decode.
    pub goals_undecodable: u64,
    /// The goal the robot holds.
    pub goal: Option<[f64; 2]>,
    /// Robot clock of the last watchdog stop.
    pub last_stop_ns: Option<u64>,
    /// The velocity being driven.
    pub velocity: (f64, f64),
    /// Robot clock of the last command applied.
    pub last_applied_ns: Option<u64>,
    /// The planner whose commands the gate takes.
    pub following: Option<proto::PlannerId>,
    /// Scan published to its command received, robot clock, ns, for applied commands (the
    /// most recent [`LATENCY_WINDOW`]).
    pub latencies_ns: VecDeque<u64>,
    /// Filter mode: the nominal commands taken and refused.
    pub nominal: NominalStats,
    /// Filter mode: a nominal's arrival to the base being given the command that answered
    /// it, robot clock, ns, for applied commands on fresh nominals (the most recent
    /// [`LATENCY_WINDOW`]).
    pub nominal_latencies_ns: VecDeque<u64>,
}

/// What `robot-agent run` reports when it exits, as `--json` prints it.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct AgentSummary {
    pub robot: String,
    pub scans_published: u64,
    pub odom_published: u64,
    pub gate: GateStats,
    /// The planner followed last.
    pub following: Option<String>,
    /// Every command not applied (the gate's refusals summed).
    pub rejected: u64,
    /// Scan published to its command received, for applied commands, ms.
    pub latency_p50_ms: f64,
    pub latency_p99_ms: f64,
    pub latency_max_ms: f64,
    pub latency_samples: usize,
    /// Filter mode: the nominal commands taken, refused and sent stale, and a nominal's
    /// arrival to the base being given its answer, for applied answers, ms.
    pub nominal: NominalStats,
    pub nominal_latency_p50_ms: f64,
    pub nominal_latency_p99_ms: f64,
}

/// How often the driver hears how the agent is doing, ns.
const HEALTH_PERIOD_NS: u64 = 1_000_000_000;

impl AgentStats {
    /// How robot `robot` is doing at `now_ns` (robot clock), in `mode`, with a hold of
    /// `hold_ns`.
    pub fn health(
        &self,
        robot: &RobotId,
        mode: AgentMode,
        now_ns: u64,
        hold_ns: u64,
    ) -> AgentHealth {
        let command_age_ns = self.last_applied_ns.map(|t| now_ns.saturating_sub(t));
        let mut recent: Vec<u64> = self
            .latencies_ns
            .iter()
            .rev()
            .take(HEALTH_LATENCIES)
            .copied()
            .collect();
        recent.sort_unstable();
        AgentHealth {
            robot: robot.clone(),
            mode,
            commanded: command_age_ns.is_some_and(|a| a <= hold_ns),
            following: self.following.clone(),
            command_age_ns,
            latency_p50_ns: recent.get(recent.len() / 2).copied(),
            gate: self.gate,
            scans_published: self.scans_published,
            velocity: self.velocity,
            goal: self.goal,
        }
    }

    /// The exit summary of robot `robot`.
    pub fn summary(&self, robot: &RobotId) -> AgentSummary {
        let (p50, p99, max) = self.latency_p50_p99_max_ns();
        let (nominal_p50, nominal_p99, _) =
            proto::stats::p50_p99_max(self.nominal_latencies_ns.iter().copied());
        AgentSummary {
            robot: robot.to_string(),
            scans_published: self.scans_published,
            odom_published: self.odom_published,
            gate: self.gate,
            following: self.following.as_ref().map(ToString::to_string),
            rejected: self.gate.rejected(),
            latency_p50_ms: p50 as f64 * 1e-6,
            latency_p99_ms: p99 as f64 * 1e-6,
            latency_max_ms: max as f64 * 1e-6,
            latency_samples: self.latencies_ns.len(),
            nominal: self.nominal,
            nominal_latency_p50_ms: nominal_p50 as f64 * 1e-6,
            nominal_latency_p99_ms: nominal_p99 as f64 * 1e-6,
        }
    }

    /// `(p50, p99, max)` of the kept latencies, ns; zeros when there are none.
    pub fn latency_p50_p99_max_ns(&self) -> (u64, u64, u64) {
        proto::stats::p50_p99_max(self.latencies_ns.iter().copied())
    }
}

/// Counts events and lets one log line through per interval.
#[derive(Debug)]
struct LogLimiter {
    interval_ns: u64,
    next_ns: u64,
    suppressed: u64,
}

impl LogLimiter {
    fn new(interval_s: f64) -> Self {
        Self {
            interval_ns: (interval_s * 1e9) as u64,
            next_ns: 0,
            suppressed: 0,
        }
    }

    /// `Some(n)` when a line may be logged, `n` being how many were held back before it.
    fn allow(&mut self, now_ns: u64) -> Option<u64> {
        if now_ns >= self.next_ns {
            self.next_ns = now_ns.saturating_add(self.interval_ns);
            Some(std::mem::take(&mut self.suppressed))
        } else {
            self.suppressed += 1;
            None
        }
    }
}

/// The goal the agent holds and re-announces. `seq` orders goals from every source: the
/// newest wins. A seq ahead of the agent's wall clock is held only as far as the clock (a
/// forged frame's near `u64::MAX` would otherwise outrank every goal an operator can send);
/// a Pi without a clock battery that boots behind holds goals at lower seqs, which costs
/// only the order of two goals sent within that lag of each other.
#[derive(Clone, Copy, Debug, PartialEq)]
struct HeldGoal {
    seq: u64,
    /// `None`: cancelled.
    target: Option<GoalTarget>,
}

type Inbox = zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// A robot's end of the wire contract: its publishers, its subscriptions and its liveliness
/// token (declared last, so that a planner that sees the robot can already reach it).
#[derive(Debug)]
pub struct RobotLink {
    pub scan: zenoh::pubsub::Publisher<'static>,
    pub odom: zenoh::pubsub::Publisher<'static>,
    pub goal: zenoh::pubsub::Publisher<'static>,
    pub commands: Inbox,
    pub goals: Inbox,
    /// Nominal commands, for filter mode.
    pub nominals: Inbox,
    /// The planners' liveliness tokens: the gate lets go of a planner when its token goes.
    pub planners: Inbox,
    _token: zenoh::liveliness::LivelinessToken,
}

impl RobotLink {
    pub async fn declare(
        session: &zenoh::Session,
        keys: &Keys,
        robot: &RobotId,
    ) -> Result<Self, TransportError> {
        // Not express: a frame still goes out at once on an idle link (zenoh waits for more
        // only while frames keep coming), and a router carrying many robots can batch them
        // towards the planner, one write for many.
        let publisher = |key: String| async move {
            let declared = declared_key(session, &key)?;
            session
                .declare_publisher(declared)
                .await
                .map_err(declare_error("publisher", &key))
        };
        let subscriber = |key: String| async move {
            session
                .declare_subscriber(key.clone())
                .await
                .map_err(declare_error("subscriber", &key))
        };
        let scan = publisher(keys.scan(robot)).await?;
        let odom = publisher(keys.odom(robot)).await?;
        let goal = publisher(keys.goal(robot)).await?;
        let commands = subscriber(keys.cmd(robot)).await?;
        let goals = subscriber(keys.goal(robot)).await?;
        let nominals = subscriber(keys.nominal(robot)).await?;
        let planners_key = keys.all_planners_alive();
        let planners = session
            .liveliness()
            .declare_subscriber(planners_key.clone())
            .await
            .map_err(declare_error("liveliness subscriber", &planners_key))?;
        let alive_key = keys.alive(robot);
        let token = session
            .liveliness()
            .declare_token(alive_key.clone())
            .await
            .map_err(declare_error("liveliness token", &alive_key))?;
        Ok(Self {
            scan,
            odom,
            goal,
            commands,
            goals,
            nominals,
            planners,
            _token: token,
        })
    }
}

/// What the agent loop did, told as it happens to an [`AgentObserver`] (a recorder).
#[derive(Clone, Copy, Debug)]
pub enum AgentEvent<'a> {
    /// Odometry published, stamped `stamp_ns` (robot clock). A scan's own odometry comes
    /// first, of the same stamp.
    Odometry {
        seq: u64,
        stamp_ns: u64,
        odom: &'a OdomReading,
    },
    /// A scan published, stamped `stamp_ns` (robot clock).
    Scan {
        seq: u64,
        stamp_ns: u64,
        scan: &'a LaserScan,
        lidar_fault: Option<&'a str>,
    },
    /// A frame arrived on the command key, and what the gate did with it.
    Command(CommandEvent<'a>),
    /// The velocity given to the base changed, for `cause`.
    Velocity {
        stamp_ns: u64,
        v_mps: f64,
        omega_radps: f64,
        cause: VelocityCause,
    },
}

/// A frame on the command key and the gate's verdict on it.
#[derive(Clone, Copy, Debug)]
pub struct CommandEvent<'a> {
    /// When it arrived, robot clock, ns.
    pub received_ns: u64,
    /// `None`: the frame did not decode as a command (counted as `undecodable`).
    pub command: Option<&'a Command>,
    /// `None` with `command`.
    pub verdict: Option<Verdict>,
    /// The velocity given to the base once the gate had judged it.
    pub v_mps: f64,
    pub omega_radps: f64,
    /// The planner the gate follows after it.
    pub following: Option<&'a PlannerId>,
}

/// Why the velocity given to the base changed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VelocityCause {
    /// A command was applied.
    Command,
    /// The hold ran out with no fresh command: the robot stops.
    WatchdogStop,
    /// The agent is leaving: the robot stops.
    Shutdown,
}

impl VelocityCause {
    /// `command`, `watchdog_stop` or `shutdown`.
    pub fn name(self) -> &'static str {
        match self {
            VelocityCause::Command => "command",
            VelocityCause::WatchdogStop => "watchdog_stop",
            VelocityCause::Shutdown => "shutdown",
        }
    }
}

/// Told every [`AgentEvent`] of the loop, on the loop's task: it must return at once (a
/// recorder hands the event to a thread of its own), or it delays the control loop.
pub trait AgentObserver: Send + Sync {
    fn on_event(&self, event: &AgentEvent<'_>);
}

/// The observer of [`run_agent`]: none.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoObserver;

impl AgentObserver for NoObserver {
    fn on_event(&self, _: &AgentEvent<'_>) {}
}

/// Runs the agent of `robot` on `session` until `shutdown` resolves, then stops the robot.
///
/// `goal` is the robot's starting mission (seq 0): any goal an operator sends is newer.
#[allow(clippy::too_many_arguments)]
pub async fn run_agent(
    session: &zenoh::Session,
    robot: RobotId,
    driver: &mut dyn Driver,
    settings: &AgentSettings,
    clock: &dyn Clock,
    goal: Option<[f64; 2]>,
    stats: Arc<Mutex<AgentStats>>,
    shutdown: impl Future<Output = ()>,
) -> Result<AgentStats, AgentError> {
    run_agent_observed(
        session,
        robot,
        driver,
        settings,
        clock,
        goal,
        stats,
        shutdown,
        &NoObserver,
    )
    .await
}

/// [`run_agent`], telling `observer` every scan, odometry, command and velocity change.
#[allow(clippy::too_many_arguments)]
pub async fn run_agent_observed(
    session: &zenoh::Session,
    robot: RobotId,
    driver: &mut dyn Driver,
    settings: &AgentSettings,
    clock: &dyn Clock,
    goal: Option<[f64; 2]>,
    stats: Arc<Mutex<AgentStats>>,
    shutdown: impl Future<Output = ()>,
    observer: &dyn AgentObserver,
) -> Result<AgentStats, AgentError> {
    let keys = Keys::new(&settings.prefix).map_err(|e| TransportError::Setting {
        field: "prefix",
        value: settings.prefix.clone(),
        reason: e.to_string(),
    })?;
    let link = RobotLink::declare(session, &keys, &robot).await?;
    let (scan_pub, odom_pub, goal_pub) = (&link.scan, &link.odom, &link.goal);
    let (cmd_sub, goal_sub, planners_sub) = (&link.commands, &link.goals, &link.planners);
    let nominal_sub = &link.nominals;
    let filter_mode = settings.mode == AgentMode::Filter;
    let mut nominals = NominalInbox::new(settings.nominal_timeout_ms.saturating_mul(1_000_000));
    // The count of the driver's newest nominal taken.
    let mut driver_nominals: Option<u64> = None;
    tracing::info!(%robot, prefix = %settings.prefix, hold_ms = settings.hold_ms, "agent up");

    // A fresh epoch per run: answers to a previous run of this agent are refused.
    let epoch: u64 = rand::random();
    let mut gate = CommandGate::new(
        robot.clone(),
        settings.hold_ns(),
        settings.max_command_age_ms.saturating_mul(1_000_000),
        epoch,
    );
    // Whatever ends this function (its shutdown, an error, a panic), the base is stopped.
    let mut guard = StopOnExit {
        driver,
        clock,
        done: false,
    };
    let driver = &mut *guard.driver;
    let mut held_goal = goal.map(|[x_m, y_m]| HeldGoal {
        seq: 0,
        target: Some(GoalTarget::at(x_m, y_m)),
    });
    // The count of the driver's newest goal taken.
    let mut driver_goals: Option<u64> = None;
    let mut reject_log = LogLimiter::new(settings.reject_log_interval_s);
    let (mut scan_seq, mut odom_seq) = (0u64, 0u64);
    let odom_period_ns = (1e9 / settings.odom_rate_hz) as u64;
    let goal_period_ns = (settings.goal_announce_s * 1e9) as u64;
    let (mut next_odom_ns, mut next_goal_ns, mut next_health_ns) = (0u64, 0u64, 0u64);
    let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / settings.control_rate_hz));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    tokio::pin!(shutdown);
    let scan_ready = driver.scan_ready();
    let scan_ready = || async {
        match &scan_ready {
            Some(notify) => notify.notified().await,
            None => std::future::pending().await,
        }
    };

    loop {
        let turn = tokio::select! {
            _ = &mut shutdown => break,
            sample = cmd_sub.recv_async() => {
                let Ok(sample) = sample else { break };
                let now_ns = clock.now_ns();
                let mut latency_ns = None;
                let (switches, stops) =
                    (gate.stats().planner_switches, gate.stats().watchdog_stops);
                let command = match msg::decode(&sample.payload().to_bytes()) {
                    Ok(Message::Command(cmd)) => Some(cmd),
                    _ => None,
                };
                let verdict = match &command {
                    Some(cmd) => {
                        latency_ns = Some(now_ns.saturating_sub(cmd.scan_stamp_ns));
                        Some(gate.offer(cmd, now_ns))
                    }
                    None => {
                        gate.note_undecodable();
                        None
                    }
                };
                if gate.stats().planner_switches != switches {
                    tracing::info!(%robot, planner = ?gate.following(), "following another planner");
                }
                if verdict != Some(Verdict::Applied) {
                    if let Some(held_back) = reject_log.allow(now_ns) {
                        let s = gate.stats();
                        tracing::warn!(%robot, ?verdict, held_back, late = s.late, stale = s.stale,
                            duplicate = s.duplicate, other_planner = s.other_planner, undecodable = s.undecodable,
                            "command rejected");
                    }
                }
                let (v, omega) = gate.velocity(now_ns);
                driver.set_velocity(v, omega, now_ns)?;
                observer.on_event(&AgentEvent::Command(CommandEvent {
                    received_ns: now_ns,
                    command: command.as_ref(),
                    verdict,
                    v_mps: v,
                    omega_radps: omega,
                    following: gate.following(),
                }));
                let cause = if verdict == Some(Verdict::Applied) {
                    Some(VelocityCause::Command)
                } else {
                    (gate.stats().watchdog_stops != stops).then_some(VelocityCause::WatchdogStop)
                };
                if let Some(cause) = cause {
                    observer.on_event(&AgentEvent::Velocity {
                        stamp_ns: now_ns,
                        v_mps: v,
                        omega_radps: omega,
                        cause,
                    });
                }
                let mut st = lock_unpoisoned(&stats);
                st.gate = gate.stats();
                st.velocity = (v, omega);
                st.following = gate.following().cloned();
                if verdict == Some(Verdict::Applied) {
                    st.last_applied_ns = Some(now_ns);
                }
                if let (Some(Verdict::Applied), Some(l)) = (verdict, latency_ns) {
                    keep_latest(&mut st.latencies_ns, l);
                    if let Some(l) = command.as_ref().and_then(|c| nominals.applied(c.scan_seq, now_ns)) {
                        keep_latest(&mut st.nominal_latencies_ns, l);
                    }
                }
                false
            }
            sample = nominal_sub.recv_async() => {
                let Ok(sample) = sample else { break };
                match msg::decode(&sample.payload().to_bytes()) {
                    Ok(Message::Nominal(n)) => nominals.offer_frame(&n, &robot, clock.now_ns()),
                    _ => nominals.note_undecodable(),
                }
                lock_unpoisoned(&stats).nominal = nominals.stats();
                false
            }
            sample = planners_sub.recv_async() => {
                let Ok(sample) = sample else { break };
                if sample.kind() == zenoh::sample::SampleKind::Delete {
                    if let Some(planner) = keys.planner_of(sample.key_expr().as_str()) {
                        tracing::info!(%robot, %planner, "planner gone");
                        gate.planner_gone(&planner);
                        lock_unpoisoned(&stats).following = gate.following().cloned();
                    }
                }
                false
            }
            sample = goal_sub.recv_async() => {
                let Ok(sample) = sample else { break };
                match msg::decode(&sample.payload().to_bytes()) {
                    // Decoded frames are finite (`msg::decode`).
                    Ok(Message::Goal(g)) if g.robot == robot => {
                        if held_goal.is_none_or(|h| g.seq > h.seq) {
                            tracing::info!(%robot, target = ?g.target, seq = g.seq, "new goal");
                            let seq = g.seq.min(proto::clock::unix_ns(std::time::SystemTime::now()));
                            held_goal = Some(HeldGoal { seq, target: g.target });
                            lock_unpoisoned(&stats).goal = g.target.map(|t| t.xy());
                        }
                    }
                    Ok(Message::Goal(_)) => {}
                    _ => lock_unpoisoned(&stats).goals_undecodable += 1,
                }
                false
            }
            _ = tick.tick() => true,
            _ = scan_ready() => true,
        };
        if turn {
            let now_ns = clock.now_ns();
            let scan = driver.advance(now_ns)?;
            let odom = driver.odometry();
            if let Some(g) = driver.goal().filter(|g| Some(g.count) != driver_goals) {
                driver_goals = Some(g.count);
                // An operator's goal, from the robot's side: the wall clock outranks the goals
                // before it, as `planner-server goal`'s does; announced at once.
                let seq = proto::clock::unix_ns(std::time::SystemTime::now());
                tracing::info!(%robot, target = ?g.target, seq, "goal from the driver");
                held_goal = Some(HeldGoal {
                    seq,
                    target: g.target,
                });
                next_goal_ns = 0;
            }
            if let Some(n) = driver
                .nominal()
                .filter(|n| Some(n.count) != driver_nominals)
            {
                driver_nominals = Some(n.count);
                nominals.offer_reading(NominalReading {
                    v_mps: n.v_mps,
                    omega_radps: n.omega_radps,
                    received_ns: now_ns,
                });
            }
            if let Some(scan) = scan {
                // Odometry of the scan's instant goes first, so that a planner reading
                // the newest odometry plans from the pose the scan was taken at.
                publish(
                    odom_pub,
                    &odom_message(&robot, odom_seq, now_ns, &odom, driver.base_report()),
                )
                .await;
                observer.on_event(&AgentEvent::Odometry {
                    seq: odom_seq,
                    stamp_ns: now_ns,
                    odom: &odom,
                });
                odom_seq += 1;
                next_odom_ns = now_ns + odom_period_ns;
                let frame = Message::Scan(Scan {
                    robot: robot.clone(),
                    epoch,
                    seq: scan_seq,
                    stamp_ns: now_ns,
                    scan,
                    lidar_fault: driver.lidar_fault(),
                    nominal: filter_mode.then(|| nominals.for_scan(scan_seq, now_ns)),
                });
                // Before the put: an answer can come back before the put returns.
                gate.published(scan_seq);
                publish(scan_pub, &frame).await;
                if let Message::Scan(s) = &frame {
                    observer.on_event(&AgentEvent::Scan {
                        seq: scan_seq,
                        stamp_ns: now_ns,
                        scan: &s.scan,
                        lidar_fault: s.lidar_fault.as_deref(),
                    });
                }
                scan_seq += 1;
            } else if now_ns >= next_odom_ns {
                publish(
                    odom_pub,
                    &odom_message(&robot, odom_seq, now_ns, &odom, driver.base_report()),
                )
                .await;
                observer.on_event(&AgentEvent::Odometry {
                    seq: odom_seq,
                    stamp_ns: now_ns,
                    odom: &odom,
                });
                odom_seq += 1;
                next_odom_ns = now_ns + odom_period_ns;
            }
            if let (Some(g), true) = (held_goal, now_ns >= next_goal_ns) {
                let frame = Message::Goal(Goal {
                    robot: robot.clone(),
                    seq: g.seq,
                    target: g.target,
                });
                publish(goal_pub, &frame).await;
                next_goal_ns = now_ns + goal_period_ns;
            }
            let stops = gate.stats().watchdog_stops;
            let (v, omega) = gate.velocity(now_ns);
            driver.set_velocity(v, omega, now_ns)?;
            if gate.stats().watchdog_stops != stops {
                observer.on_event(&AgentEvent::Velocity {
                    stamp_ns: now_ns,
                    v_mps: v,
                    omega_radps: omega,
                    cause: VelocityCause::WatchdogStop,
                });
            }
            let mut st = lock_unpoisoned(&stats);
            if st.gate.watchdog_stops != gate.stats().watchdog_stops {
                tracing::warn!(%robot, "no fresh command within the hold time: robot stopped");
            }
            st.gate = gate.stats();
            st.last_stop_ns = gate.last_stop_ns();
            st.scans_published = scan_seq;
            st.odom_published = odom_seq;
            st.velocity = (v, omega);
            st.goal = held_goal.and_then(|g| g.target).map(|t| t.xy());
            st.nominal = nominals.stats();
            if now_ns >= next_health_ns {
                next_health_ns = now_ns + HEALTH_PERIOD_NS;
                let health = st.health(&robot, settings.mode, now_ns, settings.hold_ns());
                drop(st);
                driver.health(&health, now_ns);
            }
        }
    }
    let now_ns = clock.now_ns();
    driver.stop(now_ns)?;
    guard.done = true;
    observer.on_event(&AgentEvent::Velocity {
        stamp_ns: now_ns,
        v_mps: 0.0,
        omega_radps: 0.0,
        cause: VelocityCause::Shutdown,
    });
    let mut st = lock_unpoisoned(&stats);
    st.velocity = (0.0, 0.0);
    st.gate = gate.stats();
    tracing::info!(%robot, applied = st.gate.applied, rejected = st.gate.rejected(),
        watchdog_stops = st.gate.watchdog_stops, scans = st.scans_published, "agent down");
    Ok(st.clone())
}

/// Appends `value` to a window of the most recent [`LATENCY_WINDOW`].
fn keep_latest(window: &mut VecDeque<u64>, value: u64) {
    if window.len() == LATENCY_WINDOW {
        window.pop_front();
    }
    window.push_back(value);
}

fn odom_message(
    robot: &RobotId,
    seq: u64,
    stamp_ns: u64,
    odom: &OdomReading,
    base: Option<BaseReport>,
) -> Message {
    Message::Odom(Odom {
        robot: robot.clone(),
        seq,
        stamp_ns,
        pose: odom.pose,
        v_mps: odom.v_mps,
        omega_radps: odom.omega_radps,
        base,
    })
}

/// Puts one frame; a failed put is logged, never fatal: the next period sends a fresh one.
pub async fn publish(publisher: &zenoh::pubsub::Publisher<'_>, message: &Message) {
    match msg::encode(message) {
        Ok(bytes) => {
            if let Err(e) = publisher.put(bytes).await {
                tracing::warn!(key = %publisher.key_expr(), error = %e, "put failed");
            }
        }
        Err(e) => tracing::error!(key = %publisher.key_expr(), error = %e, "cannot encode"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_log_limiter_lets_one_line_per_interval() {
        let mut l = LogLimiter::new(1.0);
        assert_eq!(l.allow(0), Some(0));
        assert_eq!(l.allow(500_000_000), None);
        assert_eq!(l.allow(900_000_000), None);
        assert_eq!(l.allow(1_000_000_000), Some(2));
    }

    #[test]
    fn settings_name_the_bad_field() {
        let s = AgentSettings {
            odom_rate_hz: 0.0,
            ..Default::default()
        };
        let err = s.validate().expect_err("refused");
        assert!(err.to_string().contains("odom_rate_hz"), "{err}");
        assert!(AgentSettings::default().validate().is_ok());
    }

    #[test]
    fn the_sim_driver_scans_at_the_lidar_rate_and_integrates_to_the_clock() {
        let text = r#"
            name = "one"
            [[robots]]
            id = "tb3_0"
            start = [0.0, 0.0, 0.0]
            goal = [1.0, 0.0]
        "#;
        let world = World::from_toml(std::path::Path::new("one.toml"), text).expect("world");
        let id = RobotId::new("tb3_0").expect("id");
        let mut d = SimDriver::alone(&world, &id, 0, 0.01).expect("robot in world");
        assert!(d.advance(0).expect("advance").is_some(), "first scan at 0");
        d.set_velocity(0.2, 0.0, 0).expect("drive");
        let period_ns = (1e9 / world.lidar.rate_hz) as u64;
        assert!(d.advance(period_ns / 2).expect("advance").is_none());
        assert!(d.advance(period_ns).expect("advance").is_some());
        let odom = d.odometry();
        let expect_m = 0.2 * period_ns as f64 * 1e-9;
        assert!(
            (odom.pose.x_m - expect_m).abs() < 0.2 * 0.011,
            "x {}",
            odom.pose.x_m
        );
        let other = RobotId::new("tb3_9").expect("id");
        assert!(SimDriver::alone(&world, &other, 0, 0.01).is_none());
    }
}
