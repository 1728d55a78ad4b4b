//! `tb3-sim`: a simulated TurtleBot3 Burger that speaks ROS 2 over Zenoh as a real one does.
//! The built-in simulator (one robot of a world file, in real time) behind the topics, types,
//! keys, attachments and liveliness tokens of `turtlebot3_node` and its LiDAR driver: it
//! publishes `scan` (as the LDS-01, LDS-02 or LDS-03 driver writes them) and `odom` (from
//! zero where it starts, as a real robot's odometry does), and drives what arrives on
//! `cmd_vel` the way the robot's chain does, holding the last command for as long as it runs.

use super::convert;
use super::link::{unix_now_ns, GraphSettings, Ros2Error, RosNode, SampleError};
use super::liveliness::Qos;
use super::msgs::{self, Twist, TwistStamped};
use crate::agent::{Driver, SimDriver};
use fleet_glue::lock_unpoisoned;
use proto::clock::Clock;
use proto::{burger, LaserScan, Pose2};
use std::collections::VecDeque;
use std::future::Future;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Which LiDAR driver's output the simulated robot publishes: the project's one LiDAR enum.
/// - LDS-01 (hls_lfcd_lds_driver): 360 beams from angle 0, 0.0 for no echo, 0.12-3.5 m.
/// - LDS-02 (ld08_driver): a beam count that changes from scan to scan (about 460 at 5 Hz),
///   NaN for no echo, `range_min` 0 and `range_max` 100 as the driver writes them, and the
///   last beam up to one increment past `angle_max`.
/// - LDS-03 (coin_d4_driver): the world's beams, NaN for no echo, `range_min` 0.10 and
///   `range_max` 100 as the driver writes them.
pub use proto::lidar::LidarModel;

/// What the robot's chain makes of a `cmd_vel`: turtlebot3_node sends `int32(x * 100)` to the
/// board (truncated toward zero to 0.01), whose firmware clamps to its limits.
pub fn firmware_velocity(v_mps: f64, omega_radps: f64) -> (f64, f64) {
    let quantised = |x: f64| {
        if x.is_finite() {
            (x * 100.0).trunc() / 100.0
        } else {
            0.0
        }
    };
    (
        quantised(v_mps).clamp(
            -burger::FIRMWARE_MAX_LINEAR_MPS,
            burger::FIRMWARE_MAX_LINEAR_MPS,
        ),
        quantised(omega_radps).clamp(
            -burger::FIRMWARE_MAX_ANGULAR_RADPS,
            burger::FIRMWARE_MAX_ANGULAR_RADPS,
        ),
    )
}

/// Settings of the simulated robot.
#[derive(Debug, Clone, PartialEq)]
pub struct Tb3SimSettings {
    pub lidar: LidarModel,
    /// Odometry rate, Hz; turtlebot3_node publishes at about 20.
    pub odom_rate_hz: f64,
}

impl Default for Tb3SimSettings {
    fn default() -> Self {
        Self {
            lidar: LidarModel::Lds01,
            odom_rate_hz: 20.0,
        }
    }
}

/// One `cmd_vel` as the simulated robot received it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CmdVelEvent {
    /// When it arrived, on the clock the simulator was given.
    pub at_ns: u64,
    pub v_mps: f64,
    pub omega_radps: f64,
}

/// `cmd_vel` events kept (the most recent).
const CMD_LOG_LEN: usize = 20_000;

