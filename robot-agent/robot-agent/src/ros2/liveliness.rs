//! The liveliness tokens rmw_zenoh declares for a node (`NN`), a publisher (`MP`) and a
//! subscription (`MS`): declaring the same key expressions from the agent's Zenoh session is
//! what makes it show in `ros2 node list` and `ros2 topic info -v` on an rmw_zenoh graph.
//! Strings only: nothing here touches Zenoh.
//!
//! # Source
//!
//! Read in ros2/rmw_zenoh (rolling), `rmw_zenoh_cpp/src/detail/`, at the stored versions:
//! `liveliness_utils.cpp` @ 3411fdec149fe0c932f24d4d79ef908eb81d7482, `rmw_node_data.cpp` @
//! 3411fdec…, `rmw_publisher_data.cpp` @ 3e19ec730c529035a648aec80c0ae0a056943b8c, `qos.cpp`
//! @ 1322545421bb9f937c9e91bb0d1edceb2d52186f; the context's id counter in
//! `rmw_context_impl_s.cpp` at bfc065f8c80cc3bc4d1963dc44ac5a472460903a (the `fetch` mirror).
//! The zid's text comes from eclipse-zenoh (zenoh-c `z_id_to_string` → Rust `Display` of
//! `ZenohIdProto` → uhlc `ID`, `{:x}` of the little-endian u128).
//!
//! # Format
//!
//! `Entity::Entity` (liveliness_utils.cpp) joins these chunks with `/`, stopping at the first
//! empty one, so a node's token simply ends after its name:
//!
//! ```text
//! @ros2_lv/<domain>/<zid>/<nid>/<id>/<NN|MP|MS>/<enclave>/<namespace>/<node>
//!         [/<topic>/<type>/<type hash>/<qos>]            (publishers and subscriptions)
//! ```
//!
//! - `mangle_name`: every `/` of the enclave, namespace, node name, topic, type and hash
//!   becomes `%` (`SLASH_REPLACEMENT`), so the root namespace `/` is `%` and `/tb3_1/cmd_vel`
//!   is `%tb3_1%cmd_vel`. rcl hands the rmw the root namespace as `/` and the default enclave as
//!   `/` (the comment in `Entity::Entity` says so for the namespace), so both are `%`.
//! - `<nid>` and `<id>`: decimal values of one per-context counter starting at 0
//!   (`rmw_context_impl_s::get_next_entity_id`, `next_entity_id_(0)`). A node's token has its
//!   own id in both places (`NodeData::make` passes `std::to_string(id)` twice); a publisher or
//!   subscription has its node's id, then its own (`PublisherData::make`).
//! - `<topic>`: the fully qualified topic name, mangled. `<type>`: the DDS-mangled type name
//!   (`MessageTypeSupport::get_name()`, `pkg::msg::dds_::Name_`). `<type hash>`:
//!   `rosidl_stringify_type_hash` (`RIHS01_<64 hex>`; `TypeHashNotSupported` on Humble).
//! - `<qos>` (`qos_to_keyexpr`): the QoS after `QoS::best_available_qos`, each field written as
//!   its rmw enum / integer value, or left empty when it equals rmw_zenoh's own default
//!   (`QoS::QoS` in qos.cpp: KEEP_LAST 42, RELIABLE, VOLATILE, infinite deadline, lifespan and
//!   lease, AUTOMATIC):
//!   `<reliability>:<durability>:<history>,<depth>:<deadline s>,<ns>:<lifespan s>,<ns>:<liveliness>,<lease s>,<ns>`.
//!   A default rclcpp publisher (reliable, volatile, keep-last 10) is `::,10:,:,:,,`.

use std::fmt;
use std::str::FromStr;

use super::graph::{self, GraphError};

/// The admin-space prefix of every rmw_zenoh liveliness token (`ADMIN_SPACE`).
pub const ADMIN_SPACE: &str = "@ros2_lv";

/// What `mangle_name` puts in place of each `/` (`SLASH_REPLACEMENT`).
const SLASH_REPLACEMENT: char = '%';

/// Between QoS policies (`QOS_DELIMITER`).
const QOS_DELIMITER: char = ':';

/// Between the parts of one QoS policy, e.g. history kind and depth
/// (`QOS_COMPONENT_DELIMITER`).
const QOS_COMPONENT_DELIMITER: char = ',';

/// The depth rmw_zenoh uses when asked for 0 (`RMW_ZENOH_DEFAULT_HISTORY_DEPTH`, qos.cpp); it is
/// also the depth `qos_to_keyexpr` leaves out.
pub const RMW_ZENOH_DEFAULT_DEPTH: u32 = 42;

/// What is wrong with a zid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZidProblem {
    /// All 16 bytes zero: Zenoh never hands out that id (uhlc `ID` is non-zero).
    Zero,
    /// No characters.
    Empty,
    /// More than 32 hex digits: more than 16 bytes.
    TooLong,
    /// A leading `0`: Zenoh prints none, so the same id would get two spellings.
    LeadingZero,
    /// Not a lowercase hex digit (Zenoh prints lowercase and refuses uppercase).
    BadCharacter(char),
}

