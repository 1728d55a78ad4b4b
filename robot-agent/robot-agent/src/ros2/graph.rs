//! Where ROS 2 data lives on Zenoh: the key expressions of a topic for rmw_zenoh and for
//! zenoh-bridge-ros2dds, the RIHS01 type hashes rmw_zenoh puts in its keys, and the attachment
//! rmw_zenoh requires on every sample. Strings and bytes only: nothing here touches Zenoh.
//!
//! Sources: rmw_zenoh's `docs/design.md` and `attachment_helpers.cpp`, zenoh-plugin-ros2dds's
//! `ros2_utils.rs`. The liveliness tokens rmw_zenoh uses for `ros2 node list` and `ros2 topic
//! info` are [`super::liveliness`]'s.

use proto::choice::Choice;
use std::fmt;

/// The type-hash field of an rmw_zenoh key on Humble, which has no type hashes
/// (rmw_zenoh PR #388).
pub const TYPE_HASH_NOT_SUPPORTED: &str = "TypeHashNotSupported";

/// The type-hash field of a subscriber key: a single-chunk wildcard, so that a hash change
/// between distros or patch releases does not silently cut the robot's topics off.
pub const ANY_TYPE_HASH: &str = "*";

/// The ROS 2 distribution on the robot: it decides the type-hash field of publisher keys.
/// Written `humble` or `jazzy` in settings and flags.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Distro {
    /// No type hashes: keys carry [`TYPE_HASH_NOT_SUPPORTED`].
    Humble,
    /// RIHS01 hashes, from [`TypeHashes::JAZZY`].
    Jazzy,
}

impl Distro {
    /// The type-hash field for `type_name` in a publisher key on this distro.
    pub fn type_hash(self, type_name: &str) -> Result<&'static str, GraphError> {
        validate_type_name(type_name)?;
        match self {
            Distro::Humble => Ok(TYPE_HASH_NOT_SUPPORTED),
            Distro::Jazzy => {
                TypeHashes::JAZZY
                    .get(type_name)
                    .ok_or_else(|| GraphError::UnknownTypeHash {
                        distro: self,
                        type_name: type_name.to_owned(),
                    })
            }
        }
    }
}

/// The names settings files (serde's `lowercase`) and `--ros-distro` use; the default first.
impl Choice for Distro {
    const CHOICES: &'static [(Self, &'static str, &'static str)] = &[
        (
            Distro::Jazzy,
            "jazzy",
            "RIHS01 type hashes in publisher keys; turtlebot3_node's cmd_vel is TwistStamped",
        ),
        (
            Distro::Humble,
            "humble",
            "No type hashes (TypeHashNotSupported); turtlebot3_node's cmd_vel is Twist",
        ),
    ];
}

impl std::str::FromStr for Distro {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Distro::from_choice_name(s)
            .ok_or_else(|| format!("`{s}` is not a ROS 2 distro: try `jazzy` or `humble`"))
    }
}

impl fmt::Display for Distro {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.choice_name())
    }
}

/// The RIHS01 type hashes of the nine message types the agent speaks or a ROS 2 user sees next
/// to it (/tf, /tf_static, a goal pose, /diagnostics, `std_msgs/msg/Empty`).
///
/// Values from the reference's table (rosbags 0.11.9, `hash_rihs01`, `Stores.ROS2_JAZZY`); the
/// test `jazzy_table_matches_rosbags` checks them against `tests/data/cdr/type_hashes.json`,
/// which `tests/data/cdr/generate.py` writes, `type_hashes_localisation.json`, which
/// `generate_localisation.py` there writes, and `type_hashes_ros_user.json`, which
/// `generate_ros_user.py` there writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TypeHashes {
    /// `sensor_msgs/msg/LaserScan`.
    pub laser_scan: &'static str,
    /// `nav_msgs/msg/Odometry`.
    pub odometry: &'static str,
    /// `geometry_msgs/msg/Twist`.
    pub twist: &'static str,
    /// `geometry_msgs/msg/TwistStamped`.
    pub twist_stamped: &'static str,
    /// `geometry_msgs/msg/PoseWithCovarianceStamped` (AMCL's `amcl_pose`).
    pub pose_with_covariance_stamped: &'static str,
    /// `geometry_msgs/msg/PoseStamped` (RViz's "2D Goal Pose").
    pub pose_stamped: &'static str,
    /// `tf2_msgs/msg/TFMessage` (/tf and /tf_static).
    pub tf_message: &'static str,
    /// `diagnostic_msgs/msg/DiagnosticArray` (/diagnostics).
    pub diagnostic_array: &'static str,
    /// `std_msgs/msg/Empty`.
    pub empty: &'static str,
}

