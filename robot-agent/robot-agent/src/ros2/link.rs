//! The Zenoh side of a robot's ROS 2 graph: one session on the robot's own router, the keys of
//! each topic for the chosen transport, CDR payloads, rmw_zenoh's attachments and liveliness
//! tokens. Both ends use it: the agent's `ros2` driver and the simulated TurtleBot3
//! (`tb3-sim`), so they cannot disagree about a key.

use super::cdr::{CdrError, CdrMessage};
use super::graph::{self, Attachment, AttachmentError, Distro, GraphError};
use super::liveliness::{self, LivelinessError, NodeIdentity, Qos, TopicEndpoint, Zid};
use proto::choice::Choice;
use proto::lidar::LidarModel;
use serde::Deserialize;
use std::marker::PhantomData;
use zenoh::Wait;

/// How the robot's ROS 2 graph is reached over Zenoh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Transport {
    /// The robot runs ROS 2 on rmw_zenoh (`RMW_IMPLEMENTATION=rmw_zenoh_cpp`, router
    /// `rmw_zenohd`): rmw_zenoh's keys, attachments and liveliness tokens.
    RmwZenoh,
    /// The robot runs ROS 2 on DDS with zenoh-bridge-ros2dds: the topic name as the key, CDR
    /// payload, nothing else.
    Bridge,
}

/// The names settings files (serde's `kebab-case`) and `--ros-transport` use; the default
/// first.
impl Choice for Transport {
    const CHOICES: &'static [(Self, &'static str, &'static str)] = &[
        (
            Transport::RmwZenoh,
            "rmw-zenoh",
            "The robot runs ROS 2 on rmw_zenoh (rmw_zenoh_cpp, router rmw_zenohd)",
        ),
        (
            Transport::Bridge,
            "bridge",
            "The robot runs ROS 2 on DDS with zenoh-bridge-ros2dds",
        ),
    ];
}

impl std::str::FromStr for Transport {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Transport::from_choice_name(s)
            .ok_or_else(|| format!("`{s}` is not a ROS 2 transport: try `rmw-zenoh` or `bridge`"))
    }
}

impl std::fmt::Display for Transport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.choice_name())
    }
}

/// Which frame the fleet sees the robot in (`[ros2] frame`, `--ros-frame`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RosFrame {
    /// The map's once `tf_topic` carries `map_frame` -> `odom_frame` (AMCL, slam_toolbox);
    /// odometry placed by `[base] initial_pose` until then.
    Auto,
    /// The map's only: scans are held back (and the robot stays still) until the first
    /// `map_frame` -> `odom_frame` transform.
    Map,
    /// Odometry placed by `[base] initial_pose`, whatever `tf_topic` carries.
    Odom,
}

/// The names settings files and `--ros-frame` use; the default first.
impl Choice for RosFrame {
    const CHOICES: &'static [(Self, &'static str, &'static str)] = &[
        (
            RosFrame::Auto,
            "auto",
            "The map's once /tf carries map->odom, odometry placed by the initial pose until then",
        ),
        (
            RosFrame::Map,
            "map",
            "The map's only: the robot waits for map->odom on /tf",
        ),
        (
            RosFrame::Odom,
            "odom",
            "Odometry placed by the initial pose, whatever /tf carries",
        ),
    ];
}

impl std::str::FromStr for RosFrame {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        RosFrame::from_choice_name(s)
            .ok_or_else(|| format!("`{s}` is not a frame: try `auto`, `map` or `odom`"))
    }
}

