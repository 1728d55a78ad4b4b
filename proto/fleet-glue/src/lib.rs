//! What every fleet process shares, in one place: the Zenoh session flags and the one way a
//! session is opened from them ([`flags`]), the environment variables ([`env`]), transport
//! errors, Ctrl-C and SIGTERM, logging,
//! settings files, a poison-proof mutex lock, and the planners' status query ([`status`]).

pub mod choice;
pub mod env;
pub mod flags;
pub mod link;
pub mod status;

pub use flags::{declare_error, declared_key, Mode, TransportError, ZenohArgs};
pub use link::Link;

use serde::de::DeserializeOwned;
use std::path::Path;
use std::sync::{Mutex, MutexGuard};

/// Resolves on Ctrl-C or SIGTERM (what systemd sends).
pub async fn shutdown_signal() {
    #[cfg(unix)]
    {
        let mut term =
            match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
                Ok(s) => s,
                Err(e) => {
                    tracing::warn!(error = %e, "cannot watch SIGTERM; Ctrl-C only");
                    let _ = tokio::signal::ctrl_c().await;
                    return;
                }
            };
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {}
            _ = term.recv() => {}
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}

/// Logs to standard error through `tracing`, with colours only on a terminal. Quiet by
/// default (warnings and errors only); `verbose` 1 adds this project's info lines, 2 its debug
/// lines, 3 everything of every crate. `RUST_LOG`, when set, decides instead.
pub fn init_tracing(verbose: u8) {
    use std::io::IsTerminal;
    // A peer or client that starts before anyone it could connect to is up makes zenoh warn
    // that its scouting delay elapsed; it goes on connecting as it should, so at the quiet
    // level that one warning is left out.
    let filter = match verbose {
        0 => "warn,zenoh::net::runtime::orchestrator=error",
        1 => "warn,planner_server=info,planner_core=info,robot_agent=info,fleet_swarm=info,fleet_glue=info",
        2 => "info,planner_server=debug,planner_core=debug,robot_agent=debug,fleet_swarm=debug,fleet_glue=debug,zenoh=warn",
        _ => "debug",
    };
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(filter)),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
}

/// Locks a mutex, recovering it if a panicking thread poisoned it: every value behind our
/// locks is valid after any single update.
pub fn lock_unpoisoned<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Why a settings file was refused.
#[derive(Debug, thiserror::Error)]
pub enum SettingsFileError {
    #[error("{path}: cannot read: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// toml's message names the key and gives line and column.
    #[error("{path}: {reason}")]
    Parse { path: String, reason: String },
}

/// The settings in the TOML file at `path`, or `T`'s defaults when there is none: what the
/// binaries start from before their flags override single fields.
pub fn settings_file<T: DeserializeOwned + Default>(
    path: Option<&Path>,
) -> Result<T, SettingsFileError> {
    let Some(path) = path else {
        return Ok(T::default());
    };
    let text = std::fs::read_to_string(path).map_err(|source| SettingsFileError::Read {
        path: path.display().to_string(),
        source,
    })?;
    settings_text(&path.display().to_string(), &text)
}

/// The settings in `text`, the TOML of the file at `origin` (named in errors): the one parser
/// behind [`settings_file`].
pub fn settings_text<T: DeserializeOwned>(
    origin: &str,
    text: &str,
) -> Result<T, SettingsFileError> {
    toml::from_str(text).map_err(|e| SettingsFileError::Parse {
        path: origin.to_owned(),
        reason: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Default, PartialEq, serde::Deserialize)]
    #[serde(default, deny_unknown_fields)]
    struct Example {
        rate_hz: f64,
    }

    #[test]
    fn a_settings_file_names_itself_and_the_bad_key() {
        assert_eq!(
            settings_file::<Example>(None).expect("defaults"),
            Example::default()
        );
        let tmp = tempfile::tempdir().expect("temp dir");
        let dir = tmp.path();
        let file = dir.join("s.toml");
        std::fs::write(&file, "rate_hz = 5.0\nrate = 1\n").expect("write");
        let err = settings_file::<Example>(Some(&file)).expect_err("unknown key");
        let text = err.to_string();
        assert!(text.contains("s.toml") && text.contains("rate"), "{text}");
        std::fs::write(&file, "rate_hz = 5.0\n").expect("write");
        assert_eq!(
            settings_file::<Example>(Some(&file)).expect("valid"),
            Example { rate_hz: 5.0 }
        );
        let missing = settings_file::<Example>(Some(&dir.join("none.toml")));
        assert!(matches!(missing, Err(SettingsFileError::Read { .. })));
    }
}
