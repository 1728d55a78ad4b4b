//! The Zenoh flags every binary shares, spelled as zenoh's own tools spell them, the one place
//! a Zenoh session is configured from them, and the number flags (`X,Y`, `X,Y,THETA`).

use std::path::PathBuf;

use crate::Link;

/// How this process takes part in the Zenoh network.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Mode {
    /// Talks to other peers directly (one machine, or a LAN without a router).
    Peer,
    /// Talks only to the router it connects to (a fleet).
    Client,
    /// Routes for others (the laptop of a small fleet can be its own router).
    Router,
}

impl Mode {
    fn as_str(self) -> &'static str {
        match self {
            Mode::Peer => "peer",
            Mode::Client => "client",
            Mode::Router => "router",
        }
    }
}

/// Zenoh session flags, flattened into every command that opens a session.
#[derive(Clone, Debug, Default, PartialEq, Eq, clap::Args)]
pub struct ZenohArgs {
    /// Zenoh mode [default: peer, or what --config says].
    #[arg(short = 'm', long = "mode", value_enum)]
    pub mode: Option<Mode>,
    /// Endpoint to connect to, e.g. tcp/192.168.1.10:7447 (repeatable) [default: the
    /// FLEET_ROUTER variable's endpoints (comma-separated), else what --config says].
    #[arg(short = 'e', long = "connect", value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable).
    #[arg(short = 'l', long = "listen", value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Do not look for peers and routers by UDP multicast (use on shared networks and in
    /// tests; then give --connect or --listen).
    #[arg(long = "no-multicast-scouting")]
    pub no_multicast_scouting: bool,
    /// A zenoh configuration file (JSON5); the flags above override it.
    #[arg(long = "config", value_name = "FILE.json5")]
    pub config: Option<PathBuf>,
}

/// Zenoh settings for a session whose links carry many robots' traffic: the planner's (it is
/// often the router too) and the swarm's, which multiplexes robots over a few sessions. Used
/// when no `--config` file is given.
///
/// A droppable message (all of zenoh's data is, by default) waits at most `wait_before_drop`
/// for a free batch in its link's queue. Zenoh's 1 ms suits an idle machine; a link carrying
/// hundreds of robots on a busy one can be without a free batch for longer, and then drops
/// scans the planner would have answered in time. 10 ms lets those through: a frame that
/// waited 10 ms is still well inside a command's 150 ms deadline and a scan's 100 ms budget,
/// while one that cannot be queued in 10 ms is better dropped (the robot's hold covers a lost
/// command). The figures behind the choice are in BENCHMARKS.md, "The fleet over Zenoh".
pub const BUSY_LINK_DEFAULTS: &[(&str, &str)] = &[(
    "transport/link/tx/queue/congestion_control/drop/wait_before_drop",
    "10000",
)];

/// Why a session could not be configured or used.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    #[error("zenoh config {file}: {reason}")]
    ConfigFile { file: String, reason: String },
    #[error("zenoh setting `{field}` = {value}: {reason}")]
    Setting {
        field: &'static str,
        value: String,
        reason: String,
    },
    #[error("cannot open the zenoh session: {0}")]
    Open(String),
    #[error("zenoh {what} on `{key}`: {reason}")]
    Declare {
        what: &'static str,
        key: String,
        reason: String,
    },
}

/// A free port on the loopback interface.
const LOOPBACK_ANY_PORT: &str = "tcp/127.0.0.1:0";

impl ZenohArgs {
    /// Flags for a session on loopback only, as tests and single-machine runs want it. A peer
    /// or router given nothing to listen on listens on a free loopback port: zenoh's own
    /// default for them is every interface.
    pub fn loopback(mode: Mode, connect: &[String], listen: &[String]) -> Self {
        let listen = if listen.is_empty() && mode != Mode::Client {
            vec![LOOPBACK_ANY_PORT.to_string()]
        } else {
            listen.to_vec()
        };
        Self {
            mode: Some(mode),
            connect: connect.to_vec(),
            listen,
            no_multicast_scouting: true,
            config: None,
        }
    }

    /// These flags with `FLEET_ROUTER`'s endpoints ([`crate::env::FLEET_ROUTER`], whose value
    /// is `fleet_router`) as the `--connect` endpoints when none was given: `-e` wins over the
    /// variable, and the variable over the `--config` file's `connect/endpoints`. A bad value
    /// is refused even when `-e` is given: it is a mistake in the machine's setup either way.
    pub fn with_fleet_router(
        mut self,
        fleet_router: Option<&std::ffi::OsStr>,
    ) -> Result<Self, crate::env::EnvError> {
        let endpoints = crate::env::fleet_router(fleet_router)?;
        if self.connect.is_empty() {
            self.connect = endpoints;
        }
        Ok(self)
    }