impl TypeHashes {
    /// The hashes on Jazzy.
    pub const JAZZY: TypeHashes = TypeHashes {
        laser_scan: "RIHS01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828",
        odometry: "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
        twist: "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
        twist_stamped: "RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64",
        pose_with_covariance_stamped:
            "RIHS01_26432f9803e43727d3c8f668d1fdb3c630f548af631e2f4e31382371bfea3b6e",
        pose_stamped: "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
        tf_message: "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
        diagnostic_array: "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e",
        empty: "RIHS01_20b625256f32d5dbc0d04fee44f43c41e51c70d3502f84b4a08e7a9c26a96312",
    };

    /// Every `(ROS type name, hash)` pair in the table.
    pub fn entries(&self) -> [(&'static str, &'static str); 9] {
        [
            ("sensor_msgs/msg/LaserScan", self.laser_scan),
            ("nav_msgs/msg/Odometry", self.odometry),
            ("geometry_msgs/msg/Twist", self.twist),
            ("geometry_msgs/msg/TwistStamped", self.twist_stamped),
            (
                "geometry_msgs/msg/PoseWithCovarianceStamped",
                self.pose_with_covariance_stamped,
            ),
            ("geometry_msgs/msg/PoseStamped", self.pose_stamped),
            ("tf2_msgs/msg/TFMessage", self.tf_message),
            ("diagnostic_msgs/msg/DiagnosticArray", self.diagnostic_array),
            ("std_msgs/msg/Empty", self.empty),
        ]
    }

    /// The hash of `type_name` (`pkg/msg/Name`), if the table has it.
    pub fn get(&self, type_name: &str) -> Option<&'static str> {
        self.entries()
            .into_iter()
            .find(|(name, _)| *name == type_name)
            .map(|(_, hash)| hash)
    }
}

/// Which name a [`GraphError::InvalidName`] is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NameKind {
    /// The robot's ROS namespace (`--ros-namespace`).
    Namespace,
    /// A topic name.
    Topic,
    /// zenoh-bridge-ros2dds' `namespace` setting.
    BridgeNamespace,
}

impl fmt::Display for NameKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            NameKind::Namespace => "namespace",
            NameKind::Topic => "topic",
            NameKind::BridgeNamespace => "bridge namespace",
        })
    }
}

/// What is wrong with a ROS name, after the ROS rules for topic names and namespaces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NameProblem {
    /// A topic name with nothing in it (namespaces may be empty: that is the root).
    Empty,
    /// Ends with `/` (other than a namespace that is just `/`).
    TrailingSlash,
    /// Contains `//`, i.e. an empty segment.
    RepeatedSlash,
    /// A character other than an ASCII letter, digit, underscore or `/`.
    BadCharacter(char),
    /// A segment starts with a digit.
    SegmentStartsWithDigit,
}

impl fmt::Display for NameProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NameProblem::Empty => f.write_str("it is empty"),
            NameProblem::TrailingSlash => f.write_str("it ends with '/'"),
            NameProblem::RepeatedSlash => f.write_str("it contains '//'"),
            NameProblem::BadCharacter(c) => write!(
                f,
                "it contains {c:?}; only ASCII letters, digits, '_' and '/' are allowed"
            ),
            NameProblem::SegmentStartsWithDigit => f.write_str("a segment starts with a digit"),
        }
    }
}

