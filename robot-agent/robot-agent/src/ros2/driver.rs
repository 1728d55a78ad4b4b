//! The `ros2` driver: a TurtleBot3's own ROS 2 graph behind the agent's [`Driver`] trait. It
//! subscribes the robot's `scan` and `odom` and publishes `cmd_vel`, over a Zenoh session on
//! the robot's router (rmw_zenoh or zenoh-bridge-ros2dds), with nothing of ROS installed.
//!
//! Scans are stamped by the agent when it takes them in, on its own clock: the robot's ROS
//! clock is not the agent's, so the header stamp is not used. A scan is passed on only while
//! odometry is fresh, so that the planner never plans from a stale pose. When the robot's
//! LiDAR is named (`[ros2] lidar_model`, `--lidar-model`), scans carry its rated range window
//! rather than the one its ROS driver writes.
//!
//! When the robot localises (`[ros2] localisation_topic`, typically AMCL's `amcl_pose`), the
//! driver also subscribes that and reports the map's pose: odometry corrected by the latest
//! localisation, see [`super::localisation`]. Velocities stay the odometry's.

use super::convert;
use super::link::{unix_now_ns, GraphSettings, Ros2Error, RosNode, RosPublisher, SampleError};
use super::liveliness::Qos;
use super::localisation::{self, Localiser};
use super::msgs::{self, Twist, TwistStamped};
use crate::agent::{Driver, DriverError, OdomReading};
use crate::base::{BaseSettings, CmdVelSchedule, FreshOdometry, LidarMount, VelocityLimits};
use crate::nominal::DriverNominal;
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
    /// Filter mode: nominal commands taken from `cmd_in_topic`, and those that did not decode.
    pub cmd_in_received: u64,
    pub cmd_in_undecodable: u64,
    /// The last reason a sample was dropped.
    pub last_problem: Option<String>,
}

/// What the localisation subscription has seen (`[ros2] localisation_topic`).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct LocalisationStats {
    /// Messages decoded.
    pub received: u64,
    /// Messages that did not decode (CDR or attachment).
    pub undecodable: u64,
    /// Messages decoded but not applied: a non-finite pose, or a stamp more than 1 s from
    /// every odometry frame kept.
    pub refused: u64,
    /// Messages applied.
    pub applied: u64,
    /// Where the odometry frame sits in the map since the latest one applied.
    pub map_from_odom: Option<Pose2>,
}

/// What the subscription callbacks leave for the driver.
#[derive(Debug)]
struct Inbox {
    scan: Option<LaserScan>,
    odom: Option<OdomReading>,
    /// Filter mode: the newest nominal command from `cmd_in_topic`, and how many came.
    nominal: Option<DriverNominal>,
    /// The odometry history and the latest localisation; without a localisation topic it
    /// only places odometry by `initial_pose`.
    localiser: Localiser,
    localisation: LocalisationStats,
}