    /// [`ZenohArgs::with_fleet_router`] with this process's `FLEET_ROUTER`: what a binary
    /// calls once, on the flags it parsed.
    pub fn with_environment(self) -> Result<Self, crate::env::EnvError> {
        let value = crate::env::var(crate::env::FLEET_ROUTER);
        self.with_fleet_router(value.as_deref())
    }

    /// The zenoh configuration these flags describe.
    pub fn to_config(&self) -> Result<zenoh::Config, TransportError> {
        self.to_config_with(&[])
    }

    /// The zenoh configuration these flags describe, starting from zenoh's defaults changed
    /// by `defaults` (`(path, JSON5 value)` pairs) when no `--config` file is given. A file
    /// replaces them all: it is the whole configuration, as an operator wrote it.
    pub fn to_config_with(
        &self,
        defaults: &[(&'static str, &str)],
    ) -> Result<zenoh::Config, TransportError> {
        let mut config = match &self.config {
            Some(path) => {
                zenoh::Config::from_file(path).map_err(|e| TransportError::ConfigFile {
                    file: path.display().to_string(),
                    reason: e.to_string(),
                })?
            }
            None => zenoh::Config::default(),
        };
        let mut set = |field: &'static str, value: String| {
            config
                .insert_json5(field, &value)
                .map_err(|e| TransportError::Setting {
                    field,
                    value,
                    reason: e.to_string(),
                })
        };
        if self.config.is_none() {
            for &(field, value) in defaults {
                set(field, value.to_string())?;
            }
        }
        if let Some(mode) = self.mode {
            set("mode", format!("\"{}\"", mode.as_str()))?;
        }
        if !self.connect.is_empty() {
            set("connect/endpoints", json_strings(&self.connect))?;
        }
        if !self.listen.is_empty() {
            set("listen/endpoints", json_strings(&self.listen))?;
        }
        if self.no_multicast_scouting {
            set("scouting/multicast/enabled", "false".into())?;
        }
        Ok(config)
    }

    /// Opens a session with these flags.
    pub async fn open(&self) -> Result<zenoh::Session, TransportError> {
        self.open_with(&[]).await
    }

    /// The user name the session authenticates with (`transport/auth/usrpwd/user` of the
    /// config), if any: a robot's generated config names the robot.
    pub fn user(&self) -> Result<Option<String>, TransportError> {
        Ok(usrpwd_user(&self.to_config()?))
    }

    /// Opens a session with these flags over `defaults` (see [`ZenohArgs::to_config_with`]).
    pub async fn open_with(
        &self,
        defaults: &[(&'static str, &str)],
    ) -> Result<zenoh::Session, TransportError> {
        let config = self.to_config_with(defaults)?;
        // A router refuses a wrong password or certificate by closing the link, which zenoh
        // reports as any other failure to connect: say what to check.
        let hint = if usrpwd_user(&config).is_some() {
            " (if the router is up: is this file's password the one in its router-users.txt, and with quic/ or tls/ its certificate from the same fleet-credentials run?)"
        } else {
            ""
        };
        zenoh::open(config)
            .await
            .map_err(|e| TransportError::Open(format!("{e}{hint}")))
    }
}

/// The user name `config` authenticates with (`transport/auth/usrpwd/user`), if any.
fn usrpwd_user(config: &zenoh::Config) -> Option<String> {
    config
        .get_json("transport/auth/usrpwd/user")
        .ok()
        .and_then(|json| serde_json::from_str::<Option<String>>(&json).ok())
        .flatten()
}

/// How many ports [`open_on_free_loopback_port`] tries.
const FREE_PORT_ATTEMPTS: usize = 8;

/// Opens a session as `args` say but listening on a free loopback port (their `listen` is
/// replaced; its link protocol, `quic/`, `tls/` or by default `tcp/`, is kept), and returns it
/// with the endpoint it listens on: what tests and single-machine runs need to reach it. Zenoh
/// cannot report a port it chose itself, so a port is found by binding port 0 (UDP for QUIC,
/// TCP otherwise) and releasing it; should another process take it before Zenoh binds it, the
/// open fails and another port is tried.
pub async fn open_on_free_loopback_port(
    args: &ZenohArgs,
) -> Result<(zenoh::Session, String), TransportError> {
    let link = args
        .listen
        .first()
        .and_then(|e| Link::of(e))
        .unwrap_or(Link::Tcp);
    let mut last = None;
    for _ in 0..FREE_PORT_ATTEMPTS {
        let free = if link.over_udp() {
            std::net::UdpSocket::bind("127.0.0.1:0").and_then(|s| s.local_addr())
        } else {
            std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr())
        };
        let port = free
            .map_err(|e| TransportError::Open(format!("no free loopback port: {e}")))?
            .port();
        let endpoint = link.endpoint(&format!("127.0.0.1:{port}"));
        let attempt = ZenohArgs {
            listen: vec![endpoint.clone()],
            ..args.clone()
        };
        match attempt.open().await {
            Ok(session) => return Ok((session, endpoint)),
            Err(e) => last = Some(e),
        }
    }
    Err(last.unwrap_or_else(|| TransportError::Open("no free loopback port".into())))
}

/// Maps a zenoh error from declaring `what` on `key` into a [`TransportError`].
pub fn declare_error<'k>(
    what: &'static str,
    key: &'k str,
) -> impl FnOnce(zenoh::Error) -> TransportError + 'k {
    move |e| TransportError::Declare {
        what,
        key: key.to_string(),
        reason: e.to_string(),
    }
}