impl fmt::Display for ZidProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ZidProblem::Zero => f.write_str("it is zero"),
            ZidProblem::Empty => f.write_str("it is empty"),
            ZidProblem::TooLong => f.write_str("it has more than 32 hex digits"),
            ZidProblem::LeadingZero => f.write_str("it has a leading '0'"),
            ZidProblem::BadCharacter(c) => {
                write!(
                    f,
                    "it contains {c:?}; only lowercase hex digits are allowed"
                )
            }
        }
    }
}

/// Which QoS duration an [`LivelinessError::InvalidDuration`] is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DurationKind {
    Deadline,
    Lifespan,
    LivelinessLease,
}

impl fmt::Display for DurationKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            DurationKind::Deadline => "deadline",
            DurationKind::Lifespan => "lifespan",
            DurationKind::LivelinessLease => "liveliness lease duration",
        })
    }
}

/// Why a liveliness token could not be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LivelinessError {
    /// A zid that is not one Zenoh would print or hand out.
    #[error("invalid Zenoh id {input:?}: {problem}")]
    InvalidZid { input: String, problem: ZidProblem },
    /// A node name ROS would refuse (`[A-Za-z_][A-Za-z0-9_]*`).
    #[error("invalid ROS node name {0:?}: expected a letter or '_', then letters, digits or '_'")]
    InvalidNodeName(String),
    /// An enclave that is not an absolute ROS name (`/` is the default).
    #[error("invalid ROS enclave {0:?}: expected '/' or an absolute name such as '/robot'")]
    InvalidEnclave(String),
    /// A type-hash field that is neither `RIHS01_` and 64 lowercase hex digits nor
    /// `TypeHashNotSupported`.
    #[error("invalid type hash {0:?}: expected RIHS01_<64 lowercase hex> or TypeHashNotSupported")]
    InvalidTypeHash(String),
    /// A duration with a nanosecond part of a second or more.
    #[error("invalid QoS {kind}: {nsec} ns is not below one second")]
    InvalidDuration { kind: DurationKind, nsec: u64 },
    /// A bad namespace, topic or type name, by the rules of [`graph`].
    #[error(transparent)]
    Graph(#[from] GraphError),
}

/// A Zenoh session id, as its 16 bytes in the order Zenoh stores them (little-endian u128:
/// `zid_to_str` in older rmw_zenoh says "By Zenoh convention a z_id_t is a little endian
/// u128").
///
/// It prints as rmw_zenoh writes it into tokens today: `zenoh::Id::to_string()`
/// (`Entity::make`), i.e. zenoh-c `z_id_to_string`, i.e. Rust `Display` of the id: the u128 in
/// lowercase hex without leading zeros (uhlc `ID`'s `{:x}`). That is also what
/// `session.zid().to_string()` gives in zenoh for Rust, so the agent can parse its own zid
/// from that string.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Zid([u8; 16]);

impl Zid {
    /// The id from its 16 little-endian bytes (`z_id_t::id`, uhlc `ID::to_le_bytes`).
    pub fn from_le_bytes(bytes: [u8; 16]) -> Result<Self, LivelinessError> {
        if bytes == [0; 16] {
            return Err(LivelinessError::InvalidZid {
                input: format!("{bytes:02x?}"),
                problem: ZidProblem::Zero,
            });
        }
        Ok(Zid(bytes))
    }

    /// The 16 little-endian bytes.
    pub fn to_le_bytes(self) -> [u8; 16] {
        self.0
    }
}

impl FromStr for Zid {
    type Err = LivelinessError;

    /// Parses the text Zenoh prints: 1 to 32 lowercase hex digits, no leading zero, not zero.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let invalid = |problem| LivelinessError::InvalidZid {
            input: s.to_owned(),
            problem,
        };
        if s.is_empty() {
            return Err(invalid(ZidProblem::Empty));
        }
        if let Some(c) = s.chars().find(|c| !matches!(c, '0'..='9' | 'a'..='f')) {
            return Err(invalid(ZidProblem::BadCharacter(c)));
        }
        if s.len() > 32 {
            return Err(invalid(ZidProblem::TooLong));
        }
        if s == "0" {
            return Err(invalid(ZidProblem::Zero));
        }
        if s.starts_with('0') {
            return Err(invalid(ZidProblem::LeadingZero));
        }
        // Checked above: at most 32 lowercase hex digits, so this fits a u128.
        let value = u128::from_str_radix(s, 16).map_err(|_| invalid(ZidProblem::TooLong))?;
        Ok(Zid(value.to_le_bytes()))
    }
}

impl fmt::Display for Zid {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:x}", u128::from_le_bytes(self.0))
    }
}

