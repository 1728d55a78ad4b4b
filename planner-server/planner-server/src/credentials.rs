//! `planner-server fleet-credentials`: everything a fleet needs so that no one else can drive
//! it, generated in one step. A Zenoh router config with a user/password dictionary and
//! access control that denies by default, one client config per role (the planner, the
//! operator, each robot), and with `--tls` a certificate authority, the router's certificate
//! and one client certificate per role whose common name is the role's user name, for mutual
//! TLS.
//!
//! The roles, as the router enforces them (`P` the fleet prefix):
//!
//! | role | may put | may receive |
//! |---|---|---|
//! | robot X | `P/X/{scan,odom,goal}`, token `P/X/alive` | `P/X/{cmd,goal}`, planner tokens |
//! | planner | `P/*/{cmd,telemetry}`, status replies and queries, token `P/planner/*/alive` | every robot's scan, odom, goal, token; the other planners' tokens; status queries and replies |
//! | operator | `P/*/goal`, status queries | `P/*/telemetry`, status replies |
//!
//! Declarations (subscribers, queryables, liveliness subscribers and queries) pass for every
//! known user under `P/**`: they carry key names, never data, and routing needs them in both
//! directions. Everything else, and everything from or to anyone not in the dictionary, is
//! denied.

use base64::Engine as _;
use fleet_glue::flags::BUSY_LINK_DEFAULTS;
use fleet_glue::Link;
use proto::keys::Keys;
use proto::RobotId;
use rand::Rng;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The user names of the two roles that are not robots (and so ids no robot may take).
pub const PLANNER_USER: &str = "planner";
pub const OPERATOR_USER: &str = "operator";

/// The router's user/password dictionary: `user:password` lines, as zenoh reads it.
pub const USERS_FILE: &str = "router-users.txt";
pub const ROUTER_FILE: &str = "router.json5";
pub const CA_FILE: &str = "ca.pem";
pub const CA_KEY_FILE: &str = "ca-key.pem";

/// Length of generated passwords, from 62 symbols: about 190 bits.
const PASSWORD_CHARS: usize = 32;

/// Why credentials could not be generated or written.
#[derive(Debug, thiserror::Error)]
pub enum CredentialsError {
    #[error("--robots: {0}")]
    Robots(String),
    #[error("{flag} {endpoint}: {reason}")]
    Endpoint {
        flag: &'static str,
        endpoint: String,
        reason: String,
    },
    #[error("{flag}: {reason}")]
    Missing { flag: &'static str, reason: String },
    #[error("{}: already exists; give --force to overwrite it (every machine then needs its new file)", .0.display())]
    Exists(PathBuf),
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("certificate of `{who}`: {reason}")]
    Certificate { who: String, reason: String },
    #[error("--rotate {robot}: {reason}")]
    Rotate { robot: String, reason: String },
}

/// One participant of the fleet, with the user name the router knows it by.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Role {
    Planner,
    Operator,
    Robot(RobotId),
}

impl Role {
    /// The user name, which is also the common name of the role's certificate.
    pub fn user(&self) -> &str {
        match self {
            Role::Planner => PLANNER_USER,
            Role::Operator => OPERATOR_USER,
            Role::Robot(id) => id.as_str(),
        }
    }

    /// The name of the role's client config in the output folder.
    pub fn config_file(&self) -> String {
        match self {
            Role::Robot(id) => format!("robot-{id}.json5"),
            other => format!("{}.json5", other.user()),
        }
    }
}

/// What to generate.
#[derive(Clone, Debug)]
pub struct FleetSpec {
    pub robots: Vec<RobotId>,
    pub keys: Keys,
    /// The router's listen endpoint, e.g. `quic/0.0.0.0:7447`.
    pub listen: String,
    /// The endpoints clients dial, e.g. `quic/192.168.1.10:7447`.
    pub connect: Vec<String>,
    pub tls: bool,
    /// Where the router will find its dictionary (an absolute path on the router's host).
    pub users_file_on_router: String,
    /// Certificates are valid from now for this many days.
    pub valid_days: u32,
}

/// How a client reaches the router, as a rotation keeps it.
#[derive(Clone, Debug)]
pub struct ClientLink {
    /// The endpoints clients dial.
    pub connect: Vec<String>,
    pub tls: bool,
    /// A new certificate is valid from now for this many days.
    pub valid_days: u32,
}

impl ClientLink {
    /// Checks the endpoints: at least one, all on one link, an encrypted one exactly when
    /// `tls`.
    fn validate(&self) -> Result<(), CredentialsError> {
        let first = self.connect.first().ok_or_else(no_connect)?;
        let link = link_of("--connect", first, self.tls)?;
        validate_connect(&self.connect, link)
    }
}

/// One file of the output, all of which hold secrets and are written mode 0600.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FleetFile {
    pub name: String,
    pub text: String,
}