/// What the simulated robot has done; shared with whoever started it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tb3SimStats {
    pub scans_published: u64,
    pub odom_published: u64,
    pub cmd_vel_received: u64,
    /// `cmd_vel` samples dropped (CDR or attachment), and the last reason.
    pub cmd_vel_undecodable: u64,
    pub last_problem: Option<String>,
    /// The most recent `cmd_vel`s.
    pub cmd_log: VecDeque<CmdVelEvent>,
    /// Where the robot is, world frame.
    pub pose: Pose2,
    pub collided: bool,
    /// Smallest clearance of its body so far, m.
    pub min_clearance_m: f64,
    pub path_length_m: f64,
    /// When the last scan was published, on the clock the simulator was given.
    pub last_scan_ns: u64,
    /// For each scan answered, its publication to the first changed `cmd_vel` after it, ns
    /// (the most recent): the whole chain's latency as the robot sees it. A scan whose answer
    /// left the command as it was sends no `cmd_vel` and is not counted, nor is the scan after
    /// it: a change then may come from elsewhere (a new goal) rather than from that scan.
    pub scan_to_cmd_vel_ns: VecDeque<u64>,
    /// Whether a changed `cmd_vel` has arrived since the last scan, and since the one before.
    answered: bool,
    answered_previous: bool,
}

impl Tb3SimStats {
    /// `(p50, p99, max)` of [`Self::scan_to_cmd_vel_ns`], ns; zeros when empty.
    pub fn scan_to_cmd_vel_p50_p99_max_ns(&self) -> (u64, u64, u64) {
        proto::stats::p50_p99_max(self.scan_to_cmd_vel_ns.iter().copied())
    }
}