/// QoS reliability, with its `rmw_qos_reliability_policy_e` value (rmw/types.h).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reliability {
    /// `RMW_QOS_POLICY_RELIABILITY_RELIABLE` = 1; rmw_zenoh's default.
    Reliable,
    /// `RMW_QOS_POLICY_RELIABILITY_BEST_EFFORT` = 2.
    BestEffort,
}

impl Reliability {
    fn rmw_value(self) -> u32 {
        match self {
            Reliability::Reliable => 1,
            Reliability::BestEffort => 2,
        }
    }
}

/// QoS durability, with its `rmw_qos_durability_policy_e` value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Durability {
    /// `RMW_QOS_POLICY_DURABILITY_TRANSIENT_LOCAL` = 1.
    TransientLocal,
    /// `RMW_QOS_POLICY_DURABILITY_VOLATILE` = 2; rmw_zenoh's default.
    Volatile,
}

impl Durability {
    fn rmw_value(self) -> u32 {
        match self {
            Durability::TransientLocal => 1,
            Durability::Volatile => 2,
        }
    }
}

/// QoS history and depth, with the `rmw_qos_history_policy_e` value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum History {
    /// `RMW_QOS_POLICY_HISTORY_KEEP_LAST` = 1, rmw_zenoh's default. A depth of 0 means "the
    /// rmw's default", which `best_available_qos` turns into 42.
    KeepLast(u32),
    /// `RMW_QOS_POLICY_HISTORY_KEEP_ALL` = 2. rclcpp's `KeepAll` asks for depth 0, which
    /// `best_available_qos` turns into 42, so the depth field is left empty.
    KeepAll,
}

impl History {
    fn rmw_value(self) -> u32 {
        match self {
            History::KeepLast(_) => 1,
            History::KeepAll => 2,
        }
    }

    /// The depth after `best_available_qos` (0 becomes [`RMW_ZENOH_DEFAULT_DEPTH`]).
    fn adapted_depth(self) -> u32 {
        match self {
            History::KeepLast(0) | History::KeepAll => RMW_ZENOH_DEFAULT_DEPTH,
            History::KeepLast(depth) => depth,
        }
    }
}

/// QoS liveliness, with its `rmw_qos_liveliness_policy_e` value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Liveliness {
    /// `RMW_QOS_POLICY_LIVELINESS_AUTOMATIC` = 1; rmw_zenoh's default and also what it makes of
    /// `SYSTEM_DEFAULT` (so `SensorDataQoS` ends up here).
    Automatic,
    /// `RMW_QOS_POLICY_LIVELINESS_MANUAL_BY_TOPIC` = 3.
    ManualByTopic,
}

impl Liveliness {
    fn rmw_value(self) -> u32 {
        match self {
            Liveliness::Automatic => 1,
            Liveliness::ManualByTopic => 3,
        }
    }
}

/// An `rmw_time_t`: whole seconds and nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RmwDuration {
    pub sec: u64,
    pub nsec: u64,
}

impl RmwDuration {
    /// `RMW_DURATION_INFINITE` = {9223372036, 854775807}: rmw_zenoh's default deadline,
    /// lifespan and lease.
    pub const INFINITE: RmwDuration = RmwDuration {
        sec: 9_223_372_036,
        nsec: 854_775_807,
    };

    /// `RMW_DURATION_UNSPECIFIED` = {0, 0}, what rclcpp's profiles carry by default;
    /// `best_available_qos` replaces it with [`Self::INFINITE`].
    pub const UNSPECIFIED: RmwDuration = RmwDuration { sec: 0, nsec: 0 };

    /// The duration after `best_available_qos`, checked.
    fn adapted(self, kind: DurationKind) -> Result<RmwDuration, LivelinessError> {
        if self.nsec >= 1_000_000_000 {
            return Err(LivelinessError::InvalidDuration {
                kind,
                nsec: self.nsec,
            });
        }
        Ok(if self == Self::UNSPECIFIED {
            Self::INFINITE
        } else {
            self
        })
    }
}

/// The QoS of a publisher or subscription, as rmw_zenoh encodes it in the token.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Qos {
    pub reliability: Reliability,
    pub durability: Durability,
    pub history: History,
    pub deadline: RmwDuration,
    pub lifespan: RmwDuration,
    pub liveliness: Liveliness,
    pub liveliness_lease_duration: RmwDuration,
}

impl Qos {
    /// rclcpp's default (`rmw_qos_profile_default`, `QoS(10)`): reliable, volatile, keep-last
    /// 10, unspecified durations. turtlebot3_node's `cmd_vel` and `odom` use this.
    pub const DEFAULT: Qos = Qos {
        reliability: Reliability::Reliable,
        durability: Durability::Volatile,
        history: History::KeepLast(10),
        deadline: RmwDuration::UNSPECIFIED,
        lifespan: RmwDuration::UNSPECIFIED,
        liveliness: Liveliness::Automatic,
        liveliness_lease_duration: RmwDuration::UNSPECIFIED,
    };