/// Checks the robot list: valid, distinct ids, none taken by another role.
pub fn parse_robots(list: &[String]) -> Result<Vec<RobotId>, CredentialsError> {
    let mut robots: Vec<RobotId> = Vec::new();
    for raw in list {
        let id = RobotId::new(raw.trim())
            .map_err(|e| CredentialsError::Robots(format!("`{raw}`: {e}")))?;
        if [PLANNER_USER, OPERATOR_USER].contains(&id.as_str()) {
            return Err(CredentialsError::Robots(format!(
                "`{id}` is the user name of a role; name the robot otherwise"
            )));
        }
        if robots.contains(&id) {
            return Err(CredentialsError::Robots(format!("`{id}` is listed twice")));
        }
        robots.push(id);
    }
    if robots.is_empty() {
        return Err(CredentialsError::Robots("no robot named".into()));
    }
    Ok(robots)
}

/// Why `tls/` is not the default secure link, for a warning where one is chosen.
pub const TLS_LINK_WARNING: &str = "zenoh 1.10's tls/ link reads and writes one TLS connection \
from two threads without a lock (eclipse-zenoh/zenoh#2557): under traffic both ways a link can \
drop, or the process crash (both seen in this project's tests). quic/ carries the same mutual TLS and does not \
share that fault; use tls/ only where UDP cannot pass.";

/// The link of `endpoint` (given as `flag`), checked against `tls`: an encrypted link
/// (`quic/`, `tls/`) needs the certificates, and the certificates an encrypted link.
fn link_of(flag: &'static str, endpoint: &str, tls: bool) -> Result<Link, CredentialsError> {
    let (link, _) = endpoint_parts(flag, endpoint)?;
    if link.encrypted() == tls {
        return Ok(link);
    }
    Err(CredentialsError::Endpoint {
        flag,
        endpoint: endpoint.to_string(),
        reason: if tls {
            "with --tls the link is quic/ (or tls/)".into()
        } else {
            format!("a {link}/ link needs --tls (certificates)")
        },
    })
}

/// The link and host of an endpoint `link/host:port[?..][#..]`.
fn endpoint_parts(flag: &'static str, endpoint: &str) -> Result<(Link, String), CredentialsError> {
    let err = |reason: &str| CredentialsError::Endpoint {
        flag,
        endpoint: endpoint.to_string(),
        reason: reason.to_string(),
    };
    let (name, rest) = endpoint
        .split_once('/')
        .ok_or_else(|| err("not an endpoint: expected tcp/, quic/ or tls/HOST:PORT"))?;
    let link =
        Link::named(name).ok_or_else(|| err("only tcp/, quic/ and tls/ endpoints are built in"))?;
    let address = rest.split(['?', '#']).next().unwrap_or_default();
    let (host, port) = address
        .rsplit_once(':')
        .ok_or_else(|| err("no port: expected HOST:PORT"))?;
    if port.parse::<u16>().is_err() {
        return Err(err("the port is not a number from 0 to 65535"));
    }
    let host = host.trim_start_matches('[').trim_end_matches(']');
    if host.is_empty() {
        return Err(err("no host"));
    }
    Ok((link, host.to_string()))
}

impl FleetSpec {
    /// Checks the endpoints against each other and against `tls`.
    pub fn validate(&self) -> Result<(), CredentialsError> {
        let link = link_of("--listen", &self.listen, self.tls)?;
        validate_connect(&self.connect, link)
    }

    /// Every role: the planner, the operator, then the robots in the order given.
    pub fn roles(&self) -> Vec<Role> {
        let mut roles = vec![Role::Planner, Role::Operator];
        roles.extend(self.robots.iter().cloned().map(Role::Robot));
        roles
    }
}

fn no_connect() -> CredentialsError {
    CredentialsError::Missing {
        flag: "--connect",
        reason: "no endpoint: clients must be told where the router is".into(),
    }
}

/// Checks the endpoints clients dial: at least one, each on the router's link `link`.
fn validate_connect(connect: &[String], link: Link) -> Result<(), CredentialsError> {
    if connect.is_empty() {
        return Err(no_connect());
    }
    for c in connect {
        if endpoint_parts("--connect", c)?.0 != link {
            return Err(CredentialsError::Endpoint {
                flag: "--connect",
                endpoint: c.clone(),
                reason: format!("the router listens on {link}/"),
            });
        }
    }
    Ok(())
}

/// Where the router listens when not told: port 7447 on every interface, on the link of the
/// first endpoint clients dial, or else `quic/` with certificates and `tcp/` without.
pub fn default_listen(tls: bool, connect: &[String]) -> String {
    let given = connect
        .first()
        .and_then(|c| endpoint_parts("--connect", c).ok())
        .map(|(link, _)| link);
    let link = given.unwrap_or(if tls { Link::Quic } else { Link::Tcp });
    link.endpoint("0.0.0.0:7447")
}

/// Where clients dial when none is given: the listen endpoint itself, unless it listens on
/// every interface (then the caller must say which address robots reach).
pub fn default_connect(listen: &str) -> Result<String, CredentialsError> {
    let (_, host) = endpoint_parts("--listen", listen)?;
    if host == "0.0.0.0" || host == "::" {
        return Err(CredentialsError::Missing {
            flag: "--connect",
            reason: format!(
                "the router listens on every interface ({listen}); give the address robots dial, e.g. --connect {}",
                listen.replacen(&host, "192.168.1.10", 1)
            ),
        });
    }
    Ok(listen.to_string())
}

