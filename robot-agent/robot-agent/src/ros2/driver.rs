//! The `ros2` driver: a TurtleBot3's own ROS 2 graph behind the agent's [`Driver`] trait. It
//! subscribes the robot's `scan` and `odom` and publishes `cmd_vel`, over a Zenoh session on
//! the robot's router (rmw_zenoh or zenoh-bridge-ros2dds), with nothing of ROS installed.
//!
//! Scans are stamped by the agent when it takes them in, on its own clock: the robot's ROS
//! clock is not the agent's, so the header stamp is not used. A scan is passed on only while
//! odometry is fresh, so that the planner never plans from a stale pose. When the robot's
//! LiDAR is named (`[ros2] lidar_model`, `--lidar-model`), scans carry its rated range window
//! rather than the one its ROS driver writes.

use super::convert;
use super::link::{unix_now_ns, GraphSettings, Ros2Error, RosNode, RosPublisher, SampleError};
use super::liveliness::Qos;
use super::msgs::{self, Twist, TwistStamped};
use crate::agent::{Driver, DriverError, OdomReading};
use crate::base::{BaseSettings, CmdVelSchedule, FreshOdometry, LidarMount, VelocityLimits};
use fleet_glue::lock_unpoisoned;
use proto::lidar::LidarModel;
use proto::{LaserScan, Pose2};
use std::sync::{Arc, Mutex};

/// What the driver has seen and done; shared with whoever started it.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Ros2Stats {
    /// Scans decoded and accepted.
    pub scans_received: u64,
    /// Scans that did not decode (CDR or attachment).
    pub scans_undecodable: u64,
    /// Scans that decoded but whose ranges do not fit their angles, or such.
    pub scans_refused: u64,
    /// Scans not passed on because odometry was missing or stale.
    pub scans_without_odometry: u64,
    pub odom_received: u64,
    pub odom_undecodable: u64,
    pub odom_refused: u64,
    /// `cmd_vel` samples published.
    pub cmd_vel_published: u64,
    /// `cmd_vel` puts that failed.
    pub cmd_vel_failed: u64,
    /// The last reason a sample was dropped.
    pub last_problem: Option<String>,
}

/// What the subscription callbacks leave for the driver.
#[derive(Debug, Default)]
struct Inbox {
    scan: Option<LaserScan>,
    odom: Option<OdomReading>,
}

/// `cmd_vel` of the robot's type.
#[derive(Debug)]
enum CmdVelPublisher {
    Stamped(RosPublisher<TwistStamped>),
    Plain(RosPublisher<Twist>),
}

impl CmdVelPublisher {
    fn put(&mut self, v_mps: f64, omega_radps: f64) -> Result<(), Ros2Error> {
        let unix_ns = unix_now_ns();
        match self {
            CmdVelPublisher::Stamped(p) => p.put(
                &convert::twist_stamped(v_mps, omega_radps, convert::ros_time(unix_ns)),
                unix_ns,
            ),
            CmdVelPublisher::Plain(p) => p.put(&convert::twist(v_mps, omega_radps), unix_ns),
        }
    }
}

/// The `ros2` driver. Open it with [`Ros2Driver::open`] on a session connected to the robot's
/// Zenoh router (not the fleet's).
pub struct Ros2Driver {
    inbox: Arc<Mutex<Inbox>>,
    scan_ready: Arc<tokio::sync::Notify>,
    stats: Arc<Mutex<Ros2Stats>>,
    cmd_vel: CmdVelPublisher,
    schedule: CmdVelSchedule,
    limits: VelocityLimits,
    odom: FreshOdometry,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    _node: RosNode,
}

impl std::fmt::Debug for Ros2Driver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ros2Driver")
            .field("node", &self._node)
            .field("odom", &self.odom.reading())
            .finish_non_exhaustive()
    }
}

/// The agent's ROS node name, as `ros2 node list` shows it.
pub const AGENT_NODE_NAME: &str = "robot_agent";