/// Why a key expression could not be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum GraphError {
    /// A namespace or topic name that ROS would refuse.
    #[error("invalid ROS {kind} {name:?}: {problem}")]
    InvalidName {
        kind: NameKind,
        name: String,
        problem: NameProblem,
    },
    /// A type name that is not `pkg/msg/Name`.
    #[error("invalid ROS message type {0:?}: expected pkg/msg/Name")]
    InvalidTypeName(String),
    /// A type whose hash on this distro the table does not have.
    #[error("no {distro} type hash known for {type_name}")]
    UnknownTypeHash { distro: Distro, type_name: String },
}

/// Checks the segments of a name with any one leading `/` already removed: non-empty
/// segments of ASCII letters, digits and `_`, none starting with a digit, no trailing `/`.
fn check_segments(body: &str) -> Result<(), NameProblem> {
    if body.ends_with('/') {
        return Err(NameProblem::TrailingSlash);
    }
    // A leading `/` left on the body means the original name started with `//`.
    if body.starts_with('/') || body.contains("//") {
        return Err(NameProblem::RepeatedSlash);
    }
    if let Some(c) = body
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '/'))
    {
        return Err(NameProblem::BadCharacter(c));
    }
    if body
        .split('/')
        .any(|segment| segment.starts_with(|c: char| c.is_ascii_digit()))
    {
        return Err(NameProblem::SegmentStartsWithDigit);
    }
    Ok(())
}

/// A namespace without its leading `/`, or `None` for the root (`""` or `/`). A namespace
/// without a leading `/` is taken as absolute, as rclcpp does for node namespaces.
fn namespace_body(namespace: &str, kind: NameKind) -> Result<Option<&str>, GraphError> {
    let body = namespace.strip_prefix('/').unwrap_or(namespace);
    if body.is_empty() {
        return Ok(None);
    }
    check_segments(body).map_err(|problem| GraphError::InvalidName {
        kind,
        name: namespace.to_owned(),
        problem,
    })?;
    Ok(Some(body))
}

/// The fully qualified name of `topic` in `namespace`, without its leading `/`.
///
/// ROS resolution: a relative topic (`cmd_vel`) goes under the namespace; an absolute one
/// (`/cmd_vel`) ignores it. Private (`~`) and substituted (`{node}`) names are refused as bad
/// characters: the agent has no node name to expand them with.
pub fn resolve_topic(namespace: Option<&str>, topic: &str) -> Result<String, GraphError> {
    let ns = match namespace {
        Some(ns) => namespace_body(ns, NameKind::Namespace)?,
        None => None,
    };
    let invalid = |problem| GraphError::InvalidName {
        kind: NameKind::Topic,
        name: topic.to_owned(),
        problem,
    };
    let (absolute, body) = match topic.strip_prefix('/') {
        Some(rest) => (true, rest),
        None => (false, topic),
    };
    if body.is_empty() {
        // `""` and `/` both name no topic at all.
        return Err(invalid(if absolute {
            NameProblem::TrailingSlash
        } else {
            NameProblem::Empty
        }));
    }
    check_segments(body).map_err(invalid)?;
    Ok(match ns {
        Some(ns) if !absolute => format!("{ns}/{body}"),
        _ => body.to_owned(),
    })
}

/// Checks `pkg/msg/Name`: three non-empty identifier segments, the middle one `msg`.
fn validate_type_name(type_name: &str) -> Result<(&str, &str), GraphError> {
    let invalid = || GraphError::InvalidTypeName(type_name.to_owned());
    let mut parts = type_name.split('/');
    let (Some(pkg), Some("msg"), Some(name), None) =
        (parts.next(), parts.next(), parts.next(), parts.next())
    else {
        return Err(invalid());
    };
    let identifier = |s: &str| {
        s.starts_with(|c: char| c.is_ascii_alphabetic())
            && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
    };
    if !(identifier(pkg) && identifier(name)) {
        return Err(invalid());
    }
    Ok((pkg, name))
}

/// The DDS-mangled type name rmw_zenoh puts in keys: `pkg/msg/Name` becomes
/// `pkg::msg::dds_::Name_`.
pub fn dds_type_name(type_name: &str) -> Result<String, GraphError> {
    let (pkg, name) = validate_type_name(type_name)?;
    Ok(format!("{pkg}::msg::dds_::{name}_"))
}