/// A random password of [`PASSWORD_CHARS`] letters and digits.
pub fn password(rng: &mut impl Rng) -> String {
    (0..PASSWORD_CHARS)
        .map(|_| rng.sample(rand::distr::Alphanumeric) as char)
        .collect()
}

/// The router's dictionary text for `passwords` (user -> password).
pub fn users_text(passwords: &BTreeMap<String, String>) -> String {
    passwords
        .iter()
        .map(|(user, pw)| format!("{user}:{pw}\n"))
        .collect()
}

/// Parses a dictionary written by [`users_text`].
pub fn parse_users(text: &str) -> BTreeMap<String, String> {
    text.lines()
        .filter_map(|l| l.trim().split_once(':'))
        .map(|(u, p)| (u.trim().to_string(), p.trim().to_string()))
        .collect()
}

/// The access-control section of the router's config.
pub fn access_control(keys: &Keys, robots: &[RobotId], tls: bool) -> Value {
    let p = keys.prefix();
    let mut rules = Vec::new();
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    let subject = |id: &str, users: Vec<&str>| {
        let mut s = json!({ "id": id, "usernames": users });
        if tls {
            // Both must match: the password's user and the certificate's common name.
            s["cert_common_names"] = json!(users);
        }
        s
    };
    /// Adds an allow rule and returns its id.
    fn grant(
        rules: &mut Vec<Value>,
        id: String,
        flow: &str,
        msgs: &[&str],
        k: Vec<String>,
    ) -> String {
        rules.push(json!({
            "id": id, "permission": "allow", "flows": [flow], "messages": msgs, "key_exprs": k,
        }));
        id
    }

    let mut every_user: Vec<&str> = vec![PLANNER_USER, OPERATOR_USER];
    every_user.extend(robots.iter().map(RobotId::as_str));
    let decl = grant(
        &mut rules,
        "declarations".into(),
        "ingress",
        &[
            "declare_subscriber",
            "declare_queryable",
            "declare_liveliness_subscriber",
            "liveliness_query",
        ],
        vec![format!("{p}/**")],
    );
    rules.last_mut().expect("just pushed")["flows"] = json!(["ingress", "egress"]);
    subjects.push(subject("fleet-users", every_user));
    policies.push(json!({ "rules": [decl], "subjects": ["fleet-users"] }));

    let status = keys.all_statuses();
    let planner_alive = keys.all_planners_alive();
    let all = |leaf: &str| keys.all(leaf);

    let planner_rules = vec![
        grant(
            &mut rules,
            "planner-puts".into(),
            "ingress",
            &["put"],
            vec![all("cmd"), all("telemetry")],
        ),
        grant(
            &mut rules,
            "planner-replies".into(),
            "ingress",
            &["reply"],
            vec![status.clone()],
        ),
        grant(
            &mut rules,
            "planner-token".into(),
            "ingress",
            &["liveliness_token"],
            vec![planner_alive.clone()],
        ),
        grant(
            &mut rules,
            "planner-receives".into(),
            "egress",
            &["put"],
            vec![all("scan"), all("odom"), all("goal")],
        ),
        grant(
            &mut rules,
            "planner-sees-the-fleet".into(),
            "egress",
            &["liveliness_token"],
            // The robots' tokens, and the other planners' (they share the robots).
            vec![all("alive"), planner_alive.clone()],
        ),
        grant(
            &mut rules,
            "planner-answers".into(),
            "egress",
            &["query"],
            vec![status.clone()],
        ),
        // A joining planner asks the others for the robots' goals.
        grant(
            &mut rules,
            "planner-asks".into(),
            "ingress",
            &["query"],
            vec![status.clone()],
        ),
        grant(
            &mut rules,
            "planner-hears".into(),
            "egress",
            &["reply"],
            vec![status.clone()],
        ),
    ];
    subjects.push(subject("planner", vec![PLANNER_USER]));
    policies.push(json!({ "rules": planner_rules, "subjects": ["planner"] }));

    let operator_rules = vec![
        grant(
            &mut rules,
            "operator-goals".into(),
            "ingress",
            &["put"],
            vec![all("goal")],
        ),
        grant(
            &mut rules,
            "operator-asks".into(),
            "ingress",
            &["query"],
            vec![status.clone()],
        ),
        grant(
            &mut rules,
            "operator-telemetry".into(),
            "egress",
            &["put"],
            vec![all("telemetry")],
        ),
        grant(
            &mut rules,
            "operator-hears".into(),
            "egress",
            &["reply"],
            vec![status],
        ),
    ];
    subjects.push(subject("operator", vec![OPERATOR_USER]));
    policies.push(json!({ "rules": operator_rules, "subjects": ["operator"] }));

    for r in robots {
        let robot_rules = vec![
            grant(
                &mut rules,
                format!("robot-{r}-puts"),
                "ingress",
                &["put"],
                vec![keys.scan(r), keys.odom(r), keys.goal(r)],
            ),
            grant(
                &mut rules,
                format!("robot-{r}-token"),
                "ingress",
                &["liveliness_token"],
                vec![keys.alive(r)],
            ),
            grant(
                &mut rules,
                format!("robot-{r}-receives"),
                "egress",
                &["put"],
                vec![keys.cmd(r), keys.goal(r)],
            ),
            grant(
                &mut rules,
                format!("robot-{r}-sees-planners"),
                "egress",
                &["liveliness_token"],
                vec![planner_alive.clone()],
            ),
        ];
        let id = format!("robot-{r}");
        subjects.push(subject(&id, vec![r.as_str()]));
        policies.push(json!({ "rules": robot_rules, "subjects": [id] }));
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

/// Sets `path` (`a/b/c`) in `tree` to `value`, making the objects on the way.
fn set_path(tree: &mut Value, path: &str, value: Value) {
    let mut node = tree;
    for chunk in path.split('/') {
        node = &mut node[chunk];
    }
    *node = value;
}

fn b64(text: &str) -> String {
    base64::engine::general_purpose::STANDARD.encode(text)
}

/// A certificate and its private key, PEM.
#[derive(Clone, Debug)]
pub struct Pem {
    pub cert: String,
    pub key: String,
}

/// The fleet's certificate authority.
pub struct Authority {
    issuer: rcgen::Issuer<'static, rcgen::KeyPair>,
    pem: Pem,
}

impl std::fmt::Debug for Authority {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Authority").finish_non_exhaustive()
    }
}

fn cert_error(who: &str) -> impl Fn(rcgen::Error) -> CredentialsError + '_ {
    move |e| CredentialsError::Certificate {
        who: who.to_string(),
        reason: e.to_string(),
    }
}