/// Why the simulated robot could not run.
#[derive(Debug, thiserror::Error)]
pub enum Tb3SimError {
    #[error(transparent)]
    Ros2(#[from] Ros2Error),
}

/// The ROS scan an LDS driver would publish for `scan`, the `index`-th of the run.
fn ros_scan(scan: &LaserScan, model: LidarModel, rate_hz: f64, unix_ns: i64) -> msgs::LaserScan {
    let n = scan.ranges_m.len();
    let inc = scan.angle_increment_rad as f32;
    let angle_min = scan.angle_min_rad as f32;
    let last_beam = angle_min + (n.max(1) - 1) as f32 * inc;
    let (ranges, range_min, range_max, angle_max) = match model {
        // The world's own window, and 0.0 for no echo even when the world's LiDAR says NaN.
        LidarModel::Lds01 => (
            scan.ranges_m
                .iter()
                .map(|&r| if r > 0.0 { r } else { 0.0 })
                .collect(),
            scan.range_min_m,
            scan.range_max_m,
            last_beam,
        ),
        LidarModel::Lds02 => {
            let (range_min, range_max) = model.published_range_m();
            (
                nan_for_no_echo(&scan.ranges_m),
                range_min as f32,
                range_max as f32,
                last_beam - 0.5 * inc,
            )
        }
        LidarModel::Lds03 => {
            let (range_min, range_max) = model.published_range_m();
            (
                nan_for_no_echo(&scan.ranges_m),
                range_min as f32,
                range_max as f32,
                last_beam,
            )
        }
    };
    msgs::LaserScan {
        header: msgs::Header {
            stamp: convert::ros_time(unix_ns),
            frame_id: "base_scan".into(),
        },
        angle_min,
        angle_max,
        angle_increment: inc,
        time_increment: (1.0 / (rate_hz * n.max(1) as f64)) as f32,
        scan_time: (1.0 / rate_hz) as f32,
        range_min,
        range_max,
        ranges,
        intensities: Vec::new(),
    }
}

/// `ranges_m` with every beam that holds no return (0.0 or NaN) as NaN.
fn nan_for_no_echo(ranges_m: &[f32]) -> Vec<f32> {
    ranges_m
        .iter()
        .map(|&r| if r > 0.0 { r } else { f32::NAN })
        .collect()
}

/// The LDS-02 beam count of the `index`-th scan: 455 to 465, as a unit's speed wanders.
fn lds02_beams(index: u64) -> usize {
    455 + ((index * 7) % 11) as usize
}

/// Runs the robot `sim` drives as a TurtleBot3 on the ROS 2 graph `graph`, over `session`
/// (connected to, or being, the robot's router), until `shutdown` resolves. Its odometry
/// starts at zero at the robot's start pose. Several robots may share one simulated world
/// (see [`SimDriver::new`]): then they see and touch each other.
pub async fn run_tb3_sim(
    session: &zenoh::Session,
    graph: &GraphSettings,
    mut sim: SimDriver,
    settings: &Tb3SimSettings,
    clock: Arc<dyn Clock>,
    stats: Arc<Mutex<Tb3SimStats>>,
    shutdown: impl Future<Output = ()>,
) -> Result<Tb3SimStats, Tb3SimError> {
    let index = sim.index();
    let (robot, start, rate_hz) = {
        let w = &lock_unpoisoned(sim.world()).world;
        (
            w.robots[index].id.clone(),
            w.robots[index].start,
            w.lidar.rate_hz,
        )
    };
    let odom_from_world = start.inverse();

    let mut node = RosNode::join(session, graph, "turtlebot3_node").await?;
    let mut scan_pub = node
        .publisher::<msgs::LaserScan>(&graph.scan_topic, Qos::SENSOR_DATA)
        .await?;
    let mut odom_pub = node
        .publisher::<msgs::Odometry>(&graph.odom_topic, Qos::DEFAULT)
        .await?;
    let command = Arc::new(Mutex::new((0.0f64, 0.0f64)));
    let _cmd_sub = {
        let (command, stats, clock) = (command.clone(), stats.clone(), clock.clone());
        let on_cmd = move |cmd: Result<(f64, f64), SampleError>| {
            let at_ns = clock.now_ns();
            let mut st = lock_unpoisoned(&stats);
            match cmd {
                Ok((v, omega)) => {
                    *lock_unpoisoned(&command) = firmware_velocity(v, omega);
                    st.cmd_vel_received += 1;
                    // A repeat of the last command (the agent's repeated stop) answers no
                    // scan: only a changed command is the answer to the scan before it.
                    let changed = st
                        .cmd_log
                        .back()
                        .is_none_or(|e| (e.v_mps, e.omega_radps) != (v, omega));
                    let first = changed && !std::mem::replace(&mut st.answered, true);
                    if first && st.answered_previous {
                        let latency_ns = at_ns.saturating_sub(st.last_scan_ns);
                        if st.scan_to_cmd_vel_ns.len() == CMD_LOG_LEN {
                            st.scan_to_cmd_vel_ns.pop_front();
                        }
                        st.scan_to_cmd_vel_ns.push_back(latency_ns);
                    }
                    if st.cmd_log.len() == CMD_LOG_LEN {
                        st.cmd_log.pop_front();
                    }
                    st.cmd_log.push_back(CmdVelEvent {
                        at_ns,
                        v_mps: v,
                        omega_radps: omega,
                    });
                }
                Err(e) => {
                    st.cmd_vel_undecodable += 1;
                    st.last_problem = Some(format!("cmd_vel: {e}"));
                }
            }
        };
        if graph.stamped_cmd_vel() {
            node.subscribe::<TwistStamped, _>(&graph.cmd_vel_topic, Qos::DEFAULT, move |m| {
                on_cmd(m.map(|m| (m.twist.linear.x, m.twist.angular.z)))
            })
            .await?
        } else {
            node.subscribe::<Twist, _>(&graph.cmd_vel_topic, Qos::DEFAULT, move |m| {
                on_cmd(m.map(|m| (m.linear.x, m.angular.z)))
            })
            .await?
        }
    };
    tracing::info!(%robot, distro = %graph.distro, transport = %graph.transport,
        namespace = %graph.namespace, "simulated TurtleBot3 up");

    let odom_period_ns = (1e9 / settings.odom_rate_hz) as u64;
    let mut next_odom_ns = 0u64;
    let mut scan_index = 0u64;
    let mut tick = tokio::time::interval(Duration::from_millis(5));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = tick.tick() => {}
        }
        // The simulated world runs on the clock itself, so that robots sharing a world agree.
        let now_ns = clock.now_ns();
        let (v, omega) = *lock_unpoisoned(&command);
        let _ = sim.set_velocity(v, omega, now_ns);
        if settings.lidar == LidarModel::Lds02 {
            lock_unpoisoned(sim.world()).world.lidar.beams = lds02_beams(scan_index);
        }
        let scan = sim.advance(now_ns).unwrap_or(None);
        let reading = sim.odometry();
        let unix_ns = unix_now_ns();
        if scan.is_some() || now_ns >= next_odom_ns {
            let odom_from_robot = odom_from_world.compose(&reading.pose);
            let msg = convert::odom_to_ros(&odom_from_robot, v, omega, convert::ros_time(unix_ns));
            if let Err(e) = odom_pub.put(&msg, unix_ns) {
                tracing::warn!(error = %e, "odom not published");
            }
            lock_unpoisoned(&stats).odom_published += 1;
            next_odom_ns = now_ns + odom_period_ns;
        }
        if let Some(scan) = scan {
            let msg = ros_scan(&scan, settings.lidar, rate_hz, unix_ns);
            if let Err(e) = scan_pub.put(&msg, unix_ns) {
                tracing::warn!(error = %e, "scan not published");
            }
            scan_index += 1;
            let mut st = lock_unpoisoned(&stats);
            st.scans_published += 1;
            st.last_scan_ns = now_ns;
            st.answered_previous = std::mem::replace(&mut st.answered, false);
        }
        let world_sim = lock_unpoisoned(sim.world());
        let r = &world_sim.robots[index];
        let mut st = lock_unpoisoned(&stats);
        st.pose = r.pose;
        st.collided = r.collided;
        st.min_clearance_m = r.min_clearance_m;
        st.path_length_m = r.path_length_m;
    }
    let st = lock_unpoisoned(&stats).clone();
    tracing::info!(%robot, collided = st.collided, min_clearance_m = st.min_clearance_m,
        cmd_vel = st.cmd_vel_received, "simulated TurtleBot3 down");
    Ok(st)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::LidarMount;

    #[test]
    fn the_firmware_truncates_to_centimetres_and_clamps() {
        assert_eq!(firmware_velocity(0.129, -0.019), (0.12, -0.01));
        let (v, w) = firmware_velocity(0.22, 2.84);
        assert!(
            (v - 0.2108).abs() < 1e-4 && (w - 2.635).abs() < 1e-3,
            "{v} {w}"
        );
        assert_eq!(firmware_velocity(f64::NAN, 1.0), (0.0, 1.0));
    }

    #[test]
    fn simulated_lds_scans_are_accepted_by_the_driver_side_as_written() {
        let scan = LaserScan {
            angle_min_rad: 0.0,
            angle_increment_rad: std::f64::consts::TAU / 461.0,
            range_min_m: 0.12,
            range_max_m: 3.5,
            ranges_m: (0..461)
                .map(|b| if b % 3 == 0 { 0.0 } else { 1.5 })
                .collect(),
        };
        for model in LidarModel::ALL {
            let msg = ros_scan(&scan, model, 5.0, 0);
            let back = convert::scan_from_ros(&msg, &LidarMount::default()).expect("fits");
            assert_eq!(back.ranges_m.len(), 461);
            let no_echo = back.ranges_m[0];
            match model {
                LidarModel::Lds01 => assert_eq!(no_echo, 0.0),
                LidarModel::Lds02 | LidarModel::Lds03 => assert!(no_echo.is_nan()),
            }
            assert_eq!(back.ranges_m[1], 1.5);
            let window = (msg.range_min, msg.range_max);
            match model {
                LidarModel::Lds01 => assert_eq!(window, (0.12, 3.5)),
                LidarModel::Lds02 => assert_eq!(window, (0.0, 100.0)),
                LidarModel::Lds03 => assert_eq!(window, (0.10, 100.0)),
            }
        }
        let counts: std::collections::BTreeSet<usize> = (0..20).map(lds02_beams).collect();
        assert!(counts.len() > 5 && counts.iter().all(|&n| (455..=465).contains(&n)));
    }
}