    /// `SensorDataQoS` (`rmw_qos_profile_sensor_data`, rmw/qos_profiles.h): best effort,
    /// volatile, keep-last 5; its `LIVELINESS_SYSTEM_DEFAULT` is AUTOMATIC in rmw_zenoh. The
    /// LiDAR drivers publish `scan` with it.
    pub const SENSOR_DATA: Qos = Qos {
        reliability: Reliability::BestEffort,
        durability: Durability::Volatile,
        history: History::KeepLast(5),
        deadline: RmwDuration::UNSPECIFIED,
        lifespan: RmwDuration::UNSPECIFIED,
        liveliness: Liveliness::Automatic,
        liveliness_lease_duration: RmwDuration::UNSPECIFIED,
    };

    /// tf2's static broadcaster and listener (`StaticBroadcasterQoS`): reliable, transient
    /// local, keep-last 1. robot_state_publisher sends `/tf_static` with it, once.
    pub const STATIC_TF: Qos = Qos {
        reliability: Reliability::Reliable,
        durability: Durability::TransientLocal,
        history: History::KeepLast(1),
        deadline: RmwDuration::UNSPECIFIED,
        lifespan: RmwDuration::UNSPECIFIED,
        liveliness: Liveliness::Automatic,
        liveliness_lease_duration: RmwDuration::UNSPECIFIED,
    };

    /// rmw_zenoh's own default (`QoS::QoS`, qos.cpp), the baseline `qos_to_keyexpr` compares
    /// against: every field of it is written as an empty string.
    pub const RMW_ZENOH_DEFAULT: Qos = Qos {
        reliability: Reliability::Reliable,
        durability: Durability::Volatile,
        history: History::KeepLast(RMW_ZENOH_DEFAULT_DEPTH),
        deadline: RmwDuration::INFINITE,
        lifespan: RmwDuration::INFINITE,
        liveliness: Liveliness::Automatic,
        liveliness_lease_duration: RmwDuration::INFINITE,
    };

    /// The `<qos>` chunk of a token (`qos_to_keyexpr`): seven policies, each its number or
    /// empty when it equals [`Self::RMW_ZENOH_DEFAULT`], after the substitutions
    /// `best_available_qos` makes (depth 0 → 42, unspecified durations → infinite).
    pub fn key_chunk(&self) -> Result<String, LivelinessError> {
        let base = Self::RMW_ZENOH_DEFAULT;
        // A field differing from rmw_zenoh's default is written as a number, else left empty.
        fn field<T: PartialEq + fmt::Display>(out: &mut String, value: T, default: T) {
            if value != default {
                out.push_str(&value.to_string());
            }
        }
        fn duration(out: &mut String, value: RmwDuration, default: RmwDuration) {
            field(out, value.sec, default.sec);
            out.push(QOS_COMPONENT_DELIMITER);
            field(out, value.nsec, default.nsec);
        }

        let deadline = self.deadline.adapted(DurationKind::Deadline)?;
        let lifespan = self.lifespan.adapted(DurationKind::Lifespan)?;
        let lease = self
            .liveliness_lease_duration
            .adapted(DurationKind::LivelinessLease)?;

        let mut out = String::new();
        field(
            &mut out,
            self.reliability.rmw_value(),
            base.reliability.rmw_value(),
        );
        out.push(QOS_DELIMITER);
        field(
            &mut out,
            self.durability.rmw_value(),
            base.durability.rmw_value(),
        );
        out.push(QOS_DELIMITER);
        field(&mut out, self.history.rmw_value(), base.history.rmw_value());
        out.push(QOS_COMPONENT_DELIMITER);
        field(
            &mut out,
            self.history.adapted_depth(),
            base.history.adapted_depth(),
        );
        out.push(QOS_DELIMITER);
        duration(&mut out, deadline, base.deadline);
        out.push(QOS_DELIMITER);
        duration(&mut out, lifespan, base.lifespan);
        out.push(QOS_DELIMITER);
        field(
            &mut out,
            self.liveliness.rmw_value(),
            base.liveliness.rmw_value(),
        );
        out.push(QOS_COMPONENT_DELIMITER);
        duration(&mut out, lease, base.liveliness_lease_duration);
        Ok(out)
    }
}

/// The node every token belongs to: what rmw_zenoh's `NodeInfo` holds, plus the session zid
/// and the node's id.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeIdentity {
    /// The ROS domain (`ROS_DOMAIN_ID`).
    pub domain: u32,
    /// The zid of the Zenoh session that declares the tokens.
    pub zid: Zid,
    /// The node's id: unique among the entities of this session (rmw_zenoh counts nodes,
    /// publishers and subscriptions with one counter from 0).
    pub node_id: u64,
    /// The security enclave; rcl's default is `/`.
    pub enclave: String,
    /// The node's namespace: `""` or `/` for the root, else `/tb3_1` (a missing leading `/`
    /// is taken as absolute, as in [`graph`]).
    pub namespace: String,
    /// The node name, e.g. `robot_agent`.
    pub name: String,
}