fn validity(params: &mut rcgen::CertificateParams, valid_days: u32) {
    let now = time::OffsetDateTime::now_utc();
    // An hour back, for clocks a little behind the one that made it.
    params.not_before = now - time::Duration::hours(1);
    params.not_after = now + time::Duration::days(i64::from(valid_days));
}

impl Authority {
    /// A new CA, named after the fleet.
    pub fn generate(keys: &Keys, valid_days: u32) -> Result<Self, CredentialsError> {
        let who = "the certificate authority";
        let key = rcgen::KeyPair::generate().map_err(cert_error(who))?;
        let mut params =
            rcgen::CertificateParams::new(Vec::<String>::new()).map_err(cert_error(who))?;
        params.is_ca = rcgen::IsCa::Ca(rcgen::BasicConstraints::Constrained(0));
        params.distinguished_name.push(
            rcgen::DnType::CommonName,
            format!("{} fleet CA", keys.prefix()),
        );
        params.key_usages = vec![
            rcgen::KeyUsagePurpose::KeyCertSign,
            rcgen::KeyUsagePurpose::CrlSign,
        ];
        validity(&mut params, valid_days);
        let cert = params.self_signed(&key).map_err(cert_error(who))?;
        let pem = Pem {
            cert: cert.pem(),
            key: key.serialize_pem(),
        };
        Ok(Self {
            issuer: rcgen::Issuer::new(params, key),
            pem,
        })
    }

    /// The CA written by an earlier run, to sign a rotated robot's new certificate.
    pub fn load(pem: Pem) -> Result<Self, CredentialsError> {
        let who = "the certificate authority";
        let key = rcgen::KeyPair::from_pem(&pem.key).map_err(cert_error(who))?;
        let issuer = rcgen::Issuer::from_ca_cert_pem(&pem.cert, key).map_err(cert_error(who))?;
        Ok(Self { issuer, pem })
    }

    pub fn pem(&self) -> &Pem {
        &self.pem
    }

    /// A certificate for `common_name`, valid for the names in `hosts` (the router's), for
    /// server or client authentication.
    pub fn issue(
        &self,
        common_name: &str,
        hosts: &[String],
        valid_days: u32,
    ) -> Result<Pem, CredentialsError> {
        let key = rcgen::KeyPair::generate().map_err(cert_error(common_name))?;
        let mut params =
            rcgen::CertificateParams::new(hosts.to_vec()).map_err(cert_error(common_name))?;
        params
            .distinguished_name
            .push(rcgen::DnType::CommonName, common_name);
        params.key_usages = vec![rcgen::KeyUsagePurpose::DigitalSignature];
        params.extended_key_usages = if hosts.is_empty() {
            vec![rcgen::ExtendedKeyUsagePurpose::ClientAuth]
        } else {
            vec![rcgen::ExtendedKeyUsagePurpose::ServerAuth]
        };
        validity(&mut params, valid_days);
        let cert = params
            .signed_by(&key, &self.issuer)
            .map_err(cert_error(common_name))?;
        Ok(Pem {
            cert: cert.pem(),
            key: key.serialize_pem(),
        })
    }
}

/// The names the router's certificate is valid for: the hosts of every connect endpoint,
/// and loopback.
fn router_hosts(connect: &[String]) -> Result<Vec<String>, CredentialsError> {
    let mut hosts = vec!["localhost".to_string(), "127.0.0.1".to_string()];
    for c in connect {
        let (_, host) = endpoint_parts("--connect", c)?;
        if !hosts.contains(&host) {
            hosts.push(host);
        }
    }
    Ok(hosts)
}