impl Ros2Driver {
    /// Joins the robot's graph on `session` and subscribes its scan and odometry.
    pub async fn open(
        session: &zenoh::Session,
        graph: &GraphSettings,
        base: &BaseSettings,
        stats: Arc<Mutex<Ros2Stats>>,
    ) -> Result<Self, Ros2Error> {
        let mut node = RosNode::join(session, graph, AGENT_NODE_NAME).await?;
        let inbox = Arc::new(Mutex::new(Inbox::default()));
        let scan_ready = Arc::new(tokio::sync::Notify::new());
        let mount = base.mount();
        let lidar = graph.lidar_model;
        let world_from_odom = base.world_from_odom();

        let scan_sub = {
            let (inbox, stats, ready) = (inbox.clone(), stats.clone(), scan_ready.clone());
            node.subscribe::<msgs::LaserScan, _>(&graph.scan_topic, Qos::SENSOR_DATA, move |m| {
                take_scan(m, &mount, lidar, &inbox, &stats, &ready)
            })
            .await?
        };
        let odom_sub = {
            let (inbox, stats) = (inbox.clone(), stats.clone());
            node.subscribe::<msgs::Odometry, _>(&graph.odom_topic, Qos::DEFAULT, move |m| {
                take_odom(m, &world_from_odom, &inbox, &stats)
            })
            .await?
        };
        let cmd_vel = if graph.stamped_cmd_vel() {
            CmdVelPublisher::Stamped(node.publisher(&graph.cmd_vel_topic, Qos::DEFAULT).await?)
        } else {
            CmdVelPublisher::Plain(node.publisher(&graph.cmd_vel_topic, Qos::DEFAULT).await?)
        };
        tracing::info!(distro = %graph.distro, transport = %graph.transport,
            namespace = %graph.namespace, "joined the robot's ROS 2 graph");
        Ok(Self {
            inbox,
            scan_ready,
            stats,
            cmd_vel,
            schedule: base.schedule(),
            limits: base.limits(),
            odom: base.fresh_odometry(),
            _subscribers: vec![scan_sub, odom_sub],
            _node: node,
        })
    }

    /// Puts one `cmd_vel`. A failed put is counted and logged, not returned: leaving the agent
    /// loop would not stop the base (turtlebot3_node drives its last command), while the next
    /// command, or the repeated stop, may get through.
    fn publish(&mut self, v_mps: f64, omega_radps: f64) {
        let result = self.cmd_vel.put(v_mps, omega_radps);
        let mut st = lock_unpoisoned(&self.stats);
        match result {
            Ok(()) => st.cmd_vel_published += 1,
            Err(e) => {
                st.cmd_vel_failed += 1;
                tracing::error!(error = %e, "cmd_vel not published");
            }
        }
    }
}

fn note_problem(stats: &Mutex<Ros2Stats>, problem: String, count: impl FnOnce(&mut Ros2Stats)) {
    let mut st = lock_unpoisoned(stats);
    count(&mut st);
    tracing::debug!(%problem, "ROS sample dropped");
    st.last_problem = Some(problem);
}

/// Takes one scan sample in: converted (with `lidar`'s rated window when the robot's LiDAR
/// is known) and left in the inbox, or counted as refused or undecodable.
fn take_scan(
    sample: Result<msgs::LaserScan, SampleError>,
    mount: &LidarMount,
    lidar: Option<LidarModel>,
    inbox: &Mutex<Inbox>,
    stats: &Mutex<Ros2Stats>,
    ready: &tokio::sync::Notify,
) {
    match sample.map(|m| convert::scan_from_ros_as(&m, mount, lidar)) {
        Ok(Ok(scan)) => {
            lock_unpoisoned(inbox).scan = Some(scan);
            lock_unpoisoned(stats).scans_received += 1;
            ready.notify_one();
        }
        Ok(Err(refusal)) => note_problem(stats, refusal.to_string(), |s| s.scans_refused += 1),
        Err(e) => note_problem(stats, format!("scan: {e}"), |s| s.scans_undecodable += 1),
    }
}