/// Where a robot's ROS 2 topics are: the `[ros2]` table of `agent.toml`, shared by the `ros2`
/// driver and `tb3-sim`. Every field has a default.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GraphSettings {
    /// `jazzy` (TwistStamped `cmd_vel`, RIHS01 type hashes) or `humble`. Default jazzy.
    pub distro: Distro,
    /// `rmw-zenoh` (default) or `bridge`.
    pub transport: Transport,
    /// `ROS_DOMAIN_ID` (rmw-zenoh keys start with it; the bridge maps one domain and leaves it
    /// out). Default 0.
    pub domain: u32,
    /// The robot's ROS namespace, e.g. `/tb3_1`; empty for none (the default).
    pub namespace: String,
    /// The robot's Zenoh router, default `tcp/127.0.0.1:7447`, where `rmw_zenohd` and
    /// zenoh-bridge-ros2dds listen.
    pub connect: String,
    /// Topic names, relative to the namespace. Defaults `scan`, `odom`, `cmd_vel`.
    pub scan_topic: String,
    pub odom_topic: String,
    pub cmd_vel_topic: String,
    /// Whether `cmd_vel` is `TwistStamped`; by default, as turtlebot3_node's parameters on the
    /// distro set `enable_stamped_cmd_vel` (true on Jazzy, false on Humble).
    pub stamped_cmd_vel: Option<bool>,
    /// In filter mode (`mode = "filter"`), where the `ros2` driver takes the nominal commands
    /// from: the output of Nav2's controller or a teleop node remapped here, relative to the
    /// namespace. Default `cmd_vel_in`.
    pub cmd_in_topic: String,
    /// Whether `cmd_in_topic` is `TwistStamped`; by default the same type as `cmd_vel`.
    pub stamped_cmd_in: Option<bool>,
    /// The LiDAR on the robot (`lds-01`, `lds-02`, `lds-03`), read by the `ros2` driver only.
    /// When set, every scan goes to the planner with the model's rated range window in place
    /// of the one its ROS driver writes (ld08_driver writes 0.0 to 100.0, which hides the
    /// LDS-02's 0.16 m blind zone), returns outside it becoming no returns. Default none: the
    /// driver's window as published. Also --lidar-model.
    pub lidar_model: Option<LidarModel>,
    /// The robot's localisation, `geometry_msgs/msg/PoseWithCovarianceStamped` in the map
    /// frame (Nav2's AMCL publishes `amcl_pose`), relative to the namespace; read by the `ros2`
    /// driver only. When set, the pose the fleet sees is the map's: each localisation message
    /// corrects where the odometry frame sits in the map, and odometry carries the pose on
    /// between messages (see [`super::localisation`]). The map is then the fleet's world
    /// frame, so every robot of the fleet must localise in the same map, goals are map
    /// coordinates, and `[base] initial_pose` places the robot only until the first message.
    /// Default none (as is `""`): odometry placed by `initial_pose`.
    pub localisation_topic: Option<String>,
    /// Goals from the robot's graph: `geometry_msgs/msg/PoseStamped` as RViz's "2D Goal Pose"
    /// publishes it, in `map_frame` or `odom_frame`, relative to the namespace; the pose's
    /// yaw is the heading to turn to on arrival. Default `goal_pose`; `""` for none.
    pub goal_topic: String,
    /// Cancels of the robot's goal from its graph: `std_msgs/msg/Empty`. Default
    /// `goal_cancel`; `""` for none.
    pub goal_cancel_topic: String,
    /// The fleet's frame for this robot: `auto` (default), `map` or `odom` ([`RosFrame`]).
    pub frame: RosFrame,
    /// `tf2_msgs/msg/TFMessage` topics: `map_frame` -> `odom_frame` from `tf_topic`, the
    /// LiDAR's mount (`base_frame` to the scan's frame) from `tf_static_topic`. Defaults
    /// `/tf` and `/tf_static` (absolute, as tf2 uses them; `tf` for a namespaced tree).
    pub tf_topic: String,
    pub tf_static_topic: String,
    /// Frame names, as the robot's tf tree has them. Defaults `map`, `odom` and
    /// `base_footprint` (turtlebot3_node's odometry child frame).
    pub map_frame: String,
    pub odom_frame: String,
    pub base_frame: String,
    /// `diagnostic_msgs/msg/DiagnosticArray` once a second: the agent's gate, the planner it
    /// follows, command age and latency, LiDAR and odometry. Default `/diagnostics`; `""` for
    /// none.
    pub diagnostics_topic: String,
}

impl Default for GraphSettings {
    fn default() -> Self {
        Self {
            distro: Distro::Jazzy,
            transport: Transport::RmwZenoh,
            domain: 0,
            namespace: String::new(),
            connect: "tcp/127.0.0.1:7447".into(),
            scan_topic: "scan".into(),
            odom_topic: "odom".into(),
            cmd_vel_topic: "cmd_vel".into(),
            stamped_cmd_vel: None,
            cmd_in_topic: "cmd_vel_in".into(),
            stamped_cmd_in: None,
            lidar_model: None,
            localisation_topic: None,
            goal_topic: "goal_pose".into(),
            goal_cancel_topic: "goal_cancel".into(),
            frame: RosFrame::Auto,
            tf_topic: "/tf".into(),
            tf_static_topic: "/tf_static".into(),
            map_frame: "map".into(),
            odom_frame: "odom".into(),
            base_frame: "base_footprint".into(),
            diagnostics_topic: "/diagnostics".into(),
        }
    }
}