impl NodeIdentity {
    /// A node in the root namespace with rcl's default enclave `/`.
    pub fn new(domain: u32, zid: Zid, node_id: u64, name: impl Into<String>) -> Self {
        NodeIdentity {
            domain,
            zid,
            node_id,
            enclave: "/".to_owned(),
            namespace: String::new(),
            name: name.into(),
        }
    }

    /// The namespace as rcl hands it to the rmw: `/` for the root, else `/a/b`.
    fn rcl_namespace(&self) -> Result<String, LivelinessError> {
        // Checked by graph's namespace rules: resolving a placeholder topic under it fails
        // with `NameKind::Namespace` exactly when the namespace is bad.
        let resolved = graph::resolve_topic(Some(&self.namespace), "n")?;
        Ok(match resolved.strip_suffix("/n") {
            Some(ns) => format!("/{ns}"),
            None => "/".to_owned(),
        })
    }

    /// The enclave, checked: `/` or an absolute name made of valid segments.
    fn checked_enclave(&self) -> Result<&str, LivelinessError> {
        let invalid = || LivelinessError::InvalidEnclave(self.enclave.clone());
        if !self.enclave.starts_with('/') {
            return Err(invalid());
        }
        if self.enclave != "/" {
            graph::resolve_topic(None, &self.enclave).map_err(|_| invalid())?;
        }
        Ok(&self.enclave)
    }

    /// The node name, checked by ROS's rules: `[A-Za-z_][A-Za-z0-9_]*`.
    fn checked_name(&self) -> Result<&str, LivelinessError> {
        let name = &self.name;
        let ok = name.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_')
            && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !ok {
            return Err(LivelinessError::InvalidNodeName(name.clone()));
        }
        Ok(name)
    }

    /// `@ros2_lv/<domain>/<zid>/<nid>/<id>/<kind>/<enclave>/<ns>/<node>`: the chunks every
    /// token starts with.
    fn prefix(&self, entity_id: u64, kind: &str) -> Result<String, LivelinessError> {
        let enclave = mangle(self.checked_enclave()?);
        let namespace = mangle(&self.rcl_namespace()?);
        let name = self.checked_name()?;
        Ok(format!(
            "{ADMIN_SPACE}/{domain}/{zid}/{nid}/{entity_id}/{kind}/{enclave}/{namespace}/{name}",
            domain = self.domain,
            zid = self.zid,
            nid = self.node_id,
        ))
    }
}

/// A publisher or subscription of a node.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicEndpoint {
    /// The entity's own id, unique in the session and different from the node's.
    pub entity_id: u64,
    /// The topic as passed to `create_publisher`: relative names (`cmd_vel`) resolve under the
    /// node's namespace, absolute ones (`/cmd_vel`) do not.
    pub topic: String,
    /// The ROS type, `pkg/msg/Name`.
    pub type_name: String,
    /// `RIHS01_<hash>` (Jazzy and later) or [`graph::TYPE_HASH_NOT_SUPPORTED`] (Humble).
    pub type_hash: String,
    /// The endpoint's QoS.
    pub qos: Qos,
}

/// `/` → `%`, as `mangle_name` does, so that a name fits in one key chunk.
fn mangle(name: &str) -> String {
    name.replace('/', &SLASH_REPLACEMENT.to_string())
}

/// Checks a type-hash field: `RIHS01_` and 64 lowercase hex digits (what
/// `rosidl_stringify_type_hash` prints), or `TypeHashNotSupported`.
fn checked_type_hash(hash: &str) -> Result<&str, LivelinessError> {
    if hash == graph::TYPE_HASH_NOT_SUPPORTED {
        return Ok(hash);
    }
    let ok = hash.strip_prefix("RIHS01_").is_some_and(|hex| {
        hex.len() == 64 && hex.chars().all(|c| matches!(c, '0'..='9' | 'a'..='f'))
    });
    if !ok {
        return Err(LivelinessError::InvalidTypeHash(hash.to_owned()));
    }
    Ok(hash)
}

/// The token of the node itself: `@ros2_lv/<domain>/<zid>/<nid>/<nid>/NN/<enclave>/<ns>/<node>`
/// (`NodeData::make` passes the node's id as both ids; no topic chunks).
pub fn node_token(node: &NodeIdentity) -> Result<String, LivelinessError> {
    node.prefix(node.node_id, "NN")
}

/// The token of a publisher: `...MP/<enclave>/<ns>/<node>/<%topic>/<type>/<hash>/<qos>`.
pub fn publisher_token(
    node: &NodeIdentity,
    endpoint: &TopicEndpoint,
) -> Result<String, LivelinessError> {
    endpoint_token(node, endpoint, "MP")
}