fn take_odom(
    sample: Result<msgs::Odometry, SampleError>,
    world_from_odom: &Pose2,
    inbox: &Mutex<Inbox>,
    stats: &Mutex<Ros2Stats>,
) {
    match sample.map(|m| convert::odom_from_ros(&m, world_from_odom)) {
        Ok(Ok(odom)) => {
            lock_unpoisoned(inbox).odom = Some(odom);
            lock_unpoisoned(stats).odom_received += 1;
        }
        Ok(Err(refusal)) => note_problem(stats, refusal.to_string(), |s| s.odom_refused += 1),
        Err(e) => note_problem(stats, format!("odom: {e}"), |s| s.odom_undecodable += 1),
    }
}

impl Driver for Ros2Driver {
    fn advance(&mut self, now_ns: u64) -> Result<Option<LaserScan>, DriverError> {
        let (scan, odom) = {
            let mut inbox = lock_unpoisoned(&self.inbox);
            (inbox.scan.take(), inbox.odom.take())
        };
        if let Some(odom) = odom {
            self.odom.update(odom, now_ns);
        }
        let Some(scan) = scan else { return Ok(None) };
        let admitted = self.odom.admit(scan, now_ns);
        if admitted.is_none() {
            note_problem(
                &self.stats,
                "scan held back: no fresh odometry".into(),
                |s| s.scans_without_odometry += 1,
            );
        }
        Ok(admitted)
    }

    fn odometry(&self) -> OdomReading {
        self.odom.reading()
    }

    fn set_velocity(
        &mut self,
        v_mps: f64,
        omega_radps: f64,
        now_ns: u64,
    ) -> Result<(), DriverError> {
        let (v, omega) = self.limits.clamp(v_mps, omega_radps);
        if self.schedule.offer(v, omega, now_ns) {
            self.publish(v, omega);
        }
        Ok(())
    }

    fn stop(&mut self, now_ns: u64) -> Result<(), DriverError> {
        self.schedule.offer(0.0, 0.0, now_ns);
        self.publish(0.0, 0.0);
        Ok(())
    }

    fn scan_ready(&self) -> Option<Arc<tokio::sync::Notify>> {
        Some(self.scan_ready.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An LDS-02 scan as ld08_driver writes it, with one return in the blind zone and one
    /// inside the rated window.
    fn ld08_scan() -> msgs::LaserScan {
        let inc = (std::f64::consts::TAU / 460.0) as f32;
        let mut ranges = vec![f32::NAN; 460];
        ranges[0] = 0.12;
        ranges[100] = 1.5;
        msgs::LaserScan {
            angle_min: 0.0,
            angle_max: 459.0 * inc,
            angle_increment: inc,
            range_min: 0.0,
            range_max: 100.0,
            ranges,
            ..Default::default()
        }
    }

    fn take(lidar: Option<LidarModel>) -> LaserScan {
        let (inbox, stats) = (
            Mutex::new(Inbox::default()),
            Mutex::new(Ros2Stats::default()),
        );
        let ready = tokio::sync::Notify::new();
        take_scan(
            Ok(ld08_scan()),
            &LidarMount::default(),
            lidar,
            &inbox,
            &stats,
            &ready,
        );
        assert_eq!(lock_unpoisoned(&stats).scans_received, 1);
        let scan = lock_unpoisoned(&inbox).scan.take();
        scan.expect("a scan is waiting")
    }

    #[test]
    fn a_named_lidar_puts_its_rated_window_on_every_scan_forwarded() {
        let as_published = take(None);
        assert_eq!(
            (as_published.range_min_m, as_published.range_max_m),
            (0.0, 100.0)
        );
        assert_eq!(as_published.ranges_m[0], 0.12);
        let rated = take(Some(LidarModel::Lds02));
        assert_eq!((rated.range_min_m, rated.range_max_m), (0.16, 8.0));
        assert!(rated.ranges_m[0].is_nan(), "under 0.16 m: no return");
        assert_eq!(rated.ranges_m[100], 1.5);
    }
}
