//! The environment variables the fleet's binaries read: each is parsed from its value, passed
//! in (so that tests never touch the process's environment), and read from the process in one
//! place, [`var`]. A variable that is unset, empty or only blanks counts as unset, as ROS 2
//! reads `ROS_DOMAIN_ID`; any other value that cannot be used is refused, naming the variable.
//!
//! Precedence, wherever a variable stands for a flag: the flag, then the variable, then the
//! settings or `--config` file, then the default.

use std::ffi::{OsStr, OsString};
use std::str::FromStr;

/// The fleet's router(s), as `-e/--connect` gives them: one Zenoh endpoint, or several
/// separated by commas (`tcp/10.0.0.5:7447,tcp/10.0.0.6:7447`). Used when no `-e` is given.
pub const FLEET_ROUTER: &str = "FLEET_ROUTER";

/// A variable whose value cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("environment variable {name}={value:?}: {reason}")]
pub struct EnvError {
    pub name: &'static str,
    /// The value as given (lossily, if it was not UTF-8).
    pub value: String,
    pub reason: String,
}

/// The value of `name` in this process's environment; `None` when unset.
pub fn var(name: &str) -> Option<OsString> {
    std::env::var_os(name)
}

/// The text of variable `name`, whose value is `value`: `None` when unset, empty or blank;
/// refused when not UTF-8. Blanks around the text are dropped.
pub fn text<'a>(name: &'static str, value: Option<&'a OsStr>) -> Result<Option<&'a str>, EnvError> {
    let Some(value) = value else {
        return Ok(None);
    };
    let text = value.to_str().ok_or_else(|| EnvError {
        name,
        value: value.to_string_lossy().into_owned(),
        reason: "is not UTF-8".into(),
    })?;
    let text = text.trim();
    Ok((!text.is_empty()).then_some(text))
}

/// `FLEET_ROUTER`'s endpoints, from its value: none when unset or empty; each one a Zenoh
/// endpoint (`tcp/10.0.0.5:7447`, `quic/host:7447`), or the whole value is refused.
pub fn fleet_router(value: Option<&OsStr>) -> Result<Vec<String>, EnvError> {
    let Some(text) = text(FLEET_ROUTER, value)? else {
        return Ok(Vec::new());
    };
    let bad = |reason: String| EnvError {
        name: FLEET_ROUTER,
        value: text.to_string(),
        reason,
    };
    text.split(',')
        .map(str::trim)
        .enumerate()
        .map(|(i, endpoint)| {
            if endpoint.is_empty() {
                return Err(bad(format!(
                    "endpoint {} is empty: give endpoints separated by single commas, e.g. tcp/10.0.0.5:7447,tcp/10.0.0.6:7447",
                    i + 1
                )));
            }
            zenoh::config::EndPoint::from_str(endpoint)
                .map(|_| endpoint.to_string())
                .map_err(|e| {
                    bad(format!(
                        "`{endpoint}` is not a Zenoh endpoint ({e}): write it as -e takes it, e.g. tcp/10.0.0.5:7447"
                    ))
                })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn os(s: &str) -> Option<&OsStr> {
        Some(OsStr::new(s))
    }

    #[test]
    fn unset_empty_and_blank_are_unset() {
        for value in [None, os(""), os("  ")] {
            assert_eq!(fleet_router(value), Ok(vec![]), "{value:?}");
        }
    }

    #[test]
    fn one_or_several_endpoints_are_read() {
        assert_eq!(
            fleet_router(os("tcp/10.0.0.5:7447")),
            Ok(vec!["tcp/10.0.0.5:7447".to_string()])
        );
        assert_eq!(
            fleet_router(os(" tcp/10.0.0.5:7447 , quic/router.local:7447")),
            Ok(vec![
                "tcp/10.0.0.5:7447".to_string(),
                "quic/router.local:7447".to_string()
            ])
        );
    }

    #[test]
    fn a_bad_value_is_refused_naming_the_variable_and_why() {
        for (value, why) in [
            ("10.0.0.5:7447", "not a Zenoh endpoint"),
            (
                "tcp/10.0.0.5:7447,,tcp/10.0.0.6:7447",
                "endpoint 2 is empty",
            ),
            ("tcp/10.0.0.5:7447,", "endpoint 2 is empty"),
        ] {
            let e = fleet_router(os(value)).expect_err(value);
            assert_eq!(e.name, FLEET_ROUTER);
            let text = e.to_string();
            assert!(
                text.contains("FLEET_ROUTER") && text.contains(why),
                "{value}: {text}"
            );
        }
    }

    #[cfg(unix)]
    #[test]
    fn a_value_that_is_not_utf8_is_refused() {
        use std::os::unix::ffi::OsStrExt;
        let e = fleet_router(Some(OsStr::from_bytes(b"tcp/\xff:7447"))).expect_err("refused");
        assert!(e.to_string().contains("not UTF-8"), "{e}");
    }
}