/// The token of a subscription: as [`publisher_token`], with `MS`.
pub fn subscription_token(
    node: &NodeIdentity,
    endpoint: &TopicEndpoint,
) -> Result<String, LivelinessError> {
    endpoint_token(node, endpoint, "MS")
}

fn endpoint_token(
    node: &NodeIdentity,
    endpoint: &TopicEndpoint,
    kind: &str,
) -> Result<String, LivelinessError> {
    let prefix = node.prefix(endpoint.entity_id, kind)?;
    // rcl gives the rmw the fully qualified name, with its leading `/`.
    let topic = graph::resolve_topic(Some(&node.namespace), &endpoint.topic)?;
    let type_name = graph::dds_type_name(&endpoint.type_name)?;
    let hash = checked_type_hash(&endpoint.type_hash)?;
    let qos = endpoint.qos.key_chunk()?;
    Ok(format!(
        "{prefix}/{topic}/{type_name}/{hash}/{qos}",
        topic = mangle(&format!("/{topic}")),
        type_name = mangle(&type_name),
        hash = mangle(hash),
    ))
}

#[cfg(test)]
mod tests {
    //! Expected strings are derived by hand from the rmw_zenoh sources named in the module
    //! documentation; each test says which lines it follows.

    use super::*;
    use crate::ros2::graph::{NameKind, TypeHashes, TYPE_HASH_NOT_SUPPORTED};

    /// A zid whose bytes include values below 0x10, so a per-byte unpadded rendering (older
    /// rmw_zenoh's `zid_to_str`) would differ from the u128 rendering used now.
    const ZID_TEXT: &str = "a1b2c3d4e5f60718293a4b5c6d7e8f90";

    fn zid() -> Zid {
        ZID_TEXT.parse().expect("a zid as zenoh prints it")
    }

    fn node() -> NodeIdentity {
        NodeIdentity::new(0, zid(), 0, "robot_agent")
    }

    /// uhlc `ID` Display: `{:x}` of `u128::from_le_bytes`: most significant byte (the last
    /// one) first, no leading zeros.
    #[test]
    fn zid_prints_as_little_endian_u128_hex() {
        let mut bytes = [0u8; 16];
        bytes[0] = 0x01;
        assert_eq!(
            Zid::from_le_bytes(bytes).expect("non-zero zid").to_string(),
            "1"
        );
        bytes[1] = 0x0a;
        assert_eq!(
            Zid::from_le_bytes(bytes).expect("non-zero zid").to_string(),
            "a01"
        );
        let full: [u8; 16] = core::array::from_fn(|i| i as u8 + 1);
        assert_eq!(
            Zid::from_le_bytes(full).expect("non-zero zid").to_string(),
            "100f0e0d0c0b0a090807060504030201"
        );
        assert_eq!(zid().to_string(), ZID_TEXT);
        let round = Zid::from_le_bytes(zid().to_le_bytes()).expect("non-zero zid");
        assert_eq!(round, zid());
    }

    /// An independent check: zenoh for Rust (already a dependency) parses and prints the same
    /// text to the same little-endian bytes, for ids with and without low bytes.
    #[test]
    fn zid_agrees_with_zenoh() {
        for text in [ZID_TEXT, "1", "a01", "100f0e0d0c0b0a090807060504030201"] {
            let ours: Zid = text.parse().expect("a zid as zenoh prints it");
            let theirs: zenoh::session::ZenohId = text.parse().expect("zenoh parses it too");
            assert_eq!(ours.to_le_bytes(), theirs.to_le_bytes(), "{text}");
            assert_eq!(ours.to_string(), theirs.to_string(), "{text}");
        }
    }

    /// uhlc `ID::from_str` refuses empty and leading-zero text; zenoh refuses uppercase.
    #[test]
    fn zid_refuses_what_zenoh_would_not_print() {
        let problem = |s: &str| match s.parse::<Zid>() {
            Err(LivelinessError::InvalidZid { problem, .. }) => problem,
            other => panic!("{s:?}: {other:?}"),
        };
        assert_eq!(problem(""), ZidProblem::Empty);
        assert_eq!(problem("0"), ZidProblem::Zero);
        assert_eq!(problem("0abc"), ZidProblem::LeadingZero);
        assert_eq!(problem("ABC"), ZidProblem::BadCharacter('A'));
        assert_eq!(problem("12 3"), ZidProblem::BadCharacter(' '));
        assert_eq!(problem(&"1".repeat(33)), ZidProblem::TooLong);
        assert!(matches!(
            Zid::from_le_bytes([0; 16]),
            Err(LivelinessError::InvalidZid {
                problem: ZidProblem::Zero,
                ..
            })
        ));
    }

    /// `qos_to_keyexpr` against the defaults of `QoS::QoS` (qos.cpp): a default rclcpp
    /// endpoint differs only in depth (10, not 42); unspecified durations become infinite in
    /// `best_available_qos` and so are left empty.
    #[test]
    fn default_qos_chunk() {
        assert_eq!(Qos::DEFAULT.key_chunk().expect("valid QoS"), "::,10:,:,:,,");
        assert_eq!(
            Qos::RMW_ZENOH_DEFAULT.key_chunk().expect("valid QoS"),
            "::,:,:,:,,"
        );
    }

