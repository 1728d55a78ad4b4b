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
//! localisation, see [`super::localisation`]. Velocities stay the odometry's. With `[ros2]
//! frame` `auto` (the default) or `map`, a `map_frame` -> `odom_frame` transform on `/tf`
//! (AMCL's, slam_toolbox's) places odometry the same way; with `map` scans wait for it.
//!
//! Goals come from the graph too: a `PoseStamped` on `goal_pose` (RViz's "2D Goal Pose") in
//! the map or odometry frame is the robot's goal, its yaw the heading to end at; an `Empty`
//! on `goal_cancel` cancels it. The LiDAR's mount comes from `/tf_static` (`base_frame` to
//! the scan's frame) when the tree has it, else from `[base]`. Once a second the agent's
//! health goes out on `/diagnostics` ([`super::health`]).

use super::convert;
use super::diagnostics::DiagnosticArray;
use super::health::{self, SensorHealth};
use super::link::{
    unix_now_ns, GraphSettings, Ros2Error, RosFrame, RosNode, RosPublisher, SampleError,
};
use super::liveliness::Qos;
use super::localisation::{self, GoalFrame, GoalRefusal, Localiser};
use super::msgs::{self, Twist, TwistStamped};
use super::tf::{self, StaticTree};
use super::viz::{PoseStamped, TfMessage};
use crate::agent::{AgentHealth, Driver, DriverError, DriverGoal, OdomReading};
use crate::base::{BaseSettings, CmdVelSchedule, FreshOdometry, LidarMount, VelocityLimits};
use crate::nominal::DriverNominal;
use fleet_glue::lock_unpoisoned;
use proto::lidar::LidarModel;
use proto::msg::GoalTarget;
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
    /// Goals from `goal_topic` passed on, and those refused (frame, pose, not localised).
    pub goals_received: u64,
    pub goals_refused: u64,
    /// Cancels from `goal_cancel_topic`.
    pub cancels_received: u64,
    /// `map_frame` -> `odom_frame` transforms applied from `tf_topic`, and refused.
    pub tf_map_applied: u64,
    pub tf_refused: u64,
    /// Transforms taken from `tf_static_topic`.
    pub tf_static_taken: u64,
    /// The LiDAR's mount as `/tf_static` gives it, once it does.
    pub mount_from_tf: Option<Pose2>,
    /// Scans held back because `frame = map` and no map->odom has come yet.
    pub scans_without_map: u64,
    /// `/diagnostics` messages published.
    pub diagnostics_published: u64,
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
    /// The newest goal or cancel from the graph, and how many came.
    goal: Option<DriverGoal>,
    /// `/tf_static`'s transforms, for the LiDAR's mount.
    statics: StaticTree,
    /// `[base] lidar_mount`, for as long as `/tf_static` does not chain `base_frame` to the
    /// scan's frame.
    configured_mount: LidarMount,
    base_frame: String,
}

impl Inbox {
    fn new(world_from_odom: Pose2, configured_mount: LidarMount, base_frame: &str) -> Self {
        Self {
            scan: None,
            odom: None,
            nominal: None,
            localiser: Localiser::new(world_from_odom),
            localisation: LocalisationStats::default(),
            goal: None,
            statics: StaticTree::default(),
            configured_mount,
            base_frame: base_frame.to_owned(),
        }
    }

    /// The mount of a LiDAR whose scans are in `frame`: `/tf_static`'s when it chains
    /// `base_frame` to it, else the configured one. Whether it is `/tf_static`'s.
    fn mount_for(&self, frame: &str) -> (LidarMount, bool) {
        match self.statics.planar(&self.base_frame, frame) {
            Some(robot_from_sensor) => (LidarMount { robot_from_sensor }, true),
            None => (self.configured_mount, false),
        }
    }