impl Inbox {
    fn new(world_from_odom: Pose2) -> Self {
        Self {
            scan: None,
            odom: None,
            nominal: None,
            localiser: Localiser::new(world_from_odom),
            localisation: LocalisationStats::default(),
        }
    }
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
        let inbox = Arc::new(Mutex::new(Inbox::new(base.world_from_odom())));
        let scan_ready = Arc::new(tokio::sync::Notify::new());
        let mount = base.mount();
        let lidar = graph.lidar_model;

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
                take_odom(m, &inbox, &stats)
            })
            .await?
        };
        let mut subscribers = vec![scan_sub, odom_sub];
        if let Some(topic) = graph.localisation_topic() {
            let (inbox, stats) = (inbox.clone(), stats.clone());
            let sub = node
                .subscribe::<msgs::PoseWithCovarianceStamped, _>(topic, Qos::DEFAULT, move |m| {
                    take_localisation(m, &inbox, &stats)
                })
                .await?;
            subscribers.push(sub);
            tracing::info!(
                topic,
                "localisation on: until its first message, the pose is \
                odometry placed by [base] initial_pose; from it on, the map's"
            );
        }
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
            _subscribers: subscribers,
            _node: node,
        })
    }

    /// Filter mode: subscribes `graph.cmd_in_topic` (Twist or TwistStamped, as
    /// [`GraphSettings::stamped_cmd_in`] says), whose newest message is then the robot's
    /// nominal command ([`Driver::nominal`]).
    pub async fn take_nominals(&mut self, graph: &GraphSettings) -> Result<(), Ros2Error> {
        let (inbox, stats) = (self.inbox.clone(), self.stats.clone());
        let on_cmd = move |m: Result<(f64, f64), SampleError>| match m {
            Ok((v_mps, omega_radps)) => {
                let mut inbox = lock_unpoisoned(&inbox);
                let count = inbox.nominal.map_or(1, |n| n.count + 1);
                inbox.nominal = Some(DriverNominal {
                    count,
                    v_mps,
                    omega_radps,
                });
                lock_unpoisoned(&stats).cmd_in_received += 1;
            }
            Err(e) => note_problem(&stats, format!("cmd_in: {e}"), |s| {
                s.cmd_in_undecodable += 1
            }),
        };
        let topic = &graph.cmd_in_topic;
        let sub = if graph.stamped_cmd_in() {
            self._node
                .subscribe::<msgs::TwistStamped, _>(topic, Qos::DEFAULT, move |m| {
                    on_cmd(m.map(|m| (m.twist.linear.x, m.twist.angular.z)))
                })
                .await?
        } else {
            self._node
                .subscribe::<msgs::Twist, _>(topic, Qos::DEFAULT, move |m| {
                    on_cmd(m.map(|m| (m.linear.x, m.angular.z)))
                })
                .await?
        };
        self._subscribers.push(sub);
        tracing::info!(%topic, stamped = graph.stamped_cmd_in(), "filter mode: nominal commands from the graph");
        Ok(())
    }

    /// What the localisation subscription has seen (all zero without one).
    pub fn localisation_stats(&self) -> LocalisationStats {
        lock_unpoisoned(&self.inbox).localisation.clone()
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

/// Takes one odometry sample in: kept in the localiser's history and left in the inbox placed
/// in the fleet's frame (by the latest localisation, or `initial_pose` before one), or counted
/// as refused or undecodable.
fn take_odom(
    sample: Result<msgs::Odometry, SampleError>,
    inbox: &Mutex<Inbox>,
    stats: &Mutex<Ros2Stats>,
) {
    let sample = sample.map(|m| {
        let stamp_ns = convert::stamp_ns(m.header.stamp);
        convert::odom_from_ros(&m, &Pose2::default()).map(|in_odom| (stamp_ns, in_odom))
    });
    match sample {
        Ok(Ok((stamp_ns, in_odom))) => {
            {
                let mut inbox = lock_unpoisoned(inbox);
                let pose = inbox.localiser.odometry(stamp_ns, in_odom.pose);
                inbox.odom = Some(OdomReading { pose, ..in_odom });
            }
            lock_unpoisoned(stats).odom_received += 1;
        }
        Ok(Err(refusal)) => note_problem(stats, refusal.to_string(), |s| s.odom_refused += 1),
        Err(e) => note_problem(stats, format!("odom: {e}"), |s| s.odom_undecodable += 1),
    }
}

/// Takes one localisation sample in: applied to the localiser (the next odometry is placed by
/// it), or counted as refused (a non-finite pose, a stamp far from the odometry kept) or
/// undecodable. The first refusal is a warning, the rest are counted and kept as the last
/// problem.
fn take_localisation(
    sample: Result<msgs::PoseWithCovarianceStamped, SampleError>,
    inbox: &Mutex<Inbox>,
    stats: &Mutex<Ros2Stats>,
) {
    let msg = match sample {
        Ok(msg) => msg,
        Err(e) => {
            lock_unpoisoned(inbox).localisation.undecodable += 1;
            note_problem(stats, format!("localisation: {e}"), |_| {});
            return;
        }
    };
    let result = {
        let mut inbox = lock_unpoisoned(inbox);
        inbox.localisation.received += 1;
        let result = localisation::localisation_from_ros(&msg)
            .and_then(|(stamp_ns, pose)| inbox.localiser.localise(stamp_ns, pose));
        let l = &mut inbox.localisation;
        match &result {
            Ok(c) => {
                l.applied += 1;
                l.map_from_odom = Some(c.map_from_odom);
            }
            Err(_) => l.refused += 1,
        }
        result.map_err(|e| (e, l.refused == 1))
    };
    match result {
        Ok(c) if c.first => tracing::info!(frame = %msg.header.frame_id,
            x_m = c.map_from_odom.x_m, y_m = c.map_from_odom.y_m,
            theta_rad = c.map_from_odom.theta_rad,
            "localised: the pose is the map's from now on ([base] initial_pose no longer counts)"),
        Ok(c) => tracing::debug!(
            x_m = c.map_from_odom.x_m,
            y_m = c.map_from_odom.y_m,
            theta_rad = c.map_from_odom.theta_rad,
            "localisation applied"
        ),
        Err((refusal, first)) => {
            if first {
                tracing::warn!(%refusal, "localisation refused (further refusals are counted)");
            }
            note_problem(stats, refusal.to_string(), |_| {});
        }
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

    fn nominal(&self) -> Option<DriverNominal> {
        lock_unpoisoned(&self.inbox).nominal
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
            Mutex::new(Inbox::new(Pose2::default())),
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

    fn pose_close(a: &Pose2, b: &Pose2) -> bool {
        (a.x_m - b.x_m).abs() < 1e-9
            && (a.y_m - b.y_m).abs() < 1e-9
            && proto::wrap_angle(a.theta_rad - b.theta_rad).abs() < 1e-9
    }

    fn localisation_msg(
        stamp: msgs::Time,
        map_from_robot: &Pose2,
    ) -> msgs::PoseWithCovarianceStamped {
        let odom_like = convert::odom_to_ros(map_from_robot, 0.0, 0.0, stamp);
        msgs::PoseWithCovarianceStamped {
            header: msgs::Header {
                stamp,
                frame_id: "map".into(),
            },
            pose: odom_like.pose,
        }
    }

    /// Through the callbacks: odometry placed by the initial pose until the first
    /// localisation, the map's pose after it (velocities untouched), a non-finite
    /// localisation counted and not applied, an undecodable one counted.
    #[test]
    fn odometry_is_placed_by_the_latest_localisation() {
        let initial = Pose2::new(1.0, 2.0, 0.5);
        let inbox = Mutex::new(Inbox::new(initial));
        let stats = Mutex::new(Ros2Stats::default());
        let drift = Pose2::new(0.2, -0.1, 0.05);
        let truth = |k: i32| Pose2::new(3.0 + 0.01 * f64::from(k), -1.0, 2.0);
        let stamp =
            |k: i32| convert::ros_time(1_765_800_000_000_000_000 + i64::from(k) * 50_000_000);
        let odom = |k: i32| {
            let m = convert::odom_to_ros(&drift.compose(&truth(k)), 0.2, 0.0, stamp(k));
            take_odom(Ok(m), &inbox, &stats);
            lock_unpoisoned(&inbox).odom.take().expect("a reading")
        };
        let before = odom(0);
        assert!(pose_close(
            &before.pose,
            &initial.compose(&drift.compose(&truth(0)))
        ));
        take_localisation(Ok(localisation_msg(stamp(0), &truth(0))), &inbox, &stats);
        let after = odom(1);
        assert!(pose_close(&after.pose, &truth(1)), "{after:?}");
        assert_eq!((after.v_mps, after.omega_radps), (0.2, 0.0));

        let mut bad = localisation_msg(stamp(1), &Pose2::new(9.0, 9.0, 0.0));
        bad.pose.pose.position.y = f64::NAN;
        take_localisation(Ok(bad), &inbox, &stats);
        take_localisation(Err(SampleError::NoAttachment), &inbox, &stats);
        assert!(
            pose_close(&odom(2).pose, &truth(2)),
            "the bad one was not applied"
        );
        let l = lock_unpoisoned(&inbox).localisation.clone();
        assert_eq!(
            (l.received, l.applied, l.refused, l.undecodable),
            (2, 1, 1, 1)
        );
        let problem = lock_unpoisoned(&stats).last_problem.clone();
        assert!(problem.is_some_and(|p| p.contains("localisation")));
    }

    /// Publishes `odom_from_robot` as the robot's odometry, stamped now, until the driver
    /// reports `want`; returns the last stamp (Unix ns).
    async fn drive_until(
        driver: &mut Ros2Driver,
        odom: &mut RosPublisher<msgs::Odometry>,
        odom_from_robot: &Pose2,
        want: &Pose2,
    ) -> i64 {
        for _ in 0..500 {
            let unix_ns = unix_now_ns();
            let m = convert::odom_to_ros(odom_from_robot, 0.0, 0.0, convert::ros_time(unix_ns));
            odom.put(&m, unix_ns).expect("odom put");
            tokio::time::sleep(std::time::Duration::from_millis(20)).await;
            let _ = driver.advance(u64::try_from(unix_ns).unwrap_or(0));
            if pose_close(&driver.odometry().pose, want) {
                return unix_ns;
            }
        }
        panic!(
            "the driver never reported {want:?}: {:?}",
            driver.odometry()
        );
    }

    /// End to end through Zenoh on one loopback peer: a simulated robot publishes odometry
    /// and then an `amcl_pose` over rmw_zenoh in a namespace, and the pose the driver reports
    /// moves from the initial pose's to the map's.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_published_amcl_pose_moves_the_pose_the_driver_reports() {
        let args = fleet_glue::ZenohArgs::loopback(fleet_glue::Mode::Peer, &[], &[]);
        let session = tokio::time::timeout(std::time::Duration::from_secs(10), args.open())
            .await
            .expect("opened in time")
            .expect("a loopback peer opens");
        let graph = GraphSettings {
            namespace: "/tb3_1".into(),
            localisation_topic: Some("amcl_pose".into()),
            ..GraphSettings::default()
        };
        let base = BaseSettings {
            initial_pose: [1.0, 2.0, 0.0],
            ..BaseSettings::default()
        };
        let stats = Arc::new(Mutex::new(Ros2Stats::default()));
        let mut driver = Ros2Driver::open(&session, &graph, &base, stats)
            .await
            .expect("opens");
        let mut robot = RosNode::join(&session, &graph, "turtlebot3_node")
            .await
            .expect("joins");
        let mut odom = robot
            .publisher::<msgs::Odometry>("odom", Qos::DEFAULT)
            .await
            .expect("odom");
        let mut amcl = robot
            .publisher::<msgs::PoseWithCovarianceStamped>("amcl_pose", Qos::DEFAULT)
            .await
            .expect("amcl_pose");
        let odom_from_robot = Pose2::new(0.5, 0.0, 0.0);
        let placed = Pose2::new(1.5, 2.0, 0.0);
        let last = drive_until(&mut driver, &mut odom, &odom_from_robot, &placed).await;
        let map_from_robot = Pose2::new(4.0, -1.0, 1.0);
        let msg = localisation_msg(convert::ros_time(last), &map_from_robot);
        amcl.put(&msg, last).expect("amcl put");
        drive_until(&mut driver, &mut odom, &odom_from_robot, &map_from_robot).await;
        assert_eq!(driver.localisation_stats().applied, 1);
        drop(driver);
        let _ = session.close().await;
    }
}