    /// `SensorDataQoS`: BEST_EFFORT (2) and depth 5 differ from the defaults; its
    /// `LIVELINESS_SYSTEM_DEFAULT` becomes AUTOMATIC in `best_available_qos`.
    #[test]
    fn sensor_data_qos_chunk() {
        assert_eq!(
            Qos::SENSOR_DATA.key_chunk().expect("valid QoS"),
            "2::,5:,:,:,,"
        );
    }

    /// Each field of `qos_to_keyexpr` in place: durability TRANSIENT_LOCAL = 1, KEEP_ALL = 2
    /// with depth 0 → 42 (empty), deadline sec/nsec, lifespan, MANUAL_BY_TOPIC = 3 and lease.
    #[test]
    fn every_qos_field_in_its_place() {
        let qos = Qos {
            reliability: Reliability::Reliable,
            durability: Durability::TransientLocal,
            history: History::KeepAll,
            deadline: RmwDuration {
                sec: 1,
                nsec: 500_000_000,
            },
            lifespan: RmwDuration { sec: 2, nsec: 0 },
            liveliness: Liveliness::ManualByTopic,
            liveliness_lease_duration: RmwDuration { sec: 0, nsec: 7 },
        };
        assert_eq!(
            qos.key_chunk().expect("valid QoS"),
            ":1:2,:1,500000000:2,0:3,0,7"
        );
        let depth_zero = Qos {
            history: History::KeepLast(0),
            ..Qos::DEFAULT
        };
        assert_eq!(depth_zero.key_chunk().expect("valid QoS"), "::,:,:,:,,");
        let latched = Qos {
            durability: Durability::TransientLocal,
            history: History::KeepLast(1),
            ..Qos::DEFAULT
        };
        assert_eq!(latched.key_chunk().expect("valid QoS"), ":1:,1:,:,:,,");
    }

    #[test]
    fn bad_durations_are_refused() {
        let qos = Qos {
            lifespan: RmwDuration {
                sec: 1,
                nsec: 1_000_000_000,
            },
            ..Qos::DEFAULT
        };
        assert_eq!(
            qos.key_chunk(),
            Err(LivelinessError::InvalidDuration {
                kind: DurationKind::Lifespan,
                nsec: 1_000_000_000
            })
        );
    }

    /// `Entity::Entity` for a node: chunks up to the node name only; `NodeData::make` passes
    /// the node id as both `nid` and `id`; root namespace `/` and enclave `/` mangle to `%`.
    #[test]
    fn node_token_in_root_namespace() {
        assert_eq!(
            node_token(&node()).expect("valid inputs"),
            format!("@ros2_lv/0/{ZID_TEXT}/0/0/NN/%/%/robot_agent")
        );
        let slash = NodeIdentity {
            namespace: "/".to_owned(),
            ..node()
        };
        assert_eq!(
            node_token(&slash).expect("valid inputs"),
            node_token(&node()).expect("valid inputs")
        );
    }

    /// `mangle_name` on a namespace `/tb3_1` and an enclave `/fleet/a`.
    #[test]
    fn node_token_with_namespace_and_enclave() {
        let n = NodeIdentity {
            domain: 7,
            node_id: 3,
            enclave: "/fleet/a".to_owned(),
            namespace: "/tb3_1".to_owned(),
            ..node()
        };
        assert_eq!(
            node_token(&n).expect("valid inputs"),
            format!("@ros2_lv/7/{ZID_TEXT}/3/3/NN/%fleet%a/%tb3_1/robot_agent")
        );
    }

    /// `PublisherData::make`: nid = the node's id, id = the publisher's; topic fully qualified
    /// and mangled; type from `MessageTypeSupport::get_name()`; hash as
    /// `rosidl_stringify_type_hash` prints it; QoS as in `default_qos_chunk`.
    #[test]
    fn publisher_token_for_cmd_vel() {
        let n = NodeIdentity {
            namespace: "/tb3_1".to_owned(),
            ..node()
        };
        let ep = TopicEndpoint {
            entity_id: 1,
            topic: "cmd_vel".to_owned(),
            type_name: "geometry_msgs/msg/TwistStamped".to_owned(),
            type_hash: TypeHashes::JAZZY.twist_stamped.to_owned(),
            qos: Qos::DEFAULT,
        };
        assert_eq!(
            publisher_token(&n, &ep).expect("valid inputs"),
            format!(
                "@ros2_lv/0/{ZID_TEXT}/0/1/MP/%/%tb3_1/robot_agent/%tb3_1%cmd_vel/\
                 geometry_msgs::msg::dds_::TwistStamped_/{}/::,10:,:,:,,",
                TypeHashes::JAZZY.twist_stamped
            )
        );
    }

