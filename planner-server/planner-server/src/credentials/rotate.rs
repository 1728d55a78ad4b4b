//! Rotating one robot's credentials in an existing fleet: a new password, and with TLS a new
//! certificate from the fleet's CA, leaving every other role's files as they are.

use super::{
    client_config, generated_json, parse_users, password, users_text, write_files, Authority,
    ClientLink, CredentialsError, FleetFile, Pem, Role, CA_FILE, CA_KEY_FILE, USERS_FILE,
};
use proto::RobotId;
use rand::Rng;
use std::path::{Path, PathBuf};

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