const HEADER: &str = "// Generated by `planner-server fleet-credentials`. It holds secrets: keep it mode 0600,\n// copy it only to the machine it names, and regenerate rather than edit.\n";

fn json5(comment: &str, tree: &Value) -> String {
    let body = serde_json::to_string_pretty(tree).expect("a JSON tree always serialises");
    format!("{HEADER}// {comment}\n{body}\n")
}

/// The client config of `role`: dial the router at `connect`, no scouting, the role's
/// password and, with TLS, the CA and the role's certificate.
pub fn client_config(
    connect: &[String],
    role: &Role,
    password: &str,
    tls: Option<(&Pem, &Pem)>,
) -> FleetFile {
    let mut tree = json!({
        "mode": "client",
        "connect": { "endpoints": connect },
        "scouting": { "multicast": { "enabled": false } },
        "transport": { "auth": { "usrpwd": { "user": role.user(), "password": password } } },
    });
    if let Some((ca, own)) = tls {
        tree["transport"]["link"] = json!({ "tls": {
            "root_ca_certificate_base64": b64(&ca.cert),
            "connect_certificate_base64": b64(&own.cert),
            "connect_private_key_base64": b64(&own.key),
            "enable_mtls": true,
        }});
    }
    if *role == Role::Planner {
        // What the planner uses without a config file (BUSY_LINK_DEFAULTS): a file replaces
        // those defaults, so it carries them.
        for (path, value) in BUSY_LINK_DEFAULTS {
            let v: Value = serde_json::from_str(value).unwrap_or(Value::String((*value).into()));
            set_path(&mut tree, path, v);
        }
    }
    let what = match role {
        Role::Planner => {
            "The planner's client config: `planner-server serve --config planner.json5`."
                .to_string()
        }
        Role::Operator => {
            "The operator's client config: `planner-server goal|status --config operator.json5`."
                .to_string()
        }
        Role::Robot(id) => format!(
            "Robot {id}'s client config: `robot-agent run --robot {id} --config robot-{id}.json5`."
        ),
    };
    FleetFile {
        name: role.config_file(),
        text: json5(&what, &tree),
    }
}

/// The router's config: listen, the dictionary, TLS with client certificates, and the
/// access control of the roles.
pub fn router_config(spec: &FleetSpec, tls: Option<(&Pem, &Pem)>) -> FleetFile {
    let mut tree = json!({
        "mode": "router",
        "listen": { "endpoints": [spec.listen] },
        "scouting": { "multicast": { "enabled": false } },
        "transport": { "auth": { "usrpwd": { "dictionary_file": spec.users_file_on_router } } },
        "access_control": access_control(&spec.keys, &spec.robots, spec.tls),
    });
    if let Some((ca, own)) = tls {
        tree["transport"]["link"] = json!({ "tls": {
            "root_ca_certificate_base64": b64(&ca.cert),
            "listen_certificate_base64": b64(&own.cert),
            "listen_private_key_base64": b64(&own.key),
            "enable_mtls": true,
        }});
    }
    FleetFile {
        name: ROUTER_FILE.into(),
        text: json5(
            &format!(
                "The fleet's router: `zenohd -c router.json5`. It reads its users from {}.",
                spec.users_file_on_router
            ),
            &tree,
        ),
    }
}

/// Every file of a new fleet: router config and dictionary, a client config per role and,
/// with TLS, the CA (certificate and key, kept for rotating credentials later).
pub fn generate(spec: &FleetSpec, rng: &mut impl Rng) -> Result<Vec<FleetFile>, CredentialsError> {
    spec.validate()?;
    let roles = spec.roles();
    let passwords: BTreeMap<String, String> = roles
        .iter()
        .map(|r| (r.user().to_string(), password(rng)))
        .collect();
    let mut files = Vec::new();
    let authority = if spec.tls {
        Some(Authority::generate(&spec.keys, spec.valid_days)?)
    } else {
        None
    };
    let router_pem = match &authority {
        Some(ca) => Some(ca.issue("router", &router_hosts(&spec.connect)?, spec.valid_days)?),
        None => None,
    };
    files.push(router_config(
        spec,
        authority.as_ref().map(|a| a.pem()).zip(router_pem.as_ref()),
    ));
    files.push(FleetFile {
        name: USERS_FILE.into(),
        text: users_text(&passwords),
    });
    for role in &roles {
        let own = match &authority {
            Some(ca) => Some(ca.issue(role.user(), &[], spec.valid_days)?),
            None => None,
        };
        let tls = authority.as_ref().map(|a| a.pem()).zip(own.as_ref());
        files.push(client_config(
            &spec.connect,
            role,
            &passwords[role.user()],
            tls,
        ));
    }
    if let Some(ca) = &authority {
        files.push(FleetFile {
            name: CA_FILE.into(),
            text: ca.pem().cert.clone(),
        });
        files.push(FleetFile {
            name: CA_KEY_FILE.into(),
            text: ca.pem().key.clone(),
        });
    }
    Ok(files)
}