/// `<domain>/<fully qualified topic>/<mangled type>/<hash field>`: the rmw_zenoh data key.
fn rmw_zenoh_key(
    domain: u32,
    namespace: Option<&str>,
    topic: &str,
    type_name: &str,
    hash: &str,
) -> Result<String, GraphError> {
    let fq = resolve_topic(namespace, topic)?;
    let mangled = dds_type_name(type_name)?;
    Ok(format!("{domain}/{fq}/{mangled}/{hash}"))
}

/// The key an rmw_zenoh publisher of `topic` puts samples on: the exact type hash for
/// `distro` (`TypeHashNotSupported` on Humble), e.g.
/// `0/tb3_1/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_9c45...`.
pub fn rmw_zenoh_publisher_key(
    domain: u32,
    namespace: Option<&str>,
    topic: &str,
    type_name: &str,
    distro: Distro,
) -> Result<String, GraphError> {
    let hash = distro.type_hash(type_name)?;
    rmw_zenoh_key(domain, namespace, topic, type_name, hash)
}

/// The key expression to subscribe to `topic` of `type_name` over rmw_zenoh, with `*` for
/// the type hash so any distro's publisher matches.
pub fn rmw_zenoh_subscriber_key(
    domain: u32,
    namespace: Option<&str>,
    topic: &str,
    type_name: &str,
) -> Result<String, GraphError> {
    rmw_zenoh_key(domain, namespace, topic, type_name, ANY_TYPE_HASH)
}

/// The zenoh-bridge-ros2dds key of `topic`: the ROS name without its leading `/`, under the
/// bridge's `namespace` setting if it has one (`cmd_vel`, or `tb3_1/cmd_vel` with
/// `namespace: "/tb3_1"`). The same key serves publishing and subscribing; no type, no hash.
///
/// `topic` is resolved from the root: if the robot's own nodes run in a ROS namespace, pass
/// that in the topic (`tb3_1/cmd_vel`).
pub fn bridge_key(bridge_namespace: Option<&str>, topic: &str) -> Result<String, GraphError> {
    let fq = resolve_topic(None, topic)?;
    let ns = match bridge_namespace {
        Some(ns) => namespace_body(ns, NameKind::BridgeNamespace)?,
        None => None,
    };
    Ok(match ns {
        Some(ns) => format!("{ns}/{fq}"),
        None => fq,
    })
}

/// The size of an rmw_zenoh attachment: 8 + 8 + 1 + 16 bytes.
pub const ATTACHMENT_LEN: usize = 33;

/// The length prefix zenoh-ext writes before the 16-byte gid: LEB128 for 16, one byte.
const GID_LEN_PREFIX: u8 = 0x10;

/// The attachment rmw_zenoh requires on every sample; subscribers drop samples without one.
///
/// On the wire it is zenoh-ext's serialization of the tuple `(i64, i64, [u8; 16])`: the
/// sequence number and the source timestamp as 8 bytes little-endian each, then the gid as a
/// byte buffer, i.e. its length as a LEB128 varint (`0x10`) and the 16 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Attachment {
    /// Per-publisher sample counter.
    pub sequence_number: i64,
    /// When the sample was published, in nanoseconds since the Unix epoch.
    pub source_timestamp_ns: i64,
    /// The publisher's global id.
    pub gid: [u8; 16],
}

/// Why bytes are not an rmw_zenoh attachment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum AttachmentError {
    /// Not exactly [`ATTACHMENT_LEN`] bytes.
    #[error("attachment is {0} bytes, expected {ATTACHMENT_LEN}")]
    WrongLength(usize),
    /// The gid's length prefix is not the single byte `0x10`.
    #[error("attachment gid length prefix is {0:#04x}, expected 0x10")]
    BadLengthPrefix(u8),
}

impl Attachment {
    /// The 33 wire bytes.
    pub fn encode(&self) -> [u8; ATTACHMENT_LEN] {
        let mut out = [0u8; ATTACHMENT_LEN];
        out[0..8].copy_from_slice(&self.sequence_number.to_le_bytes());
        out[8..16].copy_from_slice(&self.source_timestamp_ns.to_le_bytes());
        out[16] = GID_LEN_PREFIX;
        out[17..].copy_from_slice(&self.gid);
        out
    }