/// `key` declared to the network, for the publishers of a busy key. Zenoh sends a key
/// declared this way as a number, and a router keeps the route of a declared key; a key sent
/// as a string is matched against every declared resource again on each message, which at a
/// few hundred robots was most of what the planner's process did (a router's
/// `Resource::get_matches` in the profile).
/// Synchronous (a local declaration; it waits for nothing), so that planning threads can
/// call it.
pub fn declared_key(
    session: &zenoh::Session,
    key: &str,
) -> Result<zenoh::key_expr::KeyExpr<'static>, TransportError> {
    zenoh::Wait::wait(session.declare_keyexpr(key.to_string()))
        .map_err(declare_error("key expression", key))
}

/// Parses `N` comma-separated finite numbers, as `X,Y` or `X,Y,THETA` flags are written;
/// the error names `what` was expected.
pub fn parse_numbers<const N: usize>(s: &str, what: &str) -> Result<[f64; N], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|f| f.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("`{s}` is not {what}"))?;
    match <[f64; N]>::try_from(v) {
        Ok(a) if a.iter().all(|x| x.is_finite()) => Ok(a),
        _ => Err(format!("`{s}` is not {N} finite numbers {what}")),
    }
}

/// A `--pose X,Y,THETA` flag (m, m, rad).
pub fn parse_pose(s: &str) -> Result<proto::Pose2, String> {
    parse_numbers::<3>(s, "X,Y,THETA").map(|[x, y, t]| proto::Pose2::new(x, y, t))
}

/// A `--goal X,Y` flag (m).
pub fn parse_xy(s: &str) -> Result<[f64; 2], String> {
    parse_numbers::<2>(s, "X,Y")
}