/// New credentials for one robot of an existing fleet: a new password (and with TLS a new
/// certificate from the fleet's CA). Returns the new dictionary and the robot's new config;
/// the router must be restarted to read the dictionary. `users` and `ca` are what an
/// earlier run wrote; the robot keeps dialing `link`.
pub fn rotate(
    link: &ClientLink,
    robot: &RobotId,
    users: &str,
    ca: Option<Pem>,
    rng: &mut impl Rng,
) -> Result<Vec<FleetFile>, CredentialsError> {
    link.validate()?;
    let err = |reason: String| CredentialsError::Rotate {
        robot: robot.to_string(),
        reason,
    };
    let mut passwords = parse_users(users);
    if !passwords.contains_key(robot.as_str()) {
        return Err(err(format!(
            "not in {USERS_FILE}; to add a robot, generate the fleet again with --force"
        )));
    }
    let new = password(rng);
    passwords.insert(robot.to_string(), new.clone());
    let authority = match (link.tls, ca) {
        (true, Some(pem)) => Some(Authority::load(pem)?),
        (true, None) => {
            return Err(err(format!(
                "--tls, but no {CA_FILE} and {CA_KEY_FILE} to sign with"
            )))
        }
        (false, _) => None,
    };
    let own = match &authority {
        Some(ca) => Some(ca.issue(robot.as_str(), &[], link.valid_days)?),
        None => None,
    };
    let tls = authority.as_ref().map(|a| a.pem()).zip(own.as_ref());
    Ok(vec![
        FleetFile {
            name: USERS_FILE.into(),
            text: users_text(&passwords),
        },
        client_config(&link.connect, &Role::Robot(robot.clone()), &new, tls),
    ])
}

/// Writes `files` into `dir` (made mode 0700 if missing), each mode 0600. An existing file
/// is an error unless `overwrite` names it (or every file, with `force`).
pub fn write_files(
    dir: &Path,
    files: &[FleetFile],
    force: bool,
    overwrite: &[&str],
) -> Result<Vec<PathBuf>, CredentialsError> {
    use std::io::Write as _;
    use std::os::unix::fs::{DirBuilderExt as _, OpenOptionsExt as _, PermissionsExt as _};
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| CredentialsError::Io { path, source }
    };
    if !dir.exists() {
        std::fs::DirBuilder::new()
            .recursive(true)
            .mode(0o700)
            .create(dir)
            .map_err(io(dir))?;
    }
    // Refuse before writing anything: a half-replaced fleet is worse than none.
    for f in files {
        let path = dir.join(&f.name);
        if path.exists() && !force && !overwrite.contains(&f.name.as_str()) {
            return Err(CredentialsError::Exists(path));
        }
    }
    let mut written = Vec::new();
    for f in files {
        let path = dir.join(&f.name);
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .mode(0o600)
            .open(&path)
            .map_err(io(&path))?;
        // An existing file keeps its mode through open(): set it.
        file.set_permissions(std::fs::Permissions::from_mode(0o600))
            .map_err(io(&path))?;
        file.write_all(f.text.as_bytes()).map_err(io(&path))?;
        written.push(path);
    }
    Ok(written)
}

/// Generates a new fleet into `dir` (see [`generate`] and [`write_files`]).
pub fn generate_into(
    dir: &Path,
    spec: &FleetSpec,
    force: bool,
) -> Result<Vec<PathBuf>, CredentialsError> {
    let files = generate(spec, &mut rand::rng())?;
    write_files(dir, &files, force, &[])
}

/// The JSON of a generated config (its `//` comment lines dropped).
pub fn generated_json(text: &str) -> Option<Value> {
    let body: Vec<&str> = text
        .lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect();
    serde_json::from_str(&body.join("\n")).ok()
}