    /// Parses exactly 33 bytes. Strict: any other length, or any gid length prefix but
    /// `0x10`, is refused, because rmw_zenoh writes nothing else.
    pub fn decode(bytes: &[u8]) -> Result<Self, AttachmentError> {
        let bytes: &[u8; ATTACHMENT_LEN] = bytes
            .try_into()
            .map_err(|_| AttachmentError::WrongLength(bytes.len()))?;
        if bytes[16] != GID_LEN_PREFIX {
            return Err(AttachmentError::BadLengthPrefix(bytes[16]));
        }
        let mut seq = [0u8; 8];
        seq.copy_from_slice(&bytes[0..8]);
        let mut ts = [0u8; 8];
        ts.copy_from_slice(&bytes[8..16]);
        let mut gid = [0u8; 16];
        gid.copy_from_slice(&bytes[17..]);
        Ok(Attachment {
            sequence_number: i64::from_le_bytes(seq),
            source_timestamp_ns: i64::from_le_bytes(ts),
            gid,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const TWIST: &str = "geometry_msgs/msg/Twist";
    const TWIST_HASH: &str =
        "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a";

    /// The flag, the settings file and the errors spell a distro alike.
    #[test]
    fn distro_names_are_the_settings_files() {
        use serde::de::value::{Error as DeError, StrDeserializer};
        use serde::de::IntoDeserializer;
        use serde::Deserialize;
        assert_eq!(Distro::CHOICES.len(), 2);
        for &(distro, name, _) in Distro::CHOICES {
            let d: StrDeserializer<'_, DeError> = name.into_deserializer();
            assert_eq!(Distro::deserialize(d), Ok(distro), "{name}");
            assert_eq!(name.parse::<Distro>(), Ok(distro));
            assert_eq!(distro.to_string(), name);
        }
        assert_eq!(Distro::CHOICES[0].0, Distro::Jazzy);
        let e = "rolling".parse::<Distro>().expect_err("refused");
        assert!(e.contains("`rolling`") && e.contains("humble"), "{e}");
    }

    /// The reference's example key, with and without a namespace.
    #[test]
    fn rmw_zenoh_publisher_key_jazzy() {
        let key =
            rmw_zenoh_publisher_key(0, None, "cmd_vel", TWIST, Distro::Jazzy).expect("valid names");
        assert_eq!(
            key,
            format!("0/cmd_vel/geometry_msgs::msg::dds_::Twist_/{TWIST_HASH}")
        );
        let key = rmw_zenoh_publisher_key(0, Some("/tb3_1"), "cmd_vel", TWIST, Distro::Jazzy)
            .expect("valid names");
        assert_eq!(
            key,
            format!("0/tb3_1/cmd_vel/geometry_msgs::msg::dds_::Twist_/{TWIST_HASH}")
        );
    }

    /// Humble keys carry the literal instead of a hash, for any well-formed type.
    #[test]
    fn rmw_zenoh_publisher_key_humble() {
        let key = rmw_zenoh_publisher_key(7, Some("/fleet/tb3_2"), "/odom", TWIST, Distro::Humble)
            .expect("valid names");
        // An absolute topic ignores the namespace, as in ROS.
        assert_eq!(
            key,
            "7/odom/geometry_msgs::msg::dds_::Twist_/TypeHashNotSupported"
        );
        let key = rmw_zenoh_publisher_key(
            0,
            Some("/fleet/tb3_2"),
            "odom",
            "nav_msgs/msg/Odometry",
            Distro::Humble,
        )
        .expect("valid names");
        assert_eq!(
            key,
            "0/fleet/tb3_2/odom/nav_msgs::msg::dds_::Odometry_/TypeHashNotSupported"
        );
    }

    /// Subscriber keys put `*` where the hash goes, whatever the distro.
    #[test]
    fn rmw_zenoh_subscriber_key_wildcards_the_hash() {
        let key = rmw_zenoh_subscriber_key(0, Some("tb3_1"), "scan", "sensor_msgs/msg/LaserScan")
            .expect("valid names");
        assert_eq!(key, "0/tb3_1/scan/sensor_msgs::msg::dds_::LaserScan_/*");
        // The root namespace, written either way, adds nothing.
        for root in [None, Some(""), Some("/")] {
            let key = rmw_zenoh_subscriber_key(0, root, "scan", "sensor_msgs/msg/LaserScan")
                .expect("valid names");
            assert_eq!(
                key, "0/scan/sensor_msgs::msg::dds_::LaserScan_/*",
                "{root:?}"
            );
        }
    }

    /// Every type in the table gets its own hash on Jazzy; a type outside it is an error.
    #[test]
    fn jazzy_hash_lookup() {
        for (name, hash) in TypeHashes::JAZZY.entries() {
            assert_eq!(Distro::Jazzy.type_hash(name), Ok(hash));
        }
        assert_eq!(
            Distro::Jazzy.type_hash("std_msgs/msg/String"),
            Err(GraphError::UnknownTypeHash {
                distro: Distro::Jazzy,
                type_name: "std_msgs/msg/String".to_owned(),
            })
        );
        assert_eq!(
            Distro::Humble.type_hash("std_msgs/msg/String"),
            Ok(TYPE_HASH_NOT_SUPPORTED)
        );
    }

    /// The table is the same as what rosbags computes (tests/data/cdr/type_hashes.json, made
    /// by generate.py, type_hashes_localisation.json, made by generate_localisation.py, and
    /// type_hashes_ros_user.json, made by generate_ros_user.py), and every entry is `RIHS01_`
    /// plus 64 lowercase hex digits.
    #[test]
    fn jazzy_table_matches_rosbags() {
        let mut hashes = serde_json::Map::new();
        for file in [
            "type_hashes.json",
            "type_hashes_localisation.json",
            "type_hashes_ros_user.json",
        ] {
            let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("tests/data/cdr")
                .join(file);
            let text = std::fs::read_to_string(&path).expect("the hashes are committed");
            let doc: serde_json::Value = serde_json::from_str(&text).expect("the hashes parse");
            assert_eq!(doc["store"], "ROS2_JAZZY", "{file}");
            hashes.extend(doc["hashes"].as_object().expect("a hashes object").clone());
        }
        assert_eq!(hashes.len(), 9, "one hash per type in the table");
        for (name, hash) in TypeHashes::JAZZY.entries() {
            assert_eq!(hashes[name], hash, "{name}");
            let digits = hash.strip_prefix("RIHS01_").expect("RIHS01 prefix");
            assert_eq!(digits.len(), 64, "{name}");
            assert!(
                digits
                    .chars()
                    .all(|c| c.is_ascii_digit() || ('a'..='f').contains(&c)),
                "{name}"
            );
        }
    }

    #[test]
    fn dds_type_names() {
        let cases = [
            (
                "sensor_msgs/msg/LaserScan",
                "sensor_msgs::msg::dds_::LaserScan_",
            ),
            ("nav_msgs/msg/Odometry", "nav_msgs::msg::dds_::Odometry_"),
            (
                "geometry_msgs/msg/TwistStamped",
                "geometry_msgs::msg::dds_::TwistStamped_",
            ),
        ];
        for (ros, dds) in cases {
            assert_eq!(dds_type_name(ros).as_deref(), Ok(dds));
        }
        for bad in [
            "",
            "Twist",
            "geometry_msgs/Twist",
            "geometry_msgs/srv/Twist",
            "geometry_msgs/msg/",
            "/msg/Twist",
            "geometry_msgs/msg/Twist/x",
            "geometry msgs/msg/Twist",
            "geometry_msgs/msg/9Twist",
        ] {
            assert_eq!(
                dds_type_name(bad),
                Err(GraphError::InvalidTypeName(bad.to_owned())),
                "{bad:?}"
            );
        }
    }

    /// Each ROS naming rule, for topics, namespaces and the bridge namespace, with the error
    /// naming the bad name and the kind of name.
    #[test]
    fn invalid_names_are_refused_by_kind() {
        let topic_cases = [
            ("", NameProblem::Empty),
            ("/", NameProblem::TrailingSlash),
            ("cmd_vel/", NameProblem::TrailingSlash),
            ("cmd//vel", NameProblem::RepeatedSlash),
            ("//cmd_vel", NameProblem::RepeatedSlash),
            ("cmd-vel", NameProblem::BadCharacter('-')),
            ("~/cmd_vel", NameProblem::BadCharacter('~')),
            ("{node}/cmd_vel", NameProblem::BadCharacter('{')),
            ("cmd vel", NameProblem::BadCharacter(' ')),
            ("céd", NameProblem::BadCharacter('é')),
            ("3cmd", NameProblem::SegmentStartsWithDigit),
            ("tb3_1/2d/scan", NameProblem::SegmentStartsWithDigit),
        ];
        for (topic, problem) in topic_cases {
            let err = resolve_topic(None, topic).expect_err(topic);
            assert_eq!(
                err,
                GraphError::InvalidName {
                    kind: NameKind::Topic,
                    name: topic.to_owned(),
                    problem,
                },
                "{topic:?}"
            );
        }
        let ns_cases = [
            ("/tb3_1/", NameProblem::TrailingSlash),
            ("//tb3_1", NameProblem::RepeatedSlash),
            ("/fleet//tb3_1", NameProblem::RepeatedSlash),
            ("/tb3-1", NameProblem::BadCharacter('-')),
            ("/1tb3", NameProblem::SegmentStartsWithDigit),
        ];
        for (ns, problem) in ns_cases {
            let err = rmw_zenoh_subscriber_key(0, Some(ns), "scan", "sensor_msgs/msg/LaserScan")
                .expect_err(ns);
            assert_eq!(
                err,
                GraphError::InvalidName {
                    kind: NameKind::Namespace,
                    name: ns.to_owned(),
                    problem,
                },
                "{ns:?}"
            );
            let err = bridge_key(Some(ns), "scan").expect_err(ns);
            assert_eq!(
                err,
                GraphError::InvalidName {
                    kind: NameKind::BridgeNamespace,
                    name: ns.to_owned(),
                    problem,
                },
                "{ns:?}"
            );
        }
        // The message names the name, so a user can find it in their settings.
        let err = resolve_topic(Some("/tb3-1"), "scan").expect_err("bad namespace");
        let text = err.to_string();
        assert!(
            text.contains("namespace") && text.contains("\"/tb3-1\""),
            "{text}"
        );
    }

    /// Names ROS accepts: digits after the first character, underscores anywhere, nesting.
    #[test]
    fn valid_names_resolve() {
        assert_eq!(resolve_topic(None, "cmd_vel").as_deref(), Ok("cmd_vel"));
        assert_eq!(resolve_topic(None, "/cmd_vel").as_deref(), Ok("cmd_vel"));
        assert_eq!(
            resolve_topic(Some("/fleet/tb3_1"), "_private_ish/scan2").as_deref(),
            Ok("fleet/tb3_1/_private_ish/scan2")
        );
        assert_eq!(
            resolve_topic(Some("/tb3_1"), "/tb3_1/scan").as_deref(),
            Ok("tb3_1/scan")
        );
    }

    /// The bridge's keys: the ROS name without `/`, under the bridge namespace if any.
    #[test]
    fn bridge_keys() {
        assert_eq!(bridge_key(None, "/cmd_vel").as_deref(), Ok("cmd_vel"));
        assert_eq!(bridge_key(None, "cmd_vel").as_deref(), Ok("cmd_vel"));
        assert_eq!(bridge_key(Some("/"), "cmd_vel").as_deref(), Ok("cmd_vel"));
        assert_eq!(
            bridge_key(Some("/tb3_1"), "/cmd_vel").as_deref(),
            Ok("tb3_1/cmd_vel")
        );
        assert_eq!(
            bridge_key(Some("/fleet"), "tb3_1/scan").as_deref(),
            Ok("fleet/tb3_1/scan")
        );
        assert!(matches!(
            bridge_key(None, "scan/"),
            Err(GraphError::InvalidName {
                kind: NameKind::Topic,
                ..
            })
        ));
    }

    /// Golden attachment, worked by hand:
    ///
    /// sequence number 5, source timestamp 1_765_800_000_123_456_789 ns, gid 0x00..=0x0f.
    ///
    /// - 5 as i64 little-endian: `05 00 00 00 00 00 00 00`.
    /// - 1_765_800_000_123_456_789 = 0x1881_61BE_97BE_4D15 (check: the high word 0x188161BE =
    ///   411_132_350, times 2³² is 1_765_799_997_577_625_600; the low word 0x97BE4D15 =
    ///   2_545_831_189; the sum is 1_765_800_000_123_456_789), little-endian:
    ///   `15 4d be 97 be 61 81 18`.
    /// - The gid's length, 16, as a LEB128 varint: one byte, `10`.
    /// - The gid itself: `00 01 02 … 0f`.
    ///
    /// 8 + 8 + 1 + 16 = 33 bytes.
    #[test]
    fn attachment_golden() {
        let expected: [u8; ATTACHMENT_LEN] = [
            0x05, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // sequence number
            0x15, 0x4d, 0xbe, 0x97, 0xbe, 0x61, 0x81, 0x18, // source timestamp
            0x10, // gid length prefix
            0x00, 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07, // gid
            0x08, 0x09, 0x0a, 0x0b, 0x0c, 0x0d, 0x0e, 0x0f,
        ];
        let mut gid = [0u8; 16];
        for (i, b) in gid.iter_mut().enumerate() {
            *b = u8::try_from(i).expect("i < 16");
        }
        let att = Attachment {
            sequence_number: 5,
            source_timestamp_ns: 1_765_800_000_123_456_789,
            gid,
        };
        assert_eq!(att.encode(), expected);
        assert_eq!(Attachment::decode(&expected), Ok(att));
    }

    /// Negative numbers are two's complement, as i64::to_le_bytes gives.
    #[test]
    fn attachment_negative_values() {
        let att = Attachment {
            sequence_number: -1,
            source_timestamp_ns: i64::MIN,
            gid: [0xff; 16],
        };
        let bytes = att.encode();
        assert_eq!(&bytes[0..8], &[0xff; 8]);
        assert_eq!(&bytes[8..16], &[0, 0, 0, 0, 0, 0, 0, 0x80]);
        assert_eq!(Attachment::decode(&bytes), Ok(att));
    }

    /// Strict decoding: every length but 33, and every prefix byte but 0x10, is refused.
    #[test]
    fn attachment_strict_decode() {
        let good = Attachment {
            sequence_number: 1,
            source_timestamp_ns: 2,
            gid: [3; 16],
        }
        .encode();
        for len in (0..=40).filter(|&n| n != ATTACHMENT_LEN) {
            let mut bytes = good.to_vec();
            bytes.resize(len, 0);
            assert_eq!(
                Attachment::decode(&bytes),
                Err(AttachmentError::WrongLength(len))
            );
        }
        for prefix in (0..=u8::MAX).filter(|&b| b != 0x10) {
            let mut bytes = good;
            bytes[16] = prefix;
            assert_eq!(
                Attachment::decode(&bytes),
                Err(AttachmentError::BadLengthPrefix(prefix))
            );
        }
    }

    proptest! {
        /// Any attachment survives encode then decode.
        #[test]
        fn attachment_round_trip(seq in any::<i64>(), ts in any::<i64>(), gid in any::<[u8; 16]>()) {
            let att = Attachment { sequence_number: seq, source_timestamp_ns: ts, gid };
            prop_assert_eq!(Attachment::decode(&att.encode()), Ok(att));
        }

        /// Any valid namespace and relative topic give `<domain>/<ns>/<topic>/<type>/*`.
        #[test]
        fn subscriber_key_shape(
            domain in 0u32..=232,
            ns in "[a-z_][a-z0-9_]{0,8}(/[a-zA-Z_][a-zA-Z0-9_]{0,8}){0,2}",
            topic in "[a-z_][a-z0-9_]{0,8}(/[a-zA-Z_][a-zA-Z0-9_]{0,8}){0,2}",
        ) {
            let key = rmw_zenoh_subscriber_key(domain, Some(&format!("/{ns}")), &topic, TWIST)
                .expect("generated names are valid");
            prop_assert_eq!(key, format!("{domain}/{ns}/{topic}/geometry_msgs::msg::dds_::Twist_/*"));
        }
    }
}