impl GraphSettings {
    /// The namespace, `None` when empty.
    pub fn namespace(&self) -> Option<&str> {
        Some(self.namespace.as_str()).filter(|ns| !ns.is_empty() && *ns != "/")
    }

    /// The localisation topic, `None` when unset or empty.
    pub fn localisation_topic(&self) -> Option<&str> {
        self.localisation_topic.as_deref().filter(|t| !t.is_empty())
    }

    pub fn stamped_cmd_vel(&self) -> bool {
        self.stamped_cmd_vel.unwrap_or(self.distro == Distro::Jazzy)
    }

    pub fn stamped_cmd_in(&self) -> bool {
        self.stamped_cmd_in.unwrap_or(self.stamped_cmd_vel())
    }

    /// Checks every name by building every key: a bad namespace or topic is refused at start.
    pub fn validate(&self) -> Result<(), Ros2Error> {
        let cmd_type = if self.stamped_cmd_vel() {
            super::msgs::TwistStamped::TYPE_NAME
        } else {
            super::msgs::Twist::TYPE_NAME
        };
        let cmd_in_type = if self.stamped_cmd_in() {
            super::msgs::TwistStamped::TYPE_NAME
        } else {
            super::msgs::Twist::TYPE_NAME
        };
        for (topic, type_name) in [
            (&self.scan_topic, super::msgs::LaserScan::TYPE_NAME),
            (&self.odom_topic, super::msgs::Odometry::TYPE_NAME),
            (&self.cmd_vel_topic, cmd_type),
            (&self.cmd_in_topic, cmd_in_type),
        ] {
            self.key(topic, type_name, Direction::Publish)?;
        }
        if let Some(topic) = self.localisation_topic() {
            let type_name = super::msgs::PoseWithCovarianceStamped::TYPE_NAME;
            self.key(topic, type_name, Direction::Publish)?;
        }
        let optional = [
            (&self.goal_topic, super::viz::PoseStamped::TYPE_NAME),
            (&self.goal_cancel_topic, super::msgs::Empty::TYPE_NAME),
            (&self.tf_topic, super::viz::TfMessage::TYPE_NAME),
            (&self.tf_static_topic, super::viz::TfMessage::TYPE_NAME),
            (
                &self.diagnostics_topic,
                super::diagnostics::DiagnosticArray::TYPE_NAME,
            ),
        ];
        for (topic, type_name) in optional {
            if !topic.is_empty() {
                self.key(topic, type_name, Direction::Publish)?;
            }
        }
        Ok(())
    }