/// Rotates `robot`'s credentials in the fleet `dir` holds (see [`rotate`]): rewrites only
/// the dictionary and the robot's config, whose endpoints and TLS it keeps.
pub fn rotate_into(
    dir: &Path,
    robot: &RobotId,
    valid_days: u32,
) -> Result<Vec<PathBuf>, CredentialsError> {
    let read = |name: &str| {
        let path = dir.join(name);
        std::fs::read_to_string(&path).map_err(|source| CredentialsError::Io { path, source })
    };
    let own = Role::Robot(robot.clone()).config_file();
    let old = generated_json(&read(&own)?).ok_or_else(|| CredentialsError::Rotate {
        robot: robot.to_string(),
        reason: format!("{own} is not a file this command wrote"),
    })?;
    let connect: Vec<String> =
        serde_json::from_value(old["connect"]["endpoints"].clone()).unwrap_or_default();
    if connect.is_empty() {
        return Err(CredentialsError::Rotate {
            robot: robot.to_string(),
            reason: format!("{own} names no connect endpoint to keep"),
        });
    }
    let link = ClientLink {
        connect,
        tls: old["transport"]["link"]["tls"].is_object(),
        valid_days,
    };
    let users = read(USERS_FILE)?;
    let ca = if link.tls {
        Some(Pem {
            cert: read(CA_FILE)?,
            key: read(CA_KEY_FILE)?,
        })
    } else {
        None
    };
    let files = rotate(&link, robot, &users, ca, &mut rand::rng())?;
    let names: Vec<&str> = files.iter().map(|f| f.name.as_str()).collect();
    write_files(dir, &files, false, &names)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn spec(tls: bool) -> FleetSpec {
        let link = if tls { "quic" } else { "tcp" };
        FleetSpec {
            robots: parse_robots(&["tb3_0".into(), "tb3_1".into()]).expect("robots"),
            keys: Keys::default(),
            listen: format!("{link}/0.0.0.0:7447"),
            connect: vec![format!("{link}/192.168.1.10:7447")],
            tls,
            users_file_on_router: "/etc/fleet/router-users.txt".into(),
            valid_days: 365,
        }
    }

    fn rng() -> rand_chacha::ChaCha8Rng {
        rand_chacha::ChaCha8Rng::seed_from_u64(1)
    }

    #[test]
    fn robot_lists_are_checked() {
        for (bad, says) in [
            (vec!["planner"], "role"),
            (vec!["a", "a"], "twice"),
            (vec!["a b"], "`a b`"),
            (vec![], "no robot"),
        ] {
            let list: Vec<String> = bad.iter().map(|s| s.to_string()).collect();
            let e = parse_robots(&list).expect_err("refused").to_string();
            assert!(e.contains(says) && e.starts_with("--robots"), "{e}");
        }
    }

    #[test]
    fn endpoints_are_checked_against_tls() {
        for encrypted in ["quic", "tls"] {
            let mut s = spec(false);
            s.listen = format!("{encrypted}/0.0.0.0:7447");
            let e = s.validate().expect_err("without --tls").to_string();
            assert!(
                e.starts_with("--listen") && e.contains("needs --tls"),
                "{e}"
            );
            let mut s = spec(true);
            s.listen = format!("{encrypted}/0.0.0.0:7447");
            s.connect = vec![format!("{encrypted}/10.0.0.1:7447")];
            s.validate().expect("either encrypted link with --tls");
        }
        for (listen, connect) in [("quic", "tcp"), ("quic", "tls"), ("tls", "quic")] {
            let mut s = spec(true);
            s.listen = format!("{listen}/0.0.0.0:7447");
            s.connect = vec![format!("{connect}/10.0.0.1:7447")];
            let e = s.validate().expect_err("another link").to_string();
            let says = format!("listens on {listen}/");
            assert!(e.starts_with("--connect") && e.contains(&says), "{e}");
        }
        let mut s = spec(true);
        s.listen = "tcp/0.0.0.0:7447".into();
        let e = s.validate().expect_err("--tls on tcp/").to_string();
        assert!(e.starts_with("--listen") && e.contains("quic/"), "{e}");
        // A rotation keeps the robot's own endpoints, checked the same way.
        let client = |connect: &[&str], tls| ClientLink {
            connect: connect.iter().map(|c| c.to_string()).collect(),
            tls,
            valid_days: 1,
        };
        client(&["quic/10.0.0.1:7447"], true)
            .validate()
            .expect("quic/ with certificates");
        client(&["tcp/10.0.0.1:7447"], false)
            .validate()
            .expect("tcp/ without");
        for (connect, tls, says) in [
            (&["quic/10.0.0.1:7447"][..], false, "needs --tls"),
            (&["tcp/10.0.0.1:7447"][..], true, "quic/"),
            (
                &["quic/10.0.0.1:7447", "tls/10.0.0.1:7447"][..],
                true,
                "listens on quic/",
            ),
            (&[][..], true, "no endpoint"),
        ] {
            let e = client(connect, tls)
                .validate()
                .expect_err("refused")
                .to_string();
            assert!(
                e.starts_with("--connect") && e.contains(says),
                "{connect:?}: {e}"
            );
        }
        assert_eq!(default_listen(true, &[]), "quic/0.0.0.0:7447");
        assert_eq!(default_listen(false, &[]), "tcp/0.0.0.0:7447");
        let tls_client = ["tls/192.168.1.10:7447".to_string()];
        assert_eq!(default_listen(true, &tls_client), "tls/0.0.0.0:7447");
        let e = default_connect("tcp/0.0.0.0:7447")
            .expect_err("every interface")
            .to_string();
        assert!(e.contains("--connect tcp/192.168.1.10:7447"), "{e}");
        assert_eq!(
            default_connect("tcp/127.0.0.1:7447").expect("loopback"),
            "tcp/127.0.0.1:7447"
        );
        for bad in [
            "127.0.0.1:7447",
            "udp/1.2.3.4:7447",
            "tcp/1.2.3.4",
            "tcp/1.2.3.4:http",
        ] {
            assert!(endpoint_parts("--listen", bad).is_err(), "{bad}");
        }
        assert_eq!(
            endpoint_parts("--connect", "tls/[::1]:7447?iface=eth0").expect("ipv6"),
            (Link::Tls, "::1".into())
        );
    }

    #[test]
    fn every_file_is_a_config_zenoh_reads() {
        for tls in [false, true] {
            let files = generate(&spec(tls), &mut rng()).expect("generates");
            let names: Vec<&str> = files.iter().map(|f| f.name.as_str()).collect();
            let mut expect = vec![
                "router.json5",
                "router-users.txt",
                "planner.json5",
                "operator.json5",
                "robot-tb3_0.json5",
                "robot-tb3_1.json5",
            ];
            if tls {
                expect.extend(["ca.pem", "ca-key.pem"]);
            }
            assert_eq!(names, expect);
            for f in files.iter().filter(|f| f.name.ends_with(".json5")) {
                let config = zenoh::Config::from_json5(&f.text)
                    .unwrap_or_else(|e| panic!("{} (tls {tls}): {e}", f.name));
                let text = format!("{config:?}");
                assert!(!text.is_empty());
            }
            let users = parse_users(&files[1].text);
            assert_eq!(users.len(), 4);
            assert!(users.values().all(|p| p.len() == PASSWORD_CHARS));
            let robot = &files[4].text;
            assert!(robot.contains(&users["tb3_0"]) && !robot.contains(&users["tb3_1"]));
            assert!(robot.contains("\"user\": \"tb3_0\""));
        }
    }

    #[test]
    fn the_acl_denies_by_default_and_names_each_robots_own_keys() {
        let acl = access_control(&Keys::default(), &spec(true).robots, true);
        assert_eq!(acl["default_permission"], "deny");
        let rules = acl["rules"].as_array().expect("rules");
        let rule = |id: &str| {
            rules
                .iter()
                .find(|r| r["id"] == id)
                .unwrap_or_else(|| panic!("{id}"))
        };
        assert_eq!(
            rule("robot-tb3_1-puts")["key_exprs"],
            json!(["fleet/tb3_1/scan", "fleet/tb3_1/odom", "fleet/tb3_1/goal"])
        );
        assert_eq!(rule("robot-tb3_1-receives")["flows"], json!(["egress"]));
        let subjects = acl["subjects"].as_array().expect("subjects");
        let s = subjects
            .iter()
            .find(|s| s["id"] == "robot-tb3_1")
            .expect("subject");
        assert_eq!(s["usernames"], json!(["tb3_1"]));
        assert_eq!(s["cert_common_names"], json!(["tb3_1"]));
        // No rule lets anyone put a command but the planner.
        for r in rules {
            let puts = r["messages"]
                .as_array()
                .expect("messages")
                .contains(&json!("put"));
            let cmd = r["key_exprs"].to_string().contains("cmd");
            if puts && cmd && r["flows"] == json!(["ingress"]) {
                assert_eq!(r["id"], "planner-puts");
            }
        }
    }

    #[test]
    fn rotation_changes_one_password_and_keeps_the_others() {
        let s = spec(true);
        let files = generate(&s, &mut rng()).expect("generates");
        let find = |name: &str| {
            files
                .iter()
                .find(|f| f.name == name)
                .expect(name)
                .text
                .clone()
        };
        let ca = Pem {
            cert: find(CA_FILE),
            key: find(CA_KEY_FILE),
        };
        let robot = RobotId::new("tb3_1").expect("id");
        let mut other_rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let link = ClientLink {
            connect: s.connect.clone(),
            tls: s.tls,
            valid_days: s.valid_days,
        };
        let out =
            rotate(&link, &robot, &find(USERS_FILE), Some(ca), &mut other_rng).expect("rotates");
        let (before, after) = (parse_users(&find(USERS_FILE)), parse_users(&out[0].text));
        assert_ne!(before["tb3_1"], after["tb3_1"]);
        for u in ["tb3_0", "planner", "operator"] {
            assert_eq!(before[u], after[u]);
        }
        assert_eq!(out[1].name, "robot-tb3_1.json5");
        assert!(out[1].text.contains(&after["tb3_1"]));
        let ghost = RobotId::new("tb3_9").expect("id");
        let e =
            rotate(&link, &ghost, &find(USERS_FILE), None, &mut other_rng).expect_err("unknown");
        assert!(e.to_string().contains("--force"), "{e}");
    }

    #[test]
    fn files_are_private_and_never_silently_replaced() {
        use std::os::unix::fs::PermissionsExt as _;
        let tmp = tempfile::tempdir().expect("temp dir");
        let dir = tmp.path().join("fleet");
        let files = generate(&spec(false), &mut rng()).expect("generates");
        let written = write_files(&dir, &files, false, &[]).expect("writes");
        for p in &written {
            let mode = std::fs::metadata(p).expect("meta").permissions().mode() & 0o777;
            assert_eq!(mode, 0o600, "{}", p.display());
        }
        let e = write_files(&dir, &files, false, &[]).expect_err("exists");
        assert!(e.to_string().contains("--force"), "{e}");
        std::fs::set_permissions(&written[0], std::fs::Permissions::from_mode(0o644))
            .expect("chmod");
        write_files(&dir, &files, true, &[]).expect("forced");
        let mode = std::fs::metadata(&written[0])
            .expect("meta")
            .permissions()
            .mode()
            & 0o777;
        assert_eq!(mode, 0o600);
    }
}