    /// The same for a subscription (`MS`) with sensor-data QoS, an absolute topic that
    /// ignores the namespace, and Humble's `TypeHashNotSupported`.
    #[test]
    fn subscription_token_for_scan() {
        let n = NodeIdentity {
            namespace: "/tb3_1".to_owned(),
            ..node()
        };
        let ep = TopicEndpoint {
            entity_id: 2,
            topic: "/scan".to_owned(),
            type_name: "sensor_msgs/msg/LaserScan".to_owned(),
            type_hash: TYPE_HASH_NOT_SUPPORTED.to_owned(),
            qos: Qos::SENSOR_DATA,
        };
        assert_eq!(
            subscription_token(&n, &ep).expect("valid inputs"),
            format!(
                "@ros2_lv/0/{ZID_TEXT}/0/2/MS/%/%tb3_1/robot_agent/%scan/\
                 sensor_msgs::msg::dds_::LaserScan_/TypeHashNotSupported/2::,5:,:,:,,"
            )
        );
    }

    #[test]
    fn bad_inputs_are_refused() {
        let ep = TopicEndpoint {
            entity_id: 1,
            topic: "odom".to_owned(),
            type_name: "nav_msgs/msg/Odometry".to_owned(),
            type_hash: TypeHashes::JAZZY.odometry.to_owned(),
            qos: Qos::DEFAULT,
        };
        assert!(publisher_token(&node(), &ep).is_ok());

        let bad_name = NodeIdentity {
            name: "robot/agent".to_owned(),
            ..node()
        };
        assert_eq!(
            node_token(&bad_name),
            Err(LivelinessError::InvalidNodeName("robot/agent".to_owned()))
        );
        for name in ["", "1robot", "robot-agent"] {
            let n = NodeIdentity {
                name: name.to_owned(),
                ..node()
            };
            assert!(matches!(
                node_token(&n),
                Err(LivelinessError::InvalidNodeName(_))
            ));
        }
        for enclave in ["", "fleet", "/fleet/", "/a//b"] {
            let n = NodeIdentity {
                enclave: enclave.to_owned(),
                ..node()
            };
            assert_eq!(
                node_token(&n),
                Err(LivelinessError::InvalidEnclave(enclave.to_owned()))
            );
        }
        let bad_ns = NodeIdentity {
            namespace: "/tb3 1".to_owned(),
            ..node()
        };
        assert!(matches!(
            node_token(&bad_ns),
            Err(LivelinessError::Graph(GraphError::InvalidName {
                kind: NameKind::Namespace,
                ..
            }))
        ));

        let bad_topic = TopicEndpoint {
            topic: "odom/".to_owned(),
            ..ep.clone()
        };
        assert!(matches!(
            publisher_token(&node(), &bad_topic),
            Err(LivelinessError::Graph(GraphError::InvalidName {
                kind: NameKind::Topic,
                ..
            }))
        ));
        let bad_type = TopicEndpoint {
            type_name: "nav_msgs/Odometry".to_owned(),
            ..ep.clone()
        };
        assert!(matches!(
            publisher_token(&node(), &bad_type),
            Err(LivelinessError::Graph(GraphError::InvalidTypeName(_)))
        ));
        for hash in [
            "*",
            "RIHS01_",
            "RIHS01_64C191398013AF96509D518DAC71D5164F9382553FCE5C1F8CCA5BE7924BD828",
            "rihs01_64c191398013af96509d518dac71d5164f9382553fce5c1f8cca5be7924bd828",
        ] {
            let bad_hash = TopicEndpoint {
                type_hash: hash.to_owned(),
                ..ep.clone()
            };
            assert_eq!(
                publisher_token(&node(), &bad_hash),
                Err(LivelinessError::InvalidTypeHash(hash.to_owned()))
            );
        }
    }

    /// The node namespace without a leading `/` is taken as absolute (graph's rule), and a
    /// nested namespace mangles every `/`.
    #[test]
    fn nested_namespace_mangles_every_slash() {
        let n = NodeIdentity {
            namespace: "fleet/tb3_1".to_owned(),
            ..node()
        };
        let ep = TopicEndpoint {
            entity_id: 4,
            topic: "odom".to_owned(),
            type_name: "nav_msgs/msg/Odometry".to_owned(),
            type_hash: TypeHashes::JAZZY.odometry.to_owned(),
            qos: Qos::DEFAULT,
        };
        let token = subscription_token(&n, &ep).expect("valid inputs");
        assert!(
            token.starts_with(&format!(
                "@ros2_lv/0/{ZID_TEXT}/0/4/MS/%/%fleet%tb3_1/robot_agent/%fleet%tb3_1%odom/"
            )),
            "{token}"
        );
        // One chunk per field: 13 in all, none empty.
        assert_eq!(token.split('/').count(), 13);
        assert!(token.split('/').all(|chunk| !chunk.is_empty()));
    }
}