    fn key(
        &self,
        topic: &str,
        type_name: &str,
        direction: Direction,
    ) -> Result<String, GraphError> {
        let ns = self.namespace();
        match (self.transport, direction) {
            (Transport::RmwZenoh, Direction::Publish) => {
                graph::rmw_zenoh_publisher_key(self.domain, ns, topic, type_name, self.distro)
            }
            (Transport::RmwZenoh, Direction::Subscribe) => {
                graph::rmw_zenoh_subscriber_key(self.domain, ns, topic, type_name)
            }
            (Transport::Bridge, _) => graph::bridge_key(None, &graph::resolve_topic(ns, topic)?),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Direction {
    Publish,
    Subscribe,
}

/// Why the ROS 2 link could not be set up or used.
#[derive(Debug, thiserror::Error)]
pub enum Ros2Error {
    #[error("ROS 2 name: {0}")]
    Graph(#[from] GraphError),
    #[error("ROS 2 liveliness token: {0}")]
    Liveliness(#[from] LivelinessError),
    #[error("zenoh {what} on `{key}` (robot router): {reason}")]
    Zenoh {
        what: &'static str,
        key: String,
        reason: String,
    },
}

/// Why a received sample was dropped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SampleError {
    #[error("{0}")]
    Cdr(#[from] CdrError),
    #[error("rmw_zenoh attachment: {0}")]
    Attachment(#[from] AttachmentError),
    /// rmw_zenoh subscribers drop samples without the attachment; so do we.
    #[error("no rmw_zenoh attachment")]
    NoAttachment,
}

/// One node of the robot's graph on a Zenoh session: it hands out publishers and
/// subscriptions with the right keys, and on rmw-zenoh declares the liveliness tokens that
/// make them visible to `ros2 node list` and `ros2 topic info -v`.
pub struct RosNode {
    session: zenoh::Session,
    settings: GraphSettings,
    identity: NodeIdentity,
    next_entity_id: u64,
    tokens: Vec<zenoh::liveliness::LivelinessToken>,
}

impl std::fmt::Debug for RosNode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RosNode")
            .field("identity", &self.identity)
            .field("transport", &self.settings.transport)
            .finish_non_exhaustive()
    }
}

impl RosNode {
    /// The node `name` in the settings' namespace, on `session` (connected to the robot's
    /// router). Its entities are numbered from 0 as rmw_zenoh numbers those of a context, so
    /// give each node a session of its own.
    pub async fn join(
        session: &zenoh::Session,
        settings: &GraphSettings,
        name: &str,
    ) -> Result<Self, Ros2Error> {
        settings.validate()?;
        let zid = Zid::from_le_bytes(session.zid().to_le_bytes())?;
        let mut identity = NodeIdentity::new(settings.domain, zid, 0, name);
        identity.namespace = settings.namespace.clone();
        let mut node = Self {
            session: session.clone(),
            settings: settings.clone(),
            identity,
            next_entity_id: 0,
            tokens: Vec::new(),
        };
        node.identity.node_id = node.take_entity_id();
        if settings.transport == Transport::RmwZenoh {
            let key = liveliness::node_token(&node.identity)?;
            node.declare_token(key).await?;
        }
        Ok(node)
    }

    pub fn settings(&self) -> &GraphSettings {
        &self.settings
    }

    fn take_entity_id(&mut self) -> u64 {
        let id = self.next_entity_id;
        self.next_entity_id += 1;
        id
    }

    async fn declare_token(&mut self, key: String) -> Result<(), Ros2Error> {
        let token = self
            .session
            .liveliness()
            .declare_token(key.clone())
            .await
            .map_err(|e| Ros2Error::Zenoh {
                what: "liveliness token",
                key,
                reason: e.to_string(),
            })?;
        self.tokens.push(token);
        Ok(())
    }

    /// The token of an endpoint of `topic` (rmw-zenoh only).
    async fn announce(
        &mut self,
        topic: &str,
        type_name: &str,
        qos: Qos,
        publisher: bool,
    ) -> Result<(), Ros2Error> {
        let entity_id = self.take_entity_id();
        if self.settings.transport != Transport::RmwZenoh {
            return Ok(());
        }
        let endpoint = TopicEndpoint {
            entity_id,
            topic: topic.to_owned(),
            type_name: type_name.to_owned(),
            type_hash: self.settings.distro.type_hash(type_name)?.to_owned(),
            qos,
        };
        let key = if publisher {
            liveliness::publisher_token(&self.identity, &endpoint)?
        } else {
            liveliness::subscription_token(&self.identity, &endpoint)?
        };
        self.declare_token(key).await
    }

    /// A publisher of `M` on `topic`.
    pub async fn publisher<M: CdrMessage>(
        &mut self,
        topic: &str,
        qos: Qos,
    ) -> Result<RosPublisher<M>, Ros2Error> {
        let key = self.settings.key(topic, M::TYPE_NAME, Direction::Publish)?;
        let publisher = self
            .session
            .declare_publisher(key.clone())
            .express(true)
            .await
            .map_err(|e| Ros2Error::Zenoh {
                what: "publisher",
                key: key.clone(),
                reason: e.to_string(),
            })?;
        self.announce(topic, M::TYPE_NAME, qos, true).await?;
        let gid = (self.settings.transport == Transport::RmwZenoh).then(|| {
            // rmw_zenoh derives its gids by hashing; any 16 bytes unique to the publisher do.
            let mut gid: [u8; 16] = rand::random();
            gid[0] |= 1;
            gid
        });
        Ok(RosPublisher {
            publisher,
            key,
            gid,
            sequence_number: 0,
            _message: PhantomData,
        })
    }

    /// Calls `on_sample` with every sample on `topic`, decoded (or why not), on Zenoh's
    /// receiving thread: keep it short. Drop the returned subscriber to stop.
    pub async fn subscribe<M, F>(
        &mut self,
        topic: &str,
        qos: Qos,
        on_sample: F,
    ) -> Result<zenoh::pubsub::Subscriber<()>, Ros2Error>
    where
        M: CdrMessage + 'static,
        F: Fn(Result<M, SampleError>) + Send + Sync + 'static,
    {
        let key = self
            .settings
            .key(topic, M::TYPE_NAME, Direction::Subscribe)?;
        let needs_attachment = self.settings.transport == Transport::RmwZenoh;
        let subscriber = self
            .session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                let decoded = check_attachment(needs_attachment, &sample)
                    .and_then(|()| M::decode(&sample.payload().to_bytes()).map_err(Into::into));
                on_sample(decoded);
            })
            .await
            .map_err(|e| Ros2Error::Zenoh {
                what: "subscriber",
                key,
                reason: e.to_string(),
            })?;
        self.announce(topic, M::TYPE_NAME, qos, false).await?;
        Ok(subscriber)
    }
}

impl RosNode {
    /// [`Self::subscribe`] for a topic whose publishers keep their past samples
    /// (TRANSIENT_LOCAL, as `/tf_static`'s send theirs once): the live samples, and those
    /// the publishers already running keep, fetched once from their caches. rmw_zenoh (from
    /// 0.2.4) and zenoh-bridge-ros2dds (from 1.5.1) keep them in zenoh's advanced publisher
    /// cache, which answers queries on `<key>/@adv/**` with samples on `<key>` itself (hence
    /// `_anyke`), one per publisher (hence no consolidation). The fetch runs in the
    /// background for at most `fetch_timeout`.
    pub async fn subscribe_latched<M, F>(
        &mut self,
        topic: &str,
        qos: Qos,
        fetch_timeout: std::time::Duration,
        on_sample: F,
    ) -> Result<zenoh::pubsub::Subscriber<()>, Ros2Error>
    where
        M: CdrMessage + 'static,
        F: Fn(Result<M, SampleError>) + Send + Sync + 'static,
    {
        let on_sample = std::sync::Arc::new(on_sample);
        let live = on_sample.clone();
        let subscriber = self.subscribe::<M, _>(topic, qos, move |m| live(m)).await?;
        let key = self
            .settings
            .key(topic, M::TYPE_NAME, Direction::Subscribe)?;
        let needs_attachment = self.settings.transport == Transport::RmwZenoh;
        let selector = format!("{key}/@adv/**?_anyke");
        let replies = self
            .session
            .get(selector.as_str())
            .consolidation(zenoh::query::ConsolidationMode::None)
            .timeout(fetch_timeout)
            .await
            .map_err(|e| Ros2Error::Zenoh {
                what: "query",
                key: selector.clone(),
                reason: e.to_string(),
            })?;
        tokio::spawn(async move {
            while let Ok(reply) = replies.recv_async().await {
                if let Ok(sample) = reply.result() {
                    let decoded = check_attachment(needs_attachment, sample)
                        .and_then(|()| M::decode(&sample.payload().to_bytes()).map_err(Into::into));
                    on_sample(decoded);
                }
            }
        });
        Ok(subscriber)
    }
}

fn check_attachment(required: bool, sample: &zenoh::sample::Sample) -> Result<(), SampleError> {
    if !required {
        return Ok(());
    }
    let bytes = sample.attachment().ok_or(SampleError::NoAttachment)?;
    Attachment::decode(&bytes.to_bytes())?;
    Ok(())
}

/// A publisher of one message type on one topic.
#[derive(Debug)]
pub struct RosPublisher<M> {
    publisher: zenoh::pubsub::Publisher<'static>,
    key: String,
    /// On rmw-zenoh, the gid every sample's attachment carries.
    gid: Option<[u8; 16]>,
    sequence_number: i64,
    _message: PhantomData<fn(&M)>,
}

impl<M: CdrMessage> RosPublisher<M> {
    /// Puts `message`, with rmw_zenoh's attachment stamped `unix_ns` when the transport wants
    /// one. Does not wait for the network.
    pub fn put(&mut self, message: &M, unix_ns: i64) -> Result<(), Ros2Error> {
        let put = self.publisher.put(message.encode());
        let put = match self.gid {
            Some(gid) => {
                self.sequence_number += 1;
                let attachment = Attachment {
                    sequence_number: self.sequence_number,
                    source_timestamp_ns: unix_ns,
                    gid,
                };
                put.attachment(attachment.encode().to_vec())
            }
            None => put,
        };
        put.wait().map_err(|e| Ros2Error::Zenoh {
            what: "put",
            key: self.key.clone(),
            reason: e.to_string(),
        })
    }

    /// The key samples go out on.
    pub fn key(&self) -> &str {
        &self.key
    }
}

/// Now, in nanoseconds since the Unix epoch: the source timestamp of rmw_zenoh attachments and
/// of message headers (the robot's ROS clock, not the agent's).
pub fn unix_now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_follow_the_transport_and_the_namespace() {
        let mut s = GraphSettings {
            namespace: "/tb3_1".into(),
            ..Default::default()
        };
        let scan = super::super::msgs::LaserScan::TYPE_NAME;
        assert_eq!(
            s.key("scan", scan, Direction::Subscribe).expect("valid"),
            "0/tb3_1/scan/sensor_msgs::msg::dds_::LaserScan_/*"
        );
        assert!(s
            .key("scan", scan, Direction::Publish)
            .expect("valid")
            .ends_with("/RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828"));
        s.transport = Transport::Bridge;
        assert_eq!(
            s.key("scan", scan, Direction::Publish).expect("valid"),
            "tb3_1/scan"
        );
        assert_eq!(
            s.key("/scan", scan, Direction::Subscribe).expect("valid"),
            "scan",
            "an absolute topic ignores the namespace"
        );
    }

    #[test]
    fn the_localisation_topic_is_resolved_in_the_namespace_and_checked() {
        let type_name = super::super::msgs::PoseWithCovarianceStamped::TYPE_NAME;
        let mut s = GraphSettings {
            namespace: "/tb3_1".into(),
            ..Default::default()
        };
        assert_eq!(s.localisation_topic(), None, "off by default");
        s.localisation_topic = Some(String::new());
        assert_eq!(s.localisation_topic(), None, "empty is off");
        s.localisation_topic = Some("amcl_pose".into());
        assert_eq!(s.localisation_topic(), Some("amcl_pose"));
        assert!(s.validate().is_ok());
        assert_eq!(
            s.key("amcl_pose", type_name, Direction::Subscribe)
                .expect("valid"),
            "0/tb3_1/amcl_pose/geometry_msgs::msg::dds_::PoseWithCovarianceStamped_/*"
        );
        s.transport = Transport::Bridge;
        assert_eq!(
            s.key("amcl_pose", type_name, Direction::Subscribe)
                .expect("valid"),
            "tb3_1/amcl_pose"
        );
        s.localisation_topic = Some("amcl pose".into());
        let err = s.validate().expect_err("refused");
        assert!(err.to_string().contains("amcl pose"), "{err}");
    }

    #[test]
    fn the_cmd_vel_type_follows_the_distro_unless_told() {
        let mut s = GraphSettings::default();
        assert!(s.stamped_cmd_vel());
        s.distro = Distro::Humble;
        assert!(!s.stamped_cmd_vel());
        s.stamped_cmd_vel = Some(true);
        assert!(s.stamped_cmd_vel());
    }

    #[test]
    fn a_bad_namespace_is_refused_naming_it() {
        let s = GraphSettings {
            namespace: "/tb3 1".into(),
            ..Default::default()
        };
        let err = s.validate().expect_err("refused");
        assert!(err.to_string().contains("tb3 1"), "{err}");
        assert_eq!("bridge".parse::<Transport>(), Ok(Transport::Bridge));
        assert!("dds".parse::<Transport>().is_err());
    }

    /// The flag, the settings file and the summaries spell a transport alike.
    #[test]
    fn transport_names_are_the_settings_files() {
        use serde::de::value::{Error as DeError, StrDeserializer};
        use serde::de::IntoDeserializer;
        assert_eq!(Transport::CHOICES.len(), 2);
        for &(transport, name, _) in Transport::CHOICES {
            let d: StrDeserializer<'_, DeError> = name.into_deserializer();
            assert_eq!(Transport::deserialize(d), Ok(transport), "{name}");
            assert_eq!(name.parse::<Transport>(), Ok(transport));
            assert_eq!(transport.to_string(), name);
        }
        assert_eq!(Transport::CHOICES[0].0, GraphSettings::default().transport);
        let e = "dds".parse::<Transport>().expect_err("refused");
        assert!(e.contains("`dds`") && e.contains("rmw-zenoh"), "{e}");
    }
}
