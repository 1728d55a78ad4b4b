//! What `fleet-credentials` is asked for and what it hands back: the roles and their user
//! names, the fleet to generate (or the link a rotation keeps), the output files and their
//! names, and the check of the robot list.

use super::CredentialsError;
use proto::keys::Keys;
use proto::RobotId;

/// The user names of the two roles that are not robots (and so ids no robot may take).
pub const PLANNER_USER: &str = "planner";
pub const OPERATOR_USER: &str = "operator";

/// The router's user/password dictionary: `user:password` lines, as zenoh reads it.
pub const USERS_FILE: &str = "router-users.txt";
pub const ROUTER_FILE: &str = "router.json5";
pub const CA_FILE: &str = "ca.pem";
pub const CA_KEY_FILE: &str = "ca-key.pem";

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

impl FleetSpec {
    /// Every role: the planner, the operator, then the robots in the order given.
    pub fn roles(&self) -> Vec<Role> {
        let mut roles = vec![Role::Planner, Role::Operator];
        roles.extend(self.robots.iter().cloned().map(Role::Robot));
        roles
    }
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