    fn next_goal(&mut self, target: Option<GoalTarget>) {
        let count = self.goal.map_or(1, |g| g.count + 1);
        self.goal = Some(DriverGoal { count, target });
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
    frame: RosFrame,
    /// Agent clock of the last scan and odometry taken from the inbox.
    last_scan_ns: Option<u64>,
    last_odom_ns: Option<u64>,
    diagnostics: Option<RosPublisher<DiagnosticArray>>,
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

/// How long the publishers' caches of `/tf_static` are waited for at start.
const STATIC_FETCH_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(5);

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
        let inbox = Arc::new(Mutex::new(Inbox::new(
            base.world_from_odom(),
            base.mount(),
            &graph.base_frame,
        )));
        let scan_ready = Arc::new(tokio::sync::Notify::new());
        let lidar = graph.lidar_model;

        let scan_sub = {
            let (inbox, stats, ready) = (inbox.clone(), stats.clone(), scan_ready.clone());
            node.subscribe::<msgs::LaserScan, _>(&graph.scan_topic, Qos::SENSOR_DATA, move |m| {
                take_scan(m, lidar, &inbox, &stats, &ready)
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
        if !graph.goal_topic.is_empty() {
            let (inbox, stats) = (inbox.clone(), stats.clone());
            let frames = (graph.map_frame.clone(), graph.odom_frame.clone());
            let sub = node
                .subscribe::<PoseStamped, _>(&graph.goal_topic, Qos::DEFAULT, move |m| {
                    take_goal(m, &frames, &inbox, &stats)
                })
                .await?;
            subscribers.push(sub);
        }
        if !graph.goal_cancel_topic.is_empty() {
            let (inbox, stats) = (inbox.clone(), stats.clone());
            let sub = node
                .subscribe::<msgs::Empty, _>(&graph.goal_cancel_topic, Qos::DEFAULT, move |m| {
                    match m {
                        Ok(_) => {
                            lock_unpoisoned(&inbox).next_goal(None);
                            lock_unpoisoned(&stats).cancels_received += 1;
                            tracing::info!("goal cancelled from the graph");
                        }
                        Err(e) => note_problem(&stats, format!("goal_cancel: {e}"), |_| {}),
                    }
                })
                .await?;
            subscribers.push(sub);
        }
        if graph.frame != RosFrame::Odom && !graph.tf_topic.is_empty() {
            let (inbox, stats) = (inbox.clone(), stats.clone());
            let frames = (graph.map_frame.clone(), graph.odom_frame.clone());
            let sub = node
                .subscribe::<TfMessage, _>(&graph.tf_topic, Qos::DEFAULT, move |m| {
                    take_tf(m, &frames, &inbox, &stats)
                })
                .await?;
            subscribers.push(sub);
        }
        if !graph.tf_static_topic.is_empty() {
            let (inbox, stats) = (inbox.clone(), stats.clone());
            let sub = node
                .subscribe_latched::<TfMessage, _>(
                    &graph.tf_static_topic,
                    Qos::STATIC_TF,
                    STATIC_FETCH_TIMEOUT,
                    move |m| take_tf_static(m, &inbox, &stats),
                )
                .await?;
            subscribers.push(sub);
        }
        let diagnostics = if graph.diagnostics_topic.is_empty() {
            None
        } else {
            Some(
                node.publisher(&graph.diagnostics_topic, Qos::DEFAULT)
                    .await?,
            )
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
            frame: graph.frame,
            last_scan_ns: None,
            last_odom_ns: None,
            diagnostics,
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
    lidar: Option<LidarModel>,
    inbox: &Mutex<Inbox>,
    stats: &Mutex<Ros2Stats>,
    ready: &tokio::sync::Notify,
) {
    let converted = sample.map(|m| {
        let (mount, from_tf) = lock_unpoisoned(inbox).mount_for(&m.header.frame_id);
        if from_tf {
            let mut st = lock_unpoisoned(stats);
            if st.mount_from_tf != Some(mount.robot_from_sensor) {
                let p = mount.robot_from_sensor;
                tracing::info!(frame = %m.header.frame_id, x_m = p.x_m, y_m = p.y_m,
                    theta_rad = p.theta_rad, "LiDAR mount from /tf_static");
                st.mount_from_tf = Some(p);
            }
        }
        convert::scan_from_ros_as(&m, &mount, lidar)
    });
    match converted {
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

/// Takes one goal in: placed in the fleet's frame from the map or odometry frame its header
/// names, and left in the inbox as the robot's newest goal with its heading; or counted as
/// refused (another frame, a pose that is not one, a map goal before any localisation).
fn take_goal(
    sample: Result<PoseStamped, SampleError>,
    (map_frame, odom_frame): &(String, String),
    inbox: &Mutex<Inbox>,
    stats: &Mutex<Ros2Stats>,
) {
    let msg = match sample {
        Ok(m) => m,
        Err(e) => return note_problem(stats, format!("goal: {e}"), |s| s.goals_refused += 1),
    };
    let frame = tf::frame_name(&msg.header.frame_id);
    let result = {
        let mut inbox = lock_unpoisoned(inbox);
        let goal_frame = if frame == tf::frame_name(map_frame) {
            Ok(GoalFrame::Map)
        } else if frame == tf::frame_name(odom_frame) {
            Ok(GoalFrame::Odom)
        } else {
            Err(GoalRefusal::UnknownFrame(frame.to_owned()))
        };
        let world = goal_frame.and_then(|f| {
            let pose = convert::planar_pose(&msg.pose)?;
            inbox.localiser.goal_in_world(f, pose)
        });
        if let Ok(p) = world {
            inbox.next_goal(Some(GoalTarget {
                x_m: p.x_m,
                y_m: p.y_m,
                theta_rad: Some(p.theta_rad),
            }));
        }
        world
    };
    match result {
        Ok(p) => {
            lock_unpoisoned(stats).goals_received += 1;
            tracing::info!(
                frame,
                x_m = p.x_m,
                y_m = p.y_m,
                theta_rad = p.theta_rad,
                "goal from the graph"
            );
        }
        Err(refusal) => {
            tracing::warn!(%refusal, "goal from the graph refused");
            note_problem(stats, refusal.to_string(), |s| s.goals_refused += 1);
        }
    }
}

/// Takes one `/tf` message in: a `map_frame` -> `odom_frame` transform in it places the
/// odometry from now on; the rest of the tree is not the fleet's business.
fn take_tf(
    sample: Result<TfMessage, SampleError>,
    (map_frame, odom_frame): &(String, String),
    inbox: &Mutex<Inbox>,
    stats: &Mutex<Ros2Stats>,
) {
    let msg = match sample {
        Ok(m) => m,
        Err(e) => return note_problem(stats, format!("tf: {e}"), |s| s.tf_refused += 1),
    };
    match tf::map_from_odom(&msg, map_frame, odom_frame) {
        None => {}
        Some(Ok(map_from_odom)) => {
            let c = lock_unpoisoned(inbox)
                .localiser
                .set_map_from_odom(map_from_odom);
            lock_unpoisoned(stats).tf_map_applied += 1;
            if c.first {
                tracing::info!(
                    x_m = c.map_from_odom.x_m,
                    y_m = c.map_from_odom.y_m,
                    theta_rad = c.map_from_odom.theta_rad,
                    "map->odom on /tf: the pose is the map's from now on"
                );
            }
        }
        Some(Err(refusal)) => note_problem(stats, format!("tf map->odom: {refusal}"), |s| {
            s.tf_refused += 1
        }),
    }
}

/// Takes one `/tf_static` message into the static tree.
fn take_tf_static(
    sample: Result<TfMessage, SampleError>,
    inbox: &Mutex<Inbox>,
    stats: &Mutex<Ros2Stats>,
) {
    let msg = match sample {
        Ok(m) => m,
        Err(e) => return note_problem(stats, format!("tf_static: {e}"), |s| s.tf_refused += 1),
    };
    let (taken, refused) = lock_unpoisoned(inbox).statics.insert(&msg);
    lock_unpoisoned(stats).tf_static_taken += taken as u64;
    if let Some(refusal) = refused {
        note_problem(stats, format!("tf_static: {refusal}"), |s| {
            s.tf_refused += 1
        });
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
            self.last_odom_ns = Some(now_ns);
        }
        let Some(scan) = scan else { return Ok(None) };
        self.last_scan_ns = Some(now_ns);
        if self.frame == RosFrame::Map && !lock_unpoisoned(&self.inbox).localiser.is_localised() {
            note_problem(
                &self.stats,
                "scan held back: frame = map and no map->odom on /tf yet".into(),
                |s| s.scans_without_map += 1,
            );
            return Ok(None);
        }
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

    fn goal(&self) -> Option<DriverGoal> {
        lock_unpoisoned(&self.inbox).goal
    }

    fn health(&mut self, agent: &AgentHealth, now_ns: u64) {
        let Some(out) = &mut self.diagnostics else {
            return;
        };
        let (localised, mount, mount_from_tf) = {
            let inbox = lock_unpoisoned(&self.inbox);
            let st = lock_unpoisoned(&self.stats);
            let (mount, from_tf) = match st.mount_from_tf {
                Some(p) => (p, true),
                None => (inbox.configured_mount.robot_from_sensor, false),
            };
            (inbox.localiser.is_localised(), mount, from_tf)
        };
        let sensors = {
            let st = lock_unpoisoned(&self.stats);
            let age = |t: Option<u64>| t.map(|t| now_ns.saturating_sub(t));
            SensorHealth {
                scan_age_ns: age(self.last_scan_ns),
                scans_received: st.scans_received,
                scans_refused: st.scans_refused + st.scans_undecodable,
                scans_held_back: st.scans_without_odometry + st.scans_without_map,
                odom_age_ns: age(self.last_odom_ns),
                odom_received: st.odom_received,
                odom_refused: st.odom_refused + st.odom_undecodable,
                mount,
                mount_from_tf,
                localised,
            }
        };
        let unix_ns = unix_now_ns();
        let msg = health::diagnostic_array(agent, &sensors, convert::ros_time(unix_ns));
        let result = out.put(&msg, unix_ns);
        let mut st = lock_unpoisoned(&self.stats);
        match result {
            Ok(()) => st.diagnostics_published += 1,
            Err(e) => tracing::debug!(error = %e, "diagnostics not published"),
        }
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

    fn test_inbox(initial: Pose2) -> Inbox {
        Inbox::new(initial, LidarMount::default(), "base_footprint")
    }

    fn take(lidar: Option<LidarModel>) -> LaserScan {
        let (inbox, stats) = (
            Mutex::new(test_inbox(Pose2::default())),
            Mutex::new(Ros2Stats::default()),
        );
        let ready = tokio::sync::Notify::new();
        take_scan(Ok(ld08_scan()), lidar, &inbox, &stats, &ready);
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
        let inbox = Mutex::new(test_inbox(initial));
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

    /// Through Zenoh on one loopback peer, what a ROS user's graph gives the driver: a
    /// `/tf_static` sent before the agent started (answered from a publisher cache as
    /// rmw_zenoh's advanced publisher answers, on the topic's own key) sets the LiDAR's
    /// mount; `map` -> `odom` on `/tf` moves the pose to the map's; RViz's goal in the map
    /// and in the odometry frame become goals with a heading; `goal_cancel` cancels; and the
    /// health goes out on `/diagnostics`.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn goals_frames_mount_and_diagnostics_from_the_graph() {
        use super::super::cdr::CdrMessage;
        use super::super::diagnostics::DiagnosticArray;
        use super::super::graph::{self, Attachment};
        use super::super::msgs::{Header, Vector3};
        use super::super::viz::{Transform, TransformStamped};
        use crate::agent::{AgentHealth, AgentMode};
        let args = fleet_glue::ZenohArgs::loopback(fleet_glue::Mode::Peer, &[], &[]);
        let session = tokio::time::timeout(std::time::Duration::from_secs(10), args.open())
            .await
            .expect("opened in time")
            .expect("a loopback peer opens");
        let graph = GraphSettings {
            namespace: "/tb3_1".into(),
            ..GraphSettings::default()
        };
        // robot_state_publisher's /tf_static for a Waffle, sent long before: only its cache
        // still has it.
        let transform = |parent: &str, child: &str, x: f64, z: f64, yaw: f64| TransformStamped {
            header: Header {
                frame_id: parent.into(),
                ..Default::default()
            },
            child_frame_id: child.into(),
            transform: Transform {
                translation: Vector3 { x, y: 0.0, z },
                rotation: msgs::Quaternion::from_yaw(yaw),
            },
        };
        let statics = TfMessage {
            transforms: vec![
                transform("base_footprint", "base_link", 0.0, 0.010, 0.0),
                transform("base_link", "base_scan", -0.064, 0.122, 0.0),
            ],
        };
        let static_key = graph::rmw_zenoh_publisher_key(
            0,
            None,
            "/tf_static",
            TfMessage::TYPE_NAME,
            graph.distro,
        )
        .expect("key");
        let cache_key = format!("{static_key}/@adv/pub/robot_state_publisher/1/_");
        let payload = statics.encode();
        let reply_key = static_key.clone();
        let _cache = session
            .declare_queryable(cache_key)
            .callback(move |q| {
                let attachment = Attachment {
                    sequence_number: 1,
                    source_timestamp_ns: 1,
                    gid: [7; 16],
                }
                .encode();
                let reply = q
                    .reply(reply_key.as_str(), payload.clone())
                    .attachment(attachment.to_vec());
                let _ = zenoh::Wait::wait(reply);
            })
            .await
            .expect("cache queryable");
        let base = BaseSettings {
            initial_pose: [1.0, 2.0, 0.0],
            ..BaseSettings::default()
        };
        let stats = Arc::new(Mutex::new(Ros2Stats::default()));
        let mut driver = Ros2Driver::open(&session, &graph, &base, stats.clone())
            .await
            .expect("opens");
        let mut diagnostics = Vec::new();
        let seen = Arc::new(Mutex::new(Vec::<DiagnosticArray>::new()));
        {
            let seen = seen.clone();
            let mut monitor = RosNode::join(&session, &graph, "rqt_robot_monitor")
                .await
                .expect("joins");
            let sub = monitor
                .subscribe::<DiagnosticArray, _>("/diagnostics", Qos::DEFAULT, move |m| {
                    if let Ok(m) = m {
                        lock_unpoisoned(&seen).push(m);
                    }
                })
                .await
                .expect("diagnostics subscriber");
            diagnostics.push((monitor, sub));
        }
        let mut robot = RosNode::join(&session, &graph, "turtlebot3_node")
            .await
            .expect("joins");
        let mut odom = robot
            .publisher::<msgs::Odometry>("odom", Qos::DEFAULT)
            .await
            .expect("odom");
        let mut scan = robot
            .publisher::<msgs::LaserScan>("scan", Qos::SENSOR_DATA)
            .await
            .expect("scan");
        let mut tf_out = robot
            .publisher::<TfMessage>("/tf", Qos::DEFAULT)
            .await
            .expect("tf");
        let mut goal_out = robot
            .publisher::<PoseStamped>("goal_pose", Qos::DEFAULT)
            .await
            .expect("goal_pose");
        let mut cancel_out = robot
            .publisher::<msgs::Empty>("goal_cancel", Qos::DEFAULT)
            .await
            .expect("goal_cancel");

        // The mount, from the cache, once a scan in base_scan comes.
        let mut mounted = None;
        for _ in 0..250 {
            let m = msgs::LaserScan {
                header: Header {
                    frame_id: "base_scan".into(),
                    ..Default::default()
                },
                ..ld08_scan()
            };
            scan.put(&m, unix_now_ns()).expect("scan put");
            tokio::time::sleep(std::time::Duration::from_millis(20)).await;
            mounted = lock_unpoisoned(&stats).mount_from_tf;
            if mounted.is_some() {
                break;
            }
        }
        let mount = mounted.expect("the mount came from the cached /tf_static");
        assert!(
            pose_close(&mount, &Pose2::new(-0.064, 0.0, 0.0)),
            "{mount:?}"
        );

        // map -> odom on /tf: the pose becomes the map's.
        let odom_from_robot = Pose2::new(0.5, 0.0, 0.0);
        drive_until(
            &mut driver,
            &mut odom,
            &odom_from_robot,
            &Pose2::new(1.5, 2.0, 0.0),
        )
        .await;
        let map_to_odom = TfMessage {
            transforms: vec![transform(
                "map",
                "odom",
                3.0,
                0.0,
                std::f64::consts::FRAC_PI_2,
            )],
        };
        tf_out.put(&map_to_odom, unix_now_ns()).expect("tf put");
        drive_until(
            &mut driver,
            &mut odom,
            &odom_from_robot,
            &Pose2::new(3.0, 0.5, std::f64::consts::FRAC_PI_2),
        )
        .await;

        // RViz's goals: in the map as they are, in odom through map->odom; then a cancel.
        let goal = |frame: &str, x: f64, y: f64, yaw: f64| PoseStamped {
            header: Header {
                frame_id: frame.into(),
                ..Default::default()
            },
            pose: msgs::Pose::planar(x, y, yaw),
        };
        let mut got = None;
        for _ in 0..250 {
            goal_out
                .put(&goal("map", 4.0, -1.0, 0.5), unix_now_ns())
                .expect("goal put");
            tokio::time::sleep(std::time::Duration::from_millis(20)).await;
            got = driver.goal();
            if got.is_some() {
                break;
            }
        }
        let first = got.expect("a goal from the graph");
        assert_eq!(
            first.target,
            Some(GoalTarget {
                x_m: 4.0,
                y_m: -1.0,
                theta_rad: Some(0.5)
            })
        );
        goal_out
            .put(&goal("odom", 1.0, 0.0, 0.0), unix_now_ns())
            .expect("goal put");
        let mut second = None;
        for _ in 0..250 {
            tokio::time::sleep(std::time::Duration::from_millis(20)).await;
            second = driver.goal().filter(|g| g.count > first.count);
            if second.is_some() {
                break;
            }
        }
        let t = second.and_then(|g| g.target).expect("the odometry goal");
        assert!(
            pose_close(
                &Pose2::new(t.x_m, t.y_m, t.theta_rad.expect("heading")),
                &Pose2::new(3.0, 1.0, std::f64::consts::FRAC_PI_2)
            ),
            "{t:?}"
        );
        // A goal in a frame the driver does not know is refused.
        goal_out
            .put(&goal("base_link", 1.0, 0.0, 0.0), unix_now_ns())
            .expect("goal put");
        cancel_out
            .put(&msgs::Empty::default(), unix_now_ns())
            .expect("cancel put");
        let mut cancelled = None;
        for _ in 0..250 {
            tokio::time::sleep(std::time::Duration::from_millis(20)).await;
            cancelled = driver.goal().filter(|g| g.target.is_none());
            if cancelled.is_some() {
                break;
            }
        }
        assert!(cancelled.is_some(), "the cancel came through");
        let st = lock_unpoisoned(&stats).clone();
        assert_eq!((st.goals_received, st.cancels_received), (2, 1), "{st:?}");
        assert_eq!(st.goals_refused, 1, "{st:?}");

        // Health: the agent's gate state and the sensors on /diagnostics.
        let health = AgentHealth {
            robot: proto::RobotId::new("tb3_1").expect("id"),
            mode: AgentMode::Goal,
            commanded: false,
            following: None,
            command_age_ns: None,
            latency_p50_ns: None,
            gate: Default::default(),
            scans_published: 0,
            velocity: (0.0, 0.0),
            goal: Some([4.0, -1.0]),
        };
        let mut array = None;
        for _ in 0..250 {
            driver.health(&health, u64::try_from(unix_now_ns()).unwrap_or(0));
            tokio::time::sleep(std::time::Duration::from_millis(20)).await;
            array = lock_unpoisoned(&seen).pop();
            if array.is_some() {
                break;
            }
        }
        let array = array.expect("diagnostics arrived");
        assert_eq!(array.status[0].name, "robot_agent: command gate");
        assert_eq!(
            array.status[0].level,
            super::super::diagnostics::DiagnosticStatus::WARN
        );
        assert!(array.status[0]
            .message
            .starts_with("stopped: no command yet"));
        let frame = array.status[2].values.iter().find(|kv| kv.key == "frame");
        assert_eq!(frame.map(|kv| kv.value.as_str()), Some("map"));
        drop(driver);
        drop(diagnostics);
        let _ = session.close().await;
    }
}
