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
//! | robot X | `P/X/{scan,odom,goal}`, token `P/X/alive` | `P/X/{cmd,goal,nominal}`, planner tokens |
//! | planner | `P/*/{cmd,telemetry,goal_event}`, status replies and queries, token `P/planner/*/alive` | every robot's scan, odom, goal, token; the other planners' tokens; status queries and replies |
//! | operator | `P/*/{goal,nominal}`, status queries | `P/*/{telemetry,goal_event}`, status replies |
//!
//! Declarations (subscribers, queryables, liveliness subscribers and queries) pass for every
//! known user under `P/**`: they carry key names, never data, and routing needs them in both
//! directions. Everything else, and everything from or to anyone not in the dictionary, is
//! denied.

mod acl;
mod endpoints;
mod error;
mod files;
mod pki;
mod render;
mod rotate;
mod spec;
mod users;

pub use acl::access_control;
pub use endpoints::{default_connect, default_listen, TLS_LINK_WARNING};
pub use error::CredentialsError;
pub use files::write_files;
pub use pki::{Authority, Pem};
pub use render::{client_config, generated_json, router_config};
pub use rotate::{rotate, rotate_into};
pub use spec::{
    parse_robots, ClientLink, FleetFile, FleetSpec, Role, CA_FILE, CA_KEY_FILE, OPERATOR_USER,
    PLANNER_USER, ROUTER_FILE, USERS_FILE,
};
pub use users::{parse_users, password, users_text};

use endpoints::router_hosts;
use rand::Rng;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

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

/// Generates a new fleet into `dir` (see [`generate`] and [`write_files`]).
pub fn generate_into(
    dir: &Path,
    spec: &FleetSpec,
    force: bool,
) -> Result<Vec<PathBuf>, CredentialsError> {
    let files = generate(spec, &mut rand::rng())?;
    write_files(dir, &files, force, &[])
}

#[cfg(test)]
mod tests;