fn json_strings(items: &[String]) -> String {
    serde_json::to_string(items).unwrap_or_else(|_| "[]".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_reach_the_zenoh_config() {
        let args = ZenohArgs::loopback(
            Mode::Client,
            &["tcp/127.0.0.1:7447".into()],
            &["tcp/127.0.0.1:7448".into()],
        );
        let config = args.to_config().expect("valid flags");
        assert_eq!(config.get_json("mode").expect("mode"), "\"client\"");
        assert!(config
            .get_json("connect/endpoints")
            .expect("connect")
            .contains("tcp/127.0.0.1:7447"));
        assert!(config
            .get_json("listen/endpoints")
            .expect("listen")
            .contains("tcp/127.0.0.1:7448"));
        assert_eq!(
            config
                .get_json("scouting/multicast/enabled")
                .expect("scouting"),
            "false"
        );
    }

    /// `-e` over FLEET_ROUTER over the `--config` file's endpoints.
    #[test]
    fn fleet_router_connects_where_no_flag_says_and_over_the_file() {
        let file = tempfile::Builder::new()
            .suffix(".json5")
            .tempfile()
            .expect("temp file");
        std::fs::write(
            file.path(),
            r#"{ mode: "client", connect: { endpoints: ["tcp/192.168.1.10:7447"] } }"#,
        )
        .expect("written");
        let from_file = ZenohArgs {
            config: Some(file.path().to_path_buf()),
            ..Default::default()
        };
        let endpoints = |args: &ZenohArgs| {
            args.to_config()
                .expect("valid")
                .get_json("connect/endpoints")
                .expect("connect")
        };
        let env = Some(std::ffi::OsStr::new("tcp/10.0.0.5:7447,tcp/10.0.0.6:7447"));
        // Unset: the file decides.
        let unset = from_file.clone().with_fleet_router(None).expect("unset");
        assert_eq!(unset, from_file);
        assert!(endpoints(&unset).contains("192.168.1.10"));
        // Set: the variable's endpoints replace the file's.
        let set = from_file.clone().with_fleet_router(env).expect("valid");
        let got = endpoints(&set);
        assert!(
            got.contains("10.0.0.5") && got.contains("10.0.0.6") && !got.contains("192.168"),
            "{got}"
        );
        // -e given: the flag wins.
        let flag = ZenohArgs {
            connect: vec!["tcp/127.0.0.1:7447".into()],
            ..from_file.clone()
        };
        let got = flag.clone().with_fleet_router(env).expect("valid");
        assert_eq!(got.connect, flag.connect);
        // A bad value is refused, flag or not.
        let e = flag
            .with_fleet_router(Some(std::ffi::OsStr::new("10.0.0.5")))
            .expect_err("refused");
        assert!(
            e.to_string()
                .starts_with("environment variable FLEET_ROUTER="),
            "{e}"
        );
    }

    #[test]
    fn loopback_peers_and_routers_never_listen_beyond_loopback() {
        for mode in [Mode::Peer, Mode::Router] {
            let args = ZenohArgs::loopback(mode, &["tcp/127.0.0.1:7447".into()], &[]);
            let config = args.to_config().expect("valid flags");
            let listen = config.get_json("listen/endpoints").expect("listen");
            assert!(listen.contains(LOOPBACK_ANY_PORT), "{mode:?}: {listen}");
            assert!(
                !listen.contains("[::]") && !listen.contains("0.0.0.0"),
                "{listen}"
            );
        }
        // A client does not listen at all: nothing is added for it.
        let client = ZenohArgs::loopback(Mode::Client, &["tcp/127.0.0.1:7447".into()], &[]);
        assert!(client.listen.is_empty());
    }

    #[test]
    fn defaults_apply_without_a_file_and_yield_to_one() {
        const WAIT: &str = "transport/link/tx/queue/congestion_control/drop/wait_before_drop";
        let args = ZenohArgs::loopback(Mode::Client, &[], &[]);
        let config = args.to_config_with(&[(WAIT, "12345")]).expect("valid");
        assert_eq!(config.get_json(WAIT).expect("field"), "12345");
        let dir = tempfile::tempdir().expect("temp dir");
        let file = dir.path().join("c.json5");
        std::fs::write(&file, "{ mode: \"client\" }").expect("write config");
        let with_file = ZenohArgs {
            config: Some(file),
            ..args
        };
        let config = with_file.to_config_with(&[(WAIT, "12345")]).expect("valid");
        assert_ne!(config.get_json(WAIT).expect("field"), "12345");
        assert!(
            ZenohArgs::loopback(Mode::Client, &[], &[])
                .to_config_with(&[("transport/no_such_field", "1")])
                .is_err(),
            "a wrong default is refused, naming its field"
        );
    }

    #[test]
    fn number_flags_take_exactly_n_finite_numbers() {
        assert_eq!(parse_xy("1, -2.5"), Ok([1.0, -2.5]));
        assert_eq!(parse_pose("0,1,3.1").map(|p| p.theta_rad), Ok(3.1));
        for bad in ["1", "1,2,3", "1,x", "1,NaN", "inf,0"] {
            assert!(parse_xy(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_bad_endpoint_names_the_flag() {
        let args = ZenohArgs {
            connect: vec!["not an endpoint".into()],
            ..Default::default()
        };
        let err = args.to_config().expect_err("refused");
        assert!(err.to_string().contains("connect/endpoints"), "{err}");
    }

    #[test]
    fn a_missing_config_file_names_the_file() {
        let args = ZenohArgs {
            config: Some("/nonexistent/zenoh.json5".into()),
            ..Default::default()
        };
        let err = args.to_config().expect_err("refused");
        assert!(
            err.to_string().contains("/nonexistent/zenoh.json5"),
            "{err}"
        );
    }
}
