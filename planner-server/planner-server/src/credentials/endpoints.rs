//! Where each part of the fleet listens and dials: the endpoints given on the command line,
//! checked against each other and against `--tls`, the defaults when none is given, and the
//! host names the router's certificate must cover.

use super::{ClientLink, CredentialsError, FleetSpec};
use fleet_glue::Link;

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
pub(super) fn endpoint_parts(
    flag: &'static str,
    endpoint: &str,
) -> Result<(Link, String), CredentialsError> {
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
}

impl ClientLink {
    /// Checks the endpoints: at least one, all on one link, an encrypted one exactly when
    /// `tls`.
    pub(super) fn validate(&self) -> Result<(), CredentialsError> {
        let first = self.connect.first().ok_or_else(no_connect)?;
        let link = link_of("--connect", first, self.tls)?;
        validate_connect(&self.connect, link)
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

/// The names the router's certificate is valid for: the hosts of every connect endpoint,
/// and loopback.
pub(super) fn router_hosts(connect: &[String]) -> Result<Vec<String>, CredentialsError> {
    let mut hosts = vec!["localhost".to_string(), "127.0.0.1".to_string()];
    for c in connect {
        let (_, host) = endpoint_parts("--connect", c)?;
        if !hosts.contains(&host) {
            hosts.push(host);
        }
    }
    Ok(hosts)
}
